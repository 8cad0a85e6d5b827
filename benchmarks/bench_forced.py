"""Benchmark of the road-forced simulation: one controlled forced run at 75 m/s,
15 deg, and the gradient of a forced-response objective (integral of the squared yaw-rate
deviation after the forcing) w.r.t. (kc, zeta, omega, da0) by forward mode
(diffrax.ForwardMode + jax.jacfwd), measured in the same process, as a ratio.

Usage: python benchmarks/bench_forced.py [--t1 2.0] [--json out.json]
"""

import argparse

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from _common import report, timed  # noqa: E402

import motovg_jax as mv  # noqa: E402
from motovg_jax.analysis import forced_simulation, trim, trim_continuation  # noqa: E402
from motovg_jax.models import Inputs, SELModel  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t1", type=float, default=2.0, help="simulated time, s")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    model = SELModel(mv.calibrated_parameters())
    tr = trim_continuation(model, 75.0, np.deg2rad(15.0), Inputs(da_m=0.015))
    base = mv.CompensatorParams()
    r0 = float(tr["yaw_rate"])
    n_save = int(a.t1 * 200) + 1

    def J(x):
        c = eqx.tree_at(lambda c: (c.kc, c.zeta, c.omega_rad_s, c.da0_m), base,
                        (x[0], x[1], x[2], x[3]))
        tr_c = trim(model, 75.0, np.deg2rad(15.0), Inputs(da_m=x[3]), y_guess=tr.y,
                    check_result=False)
        out = forced_simulation(model, tr_c, c, t1_s=a.t1, n_save=n_save,
                                adjoint=diffrax.ForwardMode(), throw=False)
        e = (out["yaw_rate"] - r0)[int(0.7 * 200):]
        return jnp.sum(e * e) / 200.0

    x0 = jnp.array([base.kc, base.zeta, base.omega_rad_s, base.da0_m])
    f = eqx.filter_jit(J)
    g = eqx.filter_jit(jax.jacfwd(J))
    f_first, f_warm = timed(f, x0)
    g_first, g_warm = timed(g, x0)
    res = {"machine": "2-core CPU", "t1_s": a.t1, "objective_first_call_s": f_first,
           "objective_warm_s": f_warm, "gradient_first_call_s": g_first,
           "gradient_warm_s": g_warm, "gradient_over_objective": g_warm / f_warm,
           "n_parameters": 4, "gradient": np.asarray(g(x0)).tolist()}
    report(res, a.json)


if __name__ == "__main__":
    main()
