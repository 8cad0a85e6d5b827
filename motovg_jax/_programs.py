"""Traced programs kept on disk beside the persistent compilation cache (issue 17).

JAX's persistent cache stores compiled executables, but every new process still *traces*
and lowers a program before it can look the executable up: measured 6.7 s of the trim's
10.9 s warm-cache first call, 40.5 s of the reverse design program's 80.7 s
(docs/performance.md). :func:`exported_program` wraps a function like
``equinox.filter_jit`` and, when the compilation cache is on, also serialises the traced
program (``jax.export``) into ``<cache dir>/motovg_exported/``; a later process that calls
it with the same argument structure deserialises it and calls it without tracing (the
executable itself then comes from the compilation cache).

The file name is a SHA-256 over everything the trace depends on: the source of every
module of this package, the JAX/jaxlib/equinox/diffrax/optimistix/lineax versions, the
``XLA_FLAGS``, x64, the backend, the traced-checks mode (:mod:`motovg_jax._errors`), the
function's name, the argument tree (positional and keyword) with every static value
(shapes, dtypes and weak types of the arrays; the values of everything else).

Only programs traced under ``traced_checks("nan")`` are exported (the analysis, CLI and
design programs: no host callbacks; a check that raises traces one, and neither
``jax.export`` nor the compilation cache stores those). The call falls back to
``equinox.filter_jit`` for: a static value without a
process-independent text (a lambda, a closure, an object whose ``repr`` shows its address,
a function outside the package and the libraries above); traced arguments (the program
inside a user's ``jit``, ``grad`` or ``vmap``: the wrapped function stays differentiable
and batchable); arrays spread over several devices; a program that returns non-array
values; any failure to export, store or load (a corrupt file is replaced).
``MOTOVG_NO_EXPORT=1`` turns the layer off.
"""

import functools
import hashlib
import importlib
import os
import pickle
import re
import sys
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")
_LIBRARIES = ("motovg_jax", "jax", "jaxlib", "numpy", "equinox", "diffrax", "optimistix",
              "lineax", "builtins")
_SOURCE_HASH = None
_FORMAT = "2"  # bump when the file layout changes


def _source_hash():
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for p in sorted(root.rglob("*.py")):
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
        _SOURCE_HASH = h.hexdigest()
    return _SOURCE_HASH


def _versions():
    out = []
    for name in ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "lineax"):
        mod = sys.modules.get(name)
        out.append(f"{name}={getattr(mod, '__version__', '?')}")
    return ";".join(out)


class _Unstable(Exception):
    """A static value has no process-independent text."""


def _named(obj):
    """``module.qualname`` of a function or class that can be imported back as itself."""
    if obj is type(None):
        return "NoneType"
    mod, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if not mod or not qual or "<" in qual or mod.split(".")[0] not in _LIBRARIES:
        raise _Unstable(repr(obj))
    target = importlib.import_module(mod)
    for part in qual.split("."):
        target = getattr(target, part, None)
    if target is not obj:
        raise _Unstable(repr(obj))
    return f"{mod}.{qual}"


def _stable(obj):
    """A text of ``obj`` that is the same in every process, or :class:`_Unstable`."""
    if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
        return repr(obj)
    if isinstance(obj, (tuple, list)):
        return type(obj).__name__ + "(" + ",".join(_stable(v) for v in obj) + ")"
    if isinstance(obj, dict):
        return "dict(" + ",".join(f"{_stable(k)}:{_stable(v)}" for k, v in
                                  sorted(obj.items(), key=lambda kv: repr(kv[0]))) + ")"
    if isinstance(obj, (np.dtype, type(np.float64))):
        return f"dtype({np.dtype(obj).str})"
    if isinstance(obj, type) or callable(obj) and hasattr(obj, "__qualname__"):
        return _named(obj)
    text = repr(obj)
    if _ADDRESS.search(text) or "object at" in text:
        raise _Unstable(text)
    return f"{_named(type(obj))}:{text}"


def _treedef_text(td):
    data = td.node_data()
    kids = td.children()
    if data is None:
        return "*" if not kids else "(" + ",".join(_treedef_text(k) for k in kids) + ")"
    node_type, aux = data
    return (f"{_named(node_type)}[{_stable(aux)}]"
            f"({','.join(_treedef_text(k) for k in kids)})")


def _aval(x):
    return (tuple(np.shape(x)), np.dtype(x.dtype).str, bool(getattr(x, "weak_type", False)))


def _folder():
    if os.environ.get("MOTOVG_NO_EXPORT"):
        return None
    cache = jax.config.jax_compilation_cache_dir
    return None if not cache else Path(cache) / "motovg_exported"


def _checks_mode():
    from . import _errors

    return f"{_errors._ON_ERROR}/{getattr(_errors.eqx_errors, 'EQX_ON_ERROR', '?')}"


def _jit_call(exp):
    """The exported program as a jitted call with every input on the default device, so an
    uncommitted argument (``jnp.zeros``) and a committed one (a previous result) run the
    same executable instead of compiling it twice."""
    dev = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    return jax.jit(exp.call, in_shardings=(dev,) * len(exp.in_avals))


def _single_device(x):
    sh = getattr(x, "sharding", None)
    return sh is None or len(sh.device_set) == 1


