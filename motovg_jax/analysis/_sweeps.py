"""Batched evaluations of the rear suspension and compensator used by the figure studies
(one jit-compiled, vmapped call per grid)."""

import equinox as eqx
import jax
import jax.numpy as jnp

from ..control import compensator_frequency_response
from ..forces import rear_suspension


@eqx.filter_jit
def suspension_grid(params, theta_rad, da_m):
    """Rear suspension (eqs 1-7, static: theta_dot = da_dot = 0) on the outer product of
    ``theta_rad`` (shape (n,)) and ``da_m`` (shape (k,)).

    Returns a :class:`~motovg_jax.forces.RearSuspensionState` whose fields have shape
    (k, n).
    """
    def one_da(d):
        return jax.vmap(lambda t: rear_suspension(params, t, d))(theta_rad)

    return jax.vmap(one_da)(da_m)


@eqx.filter_jit
def compensator_bode(comp, omega_rad_s):
    """Magnitude (dB) and phase (deg, continuous, starting at -90 for kc < 0) of K(j omega)."""
    k = compensator_frequency_response(comp, omega_rad_s)
    mag_db = 20.0 * jnp.log10(jnp.abs(k))
    wn = comp.omega_rad_s
    w = jnp.asarray(omega_rad_s, dtype=jnp.float64)
    den = jnp.rad2deg(jnp.arctan2(2.0 * comp.zeta * wn * w, wn * wn - w * w))
    phase = jnp.where(comp.kc < 0, -90.0, 90.0) - den
    return mag_db, phase
