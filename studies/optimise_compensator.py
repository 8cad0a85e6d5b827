"""Optimise the compensator (kc, zeta, omega, da0) for the worst-case weave damping over
15-45 deg x 20-75 m/s, with the wobble, compensator-mode, ride-height and actuator
constraints (docs/design.md), from the paper's design, no control and two random starts,
each to the stationarity test; verify the best on the full grid and in the nonlinear
forced simulation at 75 m/s, 15 deg.

Usage: python studies/optimise_compensator.py [--out results/] [--steps 200] [--lr 0.03]
Writes compensator_{history,summary}.json and _convergence/_root_loci/_forced PNGs through
motovg_jax.app.run_study (the code path of `motovg optimise` and `motovg reproduce`).
"""

import argparse

from motovg_jax.app.cli import main

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--lr", type=float, default=0.03)
    a = ap.parse_args()
    raise SystemExit(main(["optimise", "--study", "compensator", "--out", a.out, "--steps",
                           str(a.steps), "--lr", str(a.lr), "--starts", "2", "--landscape"]))
