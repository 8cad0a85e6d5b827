"""Size of the traced vector field: StableHLO op counts of the field, its Jacobian, their
parts and one trim, for each multibody engine the model offers, with the seconds to trace
and lower each.

    python benchmarks/bench_field_ops.py [--engines lean reference] [--json out.json]

An op is one StableHLO operation in the lowered module's text (``jax.jit(f).lower(...)
.as_text()``), counted before XLA's own simplification: what tracing, lowering and the
first compiler passes are given. The state is the 75 m/s, 15 deg trim of the calibrated
machine (the op count does not depend on the values).
"""

import argparse
import inspect
import re
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from _common import report

import motovg_jax as mv
from motovg_jax import multibody as mb
from motovg_jax.analysis import trim
from motovg_jax.models import Inputs, SELModel

_OP = re.compile(r"=\s*\"?stablehlo\.|^\s*\"?stablehlo\.|=\s*\"?(func|chlo)\.|^\s*(func|chlo)\.")


def count_ops(text):
    """Number of operations in a StableHLO module's text."""
    return sum(1 for line in text.splitlines() if _OP.search(line))


def lowered(f, *args):
    t0 = time.perf_counter()
    text = eqx.filter_jit(f).lower(*args).as_text()
    return {"ops": count_ops(text), "trace_lower_s": round(time.perf_counter() - t0, 3)}


def _model(params, engine):
    if "engine" in inspect.signature(SELModel).parameters:
        return SELModel(params, engine=engine)
    if engine != "reference":
        raise SystemExit(f"this tree's SELModel has no engine {engine!r}")
    return SELModel(params)


def measure(params, engine, y):
    model = _model(params, engine)
    q, nu = model.full_coordinates(y), model.full_speeds(y)
    lag, zero2 = jnp.zeros(4), jnp.zeros(2)
    rows = {
        "field": lowered(lambda y: model.vector_field(0.0, y), y),
        "jacobian": lowered(lambda y: jax.jacfwd(lambda z: model.vector_field(0.0, z))(y), y),
        "trim": lowered(lambda m: trim(m, 75.0, np.deg2rad(15.0)), model),
    }
    if engine == "reference":
        m, inertia = model.masses_inertias()
        rows["part: kinematics"] = lowered(model.kinematics_factored, q)
        rows["part: mass matrix, bias, partial velocities"] = lowered(
            lambda q, nu: mb.mass_matrix_and_bias(model.kinematics_factored, model.qdot, m,
                                                  inertia, q, nu, return_partials=True), q, nu)
        rows["part: tyres (contact kinematics + MF-MC)"] = lowered(
            lambda q, nu: model.tyre_forces(q, nu, lag, zero2, zero2), q, nu)
        rows["part: coordinate forces (rear unit eqs 1-7, joints)"] = lowered(
            lambda q, nu: model.coordinate_forces(q, nu, Inputs()), q, nu)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engines", nargs="+", default=["lean", "reference"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)
    params = mv.calibrated_parameters()
    tr = trim(SELModel(params), 75.0, np.deg2rad(15.0))
    y = jnp.asarray(tr.y)
    res = {"engines": {}}
    for engine in args.engines:
        res["engines"][engine] = measure(params, engine, y)
    if len(args.engines) > 1 and "reference" in args.engines:
        ref = res["engines"]["reference"]
        for engine in args.engines:
            if engine != "reference":
                res[f"reference / {engine}"] = {
                    k: round(ref[k]["ops"] / v["ops"], 2)
                    for k, v in res["engines"][engine].items() if k in ref}
    report(res, args.json)


if __name__ == "__main__":
    main()
