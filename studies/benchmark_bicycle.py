"""Convergence of the SEL engine to the Whipple benchmark bicycle (Meijaard et al. 2007).

For slip tyres of growing normalised stiffness C (cornering and longitudinal, per unit
load) with relaxation length 1/C, trim upright straight running at 1..10 m/s, linearise
(jacfwd) and compare the capsize, weave and castor eigenvalues with the published Table 2.
Writes benchmark_bicycle.json and benchmark_bicycle.md into --out (the same code path as
`motovg reproduce`).

Usage: python studies/benchmark_bicycle.py [--out results/]
"""

import argparse

from motovg_jax.app.figure_studies import run_benchmark_bicycle

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results")
    print(run_benchmark_bicycle(ap.parse_args().out)["benchmark_table"])
