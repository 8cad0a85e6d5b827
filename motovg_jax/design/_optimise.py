"""Projected Adam (optax) on the penalised grid objective; history, evaluation of designs.

Each iteration: one compiled pass gives the per-point outputs and their forward-mode
Jacobian (:func:`grid_outputs_and_jacobian`); the loss and its gradient follow by the chain
rule; Adam steps in normalised variables u = (x - lo) / (hi - lo), chained with the
projection onto [0, 1] (:func:`project_to_box`, an optax transform); the mode references
and trim guesses are then moved to the new design's eigenvalues and trims (continuation in
design space, so a mode is followed rather than re-found). Deterministic for a given start;
``seed`` draws a random start.
"""

import dataclasses
import time

import jax.numpy as jnp
import numpy as np

from ..analysis import TRIM_TOL, ForcingSpec
from ..control import CompensatorParams
from ._drivers import grid_loss_and_gradient, grid_outputs_and_jacobian
from ._loss import LossConfig, constraint_values, loss_and_grads, soft_min
from ._point import OUTPUT_NAMES
from ._variables import (
    COMPENSATOR_VARS,
    DESIGN_VARS,
    NO_CONTROL_DESIGN,
    bounds_arrays,
    check_design,
    design_vector,
)


def _loss_value_and_grad(outputs, jac, x, spec, cfg, swingarm_ref):
    loss, g_out, g_x = loss_and_grads(outputs, x, spec, cfg, swingarm_ref)
    grad = jnp.einsum("po,pov->v", g_out, jac) + g_x
    return loss, grad


#: the largest normalised constraint value that counts as feasible: round-off between
#: compiled programs (the same design evaluated by programs with different Jacobian
#: directions differs by ~1e-16 in its outputs), which matters because the default
#: protocol's baseline sits exactly on its constraints (g = 0)
FEASIBILITY_TOL = 1e-9


@dataclasses.dataclass
class DesignEvaluation:
    """Outputs of one design on a grid: ``outputs`` (n_points, 8) named by
    :data:`OUTPUT_NAMES`, ``jacobian`` (n_points, 8, n_vars; None from a reverse-mode
    evaluation), selected eigenvalues
    ``eigenvalues`` (n_points, 3: weave, wobble, compensator), ``loss``, ``grad`` (d loss /
    dx), ``constraints`` (dict of arrays, g <= 0 feasible), ``worst_weave_zeta`` (true
    minimum), ``soft_worst_weave_zeta``."""

    x: np.ndarray
    outputs: np.ndarray
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    trim_y: np.ndarray
    loss: float
    grad: np.ndarray
    constraints: dict
    worst_weave_zeta: float
    soft_worst_weave_zeta: float

    @property
    def max_violation(self):
        return float(max(np.max(v) for v in self.constraints.values()))

    @property
    def feasible(self):
        return self.max_violation <= FEASIBILITY_TOL

    def output(self, name):
        return self.outputs[:, OUTPUT_NAMES.index(name)]


GRADIENT_MODES = ("forward", "reverse")


@dataclasses.dataclass
class RobustEvaluation:
    """One design on several parameter sets (:class:`ProblemSet` each): ``sets`` the
    per-set :class:`DesignEvaluation`; the loss, its gradient, the worst and soft-worst
    weave damping are the **means** over the sets (the robust objective maximises the
    mean worst case); a constraint's value is its largest over the sets, so the design is
    feasible only where it is feasible on every set."""

    x: np.ndarray
    sets: list

    @property
    def loss(self):
        return float(np.mean([e.loss for e in self.sets]))

    @property
    def grad(self):
        return np.mean([e.grad for e in self.sets], axis=0)

    @property
    def worst_weave_zeta(self):
        return float(np.mean([e.worst_weave_zeta for e in self.sets]))

    @property
    def soft_worst_weave_zeta(self):
        return float(np.mean([e.soft_worst_weave_zeta for e in self.sets]))

    @property
    def constraints(self):
        return {g: np.max(np.stack([e.constraints[g] for e in self.sets]), axis=0)
                for g in self.sets[0].constraints}

    @property
    def max_violation(self):
        return float(max(e.max_violation for e in self.sets))

    @property
    def feasible(self):
        return self.max_violation <= FEASIBILITY_TOL

    @property
    def worst_per_set(self):
        return np.array([e.worst_weave_zeta for e in self.sets])


