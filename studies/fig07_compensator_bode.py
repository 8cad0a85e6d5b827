"""Fig. 7: frequency response of the compensator K(s) (paper §III).

Usage: python studies/fig07_compensator_bode.py [--out results/]
Writes PNG + JSON + CSV through motovg_jax.app.figure_studies.run_fig7 (the same code path as
`motovg reproduce`).
"""

import argparse

from motovg_jax.app.figure_studies import run_fig7
from motovg_jax.app.io import dumps

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results")
    res = run_fig7(ap.parse_args().out)
    print(dumps(res, indent=1))
