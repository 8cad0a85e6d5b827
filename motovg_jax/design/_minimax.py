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
from ._optimise import FEASIBILITY_TOL
from ._transient import named_values, transient_values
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
    g, jg, jz = _derivatives(ev, spec, cfg, swingarm_ref, fi, family)
    return kkt_residual(100.0 * ev.outputs[:, 0], 100.0 * jz, g, jg,
                        free_u=(ev.x[fi] - lo[fi]) / (hi - lo)[fi])


def kkt_residual(p, jp, g, jg, free_u, active_piece=1e-2, active_g=1e-3):
    """KKT residual of the epigraph problem (module docstring) at a design whose
    objective pieces are ``p`` (k,) (the level s is their minimum: 100 x the weave
    damping ratio at each point, or the one transient piece) with Jacobian ``jp`` (k, n),
    and constraints ``g`` (m,) with Jacobian ``jg`` (m, n), all in the normalised free
    variables: the least ||grad of the Lagrangian|| over multipliers >= 0 on the active
    pieces (within ``active_piece`` of the least; they sum to 1), the active constraints
    (g >= -``active_g``) and the bound faces the free variables ``free_u`` (normalised)
    lie on; by non-negative least squares. 0 at a KKT point (units of ``p`` per unit of
    normalised variable)."""
    from scipy.optimize import nnls

    cols = [np.concatenate([jp[i], [1.0]])
            for i in np.flatnonzero(p <= p.min() + active_piece)]
    cols += [np.concatenate([-jg[j], [0.0]]) for j in np.flatnonzero(g >= -active_g)]
    n = jp.shape[1]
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


class _Iterate:
    """One design of the minimax with its linear evaluation ``ev`` and, with a transient
    objective, its forced run's values ``tv``: the objective pieces ``p`` (k,), the
    constraints ``g`` (m,) and their Jacobians in the normalised free variables; the
    level (the least piece, / 100: damping-ratio units), the violation and feasibility
    over every constraint."""

    def __init__(self, ev, p, jp, g, jg, tv=None, tg=None, omega=None):
        self.ev, self.p, self.jp, self.g, self.jg, self.tv = ev, p, jp, g, jg, tv
        self.omega = omega  # the transient band's frequency (rad/s), or None
        self.tg = {} if tg is None else tg
        tmax = max((float(np.max(v)) for v in self.tg.values()), default=-np.inf)
        self.max_violation = max(ev.max_violation, tmax)
        self.feasible = self.max_violation <= FEASIBILITY_TOL
        self.level = float(p.min()) / 100.0

    def merit(self):
        """Order of designs: feasible ones by level, above infeasible ones by violation."""
        return (1, self.level) if self.feasible else (0, -self.max_violation)


