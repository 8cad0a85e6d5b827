"""XLA flags the package sets for the CPU backend (docs/performance.md, "Memory mappings
and the cache-load crash").

``--xla_cpu_use_fusion_emitters=false``: with XLA's new CPU fusion emitters (the default
in jaxlib 0.10.2) every fusion becomes its own object file, JIT-linked with three memory
mappings of its own. A design or sensitivity program of 150 000-190 000 StableHLO ops then
adds 16 000-18 000 mappings to the process (``vm.max_map_count`` is 65 530 on common
Linux systems), and loading such a program from the persistent cache segfaults: jaxlib's
object loader resolves the objects' symbols recursively, about 1 000 levels deep, on a
thread-pool thread with a 2 MB stack (gdb backtrace in docs/performance.md). With the
legacy emitters the same programs add 4x fewer mappings, compile faster and load from the
cache. The flag only concerns the CPU backend.

The flag is added to ``$XLA_FLAGS`` at import, before any JAX backend exists, unless
``$XLA_FLAGS`` already names it (a user's choice wins) or ``$MOTOVG_KEEP_XLA_FLAGS`` is set.
If a backend was already initialised (JAX used before ``import motovg_jax``), the flag
cannot take effect and a warning says so.
"""

import os
import sys

FLAG = "--xla_cpu_use_fusion_emitters=false"


def _backends_initialised():
    xb = sys.modules.get("jax._src.xla_bridge")
    return bool(getattr(xb, "_backends", None)) if xb is not None else False


def set_xla_cpu_flags():
    """Add :data:`FLAG` to ``$XLA_FLAGS`` (see the module docstring). Returns True when the
    flag is in force for the backends this process will create."""
    if os.environ.get("MOTOVG_KEEP_XLA_FLAGS"):
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_use_fusion_emitters" in flags:
        return FLAG in flags.split()
    if _backends_initialised():
        import warnings

        warnings.warn("motovg_jax: a JAX backend was initialised before `import motovg_jax`,"
                      f" so XLA_FLAGS={FLAG} cannot take effect; large programs then use 4x"
                      " more memory mappings and may crash when loaded from the persistent"
                      " cache (docs/performance.md). Import motovg_jax first, or set the"
                      " flag in XLA_FLAGS.", stacklevel=3)
        return False
    os.environ["XLA_FLAGS"] = (flags + " " + FLAG).strip()
    return True
