"""The design objective at one operating point: the package's pipeline
(:func:`~motovg_jax.analysis.modes_at_trim`, whose derivative rule gives every tangent)
for the designed machine, then the damping ratios of the closed-loop weave, wobble and
compensator modes, the trimmed swing-arm angle and the linear actuator proxies for the
road forcing (docs/design.md).
"""

import jax
import jax.numpy as jnp

from ..analysis import (
    DISTANCE_STATES,
    TRIM_TOL,
    ForcingSpec,
    damping_ratio,
    modes_at_trim,
    operating_point,
)
from ..forces import rear_suspension
from ..models import Inputs
from ._variables import apply_design

#: Outputs of :func:`point_outputs` (all real): damping ratios of the closed-loop weave,
#: wobble and compensator modes; the trimmed swing-arm angle (rad); and the linear
#: actuator proxies for the road forcing (steady-state amplitudes of da - da0 (m) and
#: da_dot (m/s), peak actuator force |F0| + |F1| (N) and the power bound
#: (|F0| + |F1|) |va| (W)).
OUTPUT_NAMES = ("zeta_weave", "zeta_wobble", "zeta_compensator", "swingarm_angle_rad",
                "da_amp_m", "va_amp_m_s", "force_peak_N", "power_peak_W")
REF_NAMES = ("weave", "wobble", "compensator")
#: how the compensator mode is selected (docs/design.md "The compensator mode"):
#: "dominant" the eigenvalue the compensator's states dominate, "followed" the eigenvalue
#: nearest the followed reference
COMPENSATOR_MODES = ("dominant", "followed")


def check_compensator_mode(compensator_mode):
    """``compensator_mode`` itself, or a one-line error naming :data:`COMPENSATOR_MODES`."""
    if compensator_mode not in COMPENSATOR_MODES:
        raise ValueError(f"`compensator_mode` must be one of {COMPENSATOR_MODES}, got "
                         f"{compensator_mode!r}")
    return compensator_mode



def _force_terms(model, theta0, da0):
    """Actuator force (N) at the trim and its gradient w.r.t. (theta, theta_dot, da,
    da_dot): the linear force proxy's coefficients."""

    def force(t, td, d, dd):
        return rear_suspension(model.params, t, d, td, dd,
                               model.damper_coupling).actuator_force_N

    f0 = force(theta0, 0.0, da0, 0.0)
    gf = jnp.stack(jax.grad(force, argnums=(0, 1, 2, 3))(theta0, 0.0, da0, 0.0))
    return f0, gf


def _proxies(X, U, force0, force_grad, state_names):
    """(da amplitude m, da_dot amplitude m/s, force peak N, power bound W) from the
    closed-loop phasor ``X`` and the actuator phasors ``U = (da - da0, da_dot)``."""
    da, va = U[0], U[1]
    th = X[state_names.index("swingarm_angle")]
    thd = X[state_names.index("swingarm_rate")]
    g = force_grad
    f1 = g[0] * th + g[1] * thd + g[2] * da + g[3] * va
    smooth_abs = lambda z: jnp.sqrt(jnp.real(z * jnp.conj(z)) + 1e-30)  # noqa: E731
    fpk = smooth_abs(force0) + smooth_abs(f1)
    return smooth_abs(da), smooth_abs(va), fpk, fpk * smooth_abs(va)


def _point(m, c, speed_m_s, roll_rad, y_guess, refs, forcing, compensator_mode="dominant"):
    """(outputs, selected eigenvalues, trim state, trim residual) of the designed model
    ``m`` and compensator ``c`` at one point: the trim, then :func:`modes_at_trim` (whose
    derivative rule gives every tangent), then the damping ratios and the proxies."""
    tr = operating_point(m, speed_m_s, roll_rad, Inputs(da_m=c.da0_m), y_guess)
    cref = REF_NAMES.index("compensator") if check_compensator_mode(
        compensator_mode) == "dominant" else None
    r = modes_at_trim(m, c, tr.y, tr.inputs, refs, forcing, compensator_ref=cref)
    th0 = r.y[m.index("swingarm_angle")]
    f0, gf = _force_terms(m, th0, c.da0_m)
    names = tuple(n for n in m.state_names if n not in DISTANCE_STATES)
    lams = r.eigenvalues
    out = jnp.stack([damping_ratio(lams[0]), damping_ratio(lams[1]), damping_ratio(lams[2]),
                     th0, *_proxies(r.road_response, r.actuator_response, f0, gf, names)])
    return jnp.where(tr.residual < TRIM_TOL, out, jnp.nan), lams, r.y, tr.residual


def point_outputs(x, model, comp, speed_m_s, roll_rad, y_guess, refs, forcing=ForcingSpec(),
                  compensator_mode="dominant"):
    """:data:`OUTPUT_NAMES` at one operating point for design ``x``, and an aux tuple
    (selected eigenvalues (3,) complex, trim state, trim residual).

    ``refs``: reference eigenvalues (weave, wobble, compensator) of the closed loop at this
    point (from the previous design, or named by :func:`motovg_jax.analysis.grid_modes`);
    the nearest eigenvalue is taken, the choice held fixed under differentiation.
    ``compensator_mode`` (:data:`COMPENSATOR_MODES`): "dominant" (default) takes as the
    compensator mode the eigenvalue the compensator's states dominate instead of the one
    nearest ``refs[2]`` ("followed"; docs/design.md "The compensator mode").
    Failed trims (residual >= TRIM_TOL) give NaN outputs. Differentiable (forward and
    reverse) in ``x`` and in the model's and compensator's float parameters, by the rule of
    :func:`~motovg_jax.analysis.modes_at_trim` (implicit trim tangent, eigenvalue
    perturbation; docs/design.md "Tangents").
    """
    x = jnp.asarray(x, dtype=jnp.float64)
    m, c = apply_design(model, comp, x)
    out, lams, y, res = _point(m, c, speed_m_s, roll_rad, y_guess, refs, forcing,
                               compensator_mode)
    return out, (lams, y, res)
