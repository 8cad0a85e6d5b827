"""Benchmark of the speed x roll grid: trim + linearise + eigenvalues, nominal and
controlled, on the 3 x 69 grid of Figs 9-11 (7 -> 75 m/s at 15, 30, 45 deg), against the
baseline a user would write without JAX transforms, measured in the same process:

    per point: scipy.optimize.root (hybr, finite-difference Jacobian) on the same jitted
    vector field, continuation from the neighbouring point; a forward-difference Jacobian
    for A and B; numpy.linalg.eig of A and of the closed loop.

Usage: python benchmarks/bench_grid.py [--n 69] [--baseline-points 12] [--json out.json]
The baseline is timed on ``--baseline-points`` points of the 15 deg line (continuation
from the top speed) and scaled per point to the grid size (stated in the output).
"""

import argparse
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize
from _common import report

jax.config.update("jax_enable_x64", True)

from motovg_jax.analysis import (  # noqa: E402
    DISTANCE_STATES,
    closed_loop_matrix,
    feedforward_drive_torque,
    sweep_grid,
    trim_continuation,
    trim_unknowns,
)
from motovg_jax.control import CompensatorParams  # noqa: E402
from motovg_jax.models import Inputs, SELModel  # noqa: E402
from motovg_jax.params import default_parameters  # noqa: E402

FREE_LENGTH_M = 0.340388  # the full-trim calibration (docs/parameters.md)


def baseline_line(model, speeds_desc, roll, y_start, comp):
    """scipy root + FD Jacobian + numpy eig per point along one roll line."""
    names = trim_unknowns(model)
    idx = np.array([model.index(n) for n in names])
    rows = np.array([i for i, n in enumerate(model.state_names) if n not in DISTANCE_STATES])
    # one jitted field for everything (built once: a fresh jit per point would recompile)
    g = jax.jit(lambda y, ts, td, da, dd: model.vector_field(
        0.0, y, Inputs(steer_torque_Nm=ts, drive_torque_Nm=td, da_m=da, da_dot_m_s=dd)))

    def f(y, ts, td):
        return g(y, ts, td, 0.015, 0.0)

    y = np.asarray(y_start, dtype=float)
    td = float(feedforward_drive_torque(model, speeds_desc[0]))
    ts = 0.0
    out = []
    for v in speeds_desc:
        y = y.copy()
        ratio = v / y[model.index("u")]
        for n in ("rear_spin_rate", "front_spin_rate", "v"):
            y[model.index(n)] *= ratio
        y[model.index("yaw_rate")] /= ratio
        y[model.index("u")] = v
        y[model.index("roll")] = roll

        def res(x, y=y):
            yy = y.copy()
            yy[idx] = x[:-2]
            return np.asarray(f(yy, x[-2], x[-1]))[rows]

        sol = scipy.optimize.root(res, np.concatenate([y[idx], [ts, td]]), method="hybr",
                                  options={"xtol": 1e-12})
        y[idx] = sol.x[:-2]
        ts, td = sol.x[-2], sol.x[-1]
        # forward-difference A (states without distances) and B (da, da_dot columns)
        keep = rows
        f0 = np.asarray(f(y, ts, td))[keep]
        A = np.empty((len(keep), len(keep)))
        for j, k in enumerate(keep):
            h = 1e-7 * max(1.0, abs(y[k]))
            yp = y.copy()
            yp[k] += h
            A[:, j] = (np.asarray(f(yp, ts, td))[keep] - f0) / h
        B = np.zeros((len(keep), 8))
        B[:, 2] = (np.asarray(g(y, ts, td, 0.015 + 1e-7, 0.0))[keep] - f0) / 1e-7
        B[:, 3] = (np.asarray(g(y, ts, td, 0.015, 1e-7))[keep] - f0) / 1e-7

        class L:
            pass

        lin = L()
        lin.A, lin.B = A, B
        lin.state_names = tuple(model.state_names[k] for k in keep)
        lin.input_names = ("steer_torque_Nm", "drive_torque_Nm", "da_m", "da_dot_m_s",
                           "rear_road_m", "front_road_m", "rear_road_slope",
                           "front_road_slope")
        en = np.linalg.eigvals(A)
        ec = np.linalg.eigvals(np.asarray(closed_loop_matrix(lin, comp)))
        out.append((sol.success, float(np.max(np.abs(sol.fun))), en, ec))
    return out


