"""The exported-program layer (motovg_jax/_programs.py): a traced program stored beside the
compilation cache is loaded by a new process without tracing, gives the same numbers, and
every case it cannot serve falls back to equinox.filter_jit."""

import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from motovg_jax import _programs as P
from motovg_jax._errors import traced_checks
from motovg_jax.models import Inputs

TRACES = []


def _poly(x, params, n):
    TRACES.append(n)  # runs only while tracing
    return {"y": params["a"] * jnp.sin(x) ** n + params["b"], "n2": jnp.asarray(2 * n)}


poly = P.exported_program(_poly)


def _apply(x, fn):
    return fn(x)


apply = P.exported_program(_apply)


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setattr(P, "_folder", lambda: tmp_path)
    monkeypatch.setattr(poly, "_memory", {})
    monkeypatch.setattr(poly, "stats", {"exported": 0, "loaded": 0, "fallback": 0})
    TRACES.clear()
    return tmp_path


def _args():
    return jnp.linspace(0.0, 1.0, 5), {"a": jnp.asarray(2.0), "b": np.float64(0.5)}


def _expected(n):
    x, p = _args()
    return 2.0 * np.sin(np.asarray(x)) ** n + 0.5


def test_export_then_load_in_memory_and_from_disk(folder):
    with traced_checks("nan"):
        out = poly(*_args(), 3)
        np.testing.assert_allclose(out["y"], _expected(3), rtol=1e-15)
        assert int(out["n2"]) == 6 and poly.stats["exported"] == 1
        assert len(list(folder.glob("*.bin"))) == 1
        poly(*_args(), 3)  # in memory: no new trace, no new file
        assert TRACES == [3]
        poly(*_args(), 4)  # another static value: another program
        assert len(list(folder.glob("*.bin"))) == 2
        poly._memory.clear()  # as a new process would: from the file, without tracing
        TRACES.clear()
        out = poly(*_args(), 3)
    assert TRACES == [] and poly.stats["loaded"] == 1
    np.testing.assert_allclose(out["y"], _expected(3), rtol=1e-15)


def test_specialised_program_runs_new_arrays_without_tracing(folder, monkeypatch):
    """``specialise``: the program for fixed structure and statics as a function of the
    array leaves; new values of the arrays run it without a trace or a key, with the plain
    jit behind it when nothing is exported, and a wrong number of arrays is refused."""
    x, p = _args()
    with traced_checks("nan"):
        g = poly.specialise(x, p, 3)
        assert TRACES == [3] and poly.stats["exported"] == 1
        monkeypatch.setattr(poly, "_key", lambda *a: pytest.fail("key computed again"))
        for scale in (1.0, 0.5):
            out = g([x * scale, p["a"], p["b"]])
            np.testing.assert_allclose(
                out["y"], 2.0 * np.sin(np.asarray(x) * scale) ** 3 + 0.5, rtol=1e-15)
        assert TRACES == [3] and int(out["n2"]) == 6
        with pytest.raises(ValueError, match="1 arrays given"):
            g([x])
    monkeypatch.setattr(P, "_folder", lambda: None)  # no cache: the plain jit
    out = poly.specialise(x, p, 2)([x * 0.5, p["a"], p["b"]])
    np.testing.assert_allclose(out["y"], 2.0 * np.sin(np.asarray(x) * 0.5) ** 2 + 0.5,
                               rtol=1e-15)


def _weak_out(x):
    return {"y": x * 2.0, "weak": jnp.asarray(0.5) + 0.0}


weak_out = P.exported_program(_weak_out)


def test_outputs_are_the_same_whether_exported_or_loaded(folder, monkeypatch):
    """The process that exports a program gets the outputs a later process loading it
    gets (the same dtypes and weak types), so a program fed by another's output has one
    key in every process, and a warm process loads it instead of tracing it again."""
    monkeypatch.setattr(weak_out, "_memory", {})
    x = jnp.linspace(0.0, 1.0, 3)
    with traced_checks("nan"):
        first = weak_out(x)
        weak_out._memory.clear()
        again = weak_out(x)
    assert weak_out.stats["loaded"] >= 1
    assert [P._aval(v) for v in jax.tree.leaves(first)] == [
        P._aval(v) for v in jax.tree.leaves(again)]