@dataclasses.dataclass
class ProblemSet:
    """One parameter set of a robust objective: its ``model``, ``spec`` (references and
    trim guesses for that machine), loss configuration ``cfg`` and ride-height reference
    ``swingarm_ref`` (:func:`robust_sets` builds them)."""

    model: object
    spec: object
    cfg: object
    swingarm_ref: object


def _evaluate(sets, x, forcing, free, mode):
    evs = [evaluate_design(x, p.model, p.spec, p.cfg, p.swingarm_ref, forcing, free=free,
                           mode=mode) for p in sets]
    return evs[0] if len(sets) == 1 else RobustEvaluation(x=np.asarray(evs[0].x), sets=evs)


def _continued(sets, ev):
    """The sets with their references and trims moved onto the evaluation ``ev``'s."""
    evs = [ev] if len(sets) == 1 else ev.sets
    return [dataclasses.replace(p, spec=p.spec.moved_to(e))
            for p, e in zip(sets, evs, strict=True)]


@dataclasses.dataclass(frozen=True)
class StopRule:
    """When :func:`optimise` stops before its step budget: the projected gradient of the
    loss in the normalised variables u = (x - lo) / (hi - lo) (the step that projection
    onto the box leaves, ``u - clip(u - grad_u, 0, 1)``) has an infinity-norm below
    ``gtol``; or, over the last ``window`` steps, both the best feasible worst-case weave
    damping ratio has improved by less than ``ftol`` (counted once a feasible iterate
    exists) and the least penalised loss has fallen by less than ``ftol`` (so that a run
    still reducing its violations is not stopped). Reaching the step budget first is
    reported as not converged."""

    gtol: float = 1e-4
    ftol: float = 1e-4
    window: int = 10

    def __post_init__(self):
        if not (self.gtol >= 0 and self.ftol >= 0 and self.window >= 1):
            raise ValueError(f"StopRule needs gtol >= 0, ftol >= 0 and window >= 1, got "
                             f"{self}")


#: why :func:`optimise` stopped (the last history row's ``stop_reason``): the two
#: conditions of :class:`StopRule`, the budget, or ``window`` failed steps in a row (each
#: a trim that did not converge, the rate halved each time)
STOP_REASONS = ("projected_gradient", "worst_case_stalled", "kkt", "max_steps",
                "steps_failing", "trust_region_collapsed")
#: the stop reasons that count as converged (``kkt``: the minimax method's)
CONVERGED_REASONS = STOP_REASONS[:3]
#: how :func:`optimise` steps: projected Adam on the penalised loss, or SLSQP on the
#: minimax epigraph (:func:`optimise_minimax`)
OPTIMISE_METHODS = ("adam", "slsqp")


def projected_gradient_norm(u, g_u):
    """Infinity-norm of the projected gradient ``u - clip(u - g_u, 0, 1)`` (normalised
    variables; 0 at a stationary point of the box-constrained problem)."""
    u, g_u = np.asarray(u, dtype=float), np.asarray(g_u, dtype=float)
    return float(np.max(np.abs(u - np.clip(u - g_u, 0.0, 1.0))))


def convergence(history):
    """``{"converged", "stationary", "stop_reason", "steps", "projected_gradient_norm"}``
    of an :func:`optimise` history (its last row): ``converged`` — a condition of the
    :class:`StopRule` was met; ``stationary`` — the projected gradient was below its
    ``gtol`` there (the stall condition can be met away from a stationary point)."""
    last = history[-1]
    out = {"converged": last["stop_reason"] in CONVERGED_REASONS,
           "stationary": bool(last.get("stationary")),
           "stop_reason": last["stop_reason"], "steps": last["iteration"],
           "projected_gradient_norm": last["projected_gradient_norm"]}
    if "kkt_residual" in last:  # the minimax method's stationarity measure
        out["kkt_residual"] = last["kkt_residual"]
    return out


def project_to_box(lower=0.0, upper=1.0):
    """An optax transform that turns the incoming step into the one that lands the
    parameters on their projection onto the box [lower, upper] (chain it after the
    optimiser: ``optax.chain(optax.adam(lr), project_to_box())``; ``update`` needs the
    parameters)."""
    import jax
    import optax

    def init(params):
        del params
        return optax.EmptyState()

    def update(updates, state, params=None):
        if params is None:
            raise ValueError("project_to_box needs the parameters: opt.update(g, s, params)")
        step = jax.tree.map(lambda p, u: jnp.clip(p + u, lower, upper) - p, params, updates)
        return step, state

    return optax.GradientTransformation(init, update)