def optimise_minimax(model, spec, cfg, swingarm_ref, x0=None, free=DESIGN_VARS, steps=30,
                     trust_radius=0.05, max_radius=0.2, inner_steps=15,
                     kkt_tol=1e-2, forcing=ForcingSpec(), progress=True, callback=None,
                     jacobian_free=None, stop=None, family=None, transient=None):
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
    computed).

    ``transient``: a :class:`~motovg_jax.design.TransientObjective` (fixed families only):
    the objective is then the forced run's weave band decay rate at the forcing point
    ``cfg.forcing_index`` (as 100 sigma / omega_weave, the envelope's equivalent damping
    ratio, the level's unit; the band and omega_weave held at the trust region's centre's
    linear weave frequency within each region), the linear worst case and the times at
    the limits its constraints (docs/design.md "The transient protocol"); each row then also holds
    ``transient`` (:func:`~motovg_jax.design.transient_values` by name) and
    ``transient_violations``, and ``feasible`` counts them."""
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
    if transient is not None and (scheduled or not hasattr(transient, "constraints")):
        raise ValueError("`transient` must be a design.TransientObjective, with a fixed "
                         "family (a scheduled family's forced-run objective is not built)")
    scale = hi - lo
    fi = np.array([names.index(v) for v in free])
    if scheduled:
        x = family.check(family.constant() if x0 is None else x0)
    else:
        x = check_design(design_vector() if x0 is None else x0)
    fp = cfg.forcing_index

    def evaluate(xx, sp, omega=None):
        """The :class:`_Iterate` of design ``xx`` with the references of ``sp``; with a
        transient, its band at ``omega`` (rad/s; None: the design's own linear weave
        frequency at the forcing point), held in the objective piece and its Jacobian."""
        if scheduled:
            e = family.evaluate(xx, model, sp, cfg, swingarm_ref, forcing)
        else:
            e = evaluate_design(xx, model, sp, cfg, swingarm_ref, forcing, free=jfree)
        g, jg, jz = _derivatives(e, sp, cfg, swingarm_ref, fi, family)
        if transient is None:
            return _Iterate(e, 100.0 * e.outputs[:, 0], 100.0 * jz, g, jg)
        w = float(abs(e.eigenvalues[fp, 0].imag)) if omega is None else float(omega)
        tv, tj = transient_values(transient, model, xx, free, float(sp.speeds_m_s[fp]),
                                  float(sp.rolls_rad[fp]), sp.y[fp], w, forcing)
        tj = tj * scale[fi]
        tg = transient.constraints(tv, e.outputs[:, 0])
        jt = {"worst_zeta_floor": -100.0 * jz,
              "time_at_da_limit": tj[1:2] / transient.time_scale_s,
              "time_at_va_limit": tj[2:3] / transient.time_scale_s}
        g2 = np.concatenate([g] + [np.ravel(v) for v in tg.values()])
        jg2 = np.concatenate([jg] + [jt[k] for k in tg])
        return _Iterate(e, np.array([100.0 * tv[0] / w]), 100.0 * tj[:1] / w, g2, jg2,
                        tv, tg, w)

    def kkt_of(it):
        return kkt_residual(it.p, it.jp, it.g, it.jg,
                            free_u=(it.ev.x[fi] - lo[fi]) / scale[fi])

    def local_problem(it, sp, r):
        """SLSQP on the trust region around ``it``; returns the iterate it ends on and
        whether the step ended inside the region."""
        memo = {}
        u0 = (it.ev.x - lo) / scale

        def at(w):
            key = tuple(np.asarray(w[:-1], float).round(14))
            if key not in memo:
                xx = it.ev.x.copy()
                xx[fi] = lo[fi] + np.clip(w[:-1], 0.0, 1.0) * scale[fi]
                try:  # the band's frequency held at the region's centre's
                    memo[key] = evaluate(xx, sp, it.omega)
                except ValueError as err:
                    raise _Failed(str(err)) from None
            return memo[key]

        def cons(w):
            e = at(w)
            # a small margin, so that SLSQP's tolerance lands on the feasible side
            return np.concatenate([e.p - w[-1], -e.g - _MARGIN])

        def cons_jac(w):
            e = at(w)
            top = np.concatenate([e.jp, -np.ones((e.jp.shape[0], 1))], axis=1)
            return np.concatenate([top, np.concatenate([-e.jg, np.zeros((e.jg.shape[0], 1))],
                                                       axis=1)])

        bounds = [(max(0.0, u0[i] - r), min(1.0, u0[i] + r)) for i in fi] + [(None, None)]
        w0 = np.concatenate([u0[fi], [100.0 * it.level]])
        res = minimize(lambda w: -w[-1], w0, jac=lambda w: np.eye(w.size)[-1] * -1.0,
                       bounds=bounds, constraints=[{"type": "ineq", "fun": cons,
                                                    "jac": cons_jac}],
                       method="SLSQP", options={"maxiter": inner_steps, "ftol": 1e-8})
        e = at(res.x)
        du = np.abs(res.x[:-1] - u0[fi])
        on_box = (res.x[:-1] <= 1e-9) | (res.x[:-1] >= 1 - 1e-9)
        interior = bool(np.all((du < 0.99 * r) | on_box))
        return e, interior

    hist, best, failed = [], None, 0
    t0 = time.perf_counter()
    it = it0 = evaluate(x, spec)
    r, reason = trust_radius, None
    kkt = kkt_of(it)
    merit_hist = []
    bar = tqdm(range(steps + 1), desc="minimax", disable=not progress)
    for k in bar:
        if it.feasible and (best is None or it.level > best.level):
            best = it
        merit_hist.append(-np.inf if best is None else best.level)
        if it.feasible and kkt <= kkt_tol:
            reason = "kkt"
        elif stop is not None and failed >= stop.window:
            reason = "steps_failing"
        elif r < 1e-3:
            reason = "trust_region_collapsed"
        else:  # the stall test and the budget, as in optimise (no gradient test here)
            reason = _stop_reason(stop, np.inf, merit_hist, k, steps)
        row = history_row(k, it.ev, -it.level, float(r), None, reason,
                          reason == "kkt", failed > 0, t0, names)
        row["kkt_residual"] = float(kkt)
        if transient is not None:
            row["transient"] = named_values(it.tv)
            row["transient_violations"] = {g: float(np.max(v)) for g, v in it.tg.items()}
            row["max_violation"], row["feasible"] = it.max_violation, it.feasible
        hist.append(row)
        if callback is not None:
            callback(row)
        bar.set_postfix(level=f"{it.level:.4f}", viol=f"{it.max_violation:.2f}",
                        r=f"{r:.3f}")
        if reason is not None:
            break
        try:
            e, interior = local_problem(it, spec, r)
        except _Failed:
            r, failed = r * 0.5, failed + 1
            continue
        failed = 0
        if e.merit() > it.merit():
            moved = spec.moved_to(e.ev)
            if transient is not None:  # the new centre's band at its own frequency
                try:
                    e = evaluate(e.ev.x, moved)
                except ValueError:
                    r, failed = r * 0.5, failed + 1
                    continue
            spec, it = moved, e
            kkt = kkt_of(it)
            if not interior:  # the step was held by the region: widen it
                r = min(2.0 * r, max_radius)
        else:  # no better design in this region (it and its residual stay): a smaller one
            r *= 0.5
    return (it0 if best is None else best).ev, hist
