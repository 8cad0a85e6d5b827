"""Fig. 5: static actuation force vs swing-arm angle (paper §II-B).

Usage: python studies/fig05_actuator_force.py [--out results/]
Writes PNG + JSON + CSV through motovg_jax.app.figure_studies.run_fig5 (the same code path as
`motovg reproduce`).
"""

import argparse

from motovg_jax.app.figure_studies import run_fig5
from motovg_jax.app.io import dumps

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results")
    res = run_fig5(ap.parse_args().out)
    print(dumps(res, indent=1))