def evaluate_design(x, model, spec, cfg, swingarm_ref, forcing=ForcingSpec(), comp=None,
                    free=DESIGN_VARS, mode="forward"):
    """Evaluate a design on ``spec`` in one compiled pass.

    ``mode="forward"``: values + the per-output Jacobian (``jacobian``), whose columns (and
    gradient entries) of da0 / geometry variables not in ``free`` are zero.
    ``mode="reverse"``: values + the loss gradient w.r.t. all variables by one backward
    pass (:func:`grid_loss_and_gradient`; ``free`` is ignored, ``jacobian`` is None).
    """
    if mode not in GRADIENT_MODES:
        raise ValueError(f"`mode` must be one of {GRADIENT_MODES}, got {mode!r}")
    comp = CompensatorParams() if comp is None else comp
    x = jnp.asarray(check_design(x))
    if mode == "forward":
        out, jac, (lams, ys, resid) = grid_outputs_and_jacobian(x, model, comp, spec,
                                                                forcing, free)
    else:
        loss, grad, out, (lams, ys, resid) = grid_loss_and_gradient(
            x, model, comp, spec, cfg, swingarm_ref, forcing)
        jac = None
    if not bool(jnp.all(jnp.isfinite(out))):
        bad = np.flatnonzero(~np.all(np.isfinite(np.asarray(out)), axis=1))
        raise ValueError(f"design outputs not finite at grid point(s) {bad.tolist()} for "
                         f"design {np.asarray(x).tolist()}: the trim failed (residual >= "
                         f"{TRIM_TOL:g}) or a model check failed (e.g. the linkage outside its "
                         "assembly range); shrink the step or the bounds")
    if mode == "forward":
        loss, grad = _loss_value_and_grad(out, jac, x, spec, cfg, swingarm_ref)
    g = constraint_values(out, x, spec, cfg, swingarm_ref)
    return DesignEvaluation(
        x=np.asarray(x), outputs=np.asarray(out),
        jacobian=None if jac is None else np.asarray(jac),
        eigenvalues=np.asarray(lams), trim_y=np.asarray(ys), loss=float(loss),
        grad=np.asarray(grad), constraints={k: np.asarray(v) for k, v in g.items()},
        worst_weave_zeta=float(np.min(np.asarray(out)[:, 0])),
        soft_worst_weave_zeta=float(soft_min(out[:, 0], cfg.tau)))


def make_config(model, spec, forcing_index, x_paper=None, forcing=ForcingSpec(),
                free=DESIGN_VARS, mode="forward", baseline_feasible=True, **kw):
    """A :class:`LossConfig` whose references are the paper design's (``x_paper``, default
    :data:`PAPER_DESIGN`): its linear actuator proxies (with ``actuator_limits="envelope"``
    their largest values over the grid, else their values at the forced condition), its
    weave damping at the forced condition and its trimmed swing-arm angles (the
    ride-height reference, returned beside the configuration).

    ``baseline_feasible`` (default): the wobble margin is raised to the paper design's own
    largest drop of the wobble damping below the uncontrolled machine's over the grid
    where that is larger (plus 1e-12 for round-off), so that the baseline the designs are
    compared with is feasible (docs/design.md "The default protocol")."""
    cfg0 = LossConfig(forcing_index=forcing_index, **kw)
    xp = design_vector() if x_paper is None else x_paper
    ev = evaluate_design(xp, model, spec, cfg0, jnp.zeros(spec.n_points), forcing,
                         free=free, mode=mode)
    out = np.asarray(ev.outputs)
    o = (np.nanmax(out, axis=0) if cfg0.actuator_limits == "envelope"
         else out[forcing_index])
    margin = cfg0.wobble_margin
    if baseline_feasible:
        drop = np.asarray(spec.zeta_wobble_nominal) - out[:, 1]
        margin = max(margin, float(np.nanmax(drop)) + 1e-12)
    cfg = dataclasses.replace(cfg0, da_ref_m=float(o[4]), va_ref_m_s=float(o[5]),
                              force_ref_N=float(o[6]), power_ref_W=float(o[7]),
                              forced_weave_ref=float(out[forcing_index, 0]),
                              wobble_margin=margin)
    return cfg, jnp.asarray(ev.outputs[:, 3])


