"""The shared strict-JSON and atomic writer (motovg_jax._io; issue 18)."""

import json
import math

import numpy as np
import pytest

from motovg_jax import _io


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
