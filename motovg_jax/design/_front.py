"""Pareto fronts: a family's worst-case weave damping against the actuator demand it may
use (docs/design.md "Pareto fronts").

A front point is the minimax optimum at one demand budget: every actuator proxy at every
grid point at most ``ratio`` times the paper design's largest (the envelope budget of the
default protocol, scaled), without the design-point constraint (the front trades the
worst case against demand alone). The budgets are visited by continuation from the
paper's own demand (ratio 1, where the start is feasible) upwards and downwards, each
optimisation starting at its neighbour's optimum and that optimum's mode references.
"""

import dataclasses

import numpy as np

from ._optimise import convergence, optimise
from ._variables import DESIGN_VARS, KS_FAMILY, check_design, design_dict, design_vector


@dataclasses.dataclass(frozen=True, eq=False)
class FrontPoint:
    """One budget of a front: the demand ratio (of the paper design's largest proxies),
    the d amplitude budget it gives (m), the best feasible iterate
    (:class:`DesignEvaluation`, the start if none was feasible) and the history."""

    ratio: float
    budget_da_amp_m: float
    best: object
    history: list
    names: tuple = DESIGN_VARS  # the design vector's (a scheduled family's coefficients)

    @property
    def feasible(self):
        return bool(self.best.feasible)

    def summary(self):
        out = np.asarray(self.best.outputs)
        return {"ratio": self.ratio, "budget_da_amp_m": self.budget_da_amp_m,
                "feasible": self.feasible,
                "opt_grid_worst_weave_zeta": float(self.best.worst_weave_zeta),
                "da_amp_max_m": float(np.nanmax(out[:, 4])),
                "x": (design_dict(self.best.x) if self.names is DESIGN_VARS else
                      {n: float(v) for n, v in zip(self.names, self.best.x, strict=True)}),
                "convergence": convergence(self.history)}


def demand_cfg(cfg, ratio):
    """``cfg`` with every actuator ratio set to ``ratio`` and no design-point constraint
    (the envelope budget scaled)."""
    if cfg.actuator_limits != "envelope":
        raise ValueError(f"a demand front needs actuator_limits='envelope', got "
                         f"{cfg.actuator_limits!r}")
    if not (np.isfinite(ratio) and ratio > 0):
        raise ValueError(f"`ratios` must be finite and > 0, got {ratio}")
    return dataclasses.replace(cfg, da_ratio=float(ratio), va_ratio=float(ratio),
                               force_ratio=float(ratio), power_ratio=float(ratio),
                               forced_weave=False)


def demand_front(model, spec, cfg, swingarm_ref, ratios, x0=None, free=None, steps=30,
                 stop=None, progress=False, solver_run=None, family=None, **kw):
    """The front of the family ``free`` over the demand ``ratios`` (each > 0; 1 is the
    paper design's demand): one minimax (:func:`optimise`, ``method="slsqp"``) per ratio,
    from ``x0`` (default the paper's design, with ``spec``'s references valid there) at
    the ratio nearest 1, then by continuation to the larger and the smaller ratios. ``kw``
    go to :func:`optimise`; ``solver_run(spec, cfg, x_start)`` -> ``(best, history)``, if
    given, runs each budget instead (a solver object's own settings). Returns the
    :class:`FrontPoint` list in ascending ratio. ``family``: a scheduled family
    (``design.ScheduledFamily``; ``x0`` default its constant schedule of the paper's
    design), run by ``solver_run``."""
    scheduled = family is not None and hasattr(family, "vector_names")
    if scheduled and solver_run is None:
        raise ValueError("a scheduled family's front needs `solver_run` (DesignProblem.front)")
    free = (family.free if scheduled else KS_FAMILY.free) if free is None else tuple(free)
    rs = sorted(float(r) for r in np.atleast_1d(ratios))
    if not rs or len(set(rs)) != len(rs):
        raise ValueError(f"`ratios` must be distinct and non-empty, got {ratios}")
    for r in rs:
        demand_cfg(cfg, r)  # checks
    if scheduled:
        x = family.check(family.constant() if x0 is None else x0)
    else:
        x = check_design(design_vector() if x0 is None else x0)
    names = family.vector_names if scheduled else DESIGN_VARS
    pivot = int(np.argmin([abs(np.log(r)) for r in rs]))
    pts = {}

    def run(r, x_start, sp):
        c = demand_cfg(cfg, r)
        if solver_run is not None:
            best, hist = solver_run(sp, c, x_start)
        else:
            best, hist = optimise(model, sp, c, swingarm_ref, x0=x_start, free=free,
                                  steps=steps, stop=stop, progress=progress, method="slsqp",
                                  **kw)
        pts[r] = FrontPoint(r, float(r * cfg.da_ref_m), best, hist, names)
        return best.x, sp.moved_to(best)

    xp, spp = run(rs[pivot], x, spec)
    xs, sps = xp, spp
    for r in rs[pivot + 1:]:
        xs, sps = run(r, xs, sps)
    xs, sps = xp, spp
    for r in reversed(rs[:pivot]):
        xs, sps = run(r, xs, sps)
    return [pts[r] for r in rs]