def random_designs(n, seed=0, free=DESIGN_VARS, spread=0.25):
    """``n`` designs drawn uniformly in a box of relative half-width ``spread`` (of each
    bound range) around the paper design, clipped to the bounds, reproducible from ``seed``;
    variables not in ``free`` stay at the paper's values. Inside the bounds only: check the
    constraints with :func:`evaluate_design` (``.feasible``)."""
    rng = np.random.default_rng(seed)
    lo, hi = bounds_arrays()
    x0 = design_vector()
    mask = np.array([v in free for v in DESIGN_VARS])
    out = []
    for _ in range(n):
        x = x0 + mask * rng.uniform(-spread, spread, x0.size) * (hi - lo)
        out.append(np.clip(x, lo, hi))
    return out


def optimise(model, spec, cfg, swingarm_ref, x0=None, free=DESIGN_VARS, steps=40,
             learning_rate=0.03, forcing=ForcingSpec(), progress=True, callback=None,
             jacobian_free=None, mode="forward", stop=None, robust=None, method="adam"):
    """Projected Adam on :func:`design_loss` over the design variables in ``free`` (the
    others stay at ``x0``). Returns ``(best, history)``: the best *feasible* iterate by worst
    weave damping (the starting design if none was feasible) as a :class:`DesignEvaluation`,
    and a list of per-iteration dicts (loss, worst and soft-worst weave damping, max
    violation per constraint group, design variables, wall time).

    ``learning_rate`` is in normalised units (fraction of each bound range per step); a
    step that makes a trim fail is undone and the rate halved. ``jacobian_free`` (default
    ``free``): the variables whose Jacobian columns are computed — pass a superset to reuse
    an already compiled program (each set is its own program, minutes to compile).
    ``mode``: ``"forward"`` (per-output Jacobian in the ``jacobian_free`` directions) or
    ``"reverse"`` (one backward pass for the loss gradient, all variables; the cheaper one
    when several da0 / geometry variables are free, docs/design.md "Cost").
    ``stop``: a :class:`StopRule` to stop on stationarity before ``steps`` (the budget);
    None runs all ``steps``. Every row records ``projected_gradient_norm``; the last row
    ``stop_reason`` (:data:`STOP_REASONS`; :func:`convergence` summarises it); a row that
    repeats the previous iterate after a failed step says ``step_failed``.
    ``robust``: a list of :class:`ProblemSet` (from :func:`robust_sets`) to optimise
    their mean instead (:class:`RobustEvaluation`; ``model``, ``spec``, ``cfg`` and
    ``swingarm_ref`` are then not used): the loss, its gradient and the worst case are the
    means over the sets, and an iterate counts as feasible only if it is on every set.
    ``method="slsqp"``: the minimax by SLSQP in trust regions instead
    (:func:`optimise_minimax`, ``steps`` its trust-region iterations; ``learning_rate``
    not used; forward mode, not robust).
    """
    if method not in OPTIMISE_METHODS:
        raise ValueError(f"`method` must be one of {OPTIMISE_METHODS}, got {method!r}")
    if method == "slsqp":
        if robust is not None or mode != "forward":
            raise ValueError("`method='slsqp'` needs mode='forward' and no `robust` sets")
        from ._minimax import optimise_minimax

        return optimise_minimax(model, spec, cfg, swingarm_ref, x0=x0, free=free,
                                steps=steps, forcing=forcing, progress=progress,
                                callback=callback, jacobian_free=jacobian_free, stop=stop)
    import optax
    from tqdm.auto import tqdm

    bad = [v for v in free if v not in DESIGN_VARS]
    if bad or not free:
        raise ValueError(f"`free` must be a non-empty subset of {DESIGN_VARS}, got {free}")
    if steps < 1:
        raise ValueError(f"`steps` must be >= 1, got {steps}")
    jfree = free if jacobian_free is None else jacobian_free
    if not set(free) <= set(jfree):
        raise ValueError("`jacobian_free` must contain every variable of `free`")
    lo, hi = bounds_arrays()
    scale = hi - lo
    mask = np.array([v in free for v in DESIGN_VARS], dtype=float)
    x = check_design(design_vector() if x0 is None else x0)
    u = (x - lo) / scale
    opt = optax.chain(optax.inject_hyperparams(optax.adam)(learning_rate=learning_rate),
                      project_to_box(0.0, 1.0))
    state = opt.init(jnp.asarray(u))
    hyper = state[0].hyperparams
    if stop is not None and not isinstance(stop, StopRule):
        raise ValueError(f"`stop` must be a StopRule or None, got {type(stop).__name__}")
    hist, best, merit, least, failed_in_a_row = [], None, [], [], 0
    t0 = time.perf_counter()
    sets = [ProblemSet(model, spec, cfg, swingarm_ref)] if robust is None else list(robust)
    if not sets:
        raise ValueError("`robust` must hold at least one ProblemSet")
    ev = ev0 = _evaluate(sets, x, forcing, jfree, mode)
    it = tqdm(range(steps + 1), desc="optimise", disable=not progress)
    for k in it:
        g_u = ev.grad * scale * mask
        pgn = projected_gradient_norm(u, g_u)
        if ev.feasible and (best is None or ev.worst_weave_zeta > best.worst_weave_zeta):
            best = ev
        merit.append(-np.inf if best is None else best.worst_weave_zeta)
        least.append(min(ev.loss, least[-1]) if least else ev.loss)
        reason = _stop_reason(stop, pgn, merit, k, steps, least)
        if stop is not None and failed_in_a_row >= stop.window:
            reason = "steps_failing"
        row = history_row(k, ev, ev.loss, float(hyper["learning_rate"]), pgn, reason,
                          None if stop is None else bool(pgn < stop.gtol),
                          failed_in_a_row > 0, t0)
        if isinstance(ev, RobustEvaluation):
            row["worst_per_set"] = ev.worst_per_set.tolist()
        hist.append(row)
        if callback is not None:
            callback(row)
        it.set_postfix(zeta=f"{ev.worst_weave_zeta:.4f}", viol=f"{ev.max_violation:.2f}")
        if reason is not None:
            break
        upd, new_state = opt.update(jnp.asarray(g_u), state, jnp.asarray(u))
        u_new = np.asarray(optax.apply_updates(jnp.asarray(u), upd))
        x_new = lo + u_new * scale
        # continuation: follow the modes and trims of the current design
        sets_new = _continued(sets, ev)
        try:
            ev_new = _evaluate(sets_new, x_new, forcing, jfree, mode)
        except ValueError:
            hyper["learning_rate"] = hyper["learning_rate"] * 0.5
            failed_in_a_row += 1
            continue
        failed_in_a_row = 0
        u, state, sets, ev = u_new, new_state, sets_new, ev_new
        hyper = state[0].hyperparams
    return (ev0 if best is None else best), hist


