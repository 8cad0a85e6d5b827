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
    return mv.geometry.LinkagePoints.from_params(params)


@pytest.fixture(scope="session")
def comp():
    return mv.CompensatorParams()


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Scheduling under ``--dist loadgroup`` (pyproject.toml): every test without an
    ``xdist_group`` mark is grouped by its file, so each file's module fixtures (trims,
    models) are built on one worker, as ``--dist loadfile`` would. The long tier's largest
    programs carry ``xdist_group("compile_heavy")`` (the design tests' runner, the
    forced-run gradient, notebook 03): they run on one worker, in collection order, so
    they never compile at the same time and notebook 03 finds the design programs in the
    shared cache after the design tests; the other worker runs everything else meanwhile.
    This replaced a machine-wide file lock. The group is the longest chain of the tier, so
    its tests are moved to the front (in their order): its worker starts on it at once."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))

    def heavy(item):
        return any(m.args[:1] == ("compile_heavy",) for m in item.iter_markers("xdist_group"))

    items[:] = [i for i in items if heavy(i)] + [i for i in items if not heavy(i)]
