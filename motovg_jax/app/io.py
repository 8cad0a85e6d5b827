"""Output files and JSON: one strict writer for every result the package writes.

- :func:`jsonable` turns results into plain JSON values: numpy/JAX scalars and arrays to
  numbers and lists, complex numbers to ``{"re", "im"}``, tuples to lists. A non-finite
  float becomes ``null`` (JSON has no NaN or Infinity); :func:`jsonable` raises
  ``TypeError`` for an object it does not know instead of turning it into a string.
- :func:`dumps` is ``json.dumps(jsonable(obj), allow_nan=False)``: the text always parses
  with a strict parser (JavaScript's ``JSON.parse``, ``jq``).
- :func:`atomic_write` writes a file through a temporary file in the same folder and
  ``os.replace``, so an interrupted write (a crash, Ctrl-C) never leaves a truncated file
  under the final name; :func:`write_json`, :func:`write_text`, :func:`write_csv`,
  :func:`save_figure` and :func:`save_npz` use it.
"""

import csv
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .._atomic import atomic_write, write_text  # noqa: F401  (re-exported)


def jsonable(obj):
    """``obj`` as plain JSON values (module docstring); non-finite floats become None."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int) and not isinstance(obj, bool):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, complex):
        return {"re": jsonable(obj.real), "im": jsonable(obj.imag)}
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (np.generic, np.ndarray)) or hasattr(obj, "__jax_array__") or (
            type(obj).__module__.startswith("jax")):
        a = np.asarray(obj)
        if a.dtype.kind in "fc":  # non-finite -> None, complex -> {"re", "im"}
            return jsonable(a.tolist())
        if a.dtype.kind in "biuUS":
            return a.tolist()
    raise TypeError(f"cannot write {type(obj).__name__} as JSON: {obj!r:.80}")


def dumps(obj, **kw) -> str:
    """Strict JSON text of ``obj`` (:func:`jsonable`, ``allow_nan=False``)."""
    return json.dumps(jsonable(obj), allow_nan=False, **kw)


def write_json(path, obj, **kw):
    """Strict JSON (:func:`dumps`), written atomically."""
    write_text(path, dumps(obj, **kw))


def write_csv(path, header, rows):
    with atomic_write(path, newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def save_figure(fig, path, **kw):
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=path.suffix.lstrip(".") or "png", **kw)


def save_npz(path, **arrays):
    with atomic_write(path, "wb") as fh:
        np.savez(fh, **arrays)


def read_forced_runs(path):
    """The forced runs a design study saved (``<family>_forced.npz`` of
    :func:`~motovg_jax.app.run_study`): ``{"paper": run, "optimised": run, "uncontrolled":
    run}``, each a dict of arrays by the run's keys (``t_s``, ``roll``, ``da_m``, ...; the
    uncontrolled run holds ``t_s`` and ``yaw_rate``, on the paper run's times)."""
    with np.load(path) as z:
        runs = {tag: {k[len(tag) + 1:]: z[k] for k in z.files if k.startswith(tag + "_")}
                for tag in ("paper", "optimised")}
        runs["uncontrolled"] = {"t_s": runs["paper"]["t_s"],
                                "yaw_rate": z["uncontrolled_yaw_rate"]}
    return runs


def check_writable(path, name="--out", kind="dir"):
    """Raise ``ValueError`` naming ``name`` when ``path`` cannot be written as a ``kind``
    ("dir": a folder to write files into, "file"): an existing path of the other kind, a
    nearest existing ancestor that is not a folder, or one in which no file can be created
    (tried with a temporary file, removed at once, so it holds for root and for read-only
    file systems too). Creates nothing, so a command that fails later leaves no empty
    folder behind."""
    p = Path(path).absolute()
    if p.exists():
        if kind == "dir" and not p.is_dir():
            raise ValueError(f"`{name}` {path}: exists and is not a folder")
        if kind == "file" and p.is_dir():
            raise ValueError(f"`{name}` {path}: is a folder, not a file")
    q = p if (p.exists() and p.is_dir()) else p.parent
    while not q.exists():
        q = q.parent
    if not q.is_dir():
        raise ValueError(f"`{name}` {path}: cannot be created ({q} is not a folder)")
    try:
        fd, tmp = tempfile.mkstemp(dir=q, prefix=".motovg_write_check.")
        os.close(fd)
        os.remove(tmp)
    except OSError as e:
        raise ValueError(f"`{name}` {path}: cannot be written ({q}: "
                         f"{e.strerror or e})") from None
    return p


def save_parameters(params, path, source="motovg", note=None, provenance_from=None):
    """Write ``params`` as a parameter file (:func:`motovg_jax.params.parameters_toml`)
    that :func:`motovg_jax.params.load_parameters` reads back bit for bit, atomically.
    Returns the path."""
    from ..params import parameters_toml

    write_text(path, parameters_toml(params, source, note, provenance_from))
    return Path(path)


def source_commit():
    """The git commit of the package's source tree (``"<sha>"``, ``"<sha>+dirty"`` when it
    has uncommitted changes), or None outside a git checkout: recorded in results files so
    that a quoted number names the tree it ran on."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return sha + ("+dirty" if dirty else "") if sha else None
