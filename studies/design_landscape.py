"""The landscape the design optimiser walks on: worst-case weave damping over a kc x omega
grid (zeta = 0.5, da0 = 15 mm, shipped geometry) on the 21 optimisation points in one
vmapped call, and along da0 by continuation (docs/design.md).

Usage: python studies/design_landscape.py [--out results/] [--n 15]
Writes landscape.json and landscape.png through motovg_jax.app.run_landscape.
"""

import argparse

import motovg_jax as mv
from motovg_jax.app import run_landscape
from motovg_jax.app.io import dumps

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results")
    ap.add_argument("--n", type=int, default=15, help="kc and omega values each")
    a = ap.parse_args()
    mv.enable_compilation_cache()
    res = run_landscape(a.out, n_kc=a.n, n_omega=a.n)
    print(dumps({"kc_omega_s": res["kc_omega_s"], "da0": res["da0"],
                      "best_cell": max(max(r) for r in res["kc_omega"]["worst"])}, indent=1))
