"""Differentiable weave (or any tracked mode) eigenvalue at one operating point.

``mode_eigenvalue`` = trim (Newton, implicit-function derivatives) -> jax.jacfwd
linearisation -> closed loop with K(s) -> ``jnp.linalg.eigvals`` -> the eigenvalue closest
to a reference ``lam_ref`` (a named mode from :func:`track_modes`, held by stop_gradient:
the *selection* is not differentiated, the selected eigenvalue is). Differentiable with
respect to the compensator (kc, zeta, omega), the actuator offset da0 and every model
parameter (geometry, masses, tyres). Use forward mode (``jax.jacfwd``) for a handful of
design variables: reverse mode through a trim and an eigenvalue needs third derivatives of
the kinematics and compiles an order of magnitude slower (docs/reference/jax_numerics.md).

Valid away from eigenvalue coalescence (the derivative of a repeated eigenvalue is not
defined); the reference must be closer to the tracked eigenvalue than to any other.
"""

import jax
import jax.numpy as jnp

from ..models import Inputs
from ._linearise import linearise
from ._loci import closed_loop_matrix
from ._trim import trim


def mode_eigenvalue(model, comp, da0_m, speed_m_s, roll_rad, y_guess, lam_ref, controlled=True):
    """Eigenvalue (complex, 1/s) of the mode nearest ``lam_ref`` at the trim (speed, roll,
    actuator held at ``da0_m``), with the linear compensator ``comp`` in the loop when
    ``controlled`` (positive feedback from the yaw rate, paper §III).

    ``y_guess``: a nearby trim state (e.g. from :func:`sweep_grid`); the trim is re-solved
    to 1e-12 from it, so the value does not depend on the guess.
    """
    tr = trim(model, speed_m_s, roll_rad, Inputs(da_m=da0_m),
              y_guess=jax.lax.stop_gradient(y_guess), check_result=False)
    lin = linearise(model, tr.y, tr.inputs)
    A = closed_loop_matrix(lin, comp) if controlled else lin.A
    ev = jnp.linalg.eigvals(A)
    k = jnp.argmin(jnp.abs(ev - jax.lax.stop_gradient(lam_ref)))
    lam = ev[k]
    return jnp.where(tr.residual < 1e-7, lam, jnp.nan + 0j)


def damping_ratio(lam):
    """Damping ratio -Re(lambda) / |lambda| of an eigenvalue (smooth away from 0)."""
    return -jnp.real(lam) / jnp.abs(lam)
