"""The penalised design objective and its constraints: cheap jnp functions of the
per-point outputs (docs/design.md)."""

import equinox as eqx
import jax
import jax.numpy as jnp

from ._variables import DESIGN_VARS


class LossConfig(eqx.Module):
    """Weights and limits of :func:`design_loss` (docs/design.md).

    tau: soft-min temperature (damping ratio units): the smooth worst case is within
    tau ln(N) below the true minimum. wobble_margin: allowed drop of the wobble damping
    ratio below the uncontrolled machine's, at every point. zeta_comp_min: least damping of
    the compensator's own closed-loop mode. ride_tol_rad: allowed change of the trimmed
    swing-arm angle from the starting design's. Actuator demands from the linear
    steady-state proxies under the road forcing: with ``actuator_limits="envelope"``
    (default) each of the four (da - da0 amplitude, da_dot amplitude, force peak, power
    bound) at *every* grid point at most ``*_ratio`` times ``*_ref``, which
    :func:`make_config` sets to the paper design's largest value over the grid (equal
    demand: the paper's design is feasible). At the forced condition only (grid point
    ``forcing_index``, 75 m/s and 15 deg in the studies): with ``"absolute"`` the travel
    |da0| + |da - da0| <= ``da_limit_m`` and the rate |da_dot| <= ``va_limit_m_s`` (the
    actuator's stroke and speed, Fig. 8's saturations), and the force and power at most
    ``force_ratio`` / ``power_ratio`` times the paper design's (``*_ref``, set by
    :func:`make_config`: the paper states no force or power rating); with ``"relative"``
    all four relative to the paper design's proxies (da_ratio, va_ratio too). With
    ``forced_weave=True`` the weave damping ratio at the forced condition must also be at
    least ``forced_weave_ref`` (the paper design's there, set by :func:`make_config`): the
    forced run's decay follows it (the default). penalty: weight of the squared, softplus-smoothed
    normalised violations.
    """

    tau: float = 0.003
    wobble_margin: float = 0.002
    zeta_comp_min: float = 0.2
    ride_tol_rad: float = 0.01
    da_ratio: float = 1.0
    va_ratio: float = 1.0
    force_ratio: float = 1.0
    power_ratio: float = 1.0
    da_ref_m: float = 1.0
    va_ref_m_s: float = 1.0
    force_ref_N: float = 1.0
    power_ref_W: float = 1.0
    forcing_index: int = eqx.field(static=True, default=-1)
    penalty: float = 0.1
    actuator_limits: str = eqx.field(static=True, default="envelope")
    da_limit_m: float = 0.025
    va_limit_m_s: float = 1.15
    forced_weave: bool = eqx.field(static=True, default=True)
    forced_weave_ref: float = 0.0

    def __check_init__(self):
        if self.actuator_limits not in ACTUATOR_LIMITS:
            raise ValueError(f"`actuator_limits` must be one of {ACTUATOR_LIMITS}, got "
                             f"{self.actuator_limits!r}")


#: how the actuator's travel and rate are limited (:class:`LossConfig`)
ACTUATOR_LIMITS = ("envelope", "relative", "absolute")


def soft_min(z, tau):
    """Smooth worst case -tau log(mean exp(-z / tau)) (between min z and min z + tau ln N)."""
    z = jnp.asarray(z)
    return -tau * (jax.nn.logsumexp(-z / tau) - jnp.log(z.size))


def weighted_mean(z, weights=None):
    z = jnp.asarray(z)
    w = jnp.ones_like(z) if weights is None else jnp.asarray(weights)
    return jnp.sum(w * z) / jnp.sum(w)


def constraint_values(outputs, x, spec, cfg, swingarm_ref):
    """Normalised constraints g <= 0, as a dict of arrays (see :class:`LossConfig`)."""
    o = outputs
    k = cfg.forcing_index

    rows = slice(None) if cfg.actuator_limits == "envelope" else k

    def rel(j, ratio, ref):
        return jnp.atleast_1d(o[rows, j] / (ratio * ref) - 1.0) / 0.05

    if cfg.actuator_limits == "absolute":
        da0 = jnp.sqrt(x[DESIGN_VARS.index("da0_m")] ** 2 + 1e-12)  # smooth |da0|, m
        travel = jnp.atleast_1d((da0 + o[k, 4]) / cfg.da_limit_m - 1.0) / 0.05
        speed = rel(5, 1.0, cfg.va_limit_m_s)
    else:
        travel, speed = rel(4, cfg.da_ratio, cfg.da_ref_m), rel(5, cfg.va_ratio, cfg.va_ref_m_s)
    g = {
        "wobble": (spec.zeta_wobble_nominal - cfg.wobble_margin - o[:, 1]) / 0.01,
        "compensator_mode": (cfg.zeta_comp_min - o[:, 2]) / 0.05,
        "ride_height": ((o[:, 3] - swingarm_ref) ** 2 - cfg.ride_tol_rad**2)
        / cfg.ride_tol_rad**2,
        "actuator_travel": travel,
        "actuator_speed": speed,
        "actuator_force": rel(6, cfg.force_ratio, cfg.force_ref_N),
        "actuator_power": rel(7, cfg.power_ratio, cfg.power_ref_W),
    }
    if cfg.forced_weave:
        g["forced_weave"] = jnp.atleast_1d(cfg.forced_weave_ref - o[k, 0]) / 0.01
    return g


def design_loss(outputs, x, spec, cfg, swingarm_ref):
    """Penalised objective to minimise: -softmin(weave damping) + penalty * sum of
    (softplus-smoothed violations)^2. Pure jnp in ``outputs`` and ``x``."""
    g = constraint_values(outputs, x, spec, cfg, swingarm_ref)
    s = 0.1
    pen = sum(jnp.sum((s * jax.nn.softplus(v / s)) ** 2) for v in g.values())
    return -soft_min(outputs[:, 0], cfg.tau) + cfg.penalty * pen


@eqx.filter_jit
def loss_and_grads(outputs, x, spec, cfg, swingarm_ref):
    """:func:`design_loss` and its gradients w.r.t. the outputs and (directly) ``x``."""
    loss, (g_out, g_x) = jax.value_and_grad(design_loss, argnums=(0, 1))(
        outputs, x, spec, cfg, swingarm_ref)
    return loss, g_out, g_x