def test_falls_back_where_it_cannot_serve(folder):
    x, p = _args()
    out = poly(x, p, 3)  # checks that raise (the default mode): plain filter_jit
    assert poly.stats == {"exported": 0, "loaded": 0, "fallback": 0}
    assert not list(folder.iterdir())
    np.testing.assert_allclose(out["y"], _expected(3), rtol=1e-15)
    with traced_checks("nan"):
        # traced arguments (a user's grad): differentiable as filter_jit is
        g = jax.grad(lambda a: poly(x, {"a": a, "b": p["b"]}, 2)["y"].sum())(2.0)
        assert float(g) == pytest.approx(float(np.sum(np.sin(np.asarray(x)) ** 2)), rel=1e-14)
        # a static value without a stable text (a lambda): fallback, nothing stored
        np.testing.assert_allclose(apply(x, lambda v: v + 1.0), np.asarray(x) + 1.0)
        assert apply.stats["fallback"] == 1 and not list(folder.iterdir())
        # a wrapped lambda: two of them have one name, so neither is stored
        f = P.exported_program(lambda v: v + 1.0)
        g = P.exported_program(lambda v: 2.0 * v)
        np.testing.assert_allclose(f(x), np.asarray(x) + 1.0)
        np.testing.assert_allclose(g(x), 2.0 * np.asarray(x))
        assert f.stats["fallback"] == g.stats["fallback"] == 1 and not list(folder.iterdir())


def test_a_corrupt_file_is_exported_again(folder):
    with traced_checks("nan"):
        poly(*_args(), 3)
        (path,) = folder.glob("*.bin")
        path.write_bytes(b"truncated")
        poly._memory.clear()
        out = poly(*_args(), 3)
    assert poly.stats["exported"] == 2
    np.testing.assert_allclose(out["y"], _expected(3), rtol=1e-15)


def test_stable_texts():
    """Static values get a text that names them, or none (then the call falls back)."""
    import diffrax

    assert P._stable((1, "a", None, 2.5)) == "tuple(1,'a',None,2.5)"
    assert P._stable(np.sin) == "numpy.sin"
    assert P._stable(P.exported_program) == "motovg_jax._programs.exported_program"
    assert P._stable(np.dtype("float64")) == "dtype(<f8)"
    # classes by their names, never one text for all (a dtype branch caught every class)
    texts = {P._stable(c) for c in (tuple, list, np.float64, diffrax.Tsit5, diffrax.Dopri5)}
    assert len(texts) == 5
    # printouts that need not identify the value: a lambda, an object, an array (numpy
    # truncates it), an equinox module (it prints functions without their module)
    for bad in (lambda v: v, object(), np.zeros(3), Inputs(da_m=0.01)):
        with pytest.raises(P._Unstable):
            P._stable(bad)


def _inputs_of(model, x):
    TRACES.append("inputs_of")
    return Inputs(da_m=model.params.rear_unit.free_length_m * x,
                  steer_torque_Nm=jnp.sum(model.params.points.p2) * x)


inputs_of = P.exported_program(_inputs_of)


def test_a_new_process_loads_the_program_without_tracing(tmp_path):
    """Two interpreters on one cache folder: the first exports a program that takes the
    model (an equinox module with static fields, among them a road function) and returns
    an equinox module; the second loads it, traces nothing and gets the same numbers bit
    for bit."""
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})
        import numpy as np, jax.numpy as jnp
        import motovg_jax as mv
        from motovg_jax._cache import enable_compilation_cache
        from motovg_jax._errors import traced_checks
        from motovg_jax.models import SELModel
        import test_programs as T
        enable_compilation_cache({str(tmp_path)!r})
        m = SELModel(mv.calibrated_parameters())
        with traced_checks("nan"):
            out = T.inputs_of(m, jnp.asarray(1.5))
        print("STATS", T.inputs_of.stats, T.TRACES)
        print("TYPE", type(out).__name__)
        print("Y", np.asarray(out.da_m).tobytes().hex(),
              np.asarray(out.steer_torque_Nm).tobytes().hex())
    """)
    outs = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        outs.append(dict(line.split(" ", 1) for line in r.stdout.splitlines()
                         if line.startswith(("STATS", "Y", "TYPE"))))
    assert "'exported': 1" in outs[0]["STATS"] and "['inputs_of']" in outs[0]["STATS"], outs
    assert "'loaded': 1" in outs[1]["STATS"] and outs[1]["STATS"].endswith("[]"), outs
    assert outs[0]["Y"] == outs[1]["Y"] and outs[1]["TYPE"] == "Inputs"


class _Planted:
    """A pickle that, when loaded, writes a marker file: what a stranger would plant."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (Path(self.marker).write_text, ("ran",))


