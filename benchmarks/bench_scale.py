"""Benchmark of the scale-out: throughput of the parameter-set sweep on 1, 2
and 4 devices, as ratios in one process, with the compile time; and the wall time of a
1000-sample uncertainty run.

On a CPU machine the devices are forced host devices
(``--xla_force_host_platform_device_count=4``, set here before JAX starts unless
``XLA_FLAGS`` is already set): one process, the same batch split over ``jax.devices()[:1]``
(the exported single-device program), ``[:2]`` and ``[:4]`` (the partitioned program), so
the ratios share the process, the machine and the hour. The same script runs unchanged on
a GPU machine (``--platform gpu``: the devices it has) and records the device kind.

(The one-device route's overhead against the exported program called directly was measured
once, with private names; its result is in docs/scale.md.)

Usage: python benchmarks/bench_scale.py [--sets 64] [--samples 1000] [--skip-uncertainty]
       [--platform cpu|gpu]
       [--json benchmarks/results/bench_scale.json]
"""

import argparse
import os
import sys
import time

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--sets", type=int, default=64, help="parameter sets in the throughput batch")
ap.add_argument("--samples", type=int, default=1000, help="samples of the uncertainty run")
ap.add_argument("--skip-uncertainty", action="store_true")
ap.add_argument("--platform", default="cpu", choices=("cpu", "gpu"))
ap.add_argument("--devices", type=int, default=4, help="forced CPU devices (CPU only)")
ap.add_argument("--json", default=None)
args = ap.parse_args()
if args.platform == "cpu" and "XLA_FLAGS" not in os.environ:
    os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={args.devices}"
os.environ["JAX_PLATFORMS"] = args.platform

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import report  # noqa: E402

import motovg_jax as mv  # noqa: E402
from motovg_jax.analysis import (  # noqa: E402
    sample_parameters,
    sampled_models,
    sweep_parameter_sets,
    uncertainty,
)
from motovg_jax.models import SELModel  # noqa: E402

SPEEDS = np.array([66.0, 75.0])  # 21 continuation steps: two segment calls per batch
ROLL = [np.deg2rad(15.0)]


def timed_sweep(models, devices, n=2):
    t0 = time.perf_counter()
    r = sweep_parameter_sets(models, SPEEDS, ROLL, devices=devices)
    first = time.perf_counter() - t0
    warm = []
    for _ in range(n):
        t0 = time.perf_counter()
        r = sweep_parameter_sets(models, SPEEDS, ROLL, devices=devices)
        warm.append(time.perf_counter() - t0)
    return first, float(np.median(warm)), r


def main():
    cache = mv.enable_compilation_cache()
    n_cached = len(os.listdir(cache)) if cache else 0
    devs = jax.devices()
    model = SELModel(mv.calibrated_parameters())
    models = sampled_models(model, sample_parameters(model.params, args.sets, seed=0,
                                                     scale=0.2))
    out = {"device_kind": devs[0].device_kind, "platform": devs[0].platform,
           "n_devices_available": len(devs), "cpu_count": os.cpu_count(),
           "XLA_FLAGS": os.environ.get("XLA_FLAGS", ""), "sets": args.sets,
           "speeds_m_s": SPEEDS.tolist(), "jax": jax.__version__,
           # first calls are cold compiles only when the cache started empty
           "compilation_cache_entries_at_start": n_cached, "rows": []}
    counts = [k for k in (1, 2, 4, 8) if k <= len(devs)]
    base = None
    for k in counts:
        first, warm, r = timed_sweep(models, devs[:k])
        row = {"devices": k, "first_call_s": first, "warm_s": warm,
               "compile_and_first_run_s": first - warm,
               "sets_per_s": args.sets / warm,
               "converged_sets": int(np.asarray(r.converged).all(axis=(1, 2)).sum())}
        if base is None:
            base = row
        row["throughput_ratio_vs_1"] = row["sets_per_s"] / base["sets_per_s"]
        out["rows"].append(row)
        print(row, flush=True)
    if not args.skip_uncertainty:
        # once, on the device count with the best measured throughput
        k = max(out["rows"], key=lambda r: r["sets_per_s"])["devices"]
        t0 = time.perf_counter()
        res = uncertainty(model, 75.0, np.deg2rad(15.0), n_samples=args.samples, seed=0,
                          controlled=True, devices=devs[:k], progress=True)
        wall = time.perf_counter() - t0
        res.pop("samples")
        res.pop("bands")
        out["uncertainty"] = {"devices": k, "wall_s": wall, "result": res}
        print(f"uncertainty, {k} device(s): {wall:.1f} s", flush=True)
    report(out, args.json)


if __name__ == "__main__":
    main()
