"""Linearisation of a model's vector field by forward-mode autodiff (jax.jacfwd)."""

import equinox as eqx
import jax
import jax.numpy as jnp

EXCLUDED = ("rear_distance", "front_distance")


class Linearisation(eqx.Module):
    """``A`` (n, n) and ``B`` (n, m) of dx/dt = A x + B u about a trim, with named states
    (the travelled-distance states, cyclic on a flat road, are left out) and inputs."""

    A: jnp.ndarray
    B: jnp.ndarray
    state_names: tuple = eqx.field(static=True)
    input_names: tuple = eqx.field(static=True)


INPUT_NAMES = ("steer_torque_Nm", "drive_torque_Nm", "da_m", "da_dot_m_s")


def linearise(model, y, inputs):
    """jacfwd of ``model.vector_field`` at ``(y, inputs)``.

    Returns a :class:`Linearisation` over the reduced state without the distance states.
    """
    keep = [i for i, n in enumerate(model.state_names) if n not in EXCLUDED]
    keep_a = jnp.array(keep)
    y = jnp.asarray(y)

    def f(x, u):
        inp = eqx.tree_at(lambda i: (i.steer_torque_Nm, i.drive_torque_Nm, i.da_m,
                                     i.da_dot_m_s), inputs, tuple(u))
        return model.vector_field(0.0, y.at[keep_a].set(x), inp)[keep_a]

    u0 = jnp.stack([inputs.steer_torque_Nm, inputs.drive_torque_Nm, inputs.da_m,
                    inputs.da_dot_m_s]) * 1.0
    A, B = jax.jacfwd(f, argnums=(0, 1))(y[keep_a], u0)
    return Linearisation(A=A, B=B, state_names=tuple(model.state_names[i] for i in keep),
                         input_names=INPUT_NAMES)
