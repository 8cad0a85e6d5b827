"""The design studies of docs/design.md ("Design that designs", "Robust design") on one
actuator path, in one process (the paper design's verification loci and forced runs
computed once and shared): the kc x omega landscape (either sign of kc, per roll line),
the multi-start K(s) study, the multi-start blended study, and the robust design from the
better of the two; then the comparison table (studies/design_table.py).

Usage: python studies/design_studies.py --actuator-path spring --out results/design_spring
       [--random-starts 2] [--steps 200] [--robust 8] [--held-out 24] [--no-robust]
       [--actuator-limits {envelope,relative,absolute}] [--no-forced-weave]
       [--method {slsqp,adam}]
(defaults: the default protocol of docs/design.md)
"""

import argparse
import json
import time
from pathlib import Path

import motovg_jax as mv
from motovg_jax.app import run_landscape, run_robust_study, run_study
from motovg_jax.design import SLSQP, Adam, StopRule
from motovg_jax.models import SELModel

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--actuator-path", choices=("spring", "unit"), default="spring")
    ap.add_argument("--out", default="results/design")
    ap.add_argument("--random-starts", type=int, default=2)
    ap.add_argument("--steps", type=int, default=None,
                    help="budget per start (default 30 with slsqp, 200 with adam)")
    ap.add_argument("--robust", type=int, default=8)
    ap.add_argument("--held-out", type=int, default=24)
    ap.add_argument("--robust-steps", type=int, default=200)
    ap.add_argument("--no-robust", action="store_true")
    ap.add_argument("--studies", default="compensator,blended")
    ap.add_argument("--actuator-limits", choices=mv.design.ACTUATOR_LIMITS,
                    default="envelope")
    ap.add_argument("--method", choices=mv.design.OPTIMISE_METHODS, default="slsqp")
    ap.add_argument("--no-forced-weave", dest="forced_weave", action="store_false",
                    help="drop the design-point constraint (the weave damping at 75 m/s, "
                         "15 deg at least the paper design's)")
    ap.add_argument("--compensator-mode", choices=mv.design.COMPENSATOR_MODES,
                    default="dominant",
                    help="the compensator-mode constraint's mode (docs/design.md \"The "
                         "compensator mode\"): the one its states dominate, or the followed "
                         "reference")
    a = ap.parse_args()
    if a.steps is None:
        a.steps = 30 if a.method == "slsqp" else 200
    mv.enable_compilation_cache()
    out = Path(a.out)
    opts = {"actuator_limits": a.actuator_limits, "forced_weave": a.forced_weave,
            "compensator_mode": a.compensator_mode}
    t0 = time.perf_counter()
    model = SELModel(mv.calibrated_parameters(), actuator_path=a.actuator_path)
    solver = (SLSQP(steps=a.steps, stop=StopRule()) if a.method == "slsqp" else
              Adam(steps=a.steps, stop=StopRule()))
    shared = {}
    summ = {}
    for study in a.studies.split(","):
        s = run_study(study, out, model=model, solver=solver, starts=a.random_starts,
                      options=opts, shared=shared)
        summ[study] = s
        print(f"{study}: best start {s['best_start']}, verified worst weave zeta "
              f"{s['optimised']['verification']['worst_weave_zeta']:.4f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    land = run_landscape(out, loci_paper=shared["loci_paper"], actuator_path=a.actuator_path)
    print(f"landscape done ({time.perf_counter() - t0:.0f} s)", flush=True)
    if not a.no_robust:
        best = max(summ.values(), key=lambda s: s["optimised"]["verification"]
                   ["worst_weave_zeta"])
        nominal = json.loads((out / f"{best['study']}_summary.json").read_text())
        r = run_robust_study(out, nominal, n_train=a.robust, n_test=a.held_out,
                             steps=a.robust_steps, loci_paper=shared["loci_paper"],
                             actuator_path=a.actuator_path,
                             loss_options=opts)
        print(f"robust done ({time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"total {time.perf_counter() - t0:.0f} s")
