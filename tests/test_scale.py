"""Scale-out: batches split over several devices and processes give the
one-device numbers.

The references are computed here, on this process's one device (the exported programs the
other tests compile: a single-roll line, two parameter sets). The four-device run is a
subprocess with ``XLA_FLAGS=--xla_force_host_platform_device_count=4`` (the flag must be
set before JAX starts); the two-process run starts two ``jax.distributed`` processes on
localhost with one CPU device each. Full tier: each subprocess compiles the partitioned
segment program for its layout (1-3 min on 2 cores)."""

import os
import socket
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest
from _scale_cases import compare, parameter_batch, result_arrays, run_all
from helpers import strict_loads

HERE = Path(__file__).resolve().parent
TOL = 1e-10  # relative per array, absolute for the residuals (docs/scale.md)


def _env(**extra):
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env.update(extra)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    env["JAX_PLATFORMS"] = "cpu"
    return env


@pytest.fixture(scope="module")
def reference():
    return run_all(jax.devices()[:1])


@pytest.mark.full
def test_four_forced_devices_equal_one_device(reference, tmp_path):
    """Parameter sets (nominal and an all-NaN set: padded to 4), the root loci of three
    roll lines (15, 30 and 59.9 deg, whose trims fail: one call padded to 4 lines) and the
    kc x omega landscape (5 kc values: padded to 8) split over 4 forced host devices equal
    the one-device run to 1e-10, with the same failed points; ``motovg sweep`` records the
    4 devices in sweep.json and on stdout."""
    sweep = tmp_path / "sweep"
    p = subprocess.run([sys.executable, str(HERE / "_forced_devices_worker.py"),
                        str(tmp_path / "four.npz"), str(sweep),
                        os.environ.get("MOTOVG_CACHE_DIR", "")],
                       env=_env(XLA_FLAGS="--xla_force_host_platform_device_count=4"),
                       capture_output=True, text=True, timeout=1500)
    assert p.returncode == 0, p.stderr[-3000:]
    four = {k.replace("__", "/"): v for k, v in np.load(tmp_path / "four.npz").items()}
    diffs = compare(reference, four, TOL)
    print({k: f"{v:.2e}" for k, v in diffs.items()})
    assert max(diffs.values()) <= TOL, {k: v for k, v in diffs.items() if v > TOL}
    assert int(reference["sets/n_devices"]) == 1 and int(four["sets/n_devices"]) == 4
    assert int(four["grid/n_devices"]) == 4
    conv = four["sets/converged"]
    assert conv[0].all() and not conv[1].any()  # the NaN set fails alone
    assert four["grid0/converged"].all() and four["grid1/converged"].all()
    assert not four["grid2/converged"].all()  # the 59.9 deg line fails
    assert strict_loads(p.stdout)["n_devices"] == 4
    data = strict_loads((sweep / "sweep.json").read_text())
    assert data["n_devices"] == 4 and all(all(r) for r in data["converged"])


def _free_port():
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _two_processes(out, cache=""):
    port = _free_port()
    extra = [cache] if cache else []
    env = _env()
    env.pop("MOTOVG_NO_CACHE", None)
    procs = [subprocess.Popen([sys.executable, "-u", str(HERE / "_distributed_worker.py"),
                               str(port), str(i), str(out), *extra], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(2)]
    try:
        logs = [p.communicate(timeout=1500) for p in procs]
    finally:
        for p in procs:
            p.kill()
    for i, (p, (so, err)) in enumerate(zip(procs, logs, strict=True)):
        assert p.returncode == 0, f"process {i} (cache {cache or 'off'}): {so}\n{err[-3000:]}"
    return dict(np.load(out))


@pytest.mark.full
@pytest.mark.timeout(3000)
def test_two_processes_reproduce_one_process(tmp_path):
    """Two ``jax.distributed`` CPU processes on localhost (one device each) split the
    parameter-set batch over their devices and gather it: process 0's result equals
    this process's single-device run to 1e-10, with the persistent cache on and shared
    by both processes, first empty and then filled by that first run."""
    from motovg_jax.analysis import sweep_parameter_sets

    cache = tmp_path / "cache"
    runs = [_two_processes(tmp_path / f"dist{i}.npz", str(cache)) for i in range(2)]
    assert any(cache.iterdir())  # the first run filled the cache, the second used it
    for k in runs[0]:
        np.testing.assert_array_equal(runs[0][k], runs[1][k])  # NaNs compare equal
    got = runs[1]
    assert int(got["n_devices"]) == 2 and int(got["n_processes"]) == 2
    models, speeds, rolls = parameter_batch()
    ref = result_arrays(sweep_parameter_sets(models, speeds, rolls))
    diffs = compare(ref, got, TOL)
    print({k: f"{v:.2e}" for k, v in diffs.items()})
    assert max(diffs.values()) <= TOL, diffs
    assert got["converged"][0].all() and not got["converged"][1].any()
