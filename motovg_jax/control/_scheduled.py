"""The paper's compensator with its parameters scheduled on the measured speed and roll
(docs/design.md, "The scheduled family").

Each of kc (m/rad), zeta, omega (rad/s) and da0 (m) is a tensor-product Bernstein
polynomial of the forward speed u (m/s) and the rear frame's roll angle (rad), the model
states ``u`` and ``roll``, over the envelope 20-75 m/s x 15-45 deg:

    p(u, roll) = sum_ij c_ij B_i^(ds)(s) B_j^(dr)(t),
    s = (u - 20) / 55,  t = (roll - 15 deg) / 30 deg.

On the envelope every value is a convex combination of its coefficients (Bernstein
polynomials are non-negative and sum to 1), so coefficients inside a box give values
inside it. The nonlinear loop evaluates the schedule at the measured state at every
instant (:meth:`ScheduledCompensator.params_at`); linearised at a trim with yaw rate
r0 it also feeds back the speed and the roll (:meth:`LocalSchedule.at_trim`):

    d(va~) = dw + kc dr + r0 (dkc/du du + dkc/droll droll)
    d(dw/dt) = ... + omega^2 (dda0/du du + dda0/droll droll)
"""

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._errors import is_concrete
from ._compensator import YAW_RATE_SIGN, CompensatorParams

#: the scheduled parameters, in the order of a schedule's first axis (design-variable
#: names, docs/design.md)
SCHEDULED_PARAMS = ("kc_m_rad", "zeta", "omega_rad_s", "da0_m")
#: the measured states the schedule reads: forward speed (m/s) and roll angle (rad)
SCHEDULE_STATES = ("u", "roll")
#: the envelope the schedule's coordinates are normalised over
SCHEDULE_SPEED_RANGE_M_S = (20.0, 75.0)
SCHEDULE_ROLL_RANGE_RAD = (float(np.deg2rad(15.0)), float(np.deg2rad(45.0)))
#: the default degrees (speed, roll) of the schedule
SCHEDULE_DEGREES = (1, 2)

_FIELDS = ("kc", "zeta", "omega_rad_s", "da0_m")  # CompensatorParams' names, same order


def bernstein(degree, t):
    """The ``degree + 1`` Bernstein basis polynomials at ``t`` (stacked on the last axis)."""
    t = jnp.asarray(t, dtype=jnp.float64)
    return jnp.stack([math.comb(degree, k) * t**k * (1.0 - t) ** (degree - k)
                      for k in range(degree + 1)], axis=-1)