def test_a_planted_file_is_not_executed(folder):
    """A program file replaced by a pickle that runs code when unpickled: nothing in the
    layer unpickles it, so the code never runs and the program is exported over it."""
    import pickle

    marker = folder.parent / f"{folder.name}_ran"
    with traced_checks("nan"):
        poly(*_args(), 3)
        (path,) = folder.glob("*.bin")
        assert path.read_bytes().startswith(P._MAGIC)
        assert path.stat().st_mode & 0o777 == 0o600
        for payload in (pickle.dumps({"exported": _Planted(marker), "out_skeleton": 0}),
                        P._MAGIC + pickle.dumps(_Planted(marker)),
                        P._MAGIC + b'["pickle:loads", {"tuple": []}, []]\n' + b"x"):
            path.write_bytes(payload)
            poly._memory.clear()
            out = poly(*_args(), 3)
    assert not marker.exists()
    assert poly.stats["exported"] == 4 and poly.stats["loaded"] == 0
    np.testing.assert_allclose(out["y"], _expected(3), rtol=1e-15)
    src = Path(P.__file__).read_text()
    assert "pickle" not in src.replace("unpickled", "")


def test_tree_structures_round_trip_without_pickle():
    """The output structure is stored as JSON: equinox modules with static fields, dicts,
    None, nested tuples come back equal; a node type outside the allowed libraries is
    refused when read."""
    import motovg_jax as mv
    from motovg_jax.analysis._trim import Trim  # noqa: F401  (a module output type)
    from motovg_jax.models import SELModel

    model = SELModel(mv.default_parameters())
    trees = [{"a": (1, None, [2, 3]), "b": Inputs(da_m=0.01)}, (model.params,),
             jax.tree.structure(model)]
    for t in trees:
        td = t if isinstance(t, jax.tree_util.PyTreeDef) else jax.tree.structure(t)
        try:
            back = P._unpack(P._pack(td, b"program"))
        except P._Unstable:  # a static value with no stable text: then not stored at all
            continue
        assert back == (td, b"program")
    with pytest.raises(P._Unstable):
        P._tree_from_json(["os:system", None, []])
    with pytest.raises(P._Unstable):
        P._decode({"ref": "subprocess:run"})


def test_cache_folder_made_private_and_strangers_refused(tmp_path, monkeypatch):
    """Folders are created 0700; a folder or file that group or others can write, or that
    another user owns, is refused with one line naming it and what to do; a group-writable
    file inside an owner-only folder is harmless and accepted; a sticky world-writable
    folder above the cache (as /tmp) is accepted, a plain one refused."""
    import os

    from motovg_jax import _cache as C

    monkeypatch.setattr(C, "_CHECKED", set())
    monkeypatch.delenv("MOTOVG_NO_CACHE", raising=False)
    monkeypatch.setattr(jax.config, "update", lambda *a: None)  # leave the test cache on

    new = tmp_path / "a" / "b" / "xla"
    assert C.enable_compilation_cache(str(new)) == str(new)
    for p in (tmp_path / "a", tmp_path / "a" / "b", new):
        assert p.stat().st_mode & 0o777 == 0o700

    def refused(path, *names):
        C._CHECKED.clear()
        with pytest.raises(C.CacheFolderError) as e:
            C.enable_compilation_cache(str(path))
        msg = str(e.value)
        assert "\n" not in msg and "MOTOVG_CACHE_DIR" in msg
        for n in names:
            assert str(n) in msg, msg
        return msg

    os.chmod(new, 0o770)
    assert "chmod go-w" in refused(new, new)
    os.chmod(new, 0o755)
    (new / "sub").mkdir(mode=0o700)
    f = new / "sub" / "entry"
    f.write_bytes(b"x")
    os.chmod(f, 0o666)
    C._CHECKED.clear()
    C.enable_compilation_cache(str(new))  # behind an owner-only folder: nobody reaches it
    os.chmod(new / "sub", 0o755)
    refused(new, f)
    os.chmod(f, 0o644)
    os.chmod(new / "sub", 0o777)
    refused(new, new / "sub")
    os.chmod(new / "sub", 0o700)
    os.chmod(tmp_path / "a", 0o777)
    assert "above the cache" in refused(new, tmp_path / "a")
    os.chmod(tmp_path / "a", 0o1777)
    C._CHECKED.clear()
    C.enable_compilation_cache(str(new))
    os.chmod(tmp_path / "a", 0o700)
    if os.geteuid() == 0:  # only root can give a file away
        os.chown(f, 12345, 12345)
        assert "uid 12345" in refused(new, f)
        os.chown(f, 0, 0)


def test_the_cli_refuses_a_shared_cache_in_one_line(tmp_path):
    """``motovg`` with MOTOVG_CACHE_DIR on a group-writable folder: exit 2, one line on
    stderr naming the folder, no traceback."""
    import os

    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o775)
    env = {k: v for k, v in os.environ.items() if k != "MOTOVG_NO_CACHE"}
    env["MOTOVG_CACHE_DIR"] = str(shared)
    r = subprocess.run([sys.executable, "-m", "motovg_jax", "linkage", "--theta", "0.1",
                        "--json"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(shared) in lines[0] and "Traceback" not in r.stderr