def history_row(k, ev, loss, learning_rate, pgn, reason, stationary, step_failed, t0,
                names=DESIGN_VARS):
    """One row of an optimiser's history (the keys :func:`convergence` and the studies
    read); ``names``: the design vector's (a scheduled family's coefficients)."""
    return {"iteration": k, "loss": loss, "worst_weave_zeta": ev.worst_weave_zeta,
            "soft_worst_weave_zeta": ev.soft_worst_weave_zeta,
            "max_violation": ev.max_violation,
            "violations": {g: float(np.max(v)) for g, v in ev.constraints.items()},
            "x": {n: float(v) for n, v in zip(names, ev.x, strict=True)},
            "learning_rate": learning_rate, "projected_gradient_norm": pgn,
            "stop_reason": reason, "stationary": stationary, "step_failed": step_failed,
            "wall_s": time.perf_counter() - t0}


def _stop_reason(stop, pgn, merit, k, steps, least=None):
    """Why to stop after iteration ``k`` (None: go on); see :class:`StopRule`.
    ``merit``: the best feasible worst case after each iteration; ``least``: the least
    loss (None: not checked)."""
    if stop is not None:
        if pgn < stop.gtol:
            return "projected_gradient"
        w = stop.window
        if (k >= w and np.isfinite(merit[k - w]) and merit[k] - merit[k - w] < stop.ftol
                and (least is None or least[k - w] - least[k] < stop.ftol)):
            return "worst_case_stalled"
    return "max_steps" if k == steps else None