class Schedule(eqx.Module):
    """Tensor-product Bernstein schedules of the parameters :data:`SCHEDULED_PARAMS`.

    Attributes:
        coeffs: (4, ds + 1, dr + 1) float64: per parameter (kc m/rad, zeta, omega rad/s,
            da0 m), the coefficient at speed node i and roll node j.
    """

    coeffs: jnp.ndarray

    def __check_init__(self):
        if jnp.ndim(self.coeffs) != 3 or jnp.shape(self.coeffs)[0] != len(SCHEDULED_PARAMS):
            raise ValueError(f"`coeffs` must have shape ({len(SCHEDULED_PARAMS)}, speed "
                             f"degree + 1, roll degree + 1), got {jnp.shape(self.coeffs)}")

    @classmethod
    def constant(cls, values, degrees=SCHEDULE_DEGREES):
        """The schedule holding ``values`` (kc, zeta, omega, da0) at every point."""
        ds, dr = degrees
        v = jnp.asarray(values, dtype=jnp.float64)
        return cls(jnp.broadcast_to(v[:, None, None], (len(SCHEDULED_PARAMS), ds + 1, dr + 1)))

    @property
    def degrees(self):
        return (int(self.coeffs.shape[1]) - 1, int(self.coeffs.shape[2]) - 1)

    def _coords(self, speed_m_s, roll_rad):
        (v0, v1), (r0, r1) = SCHEDULE_SPEED_RANGE_M_S, SCHEDULE_ROLL_RANGE_RAD
        s = (jnp.asarray(speed_m_s, dtype=jnp.float64) - v0) / (v1 - v0)
        t = (jnp.asarray(roll_rad, dtype=jnp.float64) - r0) / (r1 - r0)
        return s, t, v1 - v0, r1 - r0

    def weights(self, speed_m_s, roll_rad):
        """(ds + 1, dr + 1) basis weights at (speed, roll); they sum to 1."""
        s, t, _, _ = self._coords(speed_m_s, roll_rad)
        ds, dr = self.degrees
        return bernstein(ds, s)[:, None] * bernstein(dr, t)[None, :]

    def __call__(self, speed_m_s, roll_rad):
        """(4,) values of kc, zeta, omega, da0 at (speed m/s, roll rad)."""
        return jnp.einsum("pij,ij->p", self.coeffs, self.weights(speed_m_s, roll_rad))

    def slopes(self, speed_m_s, roll_rad):
        """(4, 2) derivatives of the values w.r.t. (speed m/s, roll rad), by the Bernstein
        derivative rule (differences of neighbouring coefficients: exactly 0 for a
        constant schedule)."""
        s, t, hv, hr = self._coords(speed_m_s, roll_rad)
        ds, dr = self.degrees
        c = self.coeffs
        bs, bt = bernstein(ds, s), bernstein(dr, t)
        zero = jnp.zeros(c.shape[0])
        d_s = zero if ds == 0 else ds * jnp.einsum(
            "pij,i,j->p", c[:, 1:] - c[:, :-1], bernstein(ds - 1, s), bt) / hv
        d_t = zero if dr == 0 else dr * jnp.einsum(
            "pij,i,j->p", c[:, :, 1:] - c[:, :, :-1], bs, bernstein(dr - 1, t)) / hr
        return jnp.stack([d_s, d_t], axis=-1)


def _with_values(base, values):
    return eqx.tree_at(lambda c: tuple(getattr(c, f) for f in _FIELDS), base,
                       tuple(values[i] for i in range(len(_FIELDS))))


class _LinearAtTrim(eqx.Module):
    """A linear compensator (Ak, Bk, Ck, Dk) with its measured states: what
    ``analysis.feedback`` closes the loop with."""

    A: jnp.ndarray
    B: jnp.ndarray
    C: jnp.ndarray
    measured: tuple = eqx.field(static=True)

    def state_space(self):
        return self.A, self.B, self.C, np.zeros((1, len(self.measured)))


class LocalSchedule(eqx.Module):
    """A schedule at one operating point: the compensator with the schedule's values
    there (``params``) and the slopes of kc and da0 w.r.t. the measured speed and roll
    (``dkc`` (2,) m/rad per (m/s, rad); ``dda0`` (2,) m per (m/s, rad)): everything its
    linearisation needs (:meth:`at_trim`). The design objective builds it directly from
    its local values, so that a point's tangents are in these 8 numbers."""

    params: CompensatorParams
    dkc: jnp.ndarray
    dda0: jnp.ndarray

    @property
    def da0_m(self):
        return self.params.da0_m

    def at_trim(self, state_names, y):
        """The linear compensator at the trim ``y`` (model layout, names ``state_names``):
        states [w, da - da0], inputs (the paper's yaw rate, u, roll) (module docstring;
        the yaw rate with :data:`YAW_RATE_SIGN`, as ``analysis.feedback`` measures it)."""
        c = self.params
        r0 = YAW_RATE_SIGN * y[state_names.index("yaw_rate")]
        tz = 2.0 * c.zeta * c.omega_rad_s
        w2 = c.omega_rad_s**2
        one, zero = jnp.ones_like(tz), jnp.zeros_like(tz)
        A = jnp.stack([jnp.stack([-tz, -w2]), jnp.stack([one, zero])])
        cols = [jnp.stack([-tz * c.kc, c.kc])]
        for k in range(2):  # u, roll
            g = r0 * self.dkc[k]
            cols.append(jnp.stack([-tz * g + w2 * self.dda0[k], g]))
        B = jnp.stack(cols, axis=1)
        C = jnp.stack([jnp.stack([zero, one])])
        return _LinearAtTrim(A=A, B=B, C=C, measured=("yaw_rate",) + SCHEDULE_STATES)


