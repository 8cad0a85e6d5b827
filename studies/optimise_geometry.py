"""Optimise the compensator and the variable-geometry mechanism together (kc, zeta, omega,
da0 and the spring/actuator mounts p13, p21; docs/design.md), by default starting from the
compensator study's optimum (``--start results/compensator_summary.json``; the paper's
design without it); verify on the full grid and in the forced simulation.

Usage: python studies/optimise_geometry.py [--out results/] [--steps 40] [--start FILE]
"""

import argparse
from pathlib import Path

from motovg_jax.app.cli import main

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results")
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--lr", type=float, default=None,
                    help="default 0.01 from a --start optimum, 0.03 from the paper design")
    ap.add_argument("--start", default=None, help="a *_summary.json whose optimum starts us")
    a = ap.parse_args()
    start = a.start
    if start is None and (Path(a.out) / "compensator_summary.json").exists():
        start = str(Path(a.out) / "compensator_summary.json")
    lr = a.lr if a.lr is not None else (0.01 if start else 0.03)
    argv = ["optimise", "--study", "geometry", "--out", a.out, "--steps", str(a.steps),
            "--lr", str(lr)] + (["--start", start] if start else [])
    raise SystemExit(main(argv))
