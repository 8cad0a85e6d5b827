"""Fig. 4: spring unit length and leverage ratio vs actuator displacement (paper §II-B).

Usage: python studies/fig04_spring_vs_da.py [--out results/]
Writes PNG + JSON + CSV through motovg_jax.app.figure_studies.run_fig4 (the same code path as
`motovg reproduce`).
"""

import argparse

from motovg_jax.app.figure_studies import run_fig4
from motovg_jax.app.io import dumps

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results")
    res = run_fig4(ap.parse_args().out)
    print(dumps(res, indent=1))
