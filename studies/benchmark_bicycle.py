"""Convergence of the SEL engine to the Whipple benchmark bicycle (Meijaard et al. 2007).

For slip tyres of growing normalised stiffness C (cornering and longitudinal, per unit
load) with relaxation length 1/C, trim upright straight running at 1..10 m/s, linearise
(jacfwd) and compare the capsize, weave and castor eigenvalues with the published Table 2.
Writes benchmark_bicycle.json and benchmark_bicycle.md into --out.

Usage: python studies/benchmark_bicycle.py [--out results/]
"""

import argparse
import json
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from motovg_jax.analysis import linearise, trim
from motovg_jax.models import BENCHMARK_EIGENVALUES, benchmark_model

MODES = ("capsize", "weave", "castor")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jtrim, jlin = eqx.filter_jit(trim), eqx.filter_jit(linearise)
    rows = []
    for c in (1e2, 1e3, 1e4, 1e5):
        m = benchmark_model(c)
        for v in range(1, 11):
            tr = jtrim(m, jnp.array(float(v)), jnp.array(0.0))
            ev = np.linalg.eigvals(np.asarray(jlin(m, tr.y, tr.inputs).A))
            row = {"stiffness_per_rad": c, "speed_m_s": v, "trim_residual": float(tr.residual)}
            for name, ref in zip(MODES, BENCHMARK_EIGENVALUES[v], strict=True):
                k = int(np.argmin(np.abs(ev - ref)))
                row[name] = [float(ev[k].real), float(abs(ev[k].imag))]
                row[f"{name}_rel_err"] = float(abs(ev[k] - ref) / abs(ref))
            rows.append(row)
    (out / "benchmark_bicycle.json").write_text(json.dumps(rows, indent=1))
    lines = ["| C (1/rad) | max rel. error capsize | weave | castor | (over 1-10 m/s) |",
             "|---|---|---|---|---|"]
    for c in (1e2, 1e3, 1e4, 1e5):
        sel = [r for r in rows if r["stiffness_per_rad"] == c]
        e = [max(r[f"{n}_rel_err"] for r in sel) for n in MODES]
        lines.append(f"| {c:.0e} | {e[0]:.2e} | {e[1]:.2e} | {e[2]:.2e} | |")
    text = "\n".join(lines) + "\n"
    (out / "benchmark_bicycle.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
