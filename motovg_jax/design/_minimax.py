"""The minimax design by sequential quadratic programming: the true worst-case weave
damping ratio over the grid maximised subject to the constraints g <= 0, with no penalty
and no soft minimum (docs/design.md "Minimax by SLSQP").

Epigraph form in the normalised variables u = (x - lo) / (hi - lo) of ``free`` and a
level s (100 x damping ratio):

    maximise s   subject to   100 zeta_weave_i(x) >= s  (every point i),
                              g_j(x) <= 0               (every constraint component),

solved by SciPy's SLSQP inside a trust region |u - u_k| <= r around the current design,
whose mode references and trim guesses stay those of u_k (the continuation of every
study); the region moves to the new design when it is better (a higher worst case when
both are feasible, a smaller violation otherwise), widening when the step ended on its
edge, and shrinks by half when it is not. The stop is stationarity: a feasible design
whose KKT residual (:func:`kkt_residual`, the multipliers by non-negative least squares)
is below a tolerance, checked on the design itself, not on SLSQP's exit status.
"""

import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..analysis import ForcingSpec
from ._loss import constraint_values
from ._variables import DESIGN_VARS, bounds_arrays, check_design, design_vector


def _stack(out, x, spec, cfg, sref):
    g = constraint_values(out, x, spec, cfg, sref)
    return jnp.concatenate([jnp.ravel(v) for v in g.values()])


@eqx.filter_jit
def _constraints_and_jacobian(out, x, spec, cfg, sref):
    """Every constraint component (m,) and its Jacobians w.r.t. the outputs (m, P, 8) and
    ``x`` (m, n)."""
    g = _stack(out, x, spec, cfg, sref)
    d_out, d_x = jax.jacobian(_stack, argnums=(0, 1))(out, x, spec, cfg, sref)
    return g, d_out, d_x


#: margin (normalised constraint units) SLSQP keeps inside every constraint
_MARGIN = 1e-6


class _Failed(Exception):
    """An evaluation inside the trust region failed (a trim, a model check)."""


def vector_space(family=None):
    """``(names, lo, hi)`` of the design vector a family optimises: the fixed vector
    (:data:`DESIGN_VARS`, :data:`BOUNDS`) for None or a fixed-vector family, a scheduled
    family's coefficients (``vector_names``, ``bounds_arrays()``) for it."""
    if family is not None and hasattr(family, "vector_names"):
        return (family.vector_names, *family.bounds_arrays())
    return (DESIGN_VARS, *bounds_arrays())


def _derivatives(e, spec, cfg, swingarm_ref, fi, family=None):
    """(constraints g (m,), their Jacobian (m, n_free) and the weave damping ratios'
    (P, n_free)) in the normalised variables ``fi`` (indices into the family's vector),
    at the forward-mode evaluation ``e``."""
    _, lo, hi = vector_space(family)
    scale = hi - lo
    g, d_out, d_x = _constraints_and_jacobian(
        jnp.asarray(e.outputs), jnp.asarray(e.x), spec, cfg, swingarm_ref)
    jg = (np.einsum("mpo,pov->mv", np.asarray(d_out), e.jacobian)
          + np.asarray(d_x))[:, fi] * scale[fi]
    return np.asarray(g), jg, e.jacobian[:, 0, :][:, fi] * scale[fi]


def design_kkt_residual(ev, spec, cfg, swingarm_ref, free, family=None):
    """The minimax problem's KKT residual (:func:`kkt_residual`) of a forward-mode
    :class:`DesignEvaluation` ``ev`` (from :func:`evaluate_design` on ``spec`` with
    ``free``, or a scheduled ``family``'s ``evaluate``) over the variables ``free``: about
    0 where the worst case cannot be raised without breaking a constraint or a bound."""
    names, lo, hi = vector_space(family)
    fi = np.array([names.index(v) for v in free])
    if ev.jacobian is None:
        raise ValueError("`ev` must be a forward-mode evaluation (with its Jacobian)")
    return kkt_residual(ev, *_derivatives(ev, spec, cfg, swingarm_ref, fi, family),
                        free_u=(ev.x[fi] - lo[fi]) / (hi - lo)[fi])


