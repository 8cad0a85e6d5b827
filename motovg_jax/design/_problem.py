"""Design problems, solvers and families as objects (docs/design.md "The design API").

A :class:`DesignProblem` holds what every design function takes positionally (the model,
the operating points with their mode references, the loss configuration, the ride-height
reference) and the family whose variables are free; a solver (:class:`SLSQP`,
:class:`Adam`) says how to optimise it; a :class:`Family` says which variables a
controller family frees and how a design of it becomes a compensator. A new family is
one more :class:`Family`; a new solver one more class with a ``run`` method.
"""

import dataclasses

import numpy as np

from ..analysis import ForcingSpec
from ._front import demand_front
from ._landscape import continue_spec
from ._minimax import optimise_minimax
from ._optimise import (
    StartResult,
    StopRule,
    evaluate_design,
    make_config,
    optimise,
    start_designs,
)
from ._spec import spec_at_points
from ._studies import DEFAULT_GRID, setup_problem
from ._transient import TransientObjective, paper_limits
from ._variables import KS_FAMILY, Family, design_vector


def _base_free(family):
    """The fixed-vector variables a family's problem configuration is evaluated with."""
    return getattr(family, "base_free", family.free)


@dataclasses.dataclass(frozen=True)
class SLSQP:
    """The minimax by SLSQP in trust regions, stopped on the KKT residual
    (:func:`optimise_minimax`): the default protocol's solver. ``steps``: trust-region
    iterations."""

    steps: int = 30
    trust_radius: float = 0.05
    max_radius: float = 0.2
    stop: StopRule | None = StopRule()

    def run(self, problem, x0=None, progress=False, callback=None):
        return optimise_minimax(problem.model, problem.spec, problem.cfg,
                                problem.swingarm_ref, x0=x0, free=problem.family.free,
                                steps=self.steps, trust_radius=self.trust_radius,
                                max_radius=self.max_radius, forcing=problem.forcing,
                                progress=progress, callback=callback,
                                jacobian_free=problem.jacobian_free, stop=self.stop,
                                family=problem.family, transient=problem.transient)


@dataclasses.dataclass(frozen=True)
class Adam:
    """Projected Adam on the penalised loss (:func:`optimise`); ``learning_rate`` in
    normalised units, ``mode`` the gradient's ("forward" or "reverse")."""

    steps: int = 200
    learning_rate: float = 0.03
    mode: str = "forward"
    stop: StopRule | None = StopRule()

    def run(self, problem, x0=None, progress=False, callback=None):
        if hasattr(problem.family, "vector_names"):
            raise ValueError("a scheduled family is optimised by the minimax: use SLSQP()")
        if problem.transient is not None:
            raise ValueError("a transient objective is optimised by the minimax: use SLSQP()")
        return optimise(problem.model, problem.spec, problem.cfg, problem.swingarm_ref,
                        x0=x0, free=problem.family.free, steps=self.steps,
                        learning_rate=self.learning_rate, forcing=problem.forcing,
                        progress=progress, callback=callback,
                        jacobian_free=problem.jacobian_free, mode=self.mode, stop=self.stop)


