"""The forced transient's metrics side by side, on the committed forced runs of the design
studies (``benchmarks/results/design/<path>/<family>_forced.npz``): the half time of the
summary (``analysis.decay_time``: a log-linear fit to the yaw rate's extrema after the
forcing, about the trim's yaw rate), the half time ln 2 / sigma of the smooth
``analysis.window_decay_rate`` at three window placements, and the time at the da limit
counted with a step (``actuator_metrics``'s rule, on the saved samples) and smoothly
(``analysis.time_near_limit``). A check of whether the smooth metrics, which a design
objective can differentiate, read what the reported ones read.

Usage: python studies/transient_metrics.py [--json benchmarks/results/transient_metrics.json]
"""

import argparse
from pathlib import Path

import numpy as np

import motovg_jax as mv
from motovg_jax import design as D
from motovg_jax.analysis import (
    decay_time,
    time_near_limit,
    weave_band_decay_rate,
    window_decay_rate,
)
from motovg_jax.app.io import source_commit, write_json
from motovg_jax.control import offset_at
from motovg_jax.models import Inputs, SELModel

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "design"
T_FORCE_END_S = 2.75 * 2 * np.pi / 27.7  # the paper's 2.75 cycles at 27.7 rad/s
#: (centres (s), width (s)) of the two Gaussian windows
WINDOWS = (((0.95, 1.55), 0.10), ((1.0, 2.0), 0.15), ((0.9, 1.4), 0.08))
DA_LIMIT_M = 0.025


def closed_loop_weave(path, summary_file):
    """The closed-loop weave eigenvalue (1/s) at 75 m/s, 15 deg of the design in
    ``summary_file`` (None: the paper's design): the eigenvalue nearest the optimiser's
    followed weave there (the paper's: nearest the uncontrolled weave)."""
    model = SELModel(mv.calibrated_parameters(), actuator_path=path)
    if summary_file is None:
        m, comp = model, mv.CompensatorParams()
        tr0 = mv.trim_continuation(model, 75.0, np.deg2rad(15.0), Inputs(da_m=0.015))
        ev0 = np.linalg.eigvals(np.asarray(mv.linearise(model, tr0.y, tr0.inputs).A))
        ref = ev0[np.argmin(np.abs(ev0 - (-0.84 + 27.09j)))]
    else:
        import json

        d = D.read_design_file(summary_file)
        m, comp = d.apply(model)
        c = json.loads(Path(summary_file).read_text())["continuation"]
        ref = complex(c["refs_re"][6][0], c["refs_im"][6][0])  # 75 m/s, 15 deg; weave
    v, r = 75.0, np.deg2rad(15.0)
    da0 = float(offset_at(comp, v, r))
    tr = mv.trim_continuation(m, v, r, Inputs(da_m=da0))
    return complex(mv.mode_eigenvalue(m, comp, da0, v, r, tr.y, ref))


def metrics(t, yaw_rate, da, weave):
    ref = float(yaw_rate[0])  # the run starts at the trim
    d = decay_time(t, yaw_rate, T_FORCE_END_S, x_ref=ref)
    dt = np.gradient(t)
    sw = float(weave_band_decay_rate(t, yaw_rate, abs(weave.imag), x_ref=ref))
    return {
        "decay_time_half_s": d["half_time_s"],
        "weave_band_half_s": float(np.log(2) / sw),
        "linear_weave": [weave.real, weave.imag],
        "linear_weave_half_s": float(np.log(2) / -weave.real),
        "window_half_s": [float(np.log(2) / window_decay_rate(t, yaw_rate, c, w, ref))
                          for c, w in WINDOWS],
        "time_at_da_limit_step_s": float(np.sum(dt[np.abs(da) >= 0.99 * DA_LIMIT_M])),
        "time_at_da_limit_smooth_s": float(time_near_limit(t, da, DA_LIMIT_M)),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    mv.enable_compilation_cache()
    rows = []
    for path in ("spring", "unit"):
        for fam in ("compensator", "blended", "scheduled"):
            f = RESULTS / path / f"{fam}_forced.npz"
            if not f.exists():
                continue
            with np.load(f) as z:
                for who in (("paper", "optimised") if fam == "compensator" else
                            ("optimised",)):
                    w = closed_loop_weave(path, None if who == "paper" else
                                          RESULTS / path / f"{fam}_summary.json")
                    m = metrics(z[f"{who}_t_s"], z[f"{who}_yaw_rate"], z[f"{who}_da_m"], w)
                    rows.append({"path": path, "design": "paper" if who == "paper" else
                                 f"{fam} optimum", **m})
    print("| path | design | half time, extrema fit (s) | weave-band half time (s) | linear "
          "weave at 75 m/s, 15 deg: lambda (1/s), ln 2 / abs(Re) (s) | half time, energy "
          "windows " + " / ".join(f"{c[0]:g}-{c[1]:g} s" for c, _ in WINDOWS)
          + " (s) | time at da limit, step / smooth (s) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        lw = complex(*r["linear_weave"])
        print(f"| {r['path']} | {r['design']} | {r['decay_time_half_s']:.3f} | "
              f"{r['weave_band_half_s']:.3f} | {lw.real:.3f} {lw.imag:+.2f}j, "
              f"{r['linear_weave_half_s']:.3f} | "
              + " / ".join(f"{x:.3f}" for x in r["window_half_s"])
              + f" | {r['time_at_da_limit_step_s']:.3f} / {r['time_at_da_limit_smooth_s']:.3f} |")
    if a.json:
        write_json(a.json, {"commit": source_commit(), "windows": [
            {"centres_s": list(c), "width_s": w} for c, w in WINDOWS], "rows": rows},
            indent=1)


if __name__ == "__main__":
    main()
