import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import pytest  # noqa: E402

import motovg_jax as mv  # noqa: E402

# One persistent compilation cache for the whole test run: both xdist workers, the
# in-process CLI calls and the notebook kernels (they inherit the environment) share it, so
# a program that two test files compile (the trim, the tracking line, the simulations) is
# compiled once; `.ci/run` keeps it for the full tier after the fast one. Directory:
# $MOTOVG_TEST_CACHE_DIR, else .jax_test_cache/ in the repository (git-ignored; JAX keys
# entries by the program, so a stale entry is never used, only not hit). MOTOVG_NO_CACHE=1
# turns it off.
if not os.environ.get("MOTOVG_NO_CACHE"):
    _cache = os.environ.setdefault(
        "MOTOVG_TEST_CACHE_DIR",
        os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                     ".jax_test_cache"))
    os.environ["MOTOVG_CACHE_DIR"] = _cache
    mv.enable_compilation_cache(_cache)
    # small programs are cheaper to compile than to write and read back
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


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