def eig_floor(model, r, comp):
    """Median of 3 timings of the eigen-decompositions alone (LAPACK geev through NumPy, as
    ``jnp.linalg.eig`` on the CPU): every point's A and closed-loop matrix, eigenvectors
    included, as the grid computes them."""
    A = np.asarray(r.A).reshape((-1,) + np.asarray(r.A).shape[-2:])
    B = np.asarray(r.B).reshape((-1,) + np.asarray(r.B).shape[-2:])
    names = tuple(n for n in model.state_names if n not in DISTANCE_STATES)

    class L:
        state_names = names
        input_names = ("steer_torque_Nm", "drive_torque_Nm", "da_m", "da_dot_m_s",
                       "rear_road_m", "front_road_m", "rear_road_slope", "front_road_slope")

    mats = []
    for a, b in zip(A, B, strict=True):
        lin = L()
        lin.A, lin.B = a, b
        mats += [a, np.asarray(closed_loop_matrix(lin, comp))]
    ts = []
    for _ in range(3):
        t0 = time.perf_counter()
        for m in mats:
            np.linalg.eig(m)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=69)
    ap.add_argument("--baseline-points", type=int, default=12,
                    help="points of the scipy baseline (0: none)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    model = SELModel(default_parameters())
    model = eqx.tree_at(lambda q: q.params.rear_unit.free_length_m, model,
                        jnp.asarray(FREE_LENGTH_M))
    comp = CompensatorParams()
    speeds = np.linspace(7.0, 75.0, args.n)
    rolls = np.deg2rad([15.0, 30.0, 45.0])
    res = {"machine": "2-core CPU", "float": "float64", "grid": [3, args.n]}

    t0 = time.perf_counter()
    r = sweep_grid(model, speeds, rolls, comp=comp)
    jax.block_until_ready(r.A)
    res["jax_first_call_s"] = time.perf_counter() - t0
    ts = []
    for _ in range(3):
        t0 = time.perf_counter()
        r = sweep_grid(model, speeds, rolls, comp=comp)
        jax.block_until_ready(r.A)
        ts.append(time.perf_counter() - t0)
    res["jax_warm_s"] = float(np.median(ts))
    res["jax_points_converged"] = int(np.sum(np.asarray(r.converged)))
    res["jax_max_residual"] = float(np.nanmax(np.asarray(r.residual)))
    res["grid_points_per_s_warm"] = 3 * args.n / res["jax_warm_s"]
    floor = eig_floor(model, r, comp)
    res["eig_floor_s"] = floor
    res["ratio_jax_warm_over_eig_floor"] = res["jax_warm_s"] / floor
    if args.baseline_points == 0:
        report(res, args.json)
        return

    # baseline: start from the exact top-speed trim (not timed: both start equal-ish; the
    # JAX program includes its own roll continuation in its time)
    top = trim_continuation(model, speeds[-1], rolls[0], Inputs(da_m=0.015))
    nb = args.baseline_points
    sp = speeds[::-1][:nb]
    baseline_line(model, sp[:2], rolls[0], top.y, comp)  # compile the jitted fields
    t0 = time.perf_counter()
    bl = baseline_line(model, sp, rolls[0], top.y, comp)
    tb = time.perf_counter() - t0
    res["baseline_points_timed"] = nb
    res["baseline_s_per_point"] = tb / nb
    res["baseline_grid_estimate_s"] = tb / nb * 3 * args.n
    res["baseline_all_success"] = bool(all(b[0] for b in bl))
    res["ratio_baseline_over_jax_warm"] = res["baseline_grid_estimate_s"] / res["jax_warm_s"]
    # cross-check: baseline eigenvalues vs the JAX ones on the same points
    en = np.asarray(r.eig_nominal[0])[::-1][:nb]
    errs = []
    for (ok, _, eb, _), ej in zip(bl, en, strict=True):
        d = [np.min(np.abs(ej - x)) / max(1.0, abs(x)) for x in eb]
        errs.append(max(d))
    res["baseline_vs_jax_max_rel_eig_diff"] = float(max(errs))
    report(res, args.json)


if __name__ == "__main__":
    main()
