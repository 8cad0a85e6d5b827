"""Benchmark and derivative check of the forced transient's smooth objectives
(analysis.transient_objectives) on the paper's design at 75 m/s, 15 deg: one 3.7 s forced
run at fixed 1e-4 s steps and one forward-mode directional derivative of its outputs (the
weave band's decay rate, the smooth times at the da and va limits) along a direction in
(kc, zeta, omega, da0), timed in the same process (first call and warm), and central
differences of the outputs along it at h = 1, 0.5, 0.2, 0.1, 0.05, 0.025 of the direction.

Usage: python benchmarks/bench_transient.py [--json benchmarks/results/bench_transient.json]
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
from motovg_jax.analysis import transient_objectives, trim, trim_continuation  # noqa: E402
from motovg_jax.app.io import source_commit  # noqa: E402
from motovg_jax.models import Inputs, SELModel  # noqa: E402

WEAVE_RAD_S = 27.08  # the paper design's closed-loop weave frequency there
DIRECTION = (0.3, -0.02, 0.4, 0.0005)  # (kc m/rad, zeta, omega rad/s, da0 m)
STEPS_H = (1.0, 0.5, 0.2, 0.1, 0.05, 0.025)
OUTPUTS = ("weave_sigma_1_s", "time_at_da_limit_s", "time_at_va_limit_s")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    mv.enable_compilation_cache()
    model = SELModel(mv.calibrated_parameters())
    tr = trim_continuation(model, 75.0, np.deg2rad(15.0), Inputs(da_m=0.015))
    base = mv.CompensatorParams()

    def J(x, adjoint=None):
        c = eqx.tree_at(lambda c: (c.kc, c.zeta, c.omega_rad_s, c.da0_m), base,
                        (x[0], x[1], x[2], x[3]))
        tr_c = trim(model, 75.0, np.deg2rad(15.0), Inputs(da_m=x[3]), y_guess=tr.y,
                    check_result=False)
        o = transient_objectives(model, tr_c, c, WEAVE_RAD_S, constant_step_s=1e-4,
                                 adjoint=adjoint)
        return jnp.stack([o[k] for k in OUTPUTS])

    x0 = jnp.array([base.kc, base.zeta, base.omega_rad_s, base.da0_m])
    d = jnp.array(DIRECTION)
    f = eqx.filter_jit(J)
    jv = eqx.filter_jit(lambda x: jax.jvp(lambda z: J(z, diffrax.ForwardMode()), (x,), (d,))[1])
    f_first, f_warm = timed(f, x0, n=1)
    g_first, g_warm = timed(jv, x0, n=1)
    fd = {f"{h:g}": ((np.asarray(f(x0 + h * d)) - np.asarray(f(x0 - h * d))) / (2 * h)).tolist()
          for h in STEPS_H}
    res = {"commit": source_commit(), "machine": "2-core CPU", "outputs": list(OUTPUTS),
           "direction": list(DIRECTION), "value": np.asarray(f(x0)).tolist(),
           "forward_mode": np.asarray(jv(x0)).tolist(), "central_differences": fd,
           "run_first_call_s": f_first, "run_warm_s": f_warm,
           "derivative_first_call_s": g_first, "derivative_warm_s": g_warm,
           "derivative_over_run": g_warm / f_warm}
    report(res, a.json)


if __name__ == "__main__":
    main()
