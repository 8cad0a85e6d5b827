"""The shared strict-JSON and atomic writer (motovg_jax.app.io)."""

import json
import math

import numpy as np
import pytest

from motovg_jax.app import io as _io


def _strict(text):
    def bad(c):
        raise ValueError(f"non-standard JSON constant {c}")

    return json.loads(text, parse_constant=bad)


def test_non_finite_numbers_become_null():
    obj = {"a": float("nan"), "b": [1.0, float("inf"), -float("inf")], "c": np.float64("nan"),
           "d": np.array([1.0, np.nan]), "e": complex(1.0, float("nan")), "f": (1, 2),
           "g": np.int64(3), "h": np.bool_(True), "i": None}
    d = _strict(_io.dumps(obj))
    assert d == {"a": None, "b": [1.0, None, None], "c": None, "d": [1.0, None],
                 "e": {"re": 1.0, "im": None}, "f": [1, 2], "g": 3, "h": True, "i": None}


def test_jax_arrays_and_unknown_objects():
    import jax.numpy as jnp

    assert _strict(_io.dumps({"x": jnp.array([0.5, jnp.inf])})) == {"x": [0.5, None]}
    with pytest.raises(TypeError, match="cannot write object as JSON"):
        _io.dumps({"x": object()})


def test_atomic_write_leaves_no_partial_file(tmp_path):
    p = tmp_path / "out.json"
    _io.write_json(p, {"v": 1})
    with pytest.raises(KeyboardInterrupt), _io.atomic_write(p) as fh:
        fh.write('{"v": 2, "trunc')
        raise KeyboardInterrupt  # interrupted mid-write
    assert _strict(p.read_text()) == {"v": 1}  # the old file, untouched
    assert [q.name for q in tmp_path.iterdir()] == ["out.json"]  # no temporary left
    with pytest.raises(TypeError):
        _io.write_json(tmp_path / "new.json", {"x": object()})
    assert not (tmp_path / "new.json").exists()


def test_csv_npz_and_figure(tmp_path):
    _io.write_csv(tmp_path / "a.csv", ["x", "y"], [(1, 2.5), (2, math.pi)])
    assert (tmp_path / "a.csv").read_text().splitlines()[0] == "x,y"
    _io.save_npz(tmp_path / "a.npz", x=np.arange(3))
    assert np.load(tmp_path / "a.npz")["x"].tolist() == [0, 1, 2]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure()
    _io.save_figure(fig, tmp_path / "a.png", dpi=50)
    plt.close(fig)
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(q.name for q in tmp_path.iterdir()) == ["a.csv", "a.npz", "a.png"]


class _Unpicklable:
    def __reduce__(self):
        raise KeyboardInterrupt  # Ctrl-C while np.savez is writing the archive


def test_interrupted_npz_and_figure_leave_no_file(tmp_path):
    """A write interrupted inside the library call (np.savez half way through its archive,
    a figure whose rendering fails after the first bytes) leaves no file under the final
    name and no temporary beside it; the earlier complete file survives."""
    _io.save_npz(tmp_path / "a.npz", x=np.arange(3))
    with pytest.raises(KeyboardInterrupt):
        _io.save_npz(tmp_path / "a.npz", x=np.arange(1000),
                     y=np.array([_Unpicklable()], dtype=object))
    assert np.load(tmp_path / "a.npz")["x"].tolist() == [0, 1, 2]

    class Fig:
        def savefig(self, fh, **kw):
            fh.write(b"\x89PNG\r\n\x1a\n partial")
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _io.save_figure(Fig(), tmp_path / "b.png")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["a.npz"]


def test_reproduce_study_files_are_strict_and_atomic(tmp_path):
    """reproduce._write (every figure study's files): NaN becomes null in the JSON, and a
    figure that fails mid-write leaves the JSON and CSV complete and no PNG."""
    from motovg_jax.app.figure_studies import _write

    class Fig:
        def savefig(self, fh, **kw):
            fh.write(b"partial")
            raise RuntimeError("renderer failed")

    with pytest.raises(RuntimeError):
        _write(tmp_path, "s", {"v": np.array([1.0, np.nan]), "w": np.float64(np.inf)},
               columns={"a": np.array([1.0, 2.0]), "b": np.array([np.nan, 3.0])}, fig=Fig())
    assert _strict((tmp_path / "s.json").read_text()) == {"v": [1.0, None], "w": None}
    assert (tmp_path / "s.csv").read_text().splitlines() == ["a,b", "1.0,nan", "2.0,3.0"]
    assert sorted(q.name for q in tmp_path.iterdir()) == ["s.csv", "s.json"]


def test_atomic_files_get_the_usual_permissions(tmp_path):
    """A new file gets 0o666 less the umask (as open() would; mkstemp alone gives 0o600),
    a replaced file keeps its mode."""
    import os

    mask = os.umask(0)
    os.umask(mask)
    _io.write_text(tmp_path / "new.txt", "x")
    assert (tmp_path / "new.txt").stat().st_mode & 0o777 == 0o666 & ~mask
    os.chmod(tmp_path / "new.txt", 0o640)
    _io.write_json(tmp_path / "new.txt", {"v": 1})
    assert (tmp_path / "new.txt").stat().st_mode & 0o777 == 0o640