@dataclasses.dataclass(frozen=True, eq=False)
class DesignProblem:
    """One design problem: ``model``, the operating points ``spec``
    (:class:`GridSpec`), the loss configuration ``cfg`` (:class:`LossConfig`), the
    ride-height reference ``swingarm_ref`` (P,), the ``family`` optimised and the road
    ``forcing``. ``jacobian_free`` (default the family's variables): the Jacobian columns
    the compiled program computes (a superset reuses a program compiled for it).
    ``transient``: None (the linear worst case is the objective) or a
    :class:`TransientObjective` (the forced run's weave decay is, docs/design.md "The
    transient protocol"; :meth:`with_transient` builds it)."""

    model: object
    spec: object
    cfg: object
    swingarm_ref: object
    family: Family = KS_FAMILY
    forcing: ForcingSpec = ForcingSpec()
    jacobian_free: tuple | None = None
    transient: TransientObjective | None = None

    @classmethod
    def from_loci(cls, model, loci_paper, family=KS_FAMILY, grid=None,
                  compensator_mode="dominant", **cfg_kw):
        """The studies' problem from the paper design's root loci on ``grid`` (default
        :data:`DEFAULT_GRID`): :func:`setup_problem`, the default protocol's configuration
        unless ``cfg_kw`` says otherwise (``compensator_mode``: the spec's,
        docs/design.md "The compensator mode")."""
        spec, cfg, sref = setup_problem(model, loci_paper, _base_free(family),
                                        grid=DEFAULT_GRID if grid is None else grid,
                                        compensator_mode=compensator_mode, **cfg_kw)
        return cls(model, spec, cfg, sref, family)

    @classmethod
    def at_points(cls, model, points, family=KS_FAMILY, forcing_index=0,
                  compensator_mode="dominant", **cfg_kw):
        """A problem on a few operating points ``[(speed m/s, roll rad), ...]``
        (:func:`spec_at_points`; the forced condition at ``forcing_index``;
        ``compensator_mode`` the spec's)."""
        spec = spec_at_points(model, points, compensator_mode=compensator_mode)
        cfg, sref = make_config(model, spec, forcing_index, free=_base_free(family), **cfg_kw)
        return cls(model, spec, cfg, sref, family)

    def with_family(self, family):
        return dataclasses.replace(self, family=family)

    def with_transient(self, worst_zeta_min=None, limits="paper", **kw):
        """This problem with the forced run as its objective (docs/design.md "The
        transient protocol"): the linear worst case on its points at least
        ``worst_zeta_min`` (None: no floor), the times at the actuator limits at most the
        paper design's in the same run (``limits="paper"``) or free (``"none"``);
        ``kw``: :class:`TransientObjective`'s run settings. Returns ``(problem, the paper
        design's transient values)`` (:data:`TRANSIENT_NAMES`)."""
        if limits not in ("paper", "none"):
            raise ValueError(f"`limits` must be 'paper' or 'none', got {limits!r}")
        if self.scheduled:
            raise ValueError("the transient objective takes a fixed family (K(s), blended)")
        obj = TransientObjective(worst_zeta_min=worst_zeta_min, **kw)
        # the band at the paper design's linear closed-loop weave frequency at the point
        ev = self.evaluate(design_vector())
        w = abs(float(np.asarray(ev.eigenvalues)[self.cfg.forcing_index, 0].imag))
        lim, paper = paper_limits(obj, self.model, self.spec, self.cfg, self.forcing, w,
                                  free=self.family.free)
        return dataclasses.replace(self, transient=lim if limits == "paper" else obj), paper

    def continued_to(self, x, x_ref=None):
        """This problem with its mode references and trim guesses, valid at the fixed
        design ``x_ref`` (default the paper's), continued onto the fixed design ``x``
        (:func:`continue_spec`, along the straight line; itself if ``x`` is ``x_ref``)."""
        x_ref = design_vector() if x_ref is None else x_ref
        if np.array_equal(np.asarray(x), np.asarray(x_ref)):
            return self
        sp = continue_spec(self.model, self.spec, self.cfg, self.swingarm_ref, x_ref, x,
                           forcing=self.forcing,
                           free=self.jacobian_free or _base_free(self.family))
        return dataclasses.replace(self, spec=sp)

    @property
    def scheduled(self):
        return hasattr(self.family, "vector_names")

    def evaluate(self, x, mode="forward"):
        """:func:`evaluate_design` of ``x`` on this problem (a scheduled family's own
        ``evaluate``, forward mode)."""
        if self.scheduled:
            if mode != "forward":
                raise ValueError("a scheduled design is evaluated in forward mode")
            return self.family.evaluate(x, self.model, self.spec, self.cfg,
                                        self.swingarm_ref, self.forcing)
        return evaluate_design(x, self.model, self.spec, self.cfg, self.swingarm_ref,
                               self.forcing, free=self.jacobian_free or self.family.free,
                               mode=mode)

    def optimise(self, x0=None, solver=SLSQP(), progress=False, callback=None):
        """``(best, history)`` from ``x0`` (default the paper's design; for a scheduled
        family its constant schedule) by ``solver``."""
        if x0 is None:
            x0 = self.family.constant() if self.scheduled else design_vector()
        return solver.run(self, x0, progress, callback)

    def multistart(self, n_random=2, seed=0, solver=SLSQP(), progress=False):
        """The multi-start study (:func:`start_designs`: the paper's design, no control
        and ``n_random`` random designs), each start's mode references continued onto it
        from the paper's design, each run by ``solver``; a list of :class:`StartResult` in
        the order of the starts (a start whose continuation or first evaluation fails is
        kept with its error; :func:`best_start` picks the winner)."""
        if self.scheduled:
            raise ValueError("the scheduled family's starts are constant schedules of "
                             "fixed designs: call optimise(x0=family.constant(x)) per start")
        out = []
        for name, x0 in start_designs(self.family.free, n_random, seed).items():
            try:
                best, hist = solver.run(self.continued_to(x0), x0, progress)
            except ValueError as e:
                out.append(StartResult(name, x0, None, None, str(e).splitlines()[0]))
                continue
            out.append(StartResult(name, x0, best, hist))
        return out

    def front(self, ratios, x0=None, solver=SLSQP(), progress=False):
        """The Pareto front over demand ``ratios`` (:func:`demand_front`, by the minimax;
        ``solver`` gives its budget and stop)."""
        if not isinstance(solver, SLSQP):
            raise ValueError("a demand front is computed by the minimax: pass an SLSQP "
                             f"solver, got {type(solver).__name__}")
        def run(spec, cfg, x_start):  # the solver's own settings at each budget
            return solver.run(dataclasses.replace(self, spec=spec, cfg=cfg), x_start,
                              progress)

        return demand_front(self.model, self.spec, self.cfg, self.swingarm_ref, ratios,
                            x0=x0, free=self.family.free, solver_run=run,
                            family=self.family if self.scheduled else None)
