"""Probe of what limits the diffrax step on the benchmark workload (straight running
at 75 m/s from the trim with a 5 mm bounce offset, 5 s): the fastest eigenvalues of df/dy
at the initial state, Tsit5's step counts at two tolerances (a step count that does not
fall with the tolerance means the step is stability-limited), and optionally implicit
diffrax solvers by name (e.g. Kvaerno5 Kvaerno3) at rtol 1e-6.

Usage: python benchmarks/probe_stiffness.py [Kvaerno5 ...]   (docs/model.md, Performance)
"""

import sys
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import motovg_jax as mv  # noqa: E402
from motovg_jax.analysis import trim  # noqa: E402
from motovg_jax.models import Inputs, SELModel  # noqa: E402


def main():
    params, _ = mv.analysis.calibrate_rear_free_length(mv.default_parameters())
    model = SELModel(params)
    tr = eqx.filter_jit(trim)(model, jnp.array(75.0), jnp.array(0.0), Inputs(da_m=0.015))
    y0 = tr.y.at[model.index("z")].add(0.005)
    inputs = tr.inputs
    J = jax.jacfwd(lambda y: model.vector_field(0.0, y, inputs))(y0)
    ev = np.linalg.eigvals(np.asarray(J))
    print("fastest eigenvalues (1/s):", np.round(sorted(ev, key=lambda z: -abs(z))[:8], 2))
    ts = jnp.linspace(0, 5, 501)
    term = diffrax.ODETerm(lambda t, y, a: model.vector_field(t, y, inputs))

    def run(solver, rtol):
        ctrl = diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2)
        f = eqx.filter_jit(lambda y: diffrax.diffeqsolve(
            term, solver, 0.0, 5.0, 1e-3, y, saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=ctrl, max_steps=100000))
        t0 = time.perf_counter()
        s = f(y0)
        jax.block_until_ready(s.ys)
        tc = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(3):
            s = f(y0)
            jax.block_until_ready(s.ys)
        return {"compile_s": round(tc, 1), "run_s": round((time.perf_counter() - t0) / 3, 4),
                "steps": int(s.stats["num_steps"]),
                "accepted": int(s.stats["num_accepted_steps"])}, s.ys

    for rtol in (1e-4, 1e-6):
        r, ys_ref = run(diffrax.Tsit5(), rtol)
        print("Tsit5", rtol, r, flush=True)
    for name in sys.argv[1:]:
        solver = getattr(diffrax, name)(root_finder=diffrax.VeryChord(rtol=1e-8, atol=1e-10))
        r, ys = run(solver, 1e-6)
        print(name, 1e-6, r, "max |y - y_Tsit5|", float(jnp.max(jnp.abs(ys - ys_ref))),
              flush=True)


if __name__ == "__main__":
    main()
