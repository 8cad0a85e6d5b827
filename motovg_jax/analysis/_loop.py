"""The closed loop of a linearised machine with a linear compensator, the one way every
analysis closes it (root loci, eigenvalues and their derivatives, Fig. 6, the actuator
proxies of the design).

The compensator is any strictly proper linear system ``xc' = Ak xc + Bk y``,
``da - da0 = Ck xc`` whose inputs ``y`` are measured states of the plant: the paper's yaw
rate psi_dot = YAW_RATE_SIGN * yaw_rate (SEL's z-down axes; our z is up) for
``"yaw_rate"``, any other state in our axes. The actuator's rate is the derivative of its
displacement, ``da_dot = Ck (Ak xc + Bk y)``; a feed-through ``Dk`` would make it depend on
the derivative of the measurement, so it must be zero (add a roll-off pole instead).
Positive feedback, as in the paper (§III): da = da0 + K(s) y with no further sign change.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._errors import is_concrete
from ..control import linear_compensator_ss, measurement_sign
from ._freq import frequency_response

#: the plant's actuator inputs the loop drives
ACTUATOR_INPUTS = ("da_m", "da_dot_m_s")


class PlantMatrices(eqx.Module):
    """The (A, B) of a linearised plant with its state and input names: what
    :func:`feedback` needs of a :class:`~motovg_jax.analysis.Linearisation`."""

    A: jnp.ndarray
    B: jnp.ndarray
    state_names: tuple = eqx.field(static=True)
    input_names: tuple = eqx.field(static=True)


class ClosedLoop(eqx.Module):
    """``z' = A z + B u`` with ``z = (plant states..., compensator states...)`` and ``u``
    the plant's inputs (:data:`~motovg_jax.analysis.INPUT_NAMES`, added to what the loop
    feeds the actuator); ``C_u`` (2, n + nc) gives the actuator's displacement and rate
    (``da - da0`` m, ``da_dot`` m/s) the loop commands from ``z``."""

    A: jnp.ndarray
    B: jnp.ndarray
    C_u: jnp.ndarray
    state_names: tuple = eqx.field(static=True)
    input_names: tuple = eqx.field(static=True)


def compensator_state_space(comp):
    """``(Ak, Bk, Ck, Dk)`` of ``comp``: a tuple as it is, an object with a
    ``state_space()`` method by that, and :class:`~motovg_jax.control.CompensatorParams`
    by :func:`~motovg_jax.control.linear_compensator_ss` (K(s) of eq 8)."""
    if isinstance(comp, tuple):
        return comp
    if hasattr(comp, "state_space"):
        return comp.state_space()
    return linear_compensator_ss(comp)


def measurement_matrix(state_names, measured=("yaw_rate",)):
    """(p, n) rows picking the measured states, the yaw rate with the paper's sign."""
    bad = [m for m in measured if m not in state_names]
    if bad:
        raise ValueError(f"`measured`: unknown state(s) {bad}; choose from {state_names}")
    C = np.zeros((len(measured), len(state_names)))
    for i, m in enumerate(measured):
        C[i, state_names.index(m)] = measurement_sign(m)
    return jnp.asarray(C)


def feedback(lin, comp, measured=None):
    """The closed loop of ``lin`` (a :class:`~motovg_jax.analysis.Linearisation`, or any
    object with ``A``, ``B``, ``state_names`` and ``input_names``) with the compensator
    ``comp`` (see :func:`compensator_state_space`) fed with the states ``measured``
    (default ``comp.measured`` if it has one, else the yaw rate). Returns a
    :class:`ClosedLoop`. Pure jnp: jit, vmap and differentiable in ``lin`` and ``comp``.

    Raises:
        ValueError: the compensator has a non-zero feed-through (concrete ``Dk``), or its
            matrices do not fit together.
    """
    Ak, Bk, Ck, Dk = compensator_state_space(comp)
    if is_concrete(Dk) and bool(np.any(np.asarray(Dk) != 0)):  # traced: not checkable
        raise ValueError("the compensator must be strictly proper (Dk = 0): the actuator's "
                         "rate is the derivative of its displacement; add a roll-off pole")
    Ak, Bk, Ck = (jnp.asarray(m) for m in (Ak, Bk, Ck))
    if measured is None:
        measured = getattr(comp, "measured", ("yaw_rate",))
    nc = Ak.shape[0]
    if Ak.shape != (nc, nc) or Bk.shape != (nc, len(measured)) or Ck.shape != (1, nc):
        raise ValueError(f"compensator matrices do not fit {len(measured)} measured "
                         f"state(s) {tuple(measured)} and one actuator: Ak {Ak.shape}, "
                         f"Bk {Bk.shape}, Ck {Ck.shape}")
    A, B = jnp.asarray(lin.A), jnp.asarray(lin.B)
    n = A.shape[0]
    Cy = measurement_matrix(tuple(lin.state_names), tuple(measured))
    b_da = B[:, lin.input_names.index("da_m")]
    b_dd = B[:, lin.input_names.index("da_dot_m_s")]
    # da - da0 = Ck xc; da_dot = Ck Ak xc + Ck Bk Cy x
    dd_x = (Ck @ Bk @ Cy)[0]
    dd_c = (Ck @ Ak)[0]
    top = jnp.concatenate([A + jnp.outer(b_dd, dd_x),
                           jnp.outer(b_da, Ck[0]) + jnp.outer(b_dd, dd_c)], axis=1)
    bottom = jnp.concatenate([Bk @ Cy, Ak], axis=1)
    A_cl = jnp.concatenate([top, bottom], axis=0)
    B_cl = jnp.concatenate([B, jnp.zeros((nc, B.shape[1]), B.dtype)], axis=0)
    C_u = jnp.stack([jnp.concatenate([jnp.zeros(n, Ck.dtype), Ck[0]]),
                     jnp.concatenate([dd_x, dd_c])])
    names = tuple(lin.state_names) + tuple(f"compensator_{i}" for i in range(nc))
    return ClosedLoop(A=A_cl, B=B_cl, C_u=C_u, state_names=names,
                      input_names=tuple(lin.input_names))


def closed_loop_matrix(lin, comp):
    """State matrix of :func:`feedback` (states: plant..., then the compensator's; for
    K(s), ``[w, x = da - da0]`` of :func:`~motovg_jax.control.linear_compensator_ss`)."""
    return feedback(lin, comp).A


def da_to_yaw_rate(lin, omega_rad_s):
    """G(j omega): actuator displacement (m) -> the paper's yaw rate psi_dot (rad/s, SEL
    axes: YAW_RATE_SIGN * yaw_rate), with da_dot = j omega da: the frequency response of
    the plant's (da, da_dot) columns to the yaw rate, combined as [1, j omega]."""
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    cols = [lin.input_names.index(k) for k in ACTUATOR_INPUTS]
    C = np.asarray(measurement_matrix(tuple(lin.state_names)))
    w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
    H = np.asarray(frequency_response(A, B[:, cols], C, np.zeros((1, 2)), w))[:, 0, :]
    return H[:, 0] + 1j * w * H[:, 1]
