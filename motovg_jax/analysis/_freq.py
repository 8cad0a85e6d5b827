"""Frequency response of linear state-space systems."""

import jax
import jax.numpy as jnp


def frequency_response(A, B, C, D, omega_rad_s):
    """G(j omega) = C (j omega I - A)^-1 B + D.

    Args:
        A: (n, n), B: (n, m), C: (p, n), D: (p, m) real arrays.
        omega_rad_s: frequencies, rad/s, shape (k,) or scalar.

    Returns:
        complex array (k, p, m) (or (p, m) for a scalar omega).
    """
    A, B, C, D = (jnp.asarray(x, dtype=jnp.float64) for x in (A, B, C, D))
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"`A` must be square (n, n), got shape {A.shape}")
    n = A.shape[0]
    if B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
        raise ValueError(
            f"inconsistent shapes: A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}"
        )
    w = jnp.asarray(omega_rad_s, dtype=jnp.float64)
    eye = jnp.eye(n, dtype=jnp.complex128)

    def one(wk):
        x = jnp.linalg.solve(1j * wk * eye - A.astype(jnp.complex128), B.astype(jnp.complex128))
        return C.astype(jnp.complex128) @ x + D

    if w.ndim == 0:
        return one(w)
    return jax.vmap(one)(w.reshape(-1)).reshape(w.shape + (C.shape[0], B.shape[1]))


def magnitude_db(g):
    return 20.0 * jnp.log10(jnp.abs(g))


def phase_deg_0_360(g):
    """Phase in degrees wrapped to [0, 360) (the range of the paper's Fig. 7)."""
    return jnp.mod(jnp.rad2deg(jnp.angle(g)), 360.0)
