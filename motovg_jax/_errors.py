"""Value checks that raise a plain ``ValueError`` on concrete inputs and use
``equinox.error_if`` under tracing (jit, vmap, grad), so bad values never turn into silent
NaNs."""

import contextlib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def is_concrete(*xs) -> bool:
    """True when none of ``xs`` (pytrees) holds a JAX tracer."""
    leaves = jax.tree_util.tree_leaves(xs)
    return not any(isinstance(x, jax.core.Tracer) for x in leaves)


#: How traced checks fail: "default" (equinox's EQX_ON_ERROR, normally raise) or "nan"
#: (return NaN, no host callback: programs stay cacheable by the persistent compilation
#: cache; the caller must then check results for NaN). Set with set_traced_checks().
_ON_ERROR = "default"


def set_traced_checks(mode: str):
    """``"raise"`` (default) or ``"nan"``: how ``check`` behaves under tracing."""
    global _ON_ERROR
    if mode not in ("raise", "nan"):
        raise ValueError(f"`mode` must be 'raise' or 'nan', got {mode!r}")
    _ON_ERROR = "default" if mode == "raise" else "nan"


@contextlib.contextmanager
def traced_checks(mode: str):
    """Trace the programs compiled inside the ``with`` block with :func:`set_traced_checks`
    ``mode`` (``"nan"``: no host callbacks, so the persistent cache stores them; the caller
    checks the results), then restore the mode that held before (blocks nest)."""
    global _ON_ERROR
    before = _ON_ERROR
    set_traced_checks(mode)
    try:
        yield
    finally:
        _ON_ERROR = before


def check(x, bad, msg: str):
    """Return ``x``, raising ``msg`` where ``bad`` holds.

    Concrete ``bad``: raises ``ValueError(msg)`` immediately. Traced ``bad``: returns
    ``eqx.error_if(x, bad, msg)`` (the returned value must be used, or the check vanishes).
    """
    if is_concrete(bad):
        if bool(np.any(np.asarray(bad))):
            raise ValueError(msg)
        return x
    return eqx.error_if(x, jnp.any(bad), msg, on_error=_ON_ERROR)