def kkt_residual(ev, g, jg, jz, free_u, active_zeta=1e-4, active_g=1e-3):
    """KKT residual of the epigraph problem (module docstring) at the design ``ev``: the
    least ||grad of the Lagrangian|| over multipliers >= 0 on the active weave points
    (within ``active_zeta`` of the worst; they sum to 1), the active constraints
    (g >= -``active_g``) and the bound faces the free variables ``free_u`` (normalised)
    lie on; by non-negative least squares. ``g`` (m,), ``jg`` (m, n) and ``jz`` (P, n):
    the constraints and the Jacobians in the normalised free variables. 0 at a KKT point
    (units: 100 x damping ratio per unit of normalised variable)."""
    from scipy.optimize import nnls

    z = ev.outputs[:, 0]
    cols = [np.concatenate([100.0 * jz[i], [1.0]])
            for i in np.flatnonzero(z <= z.min() + active_zeta)]
    cols += [np.concatenate([-jg[j], [0.0]]) for j in np.flatnonzero(g >= -active_g)]
    n = jz.shape[1]
    for k in range(n):
        e = np.zeros(n + 1)
        e[k] = 1.0
        if free_u[k] <= 1e-9:
            cols.append(e)
        if free_u[k] >= 1 - 1e-9:
            cols.append(-e)
    b = np.zeros(n + 1)
    b[-1] = 1.0
    return float(nnls(np.stack(cols, axis=1), b)[1])


def _merit(ev):
    """Order of designs: feasible ones by worst case, above infeasible ones by violation."""
    return (1, ev.worst_weave_zeta) if ev.feasible else (0, -ev.max_violation)


