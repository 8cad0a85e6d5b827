"""Which closed-loop mode is the compensator's? For every committed design summary of a
results folder (the fixed K(s), blended and scheduled optima, and the paper's design), on
the 21 optimisation points: the least damping ratio of the modes whose participation in
the compensator's two states is above one half (``design.compensator_mode_damping``:
participation factors |l_k,i v_k,i|, scale-free), the damping ratio and the share of the
mode with the largest share (``analysis.compensator_dominant``: the mode the
compensator-mode constraint watches under the default rule), beside the damping ratio of the mode
the optimiser followed as the "compensator" reference (the summary's continuation) and
that mode's compensator share.
A check of the design protocol's compensator-mode constraint (zeta >= 0.2; docs/design.md
"The compensator mode": under the default rule it is applied to the mode the compensator's
states dominate, under ``compensator_mode="followed"`` to the followed reference).

Usage: python studies/compensator_mode_check.py benchmarks/results/design/spring [--json F]
"""

import argparse
import json
from pathlib import Path

import numpy as np

import motovg_jax as mv
from motovg_jax import design as D
from motovg_jax.control import compensator_at
from motovg_jax.models import Inputs, SELModel


def check(folder):
    folder = Path(folder)
    sums = {p.stem.replace("_summary", ""): json.loads(p.read_text())
            for p in sorted(folder.glob("*_summary.json"))}
    s0 = next(iter(sums.values()))
    model = SELModel(mv.calibrated_parameters(), actuator_path=s0["actuator_path"])
    grid = s0["optimisation_grid"]
    pts = [(v, np.deg2rad(r)) for r in grid["rolls_deg"] for v in grid["speeds_m_s"]]
    out = {"folder": str(folder), "actuator_path": s0["actuator_path"], "designs": {}}
    designs = {"paper": (None, None)}
    designs.update({k: (folder / f"{k}_summary.json", s) for k, s in sums.items()})
    for name, (path, summ) in designs.items():
        if path is None:
            m, comp = model, mv.CompensatorParams()
            refs = None
        else:
            d = D.read_design_file(path)
            m, comp = d.apply(model)
            c = summ["continuation"]
            refs = np.asarray(c["refs_re"]) + 1j * np.asarray(c["refs_im"])
        rows = []
        for i, (v, r) in enumerate(pts):
            da0 = mv.control.offset_at(comp, v, r)
            tr = mv.trim_continuation(m, float(v), float(r), Inputs(da_m=float(da0)))
            lin = mv.linearise(m, tr.y, tr.inputs)
            A = np.asarray(mv.feedback(lin, compensator_at(comp, m.state_names, tr.y)).A)
            ev, V = np.linalg.eig(A)
            share = np.asarray(mv.analysis.compensator_shares(V))
            zeta = -ev.real / np.abs(ev)
            kd = int(mv.analysis.compensator_dominant(ev, V, 2))
            row = {"speed_m_s": float(v), "roll_deg": float(np.rad2deg(r)),
                   "compensator_modes_zeta_min": D.compensator_mode_damping(ev, V),
                   "dominant": [float(ev[kd].real), float(ev[kd].imag)],
                   "dominant_zeta": float(zeta[kd]), "dominant_share": float(share[kd])}
            if refs is not None:
                k = int(np.argmin(np.abs(ev - refs[i, 2])))
                row.update(followed=[float(ev[k].real), float(ev[k].imag)],
                           followed_zeta=float(zeta[k]),
                           followed_compensator_share=float(share[k]))
            rows.append(row)
        zs = [r["compensator_modes_zeta_min"] for r in rows
              if r["compensator_modes_zeta_min"] is not None]
        out["designs"][name] = {
            "compensator_modes_zeta_min": min(zs) if zs else None,
            "dominant_zeta_min": min(r["dominant_zeta"] for r in rows),
            "dominant_share_min": min(r["dominant_share"] for r in rows),
            "followed_compensator_share_max": (max(r["followed_compensator_share"]
                                                   for r in rows) if refs is not None
                                               else None),
            "points": rows}
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    mv.enable_compilation_cache()
    res = check(a.folder)
    for name, d in res["designs"].items():
        print(f"{name:12s} least damping of the compensator's modes "
              f"{d['compensator_modes_zeta_min']}; of its dominant mode "
              f"{d['dominant_zeta_min']:.4f} (least share {d['dominant_share_min']:.3f}); "
              f"the followed reference's largest compensator share "
              f"{d['followed_compensator_share_max']}")
    if a.json:
        from motovg_jax.app.io import write_json

        write_json(a.json, res, indent=1)
