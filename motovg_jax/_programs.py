"""Traced programs kept on disk beside the persistent compilation cache (docs/performance.md).

JAX's persistent cache stores compiled executables, but every new process still *traces*
and lowers a program before it can look the executable up, a large part of a warm-cache
first call (measured in docs/performance.md). :func:`exported_program` wraps a function like
``equinox.filter_jit`` and, when the compilation cache is on, also serialises the traced
program (``jax.export``) into ``<cache dir>/motovg_exported/``; a later process that calls
it with the same argument structure deserialises it and calls it without tracing (the
executable itself then comes from the compilation cache).

The file name is a SHA-256 over everything the trace depends on: the source of every
module of this package, the wrapped function's module-level name and the SHA-256 of its
file, the JAX/jaxlib/NumPy/equinox/diffrax/optimistix/lineax versions, ``XLA_FLAGS``, the
JAX settings that change a trace (x64, matmul precision, dtype and rank promotion), the
backend, the traced-checks mode (:mod:`motovg_jax._errors`), and the argument tree
(positional and keyword) with every static value (shapes, dtypes and weak types of the
arrays; the values of everything else).

Only programs traced under ``traced_checks("nan")`` are exported (the analysis, CLI and
design programs: no host callbacks; a check that raises traces one, and neither
``jax.export`` nor the compilation cache stores those). The call falls back to
``equinox.filter_jit`` for: a wrapped function that is not a module-level function (a
lambda, a closure); a static value that is not a number, string, bytes, None, dtype,
tuple/list/dict of those, or an importable function or class of this package or the
libraries above (an equinox module or a NumPy array held as a static field, a lambda: their
printout need not identify them); traced arguments (the program inside a user's ``jit``,
``grad`` or ``vmap``: the wrapped function stays differentiable and batchable); arrays not
on the default device; ``jax.disable_jit`` or a ``jax.default_device``; a program that
returns non-array values; any failure to export, store or load (a corrupt file is
replaced; a program that ``jax.export`` refuses is marked ``<key>.refused`` and not traced
for export again). ``MOTOVG_NO_EXPORT=1`` turns the layer off.

A file holds a header line, the output's tree structure as JSON (node types by their
importable names, only from the libraries above, and their auxiliary data in a tagged
JSON encoding) and the bytes of ``jax.export``'s serialisation: nothing read back is
unpickled or evaluated. Files are written owner-only (0600), and the folder is used only
when :func:`motovg_jax._cache.check_private_folder` passes (the compiled executables
beside it are machine code: a folder another user can write is refused).
"""

import functools
import hashlib
import importlib
import json
import os
import sys
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

_LIBRARIES = ("motovg_jax", "jax", "jaxlib", "numpy", "equinox", "diffrax", "optimistix",
              "lineax", "builtins")
_SOURCE_HASH = None
_FORMAT = "4"  # bump when the file layout changes
_MAGIC = b"motovg-exported " + _FORMAT.encode() + b"\n"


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


_VERSIONS = None


def _versions():
    """Versions of the libraries a trace can depend on (imported here, so a library first
    imported during a trace is not recorded as missing)."""
    global _VERSIONS
    if _VERSIONS is None:
        out = []
        for name in ("jax", "jaxlib", "numpy", "equinox", "diffrax", "optimistix", "lineax"):
            try:
                mod = importlib.import_module(name)
            except ImportError:
                mod = None
            out.append(f"{name}={getattr(mod, '__version__', '?')}")
        _VERSIONS = ";".join(out)
    return _VERSIONS


def _config():
    """The JAX settings that change what a trace produces."""
    c = jax.config
    return ";".join(f"{k}={getattr(c, k, '?')}" for k in (
        "jax_enable_x64", "jax_default_matmul_precision", "jax_numpy_dtype_promotion",
        "jax_numpy_rank_promotion"))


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
    if isinstance(obj, np.dtype):
        return f"dtype({obj.str})"
    if isinstance(obj, type) or callable(obj) and hasattr(obj, "__qualname__"):
        return _named(obj)  # functions and classes by their importable name
    if type(obj).__qualname__ == "_Missing" and type(obj).__module__.startswith("equinox"):
        return "equinox.Missing"  # equinox's sentinel for unset fields
    # anything else (an equinox module or a numpy array held as a static value, an
    # arbitrary object): its printout need not identify it (equinox prints functions
    # without their module, numpy truncates arrays), so no stored program for it
    raise _Unstable(f"{type(obj).__name__}: {repr(obj)[:200]}")


