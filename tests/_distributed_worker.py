"""One process of the two-process ``jax.distributed`` check (tests/test_scale.py): the
same script runs as process 0 and 1 on localhost, each with one CPU device; both sweep the
same batch of parameter sets (split over the two processes' devices) and process 0 writes
the gathered result.

Usage: python tests/_distributed_worker.py PORT PROCESS_ID OUT.npz [CACHE_DIR]

With CACHE_DIR the persistent compilation cache (and the exported programs beside it) is
on, shared by both processes (docs/scale.md, "Two processes and the persistent cache").
"""

import os
import sys

os.environ["JAX_PLATFORMS"] = "cpu"
os.environ.pop("XLA_FLAGS", None)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)


def main():
    port, pid, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    cache = sys.argv[4] if len(sys.argv) > 4 else ""
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=f"localhost:{port}", num_processes=2,
                               process_id=pid, local_device_ids=[0])
    if cache:
        import motovg_jax as mv

        mv.enable_compilation_cache(cache)
    import numpy as np
    from _scale_cases import parameter_batch, result_arrays

    from motovg_jax.analysis import sweep_parameter_sets

    print(f"process {pid}: initialised, {jax.device_count()} devices", flush=True)
    models, speeds, rolls = parameter_batch()
    res = sweep_parameter_sets(models, speeds, rolls)
    arrays = result_arrays(res)  # gathered to every process
    print(f"process {pid}: swept {res.n_devices} devices", flush=True)
    if pid == 0:
        np.savez(out, n_devices=res.n_devices, n_processes=jax.process_count(), **arrays)
    jax.distributed.shutdown()
    print(f"process {pid}: shut down", flush=True)


if __name__ == "__main__":
    main()
