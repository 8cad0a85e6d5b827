"""Shared by the benchmark scripts: warm timing and the JSON report."""

import time

import jax
import numpy as np


def timed(f, *a, n=3):
    """(first call s, median of ``n`` warm calls s) of ``f(*a)``."""
    t0 = time.perf_counter()
    jax.block_until_ready(f(*a))
    first = time.perf_counter() - t0
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        jax.block_until_ready(f(*a))
        ts.append(time.perf_counter() - t0)
    return first, float(np.median(ts))


def report(res, path=None):
    """Print ``res`` as JSON and write it to ``path`` when given."""
    from motovg_jax.app.io import dumps, write_json

    print(dumps(res, indent=1))  # strict JSON, written atomically
    if path:
        write_json(path, res, indent=1)