class ExportedProgram:
    """See :func:`exported_program`."""

    def __init__(self, fn):
        self._fn = fn
        self._jit = eqx.filter_jit(fn)
        self._name = f"{fn.__module__}.{fn.__qualname__}"
        self._memory = {}  # key -> (Exported, output treedef) or None (not exportable)
        self.stats = {"exported": 0, "loaded": 0, "fallback": 0}
        functools.update_wrapper(self, fn)

    def _key(self, treedef, mask, statics, arrays):
        text = "|".join([
            _FORMAT, _source_hash(), _versions(), os.environ.get("XLA_FLAGS", ""),
            str(jax.config.jax_enable_x64), jax.default_backend(), _checks_mode(), self._name,
            _treedef_text(treedef), repr(mask), _stable(statics),
            repr([_aval(x) for x in arrays])])
        return hashlib.sha256(text.encode()).hexdigest()

    def _load(self, folder, key):
        path = folder / f"{key}.bin"
        if not path.exists():
            return None
        try:
            with open(path, "rb") as fh:
                payload = pickle.load(fh)
            exp = jax.export.deserialize(bytearray(payload["exported"]))
            # the output's structure from a skeleton object (its arrays replaced by their
            # indices): unpickled treedefs of equinox modules do not unflatten
            out_tree = jax.tree.structure(payload["out_skeleton"])
            if out_tree.num_leaves != len(exp.out_avals):
                return None
            return _jit_call(exp), out_tree
        except Exception:  # a corrupt or foreign file: export again over it
            return None

    def _export(self, folder, key, treedef, mask, statics, arrays):
        out_tree = []

        def flat(*arr):
            it_a, it_s = iter(arr), iter(statics)
            args, kwargs = jax.tree.unflatten(
                treedef, [next(it_a) if m else next(it_s) for m in mask])
            out = self._fn(*args, **kwargs)
            dyn, static = eqx.partition(out, eqx.is_array)
            if jax.tree.leaves(static):
                raise _Unstable("the program returns non-array values")
            o_leaves, o_tree = jax.tree.flatten(dyn)
            out_tree.append(o_tree)
            return o_leaves

        specs = [jax.ShapeDtypeStruct(np.shape(x), x.dtype,
                                      weak_type=bool(getattr(x, "weak_type", False)))
                 for x in arrays]
        exp = jax.export.export(jax.jit(flat))(*specs)
        entry = (_jit_call(exp), out_tree[0])
        try:
            from ._io import atomic_write

            skeleton = jax.tree.unflatten(out_tree[0], list(range(out_tree[0].num_leaves)))
            blob = pickle.dumps({"exported": bytes(exp.serialize()), "out_skeleton": skeleton})
            back = pickle.loads(blob)["out_skeleton"]  # the structure must come back
            if jax.tree.structure(back) != out_tree[0]:
                return entry
            with atomic_write(folder / f"{key}.bin", "wb") as fh:
                fh.write(blob)
        except Exception:
            pass  # kept in memory for this process only
        return entry

    @staticmethod
    def _refuse(path, err):
        try:
            from ._io import write_text

            write_text(path, f"{type(err).__name__}: {err}"[:2000])
        except OSError:
            pass

    def __call__(self, *args, **kwargs):
        from . import _errors

        folder = _folder()
        if folder is None or _errors._ON_ERROR != "nan":
            # checks that raise trace host callbacks, which neither jax.export nor the
            # persistent cache store: only programs traced under traced_checks("nan")
            return self._jit(*args, **kwargs)
        leaves, treedef = jax.tree.flatten((args, kwargs))
        mask = [bool(eqx.is_array(x)) for x in leaves]
        arrays = [x for x, m in zip(leaves, mask, strict=True) if m]
        statics = [x for x, m in zip(leaves, mask, strict=True) if not m]
        if any(isinstance(x, jax.core.Tracer) for x in leaves) or not all(
                _single_device(x) for x in arrays):
            return self._jit(*args, **kwargs)
        try:
            key = self._key(treedef, mask, statics, arrays)
        except _Unstable:
            self.stats["fallback"] += 1
            return self._jit(*args, **kwargs)
        if key not in self._memory:
            entry = None
            refused = folder / f"{key}.refused"
            if not refused.exists():
                entry = self._load(folder, key)
                if entry is not None:
                    self.stats["loaded"] += 1
                else:
                    try:
                        entry = self._export(folder, key, treedef, mask, statics, arrays)
                        self.stats["exported"] += 1
                    except Exception as e:  # e.g. a host callback (a traced check that
                        # raises): jax.export refuses it; remember, so that later processes
                        # do not trace it twice
                        self._refuse(refused, e)
            self._memory[key] = entry
        entry = self._memory[key]
        if entry is None:
            self.stats["fallback"] += 1
            return self._jit(*args, **kwargs)
        call, out_tree = entry
        return jax.tree.unflatten(out_tree, call(*arrays))


def exported_program(fn):
    """``equinox.filter_jit(fn)`` whose traced program is also kept on disk (module
    docstring): a new process skips tracing and lowering. The array leaves of the
    arguments (positional and keyword) are the program's inputs, everything else is
    static, as for ``equinox.filter_jit``."""
    return ExportedProgram(fn)
