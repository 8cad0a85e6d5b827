import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import pytest  # noqa: E402

import motovg_jax as mv  # noqa: E402


@pytest.fixture(scope="session")
def params():
    return mv.default_parameters()


@pytest.fixture(scope="session")
def lp(params):
    return mv.LinkagePoints.from_params(params)


@pytest.fixture(scope="session")
def comp():
    return mv.CompensatorParams()
