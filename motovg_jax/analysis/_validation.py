"""Validation studies shared by the tests, the studies and ``motovg reproduce``."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..models import BENCHMARK_EIGENVALUES, benchmark_model
from ._linearise import linearise
from ._trim import trim

BENCHMARK_MODES = ("capsize", "weave", "castor")
_JTRIM = eqx.filter_jit(trim)
_JLIN = eqx.filter_jit(linearise)


def benchmark_bicycle_errors(stiffnesses=(1e2, 1e3, 1e4, 1e5), speeds=range(1, 11)):
    """Eigenvalues of the benchmark bicycle on the SEL engine vs Meijaard et al. (2007).

    For each normalised slip stiffness C (relaxation length 1/C) and speed: trim, jacfwd,
    eigenvalues; each published eigenvalue is matched to the nearest computed one.
    Returns a list of dicts (stiffness, speed, per-mode eigenvalue and relative error).
    """
    jtrim, jlin = _JTRIM, _JLIN
    rows = []
    for c in stiffnesses:
        m = benchmark_model(c)
        for v in speeds:
            tr = jtrim(m, jnp.array(float(v)), jnp.array(0.0))
            ev = np.linalg.eigvals(np.asarray(jlin(m, tr.y, tr.inputs).A))
            row = {"stiffness_per_rad": float(c), "speed_m_s": int(v),
                   "trim_residual": float(tr.residual)}
            for name, ref in zip(BENCHMARK_MODES, BENCHMARK_EIGENVALUES[v], strict=True):
                k = int(np.argmin(np.abs(ev - ref)))
                row[name] = [float(ev[k].real), float(abs(ev[k].imag))]
                row[f"{name}_rel_err"] = float(abs(ev[k] - ref) / abs(ref))
            rows.append(row)
    return rows


def benchmark_table(rows):
    """Markdown table of the maximum relative error per mode and stiffness."""
    lines = ["| C (1/rad) | capsize | weave | castor |", "|---|---|---|---|"]
    for c in sorted({r["stiffness_per_rad"] for r in rows}):
        sel = [r for r in rows if r["stiffness_per_rad"] == c]
        e = [max(r[f"{n}_rel_err"] for r in sel) for n in BENCHMARK_MODES]
        lines.append(f"| {c:.0e} | {e[0]:.2e} | {e[1]:.2e} | {e[2]:.2e} |")
    return "\n".join(lines) + "\n"
