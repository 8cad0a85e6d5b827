"""A shared compiled kernel against the whole trim program.

Kernel sharing between commands means compiling the vector field and its Jacobian once,
as a program of its own, and driving Newton from the host around it (XLA compiles each
program whole, inlining what it calls, so a kernel is shared only across a host-level
call). This measures that route on one trim (75 m/s, 15 deg, from the trim at 74 m/s) in
two fresh interpreters without the persistent cache:

- ``whole``: the trim as one compiled program (``analysis.trim`` under ``jit``: Newton's
  loop inside), as the CLI and the grid compile it;
- ``kernel``: one compiled (residual, Jacobian) kernel, the same Newton iteration on the
  host (NumPy solve), stopping on the trim's own criteria.

Reported: the first call (trace + compile + run), the warm median of 10 and the distance
of the result to the continuation trim.

And the same two routes on the tracking line of ``motovg modes`` (69 speeds, 75 -> 76 m/s
at 15 deg; trim, linearisation, open- and closed-loop eigenvalues per speed):

- ``line_whole``: :func:`motovg_jax.analysis.point_line` with ``route="fused"`` (the
  grid's segment program);
- ``line_kernel``: the same with ``route="kernel"`` (one compiled point kernel giving the
  field, A and B at a state, Newton on the host along the line from each speed's
  neighbour, the eigenvalues of A and of the closed loop from a second small program).

Usage: python benchmarks/bench_shared_kernel.py [--out FILE]
"""

import argparse
import json
import subprocess
import sys
import time

ROUTES = ("whole", "kernel", "line_whole", "line_kernel")


def child(route):
    import equinox as eqx
    import jax
    import jax.numpy as jnp
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    import motovg_jax as mv
    from motovg_jax import analysis as an
    from motovg_jax.models import Inputs, SELModel

    model = SELModel(mv.calibrated_parameters())
    ref = an.trim_continuation(model, 75.0, np.deg2rad(15.0), Inputs(da_m=0.015))
    guess = an.trim_continuation(model, 74.0, np.deg2rad(15.0), Inputs(da_m=0.015))
    idx = np.array([model.index(n) for n in an.trim_unknowns(model)])
    rows = np.array([i for i, n in enumerate(model.state_names)
                     if n not in an.DISTANCE_STATES])
    v, roll = jnp.asarray(75.0), jnp.asarray(np.deg2rad(15.0))

    def kernel(m, y0, x, inputs):
        def r(x):
            inp = eqx.tree_at(lambda i: (i.steer_torque_Nm, i.drive_torque_Nm), inputs,
                              (x[-2], x[-1]))
            return m.vector_field(0.0, y0.at[idx].set(x[:-2]), inp)[rows]
        return r(x), jax.jacfwd(r)(x)

    K = eqx.filter_jit(kernel)
    whole = eqx.filter_jit(lambda m, v, r, i, g: an.trim(m, v, r, i, y_guess=g,
                                                         check_result=False))

    def at_speed(y, v):
        """The neighbouring trim's state rescaled to speed ``v``, as ``analysis.trim``
        starts its continuation."""
        ratio = v / y[model.index("u")]
        for name in ("rear_spin_rate", "front_spin_rate", "v"):
            y[model.index(name)] *= ratio
        y[model.index("yaw_rate")] /= ratio
        y[model.index("u")] = v
        return y

    def newton(y, tq, residual_and_jacobian):
        """Newton on the host in place on ``y[idx]`` and the torques ``tq``, stopping on
        the trim's criteria; returns the number of iterations."""
        for it in range(60):
            f, J = residual_and_jacobian(y, tq)
            dx = np.linalg.solve(J, f)
            y[idx] -= dx[:-2]
            tq -= dx[-2:]
            if (np.all(np.abs(dx) < 1e-9 + 1e-10 * np.abs(np.concatenate([y[idx], tq])))
                    and np.max(np.abs(f)) < 1e-9):
                break
        return it + 1

    def host_trim():
        y = at_speed(np.asarray(guess.y).copy(), 75.0)
        y[model.index("roll")] = float(roll)
        tq = np.array([float(guess.inputs.steer_torque_Nm),
                       float(guess.inputs.drive_torque_Nm)])

        def fJ(y, tq):
            x = jnp.asarray(np.concatenate([y[idx], tq]))
            return (np.asarray(a) for a in K(model, jnp.asarray(y), x, guess.inputs))

        iters = newton(y, tq, fJ)
        return y[idx], iters

    def line(route):
        g = jax.block_until_ready(an.point_line(model, 75.0, float(roll), route=route))
        return np.asarray(g.y[0, 0])[idx], None

    def run():
        if route == "line_kernel":
            return line("kernel")
        if route == "line_whole":
            return line("fused")
        if route == "kernel":
            return host_trim()
        tr = whole(model, v, roll, guess.inputs, guess.y)
        return np.asarray(jax.block_until_ready(tr.y))[idx], None

    t0 = time.perf_counter()
    run()
    first = time.perf_counter() - t0
    ts = []
    for _ in range(10):
        t0 = time.perf_counter()
        x, iters = run()
        ts.append(time.perf_counter() - t0)
    err = float(np.max(np.abs(x - np.asarray(ref.y)[idx])))
    print("RESULT " + json.dumps({"first_call_s": first, "warm_s": float(np.median(ts)),
                                  "newton_iterations": iters, "max_abs_to_trim": err}))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", choices=ROUTES)
    ap.add_argument("--out", default="benchmarks/results/bench_shared_kernel.json")
    args = ap.parse_args()
    if args.child:
        child(args.child)
        sys.exit(0)
    import os

    from _common import report

    env = dict(os.environ, MOTOVG_NO_CACHE="1")
    res = {"case": "one trim, 75 m/s, 15 deg, from the trim at 74 m/s; no persistent cache"}
    for route in ROUTES:
        r = subprocess.run([sys.executable, __file__, "--child", route], env=env,
                           capture_output=True, text=True, timeout=1200)
        line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
        if not line:
            raise SystemExit(f"{route}: no result\n{r.stderr[-2000:]}")
        res[route] = json.loads(line[0].split(" ", 1)[1])
    res["kernel_over_whole"] = {k: res["kernel"][k] / res["whole"][k]
                                for k in ("first_call_s", "warm_s")}
    res["line_kernel_over_line_whole"] = {k: res["line_kernel"][k] / res["line_whole"][k]
                                          for k in ("first_call_s", "warm_s")}
    report(res, args.out)
