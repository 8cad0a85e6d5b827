"""What "nominal" means (paper §IV-A): our nominal machine (da held at da0 = 15 mm, K = 0)
against the conventional rear suspension (da = 0: l = l0, no offset), and what the choice
changes in the trim, the modes and the controlled-machine comparisons of Figs 9-11.

Nothing is fitted. The root loci 7 -> 75 m/s at 15, 30, 45 deg are computed with da0 = 0
(the conventional unit) and with da0 = 15 mm (our nominal, and the controlled machine with
K(s) about it) on both actuator paths, and the counts of the paper's statements
(docs/compensator.md, C3-C7) are recomputed with the conventional unit as the baseline.

Usage: python studies/nominal_machine.py [--out results/nominal_machine.json] [--n 69]
"""

import argparse
import json
from pathlib import Path

import numpy as np

import motovg_jax as mv
from motovg_jax.analysis import root_loci
from motovg_jax.models import SELModel

ROLLS_DEG = (15.0, 30.0, 45.0)


def _zeta(lam):
    return -lam.real / np.abs(lam)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/nominal_machine.json"))
    ap.add_argument("--n", type=int, default=69, help="speeds 7 -> 75 m/s")
    args = ap.parse_args(argv)
    mv.enable_compilation_cache()
    params = mv.calibrated_parameters()
    speeds = np.linspace(7.0, 75.0, args.n)
    rolls = np.deg2rad(ROLLS_DEG)
    conv = root_loci(SELModel(params), speeds, rolls, da0_m=0.0, progress=True)
    ours = {p: root_loci(SELModel(params, actuator_path=p), speeds, rolls, da0_m=0.015,
                         progress=True) for p in ("spring", "unit")}
    base = ours["spring"]
    res = {"speeds_m_s": speeds.tolist(), "rolls_deg": list(ROLLS_DEG), "per_roll": []}
    for i, r in enumerate(ROLLS_DEG):
        row = {"roll_deg": r,
               "theta_trim_75_rad": {"da0_0": float(conv["theta_rad"][i][-1]),
                                     "da0_15mm": float(base["theta_rad"][i][-1])}}
        for m in ("weave", "wobble"):
            c, o = conv["nominal"][i][m], base["nominal"][i][m]
            row[f"{m}_75_da0_0"] = [float(c[-1].real), float(c[-1].imag)]
            row[f"{m}_75_da0_15mm"] = [float(o[-1].real), float(o[-1].imag)]
            row[f"{m}_max_abs_diff_1_s"] = float(np.nanmax(np.abs(c - o)))
            row[f"{m}_max_zeta_rel_diff"] = float(np.nanmax(np.abs(_zeta(c) / _zeta(o) - 1)))
        for p, lo in ours.items():
            zc = _zeta(lo["controlled"][i]["weave"])
            ok = np.isfinite(zc)
            out = {}
            for tag, ref in (("vs_da0_15mm", lo["nominal"][i]), ("vs_conventional",
                                                                 conv["nominal"][i])):
                zn = _zeta(ref["weave"])
                good = ok & np.isfinite(zn)
                hi = good & (speeds >= 50.0)
                wn, wc = _zeta(ref["wobble"]), _zeta(lo["controlled"][i]["wobble"])
                out[tag] = {"weave_better": int(np.sum(zc[good] > zn[good])),
                            "of": int(good.sum()),
                            "weave_better_high": int(np.sum(zc[hi] > zn[hi])),
                            "of_high": int(hi.sum()),
                            "wobble_max_rel_change": float(np.nanmax(np.abs(wc / wn - 1)))}
            row[f"controlled_{p}"] = out
        res["per_roll"].append(row)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1, allow_nan=False))
    for row in res["per_roll"]:
        print(f"roll {row['roll_deg']:g} deg: theta at 75 m/s {row['theta_trim_75_rad']}")
        for m in ("weave", "wobble"):
            print(f"  {m}: 75 m/s da0=0 {row[f'{m}_75_da0_0']}, da0=15mm "
                  f"{row[f'{m}_75_da0_15mm']}; max |d lambda| {row[f'{m}_max_abs_diff_1_s']:.4f}"
                  f" 1/s, max |d zeta|/zeta {row[f'{m}_max_zeta_rel_diff']:.4f}")
        for p in ("spring", "unit"):
            print(f"  controlled ({p}): {row[f'controlled_{p}']}")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
