"""The persistent XLA compilation cache (used by the CLI, the notebooks and the tests)."""

import os
from pathlib import Path


def enable_compilation_cache(path=None):
    """Store compiled programs on disk so a repeated run does not compile again.

    Directory: ``path``, else ``$MOTOVG_CACHE_DIR``, else ``~/.cache/motovg_jax/xla``.
    Programs with host callbacks (``throw=True`` solvers, ``eqx.error_if`` under jit) are
    not stored by JAX; the analysis programs avoid them. Returns the directory used, or
    None when ``$MOTOVG_NO_CACHE`` is set (the test suite sets it).
    """
    import jax

    if os.environ.get("MOTOVG_NO_CACHE"):
        return None

    cache = path or os.environ.get("MOTOVG_CACHE_DIR") or str(
        Path.home() / ".cache" / "motovg_jax" / "xla")
    Path(cache).mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return str(cache)