def _treedef_text(td):
    data = td.node_data()
    kids = td.children()
    if data is None:
        return "*" if not kids else "(" + ",".join(_treedef_text(k) for k in kids) + ")"
    node_type, aux = data
    return (f"{_named(node_type)}[{_stable(aux)}]"
            f"({','.join(_treedef_text(k) for k in kids)})")


def _imported(name):
    """The function or class named ``module.qualname``, imported from one of the libraries
    in ``_LIBRARIES`` only; :class:`_Unstable` for anything else."""
    if name == "NoneType":
        return type(None)
    mod, _, qual = name.rpartition(":")
    if not mod or mod.split(".")[0] not in _LIBRARIES:
        raise _Unstable(name)
    target = importlib.import_module(mod)
    for part in qual.split("."):
        target = getattr(target, part)
    return target


def _named_ref(obj):
    """``module:qualname`` (``_named`` with the module split off, so that it can be
    imported back)."""
    text = _named(obj)
    return text if text == "NoneType" else f"{obj.__module__}:{obj.__qualname__}"


def _encode(obj):
    """A JSON value for a pytree node's auxiliary data, tagged so that :func:`_decode`
    gives back an equal object: ``None``, booleans, integers, strings and finite floats as
    themselves; ``{"tuple": [...]}``, ``{"list": [...]}``, ``{"dict": [[k, v], ...]}``,
    ``{"dtype": str}``, ``{"ref": "module:qualname"}`` (importable functions and classes
    of the libraries in ``_LIBRARIES``), ``{"missing": 1}`` (equinox's sentinel), and
    ``{"float": repr}`` for the others. Anything else is :class:`_Unstable`."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return {"int": str(obj)}
    if isinstance(obj, float):
        return {"float": repr(obj)}
    if isinstance(obj, tuple):
        return {"tuple": [_encode(v) for v in obj]}
    if isinstance(obj, list):
        return {"list": [_encode(v) for v in obj]}
    if isinstance(obj, dict):
        return {"dict": [[_encode(k), _encode(v)] for k, v in obj.items()]}
    if isinstance(obj, np.dtype):
        return {"dtype": obj.str}
    if type(obj).__qualname__ == "_Missing" and type(obj).__module__.startswith("equinox"):
        return {"missing": 1}
    if isinstance(obj, type) or callable(obj) and hasattr(obj, "__qualname__"):
        return {"ref": _named_ref(obj)}
    raise _Unstable(f"{type(obj).__name__}: {repr(obj)[:200]}")


def _decode(obj):
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if not isinstance(obj, dict) or len(obj) != 1:
        raise _Unstable(f"not a tagged value: {str(obj)[:200]}")
    (tag, val), = obj.items()
    if tag == "int":
        return int(val)
    if tag == "float":
        return float(val)
    if tag == "tuple":
        return tuple(_decode(v) for v in val)
    if tag == "list":
        return [_decode(v) for v in val]
    if tag == "dict":
        return {_decode(k): _decode(v) for k, v in val}
    if tag == "dtype":
        return np.dtype(val)
    if tag == "missing":
        from equinox._module._flatten import MISSING

        return MISSING
    if tag == "ref":
        return _imported(val)
    raise _Unstable(f"unknown tag {tag!r}")


def _tree_to_json(td):
    """A pytree structure as JSON: ``0`` for a leaf, ``[node type, aux, [children]]``."""
    data = td.node_data()
    if data is None:
        return 0
    node_type, aux = data
    return [_named_ref(node_type), _encode(aux), [_tree_to_json(k) for k in td.children()]]


def _tree_from_json(obj):
    if obj == 0:
        return jax.tree.structure(0)
    name, aux, kids = obj
    return jax.tree_util.PyTreeDef.from_node_data_and_children(
        jax.tree_util.default_registry, (_imported(name), _decode(aux)),
        [_tree_from_json(k) for k in kids])


def _pack(out_tree, exported_bytes):
    """The file's bytes: the header line, the structure as one JSON line, the program."""
    tree = json.dumps(_tree_to_json(out_tree), allow_nan=False).encode()
    return _MAGIC + tree + b"\n" + bytes(exported_bytes)


