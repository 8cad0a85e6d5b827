"""The scheduled family: the paper's K(s) with kc, zeta, omega and da0 scheduled on the
measured speed and roll (control.ScheduledCompensator; docs/design.md, "The scheduled
family").

A scheduled design is the flat vector of the schedule's coefficients (names
``kc_m_rad[i,j]`` ..., i the speed node and j the roll node, order of
:attr:`ScheduledFamily.vector_names`). At every operating point the objective sees the
compensator of eq (8) with the schedule's values there and the slopes of kc and da0
(:class:`~motovg_jax.control.LocalSchedule`): the per-point outputs' forward-mode Jacobian
is taken in those 8 local values (one plant direction, da0) and chained with the schedule's
basis, which is linear in the coefficients.
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import traced_checks
from .._programs import exported_program
from ..analysis import TRIM_TOL, ForcingSpec
from ..control import (
    SCHEDULE_DEGREES,
    SCHEDULED_PARAMS,
    CompensatorParams,
    LocalSchedule,
    Schedule,
    ScheduledCompensator,
)
from ._drivers import _point_args, _stack
from ._loss import constraint_values, loss_and_grads, soft_min
from ._optimise import DesignEvaluation
from ._point import _point
from ._variables import BOUNDS, COMPENSATOR_VARS, DESIGN_VARS, check_design, design_vector

#: the local values a scheduled design's point depends on, in the order of the per-point
#: Jacobian: the four parameters, then d kc / d(u, roll) and d da0 / d(u, roll)
LOCAL_VARS = SCHEDULED_PARAMS + ("dkc_du", "dkc_droll", "dda0_du", "dda0_droll")


@exported_program
def _point_jac_local(local, model, comp, v, r, yg, rf, sel, forcing):
    def f(loc):
        c = LocalSchedule(
            params=eqx.tree_at(lambda c: (c.kc, c.zeta, c.omega_rad_s, c.da0_m), comp,
                               (loc[0], loc[1], loc[2], loc[3])),
            dkc=loc[4:6], dda0=loc[6:8])
        out, lams, y, res = _point(model, c, v, r, yg, rf, forcing, sel)
        return out, (out, (lams, y, res))

    jac, (out, aux) = jax.jacfwd(f, has_aux=True)(local)
    return out, jac, aux


@functools.lru_cache(maxsize=4096)
def _local_map(shape, speed_m_s, roll_rad):
    """:meth:`ScheduledFamily.local_map`, once per point (every evaluation of a study
    visits the same points)."""

    def local(theta):
        s = Schedule(jnp.reshape(theta, shape))
        d = s.slopes(speed_m_s, roll_rad)
        return jnp.concatenate([s(speed_m_s, roll_rad), d[0], d[3]])

    m = np.asarray(jax.jacfwd(local)(jnp.zeros(int(np.prod(shape)))))
    m.setflags(write=False)
    return m


@dataclasses.dataclass(frozen=True)
class ScheduledFamily:
    """The scheduled family (module docstring): ``degrees`` (speed, roll) of the schedule
    (default :data:`~motovg_jax.control.SCHEDULE_DEGREES`). Its design vector holds the
    coefficients of kc, zeta, omega and da0 (:attr:`vector_names`), each in the box of its
    parameter (:data:`BOUNDS`: by the Bernstein basis's convex hull, the scheduled values
    then stay in it on the envelope)."""

    name: str = "scheduled"
    degrees: tuple = SCHEDULE_DEGREES
    description: str = "K(s) with kc, zeta, omega, da0 scheduled on measured speed and roll"

    def __post_init__(self):
        ds, dr = self.degrees
        if not (int(ds) == ds >= 0 and int(dr) == dr >= 0):
            raise ValueError(f"`degrees` must be two non-negative integers (speed, roll), "
                             f"got {self.degrees}")

    @property
    def shape(self):
        return (len(SCHEDULED_PARAMS), self.degrees[0] + 1, self.degrees[1] + 1)

    @property
    def vector_names(self):
        """The coefficients' names, ``<parameter>[i,j]`` (speed node i, roll node j)."""
        _, ns, nr = self.shape
        return tuple(f"{p}[{i},{j}]" for p in SCHEDULED_PARAMS for i in range(ns)
                     for j in range(nr))

    #: every coefficient is free (what the solvers read as a family's free variables)
    free = vector_names
    #: the fixed-vector variables the problem's configuration is evaluated with
    base_free = COMPENSATOR_VARS

    def bounds_arrays(self):
        """(lo, hi) of every coefficient: its parameter's bounds."""
        per = np.array([BOUNDS[p] for p in SCHEDULED_PARAMS])
        n = int(np.prod(self.shape[1:]))
        return np.repeat(per[:, 0], n), np.repeat(per[:, 1], n)

    def check(self, theta):
        """Raise ``ValueError`` naming each coefficient outside its bounds (concrete)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (len(self.vector_names),):
            raise ValueError(f"a {self.name} design must have shape "
                             f"({len(self.vector_names)},), got {theta.shape}")
        lo, hi = self.bounds_arrays()
        bad = [f"{k}={v:g} not in [{a:g}, {b:g}]" for k, v, a, b in
               zip(self.vector_names, theta, lo, hi, strict=True)
               if not (a - 1e-12 <= v <= b + 1e-12)]
        if bad:
            raise ValueError("design outside its bounds: " + "; ".join(bad))
        return theta

    def constant(self, x=None):
        """The constant schedule of a fixed design vector ``x`` (:data:`DESIGN_VARS`,
        default the paper's): its kc, zeta, omega, da0 at every node."""
        x = check_design(design_vector() if x is None else x)
        vals = [x[DESIGN_VARS.index(p)] for p in SCHEDULED_PARAMS]
        return np.repeat(np.array(vals), int(np.prod(self.shape[1:])))

    def schedule(self, theta):
        """The :class:`~motovg_jax.control.Schedule` of ``theta`` (traceable)."""
        return Schedule(jnp.reshape(jnp.asarray(theta, dtype=jnp.float64), self.shape))

    def compensator(self, theta, comp=None):
        """The :class:`~motovg_jax.control.ScheduledCompensator` of ``theta``; ``comp``
        (default the paper's) gives the saturations and anti-windup gains."""
        comp = CompensatorParams() if comp is None else comp
        return ScheduledCompensator(self.schedule(self.check(theta)), comp)

    def values(self, theta, speeds_m_s, rolls_rad):
        """(n, 4) scheduled kc, zeta, omega, da0 at the points (host arrays)."""
        s = self.schedule(theta)
        return np.array([np.asarray(s(v, r)) for v, r in
                         zip(np.ravel(speeds_m_s), np.ravel(rolls_rad), strict=True)])

    def local_map(self, speed_m_s, roll_rad):
        """(8, n_coefficients): the linear map from the coefficients to the local values
        :data:`LOCAL_VARS` at one point (the schedule is linear in its coefficients)."""
        return _local_map(self.shape, float(speed_m_s), float(roll_rad))

    def evaluate(self, theta, model, spec, cfg, swingarm_ref, forcing=ForcingSpec(),
                 comp=None):
        """A :class:`~motovg_jax.design.DesignEvaluation` of the scheduled design ``theta``
        on ``spec`` (its ``x`` is ``theta``, its Jacobian (P, 8, n_coefficients))."""
        if cfg.actuator_limits == "absolute":
            raise ValueError("`actuator_limits='absolute'` (the travel da0 + |d| at the "
                             "forced point) is not defined for a scheduled design; use "
                             "'envelope' or 'relative'")
        comp = CompensatorParams() if comp is None else comp
        theta = self.check(theta)
        args = _point_args(spec)
        maps = [self.local_map(v, r) for v, r, *_ in args]
        with traced_checks("nan"):
            res = [_point_jac_local(jnp.asarray(m @ theta), model, comp, *a, forcing)
                   for m, a in zip(maps, args, strict=True)]
        out, jac_l, (lams, ys, _) = _stack(res)
        out = np.asarray(out)
        if not np.all(np.isfinite(out)):
            bad = np.flatnonzero(~np.all(np.isfinite(out), axis=1))
            raise ValueError(f"scheduled design outputs not finite at grid point(s) "
                             f"{bad.tolist()}: the trim failed (residual >= {TRIM_TOL:g}) "
                             "or a model check failed; shrink the step or the bounds")
        jac = np.einsum("pol,plv->pov", np.asarray(jac_l), np.stack(maps))
        x = jnp.asarray(theta)
        loss, g_out, g_x = loss_and_grads(jnp.asarray(out), x, spec, cfg, swingarm_ref)
        grad = np.einsum("po,pov->v", np.asarray(g_out), jac) + np.asarray(g_x)
        g = constraint_values(jnp.asarray(out), x, spec, cfg, swingarm_ref)
        return DesignEvaluation(
            x=np.asarray(theta), outputs=out, jacobian=jac, eigenvalues=np.asarray(lams),
            trim_y=np.asarray(ys), loss=float(loss), grad=grad,
            constraints={k: np.asarray(v) for k, v in g.items()},
            worst_weave_zeta=float(np.min(out[:, 0])),
            soft_worst_weave_zeta=float(soft_min(jnp.asarray(out[:, 0]), cfg.tau)))


#: the scheduled family with the default degrees
SCHEDULED_FAMILY = ScheduledFamily()
