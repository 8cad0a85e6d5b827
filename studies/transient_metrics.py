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

from motovg_jax.analysis import decay_time, time_near_limit, window_decay_rate
from motovg_jax.app.io import source_commit, write_json

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "design"
T_FORCE_END_S = 2.75 * 2 * np.pi / 27.7  # the paper's 2.75 cycles at 27.7 rad/s
#: (centres (s), width (s)) of the two Gaussian windows
WINDOWS = (((0.95, 1.55), 0.10), ((1.0, 2.0), 0.15), ((0.9, 1.4), 0.08))
DA_LIMIT_M = 0.025


def metrics(t, yaw_rate, da):
    ref = float(yaw_rate[0])  # the run starts at the trim
    d = decay_time(t, yaw_rate, T_FORCE_END_S, x_ref=ref)
    dt = np.gradient(t)
    return {
        "decay_time_half_s": d["half_time_s"],
        "window_half_s": [float(np.log(2) / window_decay_rate(t, yaw_rate, c, w, ref))
                          for c, w in WINDOWS],
        "time_at_da_limit_step_s": float(np.sum(dt[np.abs(da) >= 0.99 * DA_LIMIT_M])),
        "time_at_da_limit_smooth_s": float(time_near_limit(t, da, DA_LIMIT_M)),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rows = []
    for path in ("spring", "unit"):
        for fam in ("compensator", "blended", "scheduled"):
            f = RESULTS / path / f"{fam}_forced.npz"
            if not f.exists():
                continue
            with np.load(f) as z:
                for who in (("paper", "optimised") if fam == "compensator" else
                            ("optimised",)):
                    m = metrics(z[f"{who}_t_s"], z[f"{who}_yaw_rate"], z[f"{who}_da_m"])
                    rows.append({"path": path, "design": "paper" if who == "paper" else
                                 f"{fam} optimum", **m})
    print("| path | design | half time, extrema fit (s) | half time, windows "
          + " / ".join(f"{c[0]:g}-{c[1]:g} s" for c, _ in WINDOWS)
          + " (s) | time at da limit, step / smooth (s) |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['path']} | {r['design']} | {r['decay_time_half_s']:.3f} | "
              + " / ".join(f"{x:.3f}" for x in r["window_half_s"])
              + f" | {r['time_at_da_limit_step_s']:.3f} / {r['time_at_da_limit_smooth_s']:.3f} |")
    if a.json:
        write_json(a.json, {"commit": source_commit(), "windows": [
            {"centres_s": list(c), "width_s": w} for c, w in WINDOWS], "rows": rows},
            indent=1)


if __name__ == "__main__":
    main()
