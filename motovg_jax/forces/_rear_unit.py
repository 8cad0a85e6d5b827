"""The variable-geometry rear spring/damper unit as forces (paper §II-B, eqs 5-7).

Sign conventions (docs/conventions.md): the unit force ``Fs`` is positive in compression
(pushing p13 and p21' apart); the swing-arm moment ``M`` is the generalised force on the
swing-arm angle theta, positive in the direction of increasing theta (rebound: wheel away
from the frame), so the spring's static moment is positive.

The actuator path (docs/compensator.md, "The actuator path"): ``damper_coupling`` kappa in
[0, 1] says how much of the actuator's rate the damper sees. Its stroke rate is
dl/dtheta theta_dot + kappa dl/dda da_dot, while the spring sees the full rate of l.
kappa = 1 is eq (7) as printed (the actuator displaces the whole spring/damper unit, path
``"unit"``), and it is the default of the functions here, which state the paper's
equations; a model's path is its own (``SELModel.actuator_path``, default ``"spring"``).
kappa = 0 is a damper the actuator does not move (path ``"spring"``: the actuator carries
the spring's lower seat, the damper beside it is stroked by the swing arm alone). The
actuator carries the spring force and kappa times the damper force, so eq (5) reads
Fa = (F_spring + kappa F_damper) da / l.
"""

import equinox as eqx
import jax.numpy as jnp

from .._types import Scalar
from ..geometry._linkage import (
    dl_dda_from_length,
    leverage_from_lengths,
    spring_length_from_l0,
    spring_length_l0_and_rate,
)

#: The actuator paths and the damper coupling each one means (module docstring).
ACTUATOR_PATHS = {"unit": 1.0, "spring": 0.0}


def damper_coupling_of(actuator_path):
    """The damper coupling kappa (1 or 0) of a named actuator path; a one-line error for
    any other name."""
    if actuator_path not in ACTUATOR_PATHS:
        raise ValueError(f"`actuator_path` must be one of {sorted(ACTUATOR_PATHS)}, got "
                         f"{actuator_path!r}")
    return ACTUATOR_PATHS[actuator_path]


def rear_unit_force(rear_unit, l, l_dot=0.0):
    """Spring/damper force f(l, l_dot) = k (free_length - l) - c l_dot (N, compression > 0).

    Args:
        rear_unit: ``RearUnitParams`` (or a ``MotorcycleParams``).
        l: unit length, m. l_dot: its rate, m/s.
    """
    ru = rear_unit.rear_unit if hasattr(rear_unit, "rear_unit") else rear_unit
    return ru.stiffness_N_per_m * (ru.free_length_m - l) + _damper_force(ru, l_dot)


def _damper_force(ru, rate):
    """The damper's part of the unit's force, -c rate (N, compression > 0)."""
    return -ru.damping_Ns_per_m * rate


def actuator_force_static(spring_force_N, l, da):
    """Actuator force Fa = Fs da / l (N) needed to hold the displacement da — eq (5).

    ``spring_force_N`` may be the static spring force or the dynamic spring/damper force.
    Positive Fa acts in the direction of increasing da.
    """
    return spring_force_N * jnp.asarray(da, dtype=jnp.float64) / l


class RearSuspensionState(eqx.Module):
    """Everything eqs (1)-(7) give at one (theta, da, theta_dot, da_dot)."""

    l0_m: Scalar
    l_m: Scalar
    dl0_dtheta_m_per_rad: Scalar
    dl_dtheta_m_per_rad: Scalar
    dl_dda: Scalar
    l_dot_m_s: Scalar
    damper_rate_m_s: Scalar
    spring_force_N: Scalar
    damper_force_N: Scalar
    actuator_force_N: Scalar
    moment_Nm: Scalar
    actuator_power_W: Scalar


def rear_suspension(params, theta, da=0.0, theta_dot=0.0, da_dot=0.0,
                    damper_coupling=1.0) -> RearSuspensionState:
    """Evaluate the variable-geometry rear suspension (eqs 1-7).

    Args:
        params: ``MotorcycleParams`` (linkage points and rear unit).
        theta: swing-arm angle, rad. da: actuator displacement, m.
        theta_dot: rad/s. da_dot: m/s.
        damper_coupling: kappa in [0, 1], the share of the actuator's rate the damper sees
            (module docstring; 1: path ``"unit"``, eq (7) as written; 0: path ``"spring"``).
            Differentiable.

    Returns:
        :class:`RearSuspensionState`: ``l_dot_m_s`` = dl/dtheta theta_dot + dl/dda da_dot
        (the spring's rate); ``damper_rate_m_s`` = dl/dtheta theta_dot + kappa dl/dda da_dot;
        ``spring_force_N`` the total force k (free_length - l) - c damper_rate (compression
        > 0), of which ``damper_force_N`` = -c damper_rate; ``moment_Nm`` = spring_force_N
        dl/dtheta (eq 7; with kappa = 1 exactly M = f(l, l_dot) dl/dtheta);
        ``actuator_force_N`` = (spring_force_N - (1 - kappa) damper_force_N) da / l (eq 5 with
        the forces the actuator carries); ``actuator_power_W`` = Fa da_dot.
    """
    theta = jnp.asarray(theta, dtype=jnp.float64)
    da = jnp.asarray(da, dtype=jnp.float64)
    l0, dl0 = spring_length_l0_and_rate(params, theta)  # eq (1) and its derivative
    l = spring_length_from_l0(l0, da)  # eq (2)
    lt = leverage_from_lengths(l0, dl0, l)  # eq (3)
    ld = dl_dda_from_length(l, da)  # eq (4)
    l_dot = lt * theta_dot + ld * da_dot
    kappa = jnp.asarray(damper_coupling, dtype=jnp.float64)
    rate = lt * theta_dot + kappa * ld * da_dot
    fs = rear_unit_force(params, l, rate)
    ru = params.rear_unit
    fd = _damper_force(ru, rate)
    fa = actuator_force_static(fs - (1.0 - kappa) * fd, l, da)
    return RearSuspensionState(
        l0_m=l0,
        l_m=l,
        dl0_dtheta_m_per_rad=dl0,
        dl_dtheta_m_per_rad=lt,
        dl_dda=ld,
        l_dot_m_s=l_dot,
        damper_rate_m_s=rate,
        spring_force_N=fs,
        damper_force_N=fd,
        actuator_force_N=fa,
        moment_Nm=fs * lt,
        actuator_power_W=fa * da_dot,
    )


def suspension_moment(params, theta, da=0.0, theta_dot=0.0, da_dot=0.0, damper_coupling=1.0):
    """Equivalent swing-arm moment M(theta, da, theta_dot, da_dot) (N m) — eq (7), with the
    damper coupling of :func:`rear_suspension`."""
    return rear_suspension(params, theta, da, theta_dot, da_dot, damper_coupling).moment_Nm