def optimise_minimax(model, spec, cfg, swingarm_ref, x0=None, free=DESIGN_VARS, steps=30,
                     trust_radius=0.05, max_radius=0.2, inner_steps=15,
                     kkt_tol=1e-2, forcing=ForcingSpec(), progress=True, callback=None,
                     jacobian_free=None, stop=None, family=None):
    """Maximise the worst-case weave damping ratio on ``spec`` subject to the constraints
    of ``cfg`` (module docstring) over the variables ``free``.

    At most ``steps`` trust-region iterations of at most ``inner_steps`` SLSQP iterations
    each. ``trust_radius``: the starting half-width in normalised units, doubled (up to
    ``max_radius``) after a step the region held, halved after a step that found nothing
    better. ``stop``: a :class:`StopRule` whose ``ftol`` and ``window`` also stop a run
    whose best feasible worst case gains less than ``ftol`` over ``window`` iterations
    (None: only the KKT test, the region's collapse below 1e-3 and the budget stop it).

    Stationary ("kkt"): a feasible design whose :func:`kkt_residual` is at most
    ``kkt_tol``, checked at the current design after every region.

    Returns ``(best, history)`` as :func:`optimise` does (the best feasible
    :class:`DesignEvaluation`, else the start). The rows have the same keys
    (``learning_rate`` holds the trust radius, ``loss`` minus the worst case,
    ``projected_gradient_norm`` None) and ``kkt_residual``;
    ``stop_reason`` is one of "kkt", "worst_case_stalled", "trust_region_collapsed",
    "max_steps", "steps_failing".

    ``family``: a scheduled family (``design.ScheduledFamily``) optimises its coefficient
    vector instead (``x0`` default: the paper's design as a constant schedule; ``free``
    and ``jacobian_free`` then name its coefficients; every coefficient's Jacobian is
    computed)."""
    from scipy.optimize import minimize
    from tqdm.auto import tqdm

    from ._optimise import _stop_reason, evaluate_design, history_row

    names, lo, hi = vector_space(family)
    scheduled = names is not DESIGN_VARS
    bad = [v for v in free if v not in names]
    if bad or not free:
        raise ValueError(f"`free` must be a non-empty subset of {names}, got {free}")
    jfree = free if jacobian_free is None else jacobian_free
    if steps < 1 or inner_steps < 1:
        raise ValueError(f"`steps` and `inner_steps` must be >= 1, got {steps}, "
                         f"{inner_steps}")
    if not set(free) <= set(jfree):
        raise ValueError("`jacobian_free` must contain every variable of `free`")
    if stop is not None and not hasattr(stop, "window"):
        raise ValueError(f"`stop` must be a StopRule or None, got {type(stop).__name__}")
    if not 0 < trust_radius <= max_radius <= 1:
        raise ValueError(f"`trust_radius` and `max_radius` must satisfy 0 < trust_radius <= "
                         f"max_radius <= 1, got {trust_radius}, {max_radius}")
    scale = hi - lo
    fi = np.array([names.index(v) for v in free])
    if scheduled:
        x = family.check(family.constant() if x0 is None else x0)
    else:
        x = check_design(design_vector() if x0 is None else x0)

    def evaluate(xx, sp):
        if scheduled:
            return family.evaluate(xx, model, sp, cfg, swingarm_ref, forcing)
        return evaluate_design(xx, model, sp, cfg, swingarm_ref, forcing, free=jfree)

    def local_problem(ev, sp, r):
        """SLSQP on the trust region around ``ev``; returns the evaluation it ends on and
        SciPy's result."""
        memo = {}
        u0 = (ev.x - lo) / scale

        def at(w):
            key = tuple(np.asarray(w[:-1], float).round(14))
            if key not in memo:
                xx = ev.x.copy()
                xx[fi] = lo[fi] + np.clip(w[:-1], 0.0, 1.0) * scale[fi]
                try:
                    e = evaluate(xx, sp)
                except ValueError as err:
                    raise _Failed(str(err)) from None
                memo[key] = (e, *_derivatives(e, sp, cfg, swingarm_ref, fi, family))
            return memo[key]

        def cons(w):
            e, g, _, _ = at(w)
            # a small margin, so that SLSQP's tolerance lands on the feasible side
            return np.concatenate([100.0 * e.outputs[:, 0] - w[-1], -g - _MARGIN])

        def cons_jac(w):
            e, _, jg, jz = at(w)
            top = np.concatenate([100.0 * jz, -np.ones((jz.shape[0], 1))], axis=1)
            return np.concatenate([top, np.concatenate([-jg, np.zeros((jg.shape[0], 1))],
                                                       axis=1)])

        bounds = [(max(0.0, u0[i] - r), min(1.0, u0[i] + r)) for i in fi] + [(None, None)]
        w0 = np.concatenate([u0[fi], [100.0 * ev.worst_weave_zeta]])
        res = minimize(lambda w: -w[-1], w0, jac=lambda w: np.eye(w.size)[-1] * -1.0,
                       bounds=bounds, constraints=[{"type": "ineq", "fun": cons,
                                                    "jac": cons_jac}],
                       method="SLSQP", options={"maxiter": inner_steps, "ftol": 1e-8})
        e = at(res.x)[0]
        du = np.abs(res.x[:-1] - u0[fi])
        on_box = (res.x[:-1] <= 1e-9) | (res.x[:-1] >= 1 - 1e-9)
        interior = bool(np.all((du < 0.99 * r) | on_box))
        return e, res, interior

    hist, best, failed = [], None, 0
    t0 = time.perf_counter()
    ev = ev0 = evaluate(x, spec)
    r, reason = trust_radius, None
    kkt = design_kkt_residual(ev, spec, cfg, swingarm_ref, free, family)
    merit_hist = []
    it = tqdm(range(steps + 1), desc="minimax", disable=not progress)
    for k in it:
        if ev.feasible and (best is None or ev.worst_weave_zeta > best.worst_weave_zeta):
            best = ev
        merit_hist.append(-np.inf if best is None else best.worst_weave_zeta)
        if ev.feasible and kkt <= kkt_tol:
            reason = "kkt"
        elif stop is not None and failed >= stop.window:
            reason = "steps_failing"
        elif r < 1e-3:
            reason = "trust_region_collapsed"
        else:  # the stall test and the budget, as in optimise (no gradient test here)
            reason = _stop_reason(stop, np.inf, merit_hist, k, steps)
        row = history_row(k, ev, -ev.worst_weave_zeta, float(r), None, reason,
                          reason == "kkt", failed > 0, t0, names)
        row["kkt_residual"] = float(kkt)
        hist.append(row)
        if callback is not None:
            callback(row)
        it.set_postfix(zeta=f"{ev.worst_weave_zeta:.4f}", viol=f"{ev.max_violation:.2f}",
                       r=f"{r:.3f}")
        if reason is not None:
            break
        try:
            e, res, interior = local_problem(ev, spec, r)
        except _Failed:
            r, failed = r * 0.5, failed + 1
            continue
        failed = 0
        if _merit(e) > _merit(ev):
            spec = spec.moved_to(e)
            ev = e
            kkt = design_kkt_residual(ev, spec, cfg, swingarm_ref, free, family)
            if not interior:  # the step was held by the region: widen it
                r = min(2.0 * r, max_radius)
        else:  # no better design in this region (ev and its residual stay): a smaller one
            r *= 0.5
    return (ev0 if best is None else best), hist
