"""Benchmark of the SEL model: vector-field evaluation (one jitted call from
Python; inside a compiled 1000-evaluation loop, alone and per state of a vmapped batch of
16), compile times, a 5 s simulation with diffrax (Tsit5 and the Rosenbrock-W ROS34PW2)
and with the JAX-native variable-order BDF (`solver="bdf"`, at the common tolerances and
at 10x tighter ones, whose error is at or below LSODA's), and the same simulation with
scipy.integrate.solve_ivp (LSODA and Radau, and BDF: the algorithm of `solver="bdf"`, as a
cross-check of where its speed comes from) calling the same jitted vector field, measured
in the same process; every solver's error against a tight Tsit5 reference (rtol 1e-11).

Usage: python benchmarks/bench_model.py [--speeds 75 5] [--json out.json]
Workload at each speed: straight running from the exact trim with a 5 mm upward offset of
the main frame (in-plane transient: bounce, pitch, wheel hop; the lateral states stay at
zero by symmetry). Tolerances rtol 1e-6, atol 1e-8 for every solver (bdf_tight: 1e-7,
1e-9). Times: medians of
warm runs (10 for diffrax, 9 for scipy after one untimed run that compiles the field for
the argument types scipy passes). The error is the
largest over states of max_t |y - y_ref| / (max_t |y_ref| + 1e-6) at the 501 save times.
"""

import argparse
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from _common import report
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
    ap.add_argument("--speeds", type=float, nargs="+", default=[75.0, 5.0])
    args = ap.parse_args()
    res = {"machine": "2-core CPU (this project's dev/CI machine class)", "float": "float64"}
    params, _ = mv.analysis.calibrate_rear_free_length(mv.default_parameters())
    model = SELModel(params)
    jtrim = eqx.filter_jit(trim)
    T = args.duration
    ts = jnp.linspace(0.0, T, 501)
    sims = {
        name: eqx.filter_jit(lambda y, inp, s=solver, r=rtol, a=atol: simulate(
            model, y, T, ts, inputs=inp, solver=s, rtol=r, atol=a, max_steps=400_000))
        for name, solver, rtol, atol in (("tsit5", "tsit5", 1e-6, 1e-8),
                                         ("ros34pw2", "ros34pw2", 1e-6, 1e-8),
                                         ("bdf", "bdf", 1e-6, 1e-8),
                                         ("bdf_tight", "bdf", 1e-7, 1e-9),
                                         ("reference", "tsit5", 1e-11, 1e-13))}
    vf = jax.jit(lambda t, y, inp: model.vector_field(t, y, inp))
    for speed in args.speeds:
        key = f"{speed:g}_m_s"
        r = res[key] = {}
        tr = jtrim(model, jnp.array(speed), jnp.array(0.0), Inputs(da_m=0.015))
        y0 = tr.y.at[model.index("z")].add(0.005)
        inputs = tr.inputs
        if "vector_field_compile_s" not in res:
            t0 = time.perf_counter()
            vf.lower(0.0, y0, inputs).compile()
            res["vector_field_compile_s"] = time.perf_counter() - t0
            vf(0.0, y0, inputs).block_until_ready()
            res["vector_field_eval_ms"] = 1e3 * median_time(lambda: vf(0.0, y0, inputs), 200)
            # the cost inside a compiled loop (what a diffrax solver pays per evaluation),
            # alone and per state of a vmapped batch of 16
            for batch in (1, 16):
                loop = jax.jit(lambda y: jax.lax.fori_loop(0, 1000, lambda i, y: y + 1e-9 * (
                    jax.vmap(lambda yy: model.vector_field(0.0, yy, inputs))(y)), y))
                yb = jnp.tile(y0, (batch, 1))
                loop(yb).block_until_ready()
                res[f"vector_field_in_loop_us_per_state_batch{batch}"] = 1e3 * median_time(
                    lambda yb=yb, loop=loop: loop(yb), 5) / batch
        ref = np.asarray(sims["reference"](y0, inputs).ys)
        scale = np.abs(ref).max(axis=0) + 1e-6

        def error(ys):
            return float((np.abs(np.asarray(ys) - ref) / scale).max())

        for name in ("tsit5", "ros34pw2", "bdf", "bdf_tight"):
            t0 = time.perf_counter()
            sim = sims[name](y0, inputs)
            jax.block_until_ready(sim.ys)
            r[f"{name}_compile_plus_first_run_s"] = time.perf_counter() - t0
            r[f"{name}_s"] = median_time(lambda f=sims[name]: f(y0, inputs).ys, 10)
            r[f"{name}_steps"] = int(sim.num_steps)
            r[f"{name}_error"] = error(sim.ys)
            if name.startswith("bdf"):
                r[f"{name}_nfev"] = int(sim.stats["nfev"])
                r[f"{name}_njev"] = int(sim.stats["njev"])
        fastest = min(r["tsit5_s"], r["ros34pw2_s"])

        def f_np(t, y):
            return np.asarray(vf(t, jnp.asarray(y), inputs))

        for method in ("LSODA", "Radau", "BDF"):
            # One untimed run first: it compiles the jitted field for the argument types this
            # method passes (a first Radau run took 5.5 s instead of 0.8 s from retracing).
            solve_ivp(f_np, (0.0, T), np.asarray(y0), method=method, rtol=1e-6, atol=1e-8,
                      t_eval=np.asarray(ts))
            runs = []
            for _ in range(9):
                t0 = time.perf_counter()
                out = solve_ivp(f_np, (0.0, T), np.asarray(y0), method=method, rtol=1e-6,
                                atol=1e-8, t_eval=np.asarray(ts))
                runs.append(time.perf_counter() - t0)
            dt = float(np.median(runs))
            r[f"scipy_{method}_runs_s"] = runs
            r[f"scipy_{method}_s"] = dt
            r[f"scipy_{method}_nfev"] = int(out.nfev)
            r[f"scipy_{method}_success"] = bool(out.success)
            r[f"scipy_{method}_error"] = error(out.y.T)
            r[f"ratio_scipy_{method}_over_tsit5"] = dt / r["tsit5_s"]
            r[f"ratio_scipy_{method}_over_fastest_diffrax"] = dt / fastest
            r[f"ratio_scipy_{method}_over_bdf"] = dt / r["bdf_s"]
            r[f"ratio_scipy_{method}_over_bdf_tight"] = dt / r["bdf_tight_s"]
        print(key, r, flush=True)
    report(res, args.json)


if __name__ == "__main__":
    main()
