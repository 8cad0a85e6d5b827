"""Shared by the benchmark scripts: warm timing and the JSON report."""

import json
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
    print(json.dumps(res, indent=1))
    if path:
        with open(path, "w") as fh:
            json.dump(res, fh, indent=1)
