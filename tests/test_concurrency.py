"""Concurrent use of one cache folder: four ``motovg`` processes started together on an
empty persistent cache (compilation cache and exported programs) all succeed, and give
the numbers that the same commands give one at a time afterwards (on the cache the
concurrent run filled), bit for bit (docs/scale.md, "Concurrent processes")."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.full, pytest.mark.timeout(3600)]

COMMANDS = {
    "modes": ["modes", "--speed", "75", "--roll", "15", "--controlled", "--json"],
    "sweep": ["sweep", "--roll", "15", "--n", "12", "--json", "--out", "{out}"],
    "force": ["force", "--speed", "75", "--roll", "15", "--duration", "2", "--json",
              "--out", "{out}"],
    "nyquist": ["nyquist", "--speed", "75", "--roll", "15", "--json", "--out", "{out}"],
}


def _env(cache):
    env = {k: v for k, v in os.environ.items()
           if k not in ("MOTOVG_NO_CACHE", "MOTOVG_NO_EXPORT", "PYTEST_XDIST_WORKER")}
    env.update(MOTOVG_CACHE_DIR=str(cache), JAX_PLATFORMS="cpu")
    return env


def _start(name, root, cache):
    out = root / name
    argv = [a.replace("{out}", str(out)) for a in COMMANDS[name]]
    return subprocess.Popen([sys.executable, "-m", "motovg_jax", *argv], env=_env(cache),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _files(root, name):
    """The data files a command wrote (not its figures), by name: their bytes."""
    d = root / name
    if not d.exists():
        return {}
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())
            if p.suffix in (".json", ".csv", ".npz")}


def test_four_processes_on_one_empty_cache(tmp_path):
    cache, root = tmp_path / "cache", tmp_path / "runs"
    t0 = time.perf_counter()
    procs = {n: _start(n, root, cache) for n in COMMANDS}
    together = {n: p.communicate(timeout=3000) for n, p in procs.items()}
    wall_together = time.perf_counter() - t0
    for n, p in procs.items():
        assert p.returncode == 0, f"{n} (together): {together[n][1][-3000:]}"
    first = {n: (together[n][0], _files(root, n)) for n in COMMANDS}
    assert (cache / "motovg_exported").is_dir() and any((cache / "motovg_exported").iterdir())
    t0 = time.perf_counter()
    for n in COMMANDS:  # one at a time, on the cache the four filled
        p = _start(n, root, cache)
        so, err = p.communicate(timeout=3000)
        assert p.returncode == 0, f"{n} (alone): {err[-3000:]}"
        assert so == first[n][0], f"{n}: stdout differs between together and alone"
        assert _files(root, n) == first[n][1], f"{n}: files differ"
    wall_alone = time.perf_counter() - t0
    print(f"4 processes together on an empty cache: {wall_together:.1f} s; "
          f"then one at a time on it: {wall_alone:.1f} s")
    assert Path(cache).stat().st_mode & 0o777 == 0o700