class BaseLimits:
    """The displacement and velocity limits of a compensator that holds its Fig. 8
    saturations in a ``base`` :class:`CompensatorParams`."""

    @property
    def da_min_m(self):
        return self.base.da_min_m

    @property
    def da_max_m(self):
        return self.base.da_max_m

    @property
    def va_min_m_s(self):
        return self.base.va_min_m_s

    @property
    def va_max_m_s(self):
        return self.base.va_max_m_s


class ScheduledCompensator(BaseLimits, eqx.Module):
    """The Fig. 8 compensator (eqs 8-9) with kc, zeta, omega and da0 scheduled on the
    measured speed and roll (module docstring).

    Attributes:
        schedule: :class:`Schedule`.
        base: :class:`CompensatorParams` giving the saturations and anti-windup gains (its
            kc, zeta, omega and da0 are not used).
    """

    schedule: Schedule
    base: CompensatorParams

    def params_at(self, speed_m_s, roll_rad):
        """The :class:`CompensatorParams` at (speed m/s, roll rad)."""
        return _with_values(self.base, self.schedule(speed_m_s, roll_rad))

    def offset_at(self, speed_m_s, roll_rad):
        """The scheduled actuator offset da0 (m) at (speed m/s, roll rad)."""
        return self.schedule(speed_m_s, roll_rad)[3]

    def local(self, speed_m_s, roll_rad):
        """The :class:`LocalSchedule` at (speed m/s, roll rad)."""
        d = self.schedule.slopes(speed_m_s, roll_rad)
        return LocalSchedule(params=self.params_at(speed_m_s, roll_rad), dkc=d[0],
                             dda0=d[3])

    def at_trim(self, state_names, y):
        """The linear compensator at the trim ``y`` (:meth:`LocalSchedule.at_trim`), the
        schedule read at the trim's own speed and roll."""
        u, roll = (y[state_names.index(n)] for n in SCHEDULE_STATES)
        return self.local(u, roll).at_trim(state_names, y)

    def __check_init__(self):
        """``ValueError`` unless every zeta and omega coefficient is positive and every da0
        coefficient inside the displacement limits (then so is every value on the
        envelope); concrete coefficients only."""
        c = self.schedule.coeffs
        if not is_concrete(c, self.base.da_min_m, self.base.da_max_m):
            return
        c = np.asarray(c)
        for k, name in ((1, "zeta"), (2, "omega_rad_s")):
            if not np.all(c[k] > 0):
                raise ValueError(f"`schedule`: every {name} coefficient must be positive, "
                                 f"got {c[k].ravel().tolist()}")
        lo, hi = float(self.base.da_min_m), float(self.base.da_max_m)
        if not np.all((c[3] > lo) & (c[3] < hi)):
            raise ValueError(f"`schedule`: every da0_m coefficient must lie in ({lo}, {hi})"
                             f" m, got {c[3].ravel().tolist()}")


def offset_at(comp, speed_m_s, roll_rad):
    """The actuator offset da0 (m) a compensator holds at (speed, roll): the schedule's
    for a :class:`ScheduledCompensator`, ``comp.da0_m`` otherwise."""
    if isinstance(comp, ScheduledCompensator):
        return comp.offset_at(speed_m_s, roll_rad)
    return comp.da0_m


def compensator_at(comp, state_names, y):
    """The linear compensator that closes the loop at the trim ``y``: ``comp`` itself, or
    its ``at_trim(state_names, y)`` where it has one (a scheduled compensator, whose
    linearisation depends on the operating point)."""
    at = getattr(comp, "at_trim", None)
    return comp if at is None else at(tuple(state_names), y)
