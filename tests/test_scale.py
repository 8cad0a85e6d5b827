"""Scale-out (issue 19): batches split over several devices and processes give the
single-device numbers.

The device tests run in subprocesses with ``XLA_FLAGS=--xla_force_host_platform_device_count
=4`` (the flag must be set before JAX starts); the two-process test starts two
``jax.distributed`` processes on localhost with one CPU device each. Full tier: each
compiles the segment program for its layout (1-3 min on 2 cores)."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import strict_loads

HERE = Path(__file__).resolve().parent
TOL = 1e-10  # relative, per array (docs/scale.md)


def _env(**extra):
    env = dict(os.environ)
    env.update(extra)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    env["JAX_PLATFORMS"] = "cpu"
    return env


@pytest.mark.full
def test_four_forced_devices_equal_one_device():
    """Parameter sets (3, one all-NaN: padded to 4), a grid (3 roll lines, the 59.9 deg line
    failing: padded to 4) and the kc x omega landscape (5 kc values: padded to 8) split
    over 4 forced host devices equal the one-device run to 1e-10 (relative, per array),
    with the same failed points."""
    env = _env(XLA_FLAGS="--xla_force_host_platform_device_count=4")
    cache = os.environ.get("MOTOVG_CACHE_DIR", "")
    p = subprocess.run([sys.executable, str(HERE / "_forced_devices_worker.py"), cache],
                       env=env, capture_output=True, text=True, timeout=1500)
    assert p.returncode == 0, p.stderr[-3000:]
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    out = json.loads(line[len("RESULT "):])
    print(out)
    assert out["sets_n_devices"] == [1, 4] and out["grid_n_devices"] == [1, 4]
    for part in ("sets", "grid", "landscape"):
        for k, v in out[part].items():
            assert v <= TOL, (part, k, v)
    conv = np.asarray(out["sets_converged"])
    assert conv[:2].all() and not conv[2].any()  # the NaN set fails alone
    g = np.asarray(out["grid_converged"])
    assert g[:2].all() and not g[2].all()  # the 59.9 deg line fails, the others do not


@pytest.mark.full
def test_sweep_json_records_the_device_count(tmp_path):
    """``motovg sweep`` on 2 forced devices: the roll lines go two at a time and
    sweep.json / the stdout summary say so."""
    env = _env(XLA_FLAGS="--xla_force_host_platform_device_count=2")
    p = subprocess.run([sys.executable, "-m", "motovg_jax", "sweep", "--roll", "15", "30",
                        "--speed-min", "66", "--speed-max", "75", "--n", "2", "--out",
                        str(tmp_path), "--json"], env=env, capture_output=True, text=True,
                       timeout=1500)
    assert p.returncode == 0, p.stderr[-3000:]
    assert strict_loads(p.stdout)["n_devices"] == 2
    data = strict_loads((tmp_path / "sweep.json").read_text())
    assert data["n_devices"] == 2 and all(all(r) for r in data["converged"])


def _free_port():
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


@pytest.mark.full
def test_two_processes_reproduce_one_process(tmp_path):
    """Two ``jax.distributed`` CPU processes on localhost (one device each) split the
    parameter-set batch over their devices and gather it: process 0's result equals
    this process's single-device run to 1e-10."""
    from _scale_cases import parameter_batch, result_arrays

    from motovg_jax.analysis import sweep_parameter_sets

    port = _free_port()
    out = tmp_path / "dist.npz"
    env = _env()
    env.pop("XLA_FLAGS", None)
    procs = [subprocess.Popen([sys.executable, str(HERE / "_distributed_worker.py"),
                               str(port), str(i), str(out)], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(2)]
    logs = [p.communicate(timeout=1500) for p in procs]
    for p, (_, err) in zip(procs, logs, strict=True):
        assert p.returncode == 0, err[-3000:]
    got = np.load(out)
    assert int(got["n_devices"]) == 2 and int(got["n_processes"]) == 2
    models, speeds, rolls = parameter_batch()
    ref = result_arrays(sweep_parameter_sets(models, speeds, rolls))
    for k, a in ref.items():
        b = got[k]
        fa = np.isfinite(a) if a.dtype != bool else np.ones(a.shape, bool)
        assert np.array_equal(fa, np.isfinite(b) if b.dtype != bool else fa), k
        if a.dtype == bool:
            assert np.array_equal(a, b), k
        elif fa.any():  # residuals (~1e-12 rounding noise) absolute, the rest relative
            scale = 1.0 if k == "residual" else np.max(np.abs(a[fa]))
            assert np.max(np.abs(a[fa] - b[fa])) <= TOL * scale, k
