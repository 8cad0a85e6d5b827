"""Benchmark of the SEL model (issue 3): vector-field evaluation, compile times, a 5 s
simulation at 75 m/s with diffrax, and the same simulation with scipy.integrate.solve_ivp
(LSODA and Radau) calling the same jitted vector field, measured in the same process.

Usage: python benchmarks/bench_model.py [--json out.json]
Workload: straight running at 75 m/s from the exact trim with a 5 mm upward offset of the
main frame (in-plane transient: bounce, pitch, wheel hop; the lateral states stay at zero
by symmetry). Tolerances rtol 1e-6, atol 1e-8 for every solver.
"""

import argparse
import json
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

import motovg_jax as mv
from motovg_jax.analysis import simulate, trim
from motovg_jax.models import Inputs, SELModel


def median_time(f, n=50):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        jax.block_until_ready(f())
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--duration", type=float, default=5.0)
    args = ap.parse_args()
    res = {"machine": "2-core CPU (this project's dev/CI machine class)", "float": "float64"}
    params, _ = mv.calibrate_rear_free_length(mv.default_parameters())
    model = SELModel(params)
    tr = eqx.filter_jit(trim)(model, jnp.array(75.0), jnp.array(0.0), Inputs(da_m=0.015))
    y0 = tr.y.at[model.index("z")].add(0.005)
    inputs = tr.inputs

    vf = jax.jit(lambda t, y: model.vector_field(t, y, inputs))
    t0 = time.perf_counter()
    vf.lower(0.0, y0).compile()
    res["vector_field_compile_s"] = time.perf_counter() - t0
    vf(0.0, y0).block_until_ready()
    res["vector_field_eval_ms"] = 1e3 * median_time(lambda: vf(0.0, y0), 200)

    ts = jnp.linspace(0.0, args.duration, 501)
    run = eqx.filter_jit(lambda y: simulate(model, y, args.duration, ts, inputs=inputs))
    t0 = time.perf_counter()
    sim = run(y0)
    jax.block_until_ready(sim.ys)
    res["simulate_compile_plus_first_run_s"] = time.perf_counter() - t0
    res["diffrax_tsit5_s"] = median_time(lambda: run(y0).ys, 5)
    res["diffrax_steps"] = int(sim.num_steps)

    def f_np(t, y):
        return np.asarray(vf(t, jnp.asarray(y)))

    for method in ("LSODA", "Radau"):
        t0 = time.perf_counter()
        out = solve_ivp(f_np, (0.0, args.duration), np.asarray(y0), method=method, rtol=1e-6,
                        atol=1e-8, t_eval=np.asarray(ts))
        dt = time.perf_counter() - t0
        res[f"scipy_{method}_s"] = dt
        res[f"scipy_{method}_nfev"] = int(out.nfev)
        res[f"scipy_{method}_success"] = bool(out.success)
        err = np.abs(out.y.T - np.asarray(sim.ys)).max(axis=0) / (
            np.abs(np.asarray(sim.ys)).max(axis=0) + 1e-6)
        res[f"scipy_{method}_max_rel_diff_vs_diffrax"] = float(err.max())
        res[f"ratio_scipy_{method}_over_diffrax"] = dt / res["diffrax_tsit5_s"]
    print(json.dumps(res, indent=1))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
