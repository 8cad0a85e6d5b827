"""Value checks that raise a plain ``ValueError`` on concrete inputs and use
``equinox.error_if`` under tracing (jit, vmap, grad), so bad values never turn into silent
NaNs."""

import contextlib

import equinox as eqx
import equinox._errors as eqx_errors
import jax
import jax.numpy as jnp
import numpy as np


class ComputationError(ValueError):
    """A computation that was asked for correctly did not succeed (a trim that does not
    converge, a simulation that runs out of steps). A ``ValueError`` subclass, so code that
    catches ``ValueError`` keeps working; the CLI exits with status 1 for it and with 2 for
    a plain ``ValueError`` (bad input)."""


def is_concrete(*xs) -> bool:
    """True when none of ``xs`` (pytrees) holds a JAX tracer."""
    leaves = jax.tree_util.tree_leaves(xs)
    return not any(isinstance(x, jax.core.Tracer) for x in leaves)


#: How traced checks fail: "default" (equinox's EQX_ON_ERROR, normally raise) or "nan"
#: (return NaN, no host callback: programs stay cacheable by the persistent compilation
#: cache; the caller must then check results for NaN). Set with set_traced_checks().
_ON_ERROR = "default"


#: equinox's own default (``$EQX_ON_ERROR``, read once at its import), restored by "raise"
_EQX_DEFAULT = getattr(eqx_errors, "EQX_ON_ERROR", "raise")


def _set_library_default(on_error):
    """The default ``on_error`` of the checks that libraries trace with ``eqx.error_if``
    (diffrax's input checks on ``SaveAt(ts=...)``, which are traced even with
    ``throw=False``): equinox reads the module global ``equinox._errors.EQX_ON_ERROR`` at
    trace time. Under "nan" they also trace without a host callback (measured: the two
    ``saveat.ts`` checks were the 4 callbacks of each forced run, docs/performance.md)."""
    if hasattr(eqx_errors, "EQX_ON_ERROR"):
        eqx_errors.EQX_ON_ERROR = on_error


def set_traced_checks(mode: str):
    """``"raise"`` (default) or ``"nan"``: how ``check`` (and the ``eqx.error_if`` checks
    of diffrax and the other libraries) behave under tracing."""
    global _ON_ERROR
    if mode not in ("raise", "nan"):
        raise ValueError(f"`mode` must be 'raise' or 'nan', got {mode!r}")
    _ON_ERROR = "default" if mode == "raise" else "nan"
    _set_library_default(_EQX_DEFAULT if mode == "raise" else "nan")


@contextlib.contextmanager
def traced_checks(mode: str):
    """Trace the programs compiled inside the ``with`` block with :func:`set_traced_checks`
    ``mode`` (``"nan"``: no host callbacks, so the persistent cache stores them; the caller
    checks the results), then restore the mode that held before (blocks nest)."""
    global _ON_ERROR
    before = _ON_ERROR
    before_lib = getattr(eqx_errors, "EQX_ON_ERROR", None)
    set_traced_checks(mode)
    try:
        yield
    finally:
        _ON_ERROR = before
        if before_lib is not None:
            _set_library_default(before_lib)


def check(x, bad, msg: str):
    """Return ``x``, raising ``msg`` where ``bad`` holds.

    Concrete ``bad``: raises ``ValueError(msg)`` immediately. Traced ``bad``: returns
    ``eqx.error_if(x, bad, msg)`` (the returned value must be used, or the check vanishes);
    under ``traced_checks("nan")`` it returns ``x`` with NaN where ``bad`` holds, decided
    per point under vmap (unlike ``eqx.error_if``, whose predicate is reduced over the
    whole batch).
    """
    if is_concrete(bad):
        if bool(np.any(np.asarray(bad))):
            raise ValueError(msg)
        return x
    if _ON_ERROR == "nan":
        # NaN where *this* point's check fails: equinox's error_if reduces its predicate
        # over a vmap batch (unvmap_any), so one bad point of a batch made every point of
        # it NaN (the parameter-set poison test, tests/test_analysis.py)
        fail = jnp.any(bad)
        return jax.tree.map(lambda v: jnp.where(fail, jnp.nan, v) if jnp.issubdtype(
            jnp.result_type(v), jnp.inexact) else v, x)
    return eqx.error_if(x, jnp.any(bad), msg, on_error=_ON_ERROR)
