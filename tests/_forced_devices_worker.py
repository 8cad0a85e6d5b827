"""Run by tests/test_scale.py under ``XLA_FLAGS=--xla_force_host_platform_device_count=4``
(the flag must be set before JAX starts): every case of ``_scale_cases`` split over the
four devices, saved to OUT.npz, and ``motovg sweep`` on two roll lines into SWEEP_DIR.

Usage: python tests/_forced_devices_worker.py OUT.npz SWEEP_DIR [CACHE_DIR]
"""

import os
import sys

os.environ["JAX_PLATFORMS"] = "cpu"

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402
from _scale_cases import run_all  # noqa: E402


def main():
    import motovg_jax as mv
    from motovg_jax.app.cli import main as cli

    if len(sys.argv) > 3 and sys.argv[3]:
        mv.enable_compilation_cache(sys.argv[3])
    assert len(jax.devices()) == 4, jax.devices()
    out = run_all(jax.devices())
    np.savez(sys.argv[1], **{k.replace("/", "__"): v for k, v in out.items()})
    rc = cli(["sweep", "--roll", "15", "30", "--speed-min", "66", "--speed-max", "75", "--n",
              "2", "--out", sys.argv[2], "--json"])
    sys.exit(rc)


if __name__ == "__main__":
    main()
