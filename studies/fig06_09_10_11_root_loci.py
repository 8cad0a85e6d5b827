"""Figs 9, 10, 11 (root loci 7 -> 75 m/s at 15, 30, 45 deg, nominal and with K(s), modes
named and tracked) and Fig. 6 (da -> yaw-rate Nyquist at 75 m/s, 15 deg) (paper §IV-A).

Usage: python studies/fig06_09_10_11_root_loci.py [--out results/] [--n 69]
Writes PNG + JSON + CSV through motovg_jax.app.figure_studies.run_root_loci (the same code path as
`motovg reproduce`).
"""

import argparse

from motovg_jax.app.figure_studies import run_root_loci
from motovg_jax.app.io import dumps

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results")
    ap.add_argument("--n", type=int, default=69, help="number of speeds")
    a = ap.parse_args()
    res = run_root_loci(a.out, n_speeds=a.n)
    print(dumps(res, indent=1))  # strict JSON: complex numbers as {"re", "im"}
