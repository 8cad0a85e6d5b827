"""Static planar force balance: wheel loads and the provisional rear-spring calibration.

A first, planar calibration; the calibration against the full steady-cornering trim is
``calibrate_free_length_trim`` (docs/parameters.md). Assumptions (all
stated in docs/parameters.md): rigid tyres at the nominal geometry (the frame does not
pitch), the machine's own plane carries the resultant of gravity and the centripetal
acceleration in steady cornering at roll angle phi (load factor n = 1/cos phi), no
aerodynamic forces, no drive thrust (so no squat/anti-squat moment), the rear normal load
acting vertically at the contact directly below the wheel centre.
"""

import jax
import jax.numpy as jnp

from ..geometry import leverage_ratio, spring_length, swingarm_point
from ..params import BODY_COM_POINT, BODY_NAMES, replace_values


def static_wheel_loads(params, load_factor=1.0):
    """Front and rear normal loads (N) from the moment balance of all body centres of mass.

    Contacts directly below the wheel centres p6 and p7 (upright). ``load_factor`` scales
    gravity (1/cos(roll) in steady cornering, in the machine's plane).
    Returns ``(front_N, rear_N)``.
    """
    g = params.gravity_m_s2 * load_factor
    xf = params.points.p6[0]
    xr = params.points.p7[0]
    front = 0.0
    total = 0.0
    for b in BODY_NAMES:
        m = getattr(params.bodies, b).mass_kg
        x = getattr(params.points, BODY_COM_POINT[b])[0]
        front = front + m * g * (x - xr) / (xf - xr)
        total = total + m * g
    return front, total - front


def rear_spring_force_for_balance(params, theta, da, load_factor=1.0):
    """Spring/damper unit force Fs (N, compression > 0) that holds the swing arm at
    ``theta`` with actuator displacement ``da`` under the static rear load.

    Virtual work on the swing arm + rear wheel about p11: Fs dl/dtheta + N_r dz7/dtheta
    - n g (m_rw dz7/dtheta + m_sa dz14/dtheta) = 0.
    """
    theta = jnp.asarray(theta, dtype=jnp.float64)
    _, n_rear = static_wheel_loads(params, load_factor)
    g = params.gravity_m_s2 * load_factor
    pts = params.points

    def z(point):
        return lambda t: swingarm_point(params, t, point)[1]

    dz7 = jax.jvp(z(pts.p7), (theta,), (jnp.ones_like(theta),))[1]
    dz14 = jax.jvp(z(pts.p14), (theta,), (jnp.ones_like(theta),))[1]
    m_rw = params.bodies.rear_wheel.mass_kg
    m_sa = params.bodies.swing_arm.mass_kg
    q_ext = n_rear * dz7 - g * (m_rw * dz7 + m_sa * dz14)
    return -q_ext / leverage_ratio(params, theta, da)


def calibrate_rear_free_length(params, theta_rad=0.0794, da_m=0.015, roll_rad=None):
    """Provisional rear-unit free length (m) putting the loaded swing arm at ``theta_rad``.

    Static planar balance (module docstring) with load factor 1/cos(roll_rad)
    (default roll 15 deg, the paper's trim point at 75 m/s, 15 deg, da = 15 mm).

    Returns:
        ``(calibrated_params, info)`` where ``info`` holds the free length, spring force,
        unit length and wheel loads used.
    """
    if roll_rad is None:
        roll_rad = jnp.deg2rad(15.0)
    roll_rad = float(roll_rad)
    if not 0.0 <= abs(roll_rad) < 1.4:
        raise ValueError(f"`roll_rad` must satisfy |roll_rad| < 1.4 rad, got {roll_rad}")
    n = 1.0 / jnp.cos(roll_rad)
    fs = rear_spring_force_for_balance(params, theta_rad, da_m, n)
    l = spring_length(params, theta_rad, da_m)
    free = l + fs / params.rear_unit.stiffness_N_per_m
    front, rear = static_wheel_loads(params, n)
    info = {
        "free_length_m": float(free),
        "spring_force_N": float(fs),
        "spring_length_m": float(l),
        "front_load_N": float(front),
        "rear_load_N": float(rear),
        "load_factor": float(n),
        "theta_rad": float(theta_rad),
        "da_m": float(da_m),
    }
    return replace_values(params, {"rear_unit.free_length": float(free)}), info
