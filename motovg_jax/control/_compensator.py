"""The yaw-rate -> actuator-displacement compensator K(s) with integrator anti-windup and
smooth saturation (paper §III, eqs 8-9, Fig. 8).

Realisation (docs/compensator.md). Fig. 8 integrates the actuator acceleration
``kc d(psi_dot)/dt - 2 zeta omega va - omega^2 (da - da0) - kv (va~ - va)`` to the unsaturated
velocity ``va~`` and integrates ``va - kd (da~ - da)`` to the unsaturated displacement
``da~``; ``va = sat_v(va~)``, ``da = sat_d(da~)`` (eq 9). To avoid differentiating the yaw rate
we integrate ``w = va~ - kc psi_dot`` instead of ``va~`` (the kc d/dt term then cancels):

    va~ = w + kc r                                  (direct feed-through of r = yaw rate)
    dw/dt   = -2 zeta omega va - omega^2 (da - da0) - kv (va~ - va)
    dda~/dt = va - kd (da~ - da)

State layout: ``y = [w (m/s), da~ (m)]`` (:data:`COMPENSATOR_STATE_NAMES`). There is no
algebraic loop: the outputs depend on the state and on r only.

With both saturations replaced by the identity this is exactly
``da = da0 + K(s) r``, ``K(s) = kc s / (s^2 + 2 zeta omega s + omega^2)`` (eq 8).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._errors import check, is_concrete
from .._types import Scalar

COMPENSATOR_STATE_NAMES = ("w_m_s", "da_tilde_m")

#: The compensator's input is the paper's yaw rate, in SEL's axes (x forward, y right,
#: z down), where a steady turn at positive roll (leaning right) has a positive yaw rate.
#: The model's axes have z up, so the same right turn has a negative ``yaw_rate``: the
#: paper's psi_dot = YAW_RATE_SIGN * yaw_rate. Every loop that closes K(s) around the
#: model (linear closed loop, Nyquist G, forced runs, design proxies) applies it
#: (docs/compensator.md, "Sign of the yaw rate").
YAW_RATE_SIGN = -1.0


def smooth_saturation(x, lower, upper, sc):
    """Smooth saturation of eq (9): ~x inside (lower, upper), ~lower / ~upper outside.

    Evaluated in the algebraically identical convex-combination form
    ``A upper + B lower + C x`` with ``A = 1/2 + atan(sc (x - upper))/pi``,
    ``B = 1/2 - atan(sc (x - lower))/pi`` and ``C = 1 - A - B``, each written with ``atan2``
    so that no cancellation occurs far outside the limits (the literal eq (9) loses
    ~eps |x| there). ``sc`` (1/unit of x) sets the sharpness of the transition.
    """
    x = jnp.asarray(x, dtype=jnp.float64)
    a = jnp.arctan2(1.0, sc * (upper - x)) / jnp.pi
    b = jnp.arctan2(1.0, sc * (x - lower)) / jnp.pi
    c = jnp.arctan2(sc * (upper - lower), 1.0 + sc * sc * (x - lower) * (x - upper)) / jnp.pi
    return a * upper + b * lower + c * x


def smooth_saturation_eq9(x, lower, upper, sc):
    """Eq (9) exactly as printed (kept as the reference for tests)."""
    x = jnp.asarray(x, dtype=jnp.float64)
    a = jnp.arctan(sc * (x - upper))
    b = jnp.arctan(sc * (x - lower))
    return (-a / jnp.pi + b / jnp.pi) * x + (a / jnp.pi + 0.5) * upper - (b / jnp.pi - 0.5) * lower


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


class CompensatorParams(eqx.Module):
    """Parameters of the compensator of eq (8) and Fig. 8 (defaults: the paper's values).

    Attributes (all float64 arrays, differentiable):
        kc: gain, m/rad (da in m per yaw rate in rad/s times s^-1 ... K(s) ~ kc/s at high
            frequency), paper -5.
        zeta: damping ratio, paper 0.5.
        omega_rad_s: natural frequency, rad/s, paper 10.
        da0_m: actuator offset, m, paper 0.015.
        kd_per_s, kv_per_s: back-calculation (anti-windup) gains, 1/s, paper 10000 and 3000.
        sc_d_per_m, sc_v_s_per_m: saturation sharpness of eq (9), paper 5000 for both.
        da_min_m, da_max_m: displacement limits about the p21 centre, paper -0.025, 0.025.
        va_min_m_s, va_max_m_s: velocity limits, paper -1.15, 1.15.
    """

    kc: Scalar
    zeta: Scalar
    omega_rad_s: Scalar
    da0_m: Scalar
    kd_per_s: Scalar
    kv_per_s: Scalar
    sc_d_per_m: Scalar
    sc_v_s_per_m: Scalar
    da_min_m: Scalar
    da_max_m: Scalar
    va_min_m_s: Scalar
    va_max_m_s: Scalar

    def __init__(
        self,
        kc=-5.0,
        zeta=0.5,
        omega_rad_s=10.0,
        da0_m=0.015,
        kd_per_s=10000.0,
        kv_per_s=3000.0,
        sc_d_per_m=5000.0,
        sc_v_s_per_m=5000.0,
        da_min_m=-0.025,
        da_max_m=0.025,
        va_min_m_s=-1.15,
        va_max_m_s=1.15,
    ):
        vals = dict(kc=kc, zeta=zeta, omega_rad_s=omega_rad_s, da0_m=da0_m, kd_per_s=kd_per_s,
                    kv_per_s=kv_per_s, sc_d_per_m=sc_d_per_m, sc_v_s_per_m=sc_v_s_per_m,
                    da_min_m=da_min_m, da_max_m=da_max_m, va_min_m_s=va_min_m_s,
                    va_max_m_s=va_max_m_s)  # fmt: skip
        for k, v in vals.items():
            setattr(self, k, _f64(v))
        if is_concrete(*vals.values()):
            # numpy, not jnp: jnp ops inside a jit trace return tracers even on constants
            vals = {k: np.asarray(v, dtype=np.float64) for k, v in vals.items()}
            for k in ("zeta", "omega_rad_s", "sc_d_per_m", "sc_v_s_per_m"):
                if not np.all(vals[k] > 0):
                    raise ValueError(
                        f"`CompensatorParams({k}=...)` must be positive, got {vals[k]}"
                    )
            for k in ("kd_per_s", "kv_per_s"):
                if not np.all(vals[k] >= 0):
                    raise ValueError(
                        f"`CompensatorParams({k}=...)` must be non-negative, got {vals[k]}"
                    )
            for k, v in vals.items():
                if not np.all(np.isfinite(v)):
                    raise ValueError(f"`CompensatorParams({k}=...)` must be finite, got {v}")
            if not np.all((vals["da_min_m"] < vals["da0_m"]) & (vals["da0_m"] < vals["da_max_m"])):
                raise ValueError(
                    "`CompensatorParams(da0_m=...)` must lie strictly inside "
                    f"(da_min_m, da_max_m) = ({da_min_m}, {da_max_m}), got {da0_m}"
                )
            if not np.all(vals["va_min_m_s"] < vals["va_max_m_s"]):
                raise ValueError(
                    "`CompensatorParams(va_min_m_s=..., va_max_m_s=...)` need va_min < va_max,"
                    f" got {va_min_m_s}, {va_max_m_s}"
                )


def compensator_frequency_response(params: CompensatorParams, omega_rad_s):
    """K(j omega) = kc j omega / (omega_n^2 - omega^2 + 2 j zeta omega_n omega) — eq (8).

    Returns a complex array shaped like ``omega_rad_s`` (m per rad/s of yaw rate).
    """
    s = 1j * jnp.asarray(omega_rad_s, dtype=jnp.float64)
    wn = params.omega_rad_s
    return params.kc * s / (s * s + 2.0 * params.zeta * wn * s + wn * wn)


def linear_compensator_ss(params: CompensatorParams):
    """State-space (A, B, C, D) of the linear compensator K(s) of eq (8), no saturation.

    States ``[w, da - da0]`` (the realisation of the module docstring with the saturations
    removed); input yaw rate (rad/s); output ``da - da0`` (m).
    """
    tz = 2.0 * params.zeta * params.omega_rad_s
    w2 = params.omega_rad_s**2
    one, zero = jnp.ones_like(tz), jnp.zeros_like(tz)
    A = jnp.stack([jnp.stack([-tz, -w2]), jnp.stack([one, zero])])
    B = jnp.stack([jnp.stack([-tz * params.kc]), jnp.stack([params.kc * one])])
    C = jnp.stack([jnp.stack([zero, one])])
    D = np.zeros((1, 1))  # a constant: strictly proper (checked by analysis.feedback)
    return A, B, C, D


class CompensatorOutputs(eqx.Module):
    """Outputs of the anti-windup block at one instant (m, m/s)."""

    da_m: Scalar  # saturated displacement (the actuator position)
    va_m_s: Scalar  # saturated velocity command
    da_dot_m_s: Scalar  # true time derivative of da (= sat_d'(da~) dda~/dt)
    da_tilde_m: Scalar  # unsaturated displacement
    va_tilde_m_s: Scalar  # unsaturated velocity


def _parts(params: CompensatorParams, state, yaw_rate):
    w, d_t = state[..., 0], state[..., 1]
    va_t = w + params.kc * yaw_rate
    va = smooth_saturation(va_t, params.va_min_m_s, params.va_max_m_s, params.sc_v_s_per_m)
    da = smooth_saturation(d_t, params.da_min_m, params.da_max_m, params.sc_d_per_m)
    tz = 2.0 * params.zeta * params.omega_rad_s
    dw = -tz * va - params.omega_rad_s**2 * (da - params.da0_m) - params.kv_per_s * (va_t - va)
    dd = va - params.kd_per_s * (d_t - da)
    return va_t, va, da, dw, dd


def compensator_vector_field(params: CompensatorParams, state, yaw_rate_rad_s):
    """d/dt of the compensator state ``[w, da~]`` for yaw rate ``yaw_rate_rad_s`` (rad/s)."""
    state = jnp.asarray(state, dtype=jnp.float64)
    if state.shape[-1:] != (2,):
        raise ValueError(f"`state` must have trailing shape (2,), got {state.shape}")
    _, _, _, dw, dd = _parts(params, state, yaw_rate_rad_s)
    return jnp.stack([dw, dd], axis=-1)


def compensator_outputs(params: CompensatorParams, state, yaw_rate_rad_s) -> CompensatorOutputs:
    """Actuator displacement, velocity and the true rate of da at a state and yaw rate."""
    state = jnp.asarray(state, dtype=jnp.float64)
    va_t, va, da, _, dd = _parts(params, state, yaw_rate_rad_s)
    d_t = state[..., 1]

    def sat_d(x):
        return smooth_saturation(x, params.da_min_m, params.da_max_m, params.sc_d_per_m)

    slope = jax.jvp(sat_d, (d_t,), (jnp.ones_like(d_t),))[1]
    return CompensatorOutputs(da_m=da, va_m_s=va, da_dot_m_s=slope * dd, da_tilde_m=d_t,
                              va_tilde_m_s=va_t)


def compensator_init(params: CompensatorParams, yaw_rate_rad_s=0.0):
    """Linear-regime starting state ``[-kc r0, da0]`` for a constant yaw rate ``r0``.

    It is the exact equilibrium of K(s); the smooth saturation's inner defect
    (sat(da0) - da0 ~ 1e-8 m for the paper's values) makes the anti-windup block's true
    equilibrium differ by microns — use :func:`compensator_equilibrium` for that.
    """
    r = jnp.asarray(yaw_rate_rad_s, dtype=jnp.float64)
    return jnp.stack([-params.kc * r, params.da0_m * jnp.ones_like(r)], axis=-1)


def compensator_equilibrium(params: CompensatorParams, yaw_rate_rad_s=0.0):
    """Exact equilibrium state of the anti-windup block at a constant yaw rate (Newton,
    optimistix; differentiable by the implicit function theorem).

    Raises ``ValueError`` (``eqx.error_if`` under jit) if Newton does not reach a residual
    below 1e-10 in 50 steps (the first component, dw/dt, divided by max(omega^2, 1):
    a displacement balance in m; the second in m/s). The solve itself runs with
    ``throw=False`` so that compiled programs containing it stay cacheable by JAX's
    persistent compilation cache.
    """
    r = jnp.asarray(yaw_rate_rad_s, dtype=jnp.float64)

    def fn(y, args):
        return compensator_vector_field(params, y, r)

    y0 = compensator_init(params, r)
    sol = optx.root_find(fn, optx.Newton(rtol=1e-13, atol=1e-15), y0, max_steps=50,
                         throw=False)
    # the residual as a displacement balance (dw / omega^2, m) and a rate (m/s): dw's
    # terms scale with omega^2, so an absolute bound on it fails at high omega by rounding
    f = fn(sol.value, None)
    res = jnp.maximum(jnp.abs(f[..., 0]) / jnp.maximum(params.omega_rad_s**2, 1.0),
                      jnp.abs(f[..., 1]))
    res = jnp.max(res)
    return check(
        sol.value,
        ~(res < 1e-10),
        "compensator_equilibrium: Newton did not converge (residual >= 1e-10 after 50 "
        "steps); check that da0 lies well inside the displacement limits and that the "
        "yaw rate keeps the unsaturated velocity inside its limits",
    )


def linearise_compensator(params: CompensatorParams, yaw_rate_rad_s=0.0, state=None):
    """Linearisation (A, B, C, D) of the full anti-windup block (jax.jacfwd).

    About ``state`` (default: :func:`compensator_equilibrium` at ``yaw_rate_rad_s``).
    Input: yaw rate (rad/s). Output: the saturated displacement ``da`` (m).
    """
    r = jnp.asarray(yaw_rate_rad_s, dtype=jnp.float64)
    if state is None:
        state = compensator_equilibrium(params, r)

    def out(y, u):
        return jnp.atleast_1d(compensator_outputs(params, y, u).da_m)

    A = jax.jacfwd(compensator_vector_field, argnums=1)(params, state, r)
    B = jax.jacfwd(compensator_vector_field, argnums=2)(params, state, r)[:, None]
    C = jax.jacfwd(out, argnums=0)(state, r)
    D = jax.jacfwd(out, argnums=1)(state, r)[:, None]
    return A, B, C, D
