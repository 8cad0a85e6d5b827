"""Benchmark of the design objective: cost of one gradient of the grid objective
as a multiple of one objective evaluation (the value-only program), on the 21-point
optimisation grid of the studies, measured in the same process: forward mode (per-point
outputs + their Jacobian, chain rule through the penalised loss) for the compensator
study's 4 variables (kc, zeta, omega, da0), the blended study's 6 (+ the roll- and
steer-rate gains), all of ``DESIGN_VARS`` (+ the mounts p13, p21) and the scheduled
family's 24 coefficients (the per-point Jacobian in its 8 local values, chained with the
basis), and reverse mode (one backward pass, all variables); and the wall time of the
compensator optimisation.

Usage: python benchmarks/bench_design.py [--steps 40] [--json out.json]
    [--reverse-only | --forward-only]
"""

import argparse
import time

import equinox as eqx
import jax

jax.config.update("jax_enable_x64", True)

from _common import report, timed  # noqa: E402

import motovg_jax as mv  # noqa: E402
from motovg_jax import design as D  # noqa: E402
from motovg_jax.control import CompensatorParams  # noqa: E402
from motovg_jax.models import SELModel  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--json", default=None)
    ap.add_argument("--reverse-only", action="store_true",
                    help="only the objective and the reverse-mode gradient (no optimisation)")
    ap.add_argument("--forward-only", action="store_true",
                    help="only the objective and the forward-mode gradients (no reverse "
                         "mode, no optimisation)")
    a = ap.parse_args()
    model = SELModel(mv.default_parameters())
    t0 = time.perf_counter()
    loci = D.design_loci(model, D.design_vector())
    spec, cfg, sref = D.setup_problem(model, loci,
                                      mode="reverse" if a.reverse_only else "forward")
    t_setup = time.perf_counter() - t0
    x = D.design_vector()
    comp = CompensatorParams()

    loss = eqx.filter_jit(D.design_loss)

    def value():
        out, _ = D.grid_outputs(x, model, comp, spec)
        return loss(out, x, spec, cfg, sref)

    def gradient(free):
        return D.evaluate_design(x, model, spec, cfg, sref, free=free).grad

    def reverse():
        return D.grid_loss_and_gradient(x, model, comp, spec, cfg, sref)[1]

    v_first, v_warm = timed(value, n=5)
    nan = float("nan")
    r_first, r_warm = (nan, nan) if a.forward_only else timed(reverse, n=5)
    g_first = g_warm = a_first = a_warm = b_first = b_warm = t_opt = nan
    s_first = s_warm = nan
    zs = None
    if not a.reverse_only:
        g_first, g_warm = timed(gradient, D.COMPENSATOR_VARS, n=5)
        b_first, b_warm = timed(gradient, D.STUDIES["blended"], n=5)
        a_first, a_warm = timed(gradient, D.DESIGN_VARS, n=5)
        fam = D.SCHEDULED_FAMILY
        s_first, s_warm = timed(lambda: fam.evaluate(fam.constant(x), model, spec, cfg,
                                                     sref).grad, n=5)
    if not (a.reverse_only or a.forward_only):
        t0 = time.perf_counter()
        best, hist = D.optimise(model, spec, cfg, sref, free=D.COMPENSATOR_VARS,
                                steps=a.steps, progress=False)
        t_opt = time.perf_counter() - t0
        zs = [hist[0]["worst_weave_zeta"], best.worst_weave_zeta]
    res = {"machine": "2-core CPU", "n_points": spec.n_points,
           "n_design_vars": len(D.DESIGN_VARS), "setup_s (root loci + problem)": t_setup,
           "objective_first_call_s": v_first, "objective_warm_s": v_warm,
           "gradient_4vars_first_call_s": g_first, "gradient_4vars_warm_s": g_warm,
           "gradient_4vars_over_objective": g_warm / v_warm,
           "gradient_blended_vars_first_call_s": b_first,
           "gradient_blended_vars_warm_s": b_warm,
           "gradient_blended_vars_over_objective": b_warm / v_warm,
           "gradient_all_vars_first_call_s": a_first, "gradient_all_vars_warm_s": a_warm,
           "gradient_all_vars_over_objective": a_warm / v_warm,
           "gradient_scheduled_24_coefficients_first_call_s": s_first,
           "gradient_scheduled_24_coefficients_warm_s": s_warm,
           "gradient_scheduled_over_objective": s_warm / v_warm,
           "reverse_gradient_all_vars_first_call_s": r_first,
           "reverse_gradient_all_vars_warm_s": r_warm,
           "reverse_gradient_all_vars_over_objective": r_warm / v_warm,
           "compensator_optimisation_steps": a.steps,
           "compensator_optimisation_s": t_opt,
           "worst_weave_zeta_start_end": zs}
    report(res, a.json)


if __name__ == "__main__":
    main()
