"""Value checks that raise a plain ``ValueError`` on concrete inputs and use
``equinox.error_if`` under tracing (jit, vmap, grad), so bad values never turn into silent
NaNs."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def is_concrete(*xs) -> bool:
    """True when none of ``xs`` (pytrees) holds a JAX tracer."""
    leaves = jax.tree_util.tree_leaves(xs)
    return not any(isinstance(x, jax.core.Tracer) for x in leaves)


def check(x, bad, msg: str):
    """Return ``x``, raising ``msg`` where ``bad`` holds.

    Concrete ``bad``: raises ``ValueError(msg)`` immediately. Traced ``bad``: returns
    ``eqx.error_if(x, bad, msg)`` (the returned value must be used, or the check vanishes).
    """
    if is_concrete(bad):
        if bool(np.any(np.asarray(bad))):
            raise ValueError(msg)
        return x
    return eqx.error_if(x, jnp.any(bad), msg)