def _unpack(blob):
    """``(output structure, serialised program)`` from :func:`_pack`'s bytes."""
    if not blob.startswith(_MAGIC):
        raise _Unstable("not a program file of this format")
    tree, sep, program = blob[len(_MAGIC):].partition(b"\n")
    if not sep:
        raise _Unstable("truncated program file")
    return _tree_from_json(json.loads(tree)), program


def _aval(x):
    return (tuple(np.shape(x)), np.dtype(x.dtype).str, bool(getattr(x, "weak_type", False)))


def _folder():
    if os.environ.get("MOTOVG_NO_EXPORT", "") not in ("", "0"):
        return None
    if jax.config.jax_disable_jit or jax.config.jax_default_device is not None:
        return None
    cache = jax.config.jax_compilation_cache_dir
    if not cache:
        return None
    from ._cache import check_private_folder, make_private_folder

    folder = make_private_folder(Path(cache) / "motovg_exported")
    check_private_folder(cache)  # once per process; the compilation cache's own folder
    return folder


def _checks_mode():
    from . import _errors

    return f"{_errors._ON_ERROR}/{getattr(_errors.eqx_errors, 'EQX_ON_ERROR', '?')}"


def _jit_call(exp):
    """The exported program as a jitted call with every input on the default device, so an
    uncommitted argument (``jnp.zeros``) and a committed one (a previous result) run the
    same executable instead of compiling it twice."""
    dev = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    return jax.jit(exp.call, in_shardings=(dev,) * len(exp.in_avals))


def _on_default_device(x):
    """A NumPy array, or a JAX array on the default device (the exported call runs there)."""
    sh = getattr(x, "sharding", None)
    return sh is None or sh.device_set == {jax.local_devices()[0]}


