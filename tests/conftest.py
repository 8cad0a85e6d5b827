import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import pytest  # noqa: E402

import motovg_jax as mv  # noqa: E402

# One persistent compilation cache for the test process, the in-process CLI calls and the
# notebook kernels (which inherit the environment), so a program compiled by one of them
# (e.g. the 69-speed sweep line) is loaded, not recompiled, by the others.
if "MOTOVG_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["MOTOVG_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), "motovg_test_xla")
mv.enable_compilation_cache()


@pytest.fixture(scope="session")
def params():
    return mv.default_parameters()


@pytest.fixture(scope="session")
def lp(params):
    return mv.LinkagePoints.from_params(params)


@pytest.fixture(scope="session")
def comp():
    return mv.CompensatorParams()
