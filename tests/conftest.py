import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import pytest  # noqa: E402

import motovg_jax as mv  # noqa: E402

# No persistent compilation cache in the tests (also not for the in-process CLI calls and
# the notebook kernels, which inherit the environment): two full runs crashed inside
# jaxlib 0.10.2's CPU compiler (abort / segfault in backend_compile_and_load, via
# _compile_and_write_cache) late in the process with the cache on; docs/roadmap.md.
os.environ["MOTOVG_NO_CACHE"] = "1"


@pytest.fixture(scope="session")
def params():
    return mv.default_parameters()


@pytest.fixture(scope="session")
def lp(params):
    return mv.LinkagePoints.from_params(params)


@pytest.fixture(scope="session")
def comp():
    return mv.CompensatorParams()


@pytest.fixture
def slot():
    """Run one test under the machine-wide compile lock (``helpers.heavy_compile_slot``):
    for the tests that compile the largest programs. Yields the seconds waited."""
    from helpers import heavy_compile_slot

    with heavy_compile_slot() as waited:
        yield waited