class ExportedProgram:
    """See :func:`exported_program`."""

    def __init__(self, fn):
        self._fn = fn
        self._jits = {}  # traced-checks mode -> eqx.filter_jit(fn): a trace made with
        # raising checks is never reused under "nan" checks, nor the other way round
        self._name = f"{fn.__module__}.{fn.__qualname__}"
        self._fn_key = None  # the function's identity text, "" when it has none
        self._memory = {}  # key -> (Exported, output treedef) or None (not exportable)
        self.stats = {"exported": 0, "loaded": 0, "fallback": 0}
        functools.update_wrapper(self, fn)

    def _key(self, treedef, mask, statics, arrays):
        text = "|".join([
            _FORMAT, _source_hash(), _versions(), os.environ.get("XLA_FLAGS", ""),
            _config(), jax.default_backend(), _checks_mode(), self._fn_text(),
            _treedef_text(treedef), repr(mask), _stable(statics),
            repr([_aval(x) for x in arrays])])
        return hashlib.sha256(text.encode()).hexdigest()

    def _load(self, folder, key):
        path = folder / f"{key}.bin"
        if not path.exists():
            return None
        from ._cache import check_private_folder

        check_private_folder(folder)  # raises for a file another user can write
        try:
            out_tree, program = _unpack(path.read_bytes())
            exp = jax.export.deserialize(bytearray(program))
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
            from ._atomic import atomic_write

            blob = _pack(out_tree[0], exp.serialize())
            tree_back, program = _unpack(blob)
            if tree_back != out_tree[0]:  # the structure must come back
                return entry
            # this process calls the program as a later one loads it: serialisation drops
            # the outputs' weak types, and an output that is another program's argument
            # must give that program the same key in every process
            entry = (_jit_call(jax.export.deserialize(bytearray(program))), out_tree[0])
            with atomic_write(folder / f"{key}.bin", "wb", perm=0o600) as fh:
                fh.write(blob)
        except Exception:
            pass  # kept in memory for this process only
        return entry

    def _fn_text(self):
        """``module.qualname`` and the SHA-256 of the defining file: the function must be a
        module-level function (not a lambda, a closure or a local function), importable
        back as itself (or as this wrapper), so that the name identifies the code."""
        if self._fn_key is None:
            fn, key = self._fn, ""
            mod = sys.modules.get(fn.__module__)
            qual = fn.__qualname__
            if mod is not None and "<" not in qual and getattr(mod, "__file__", None):
                target = mod
                for part in qual.split("."):
                    target = getattr(target, part, None)
                if target is fn or getattr(target, "__wrapped__", None) is fn:
                    digest = hashlib.sha256(Path(mod.__file__).read_bytes()).hexdigest()
                    key = f"{self._name}:{digest}"
            self._fn_key = key
        if not self._fn_key:
            raise _Unstable(f"{self._name} is not a module-level function")
        return self._fn_key

    @staticmethod
    def _refuse(path, err):
        try:
            from ._atomic import atomic_write

            with atomic_write(path, perm=0o600, encoding="utf-8") as fh:
                fh.write(f"{type(err).__name__}: {err}"[:2000])
        except OSError:
            pass

    def _jit(self, *args, **kwargs):
        mode = _checks_mode()
        if mode not in self._jits:
            self._jits[mode] = eqx.filter_jit(self._fn)
        return self._jits[mode](*args, **kwargs)

    @staticmethod
    def _exporting():
        """The folder programs are exported to, or None: no folder, or checks that raise
        (they trace host callbacks, which neither jax.export nor the persistent cache
        store: only programs traced under traced_checks("nan") are exported)."""
        from . import _errors

        folder = _folder()
        return None if folder is None or _errors._ON_ERROR != "nan" else folder

    def _resolve(self, args, kwargs, folder):
        """``(entry, arrays, rebuild)``: the exported ``(call, output tree)`` for these
        arguments (None where the plain jit runs instead), their array leaves, and
        ``rebuild(arrays)``, the arguments back from the array leaves. ``folder``:
        :meth:`_exporting`'s."""
        leaves, treedef = jax.tree.flatten((args, kwargs))
        mask = [bool(eqx.is_array(x)) for x in leaves]
        arrays = [x for x, m in zip(leaves, mask, strict=True) if m]
        statics = [x for x, m in zip(leaves, mask, strict=True) if not m]

        def rebuild(arr):
            it_a, it_s = iter(arr), iter(statics)
            return jax.tree.unflatten(treedef, [next(it_a) if m else next(it_s) for m in mask])

        if folder is None:
            return None, arrays, rebuild
        if any(isinstance(x, jax.core.Tracer) for x in leaves) or not all(
                _on_default_device(x) for x in arrays):
            return None, arrays, rebuild
        try:
            key = self._key(treedef, mask, statics, arrays)
        except _Unstable:
            self.stats["fallback"] += 1
            return None, arrays, rebuild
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
                    except NotImplementedError as e:  # jax.export's refusal of a host
                        # callback (a traced check that raises): remember, so that later
                        # processes do not trace it twice
                        self._refuse(refused, e)
                    except Exception:  # anything else: plain jit here, try again next time
                        pass
            self._memory[key] = entry
        entry = self._memory[key]
        if entry is None:
            self.stats["fallback"] += 1
        return entry, arrays, rebuild

    def __call__(self, *args, **kwargs):
        folder = self._exporting()
        if folder is None:
            return self._jit(*args, **kwargs)
        entry, arrays, rebuild = self._resolve(args, kwargs, folder)
        if entry is None:
            a, k = rebuild(arrays)
            return self._jit(*a, **k)
        call, out_tree = entry
        return jax.tree.unflatten(out_tree, call(*arrays))

    def specialise(self, *args, **kwargs):
        """The program for arguments with the structure, shapes, dtypes and static values
        of ``(args, kwargs)``, as ``g(arrays)``: ``arrays`` are the array leaves of such
        arguments in tree order (``jax.tree.leaves`` of ``(args, kwargs)`` filtered by
        ``equinox.is_array``). For a host loop that calls one program many times: the
        arguments are not flattened and the file key not computed again per call. The
        caller keeps the structure, static values and dtypes fixed (the exported call
        refuses other shapes; without an exported program the plain jit runs)."""
        entry, arrays, rebuild = self._resolve(args, kwargs, self._exporting())
        n = len(arrays)

        def g(new):
            if len(new) != n:
                raise ValueError(f"{self._name}: {len(new)} arrays given, the program was "
                                 f"specialised for {n}")
            if entry is None:
                a, k = rebuild(new)
                return self._jit(*a, **k)
            call, out_tree = entry
            return jax.tree.unflatten(out_tree, call(*new))

        return g


def exported_program(fn):
    """``equinox.filter_jit(fn)`` whose traced program is also kept on disk (module
    docstring): a new process skips tracing and lowering. The array leaves of the
    arguments (positional and keyword) are the program's inputs, everything else is
    static, as for ``equinox.filter_jit``."""
    return ExportedProgram(fn)