def start_designs(free=COMPENSATOR_VARS, n_random=2, seed=0):
    """The starts of a multi-start study, ``{name: design vector}``: ``"paper"`` (the
    paper's design), ``"no_control"`` (K = 0: kc = 0, the rest the paper's) and
    ``"random_<i>"`` for i < ``n_random``, each variable of ``free`` drawn uniformly over
    its whole bound range (the others at the paper's values), reproducible from ``seed``."""
    bad = [v for v in free if v not in DESIGN_VARS]
    if bad or not free:
        raise ValueError(f"`free` must be a non-empty subset of {DESIGN_VARS}, got {free}")
    if n_random < 0:
        raise ValueError(f"`n_random` must be >= 0, got {n_random}")
    rng = np.random.default_rng(seed)
    lo, hi = bounds_arrays()
    mask = np.array([v in free for v in DESIGN_VARS])
    x0 = design_vector()
    out = {"paper": x0, "no_control": design_vector(NO_CONTROL_DESIGN)}
    for i in range(n_random):
        out[f"random_{i}"] = np.where(mask, rng.uniform(lo, hi), x0)
    return out


@dataclasses.dataclass
class StartResult:
    """One start of :func:`optimise_starts`: its ``name`` and design ``x0``, the best
    feasible iterate ``best`` (:class:`DesignEvaluation`; the start itself if none was
    feasible), the ``history`` and, where the start could not be optimised, ``error``
    (then ``best`` and ``history`` are None)."""

    name: str
    x0: np.ndarray
    best: DesignEvaluation | None
    history: list | None
    error: str | None = None

    @property
    def summary(self):
        """Strict-JSON summary: the start, the result, feasibility and convergence."""
        out = {"name": self.name,
               "start": {n: float(v) for n, v in zip(DESIGN_VARS, self.x0, strict=True)},
               "error": self.error}
        if self.best is not None:
            out.update(x={n: float(v) for n, v in zip(DESIGN_VARS, self.best.x, strict=True)},
                       opt_grid_worst_weave_zeta=self.best.worst_weave_zeta,
                       feasible=self.best.feasible, max_violation=self.best.max_violation,
                       start_worst_weave_zeta=self.history[0]["worst_weave_zeta"],
                       **convergence(self.history))
        return out


def optimise_starts(model, spec, cfg, swingarm_ref, starts, x_ref=None, free=DESIGN_VARS,
                    **kw):
    """:func:`optimise` from every start of ``starts`` (``{name: x}``, e.g.
    :func:`start_designs`). The references and trim guesses of ``spec``, valid at
    ``x_ref`` (default the paper's design), are first continued onto each start
    (:func:`continue_spec`), so each start follows its own modes. ``kw`` go to
    :func:`optimise`. Returns a list of :class:`StartResult` in the order of ``starts``; a
    start whose continuation or first evaluation fails (a trim that does not converge) is
    kept with its error. :func:`best_start` picks the winner."""
    from ._landscape import continue_spec

    if "robust" in kw:
        raise ValueError("optimise_starts optimises one machine: build the robust sets "
                         "for each start and call optimise(robust=...)")
    x_ref = design_vector() if x_ref is None else check_design(x_ref)
    res = []
    for name, x0 in starts.items():
        x0 = check_design(x0)
        try:
            sp = spec if np.array_equal(x0, x_ref) else continue_spec(
                model, spec, cfg, swingarm_ref, x_ref, x0,
                forcing=kw.get("forcing", ForcingSpec()),
                free=kw.get("jacobian_free") or free)
            best, hist = optimise(model, sp, cfg, swingarm_ref, x0=x0, free=free, **kw)
        except ValueError as e:
            res.append(StartResult(name, x0, None, None, str(e).splitlines()[0]))
            continue
        res.append(StartResult(name, x0, best, hist))
    return res


def best_start(results):
    """The :class:`StartResult` whose best iterate is feasible with the largest worst-case
    weave damping ratio on the optimisation grid; ``ValueError`` if none is feasible."""
    ok = [r for r in results if r.best is not None and r.best.feasible]
    if not ok:
        raise ValueError("no start reached a feasible design: widen the bounds, relax the "
                         "constraints (LossConfig) or add starts")
    return max(ok, key=lambda r: r.best.worst_weave_zeta)
