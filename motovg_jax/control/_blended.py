"""A compensator fed by a blend of measured rates: the paper's K(s) structure (eq 8, with its
anti-windup of Fig. 8) driven by a weighted sum of the yaw, roll and steer rates instead of
the yaw rate alone (docs/design.md, "The blended family").

    da - da0 = K1(s) (g_yaw psi_dot + g_roll roll_rate + g_steer steer_rate),
    K1(s) = s / (s^2 + 2 zeta omega s + omega^2)

Each measured rate reaches the actuator through its own gain (m/rad) and the shared
second-order band-pass: a proper (strictly proper) transfer function of order 2 per
channel, whose poles lie in the left half-plane for every zeta > 0 and omega > 0 (the
design box keeps zeta >= 0.1, omega >= 2 rad/s), with a zero at s = 0 in every channel, so
a steady turn (constant rates) leaves the actuator at da0, as the paper's K(s) does. With
gains (kc, 0, 0) it is the paper's K(s) exactly. The yaw rate enters with the paper's sign
(:data:`YAW_RATE_SIGN`), the other rates in the model's axes.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._compensator import YAW_RATE_SIGN, CompensatorParams, linear_compensator_ss
from ._scheduled import SCHEDULE_STATES, BaseLimits, ScheduledCompensator

#: the measured rates of :class:`BlendedCompensator` (model state names)
BLEND_MEASURED = ("yaw_rate", "roll_rate", "steer_rate")


def measurement_sign(name):
    """The sign a measured state enters a compensator with: the paper's yaw rate is
    ``YAW_RATE_SIGN * yaw_rate`` (SEL's z-down axes); every other state as it is."""
    return YAW_RATE_SIGN if name == "yaw_rate" else 1.0


class BlendedCompensator(BaseLimits, eqx.Module):
    """The compensator of the module docstring.

    Attributes:
        gains: (3,) m/rad, the gain of each rate of ``measured`` (the yaw rate's is the
            paper's kc).
        base: :class:`CompensatorParams` giving zeta, omega, da0 and the saturations and
            anti-windup gains of Fig. 8; its ``kc`` is not used (the gains replace it).
        measured: the measured states (static), default :data:`BLEND_MEASURED`.
    """

    gains: jnp.ndarray
    base: CompensatorParams
    measured: tuple = eqx.field(static=True, default=BLEND_MEASURED)

    def __check_init__(self):
        if jnp.shape(self.gains) != (len(self.measured),):
            raise ValueError(f"`gains` must have shape ({len(self.measured)},) (one per "
                             f"measured state {self.measured}), got {jnp.shape(self.gains)}")

    @property
    def da0_m(self):
        return self.base.da0_m

    @property
    def zeta(self):
        return self.base.zeta

    @property
    def omega_rad_s(self):
        return self.base.omega_rad_s

    def anti_windup(self):
        """The Fig. 8 block with unit gain, driven by :meth:`blend`'s signal."""
        return eqx.tree_at(lambda c: c.kc, self.base, jnp.ones_like(self.base.kc))

    def weights(self):
        """(k,) weights of the measured states as the model holds them (gains x signs)."""
        signs = jnp.array([measurement_sign(n) for n in self.measured])
        return jnp.asarray(self.gains) * signs

    def state_space(self):
        """(Ak, Bk, Ck, Dk) with inputs the measured states in the paper's signs (what
        ``analysis.feedback`` expects): K1(s) times the row of gains."""
        A, B, C, _ = linear_compensator_ss(self.anti_windup())
        return A, B @ jnp.asarray(self.gains)[None, :], C, np.zeros((1, len(self.measured)))


def compensator_drive(comp, state_names):
    """``(block, indices, weights)``: how a nonlinear loop drives the compensator ``comp``
    from a model state y: the Fig. 8 block (:class:`CompensatorParams`) fed with
    ``weights @ y[indices]``. The paper's K(s) (:class:`CompensatorParams`) is fed with
    ``YAW_RATE_SIGN * yaw_rate`` (its kc inside the block); a :class:`BlendedCompensator`
    with the blend of its measured rates (unit gain inside the block); a
    :class:`~motovg_jax.control.ScheduledCompensator` is its own block, fed with the
    paper's yaw rate, the loop reading its parameters at the state
    (:func:`block_at`)."""
    if isinstance(comp, ScheduledCompensator):  # the block itself: read at the state
        return comp, (state_names.index("yaw_rate"),), jnp.array([YAW_RATE_SIGN])
    if isinstance(comp, BlendedCompensator):
        bad = [n for n in comp.measured if n not in state_names]
        if bad:
            raise ValueError(f"the compensator measures {bad}, not states of the model")
        return (comp.anti_windup(), tuple(state_names.index(n) for n in comp.measured),
                comp.weights())
    return comp, (state_names.index("yaw_rate"),), jnp.array([YAW_RATE_SIGN])


def block_at(block, state_names, y):
    """The Fig. 8 block's parameters at the model state ``y``: a scheduled compensator's
    at the state's speed and roll (its ``params_at``), any other block as it is."""
    at = getattr(block, "params_at", None)
    if at is None:
        return block
    return at(*(y[state_names.index(n)] for n in SCHEDULE_STATES))
