"""The scheduled family's study of docs/design.md ("The scheduled family") on one actuator
path: the minimax over the schedule's coefficients from the paper's design and from the
fixed K(s) study's optimum (its compensator_summary.json in --out), the winner verified
on the 207-point grid and in the nonlinear forced run; writes scheduled_summary.json,
scheduled_history.json and the figures (scheduled_schedule.png: the schedule).

Usage: python studies/design_scheduled.py --actuator-path spring \
    --out benchmarks/results/design/spring
"""

import argparse
import json
import time
from pathlib import Path

import motovg_jax as mv
from motovg_jax.app import run_study
from motovg_jax.design import SLSQP, StopRule, continuation_of, design_vector
from motovg_jax.models import SELModel

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--actuator-path", choices=("spring", "unit"), default="spring")
    ap.add_argument("--out", default="results/design")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--compensator-mode", choices=mv.design.COMPENSATOR_MODES,
                    default="dominant",
                    help="the compensator-mode constraint's mode (docs/design.md \"The "
                         "compensator mode\"): the one its states dominate, or the followed "
                         "reference")
    a = ap.parse_args()
    mv.enable_compilation_cache()
    t0 = time.perf_counter()
    ks = Path(a.out) / "compensator_summary.json"
    starts = {"paper": (design_vector(), None)}
    if ks.exists():  # the K(s) optimum as a constant schedule, on its own path's modes
        k = json.loads(ks.read_text())
        starts["compensator_optimum"] = (design_vector(k["optimised"]["x"]),
                                         continuation_of(k))
    s = run_study("scheduled", a.out,
                  model=SELModel(mv.calibrated_parameters(), actuator_path=a.actuator_path),
                  solver=SLSQP(steps=a.steps, stop=StopRule()), starts=starts,
                  options={"compensator_mode": a.compensator_mode})
    o, p = s["optimised"], s["paper"]
    print(f"scheduled: worst weave zeta {o['opt_grid_worst_weave_zeta']:.4f} on the 21 points,"
          f" {o['verification']['worst_weave_zeta']:.4f} on the 207 (paper "
          f"{p['verification']['worst_weave_zeta']:.4f}); best start {s['best_start']}; "
          f"{s['convergence']['stop_reason']} after {s['convergence']['steps']} steps; "
          f"forced half time {o['forced']['ctl_half_time_s']:.3f} s (paper "
          f"{p['forced']['ctl_half_time_s']:.3f} s)")
    print(f"total {time.perf_counter() - t0:.0f} s")
