"""The Rosenbrock-W solver ROS34PW2: order, stiff stability,
vmap, argument checks. The SEL-model cross-check against Tsit5 is in test_model.py."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from motovg_jax.analysis import ROS34PW2


def _f(t, y, args):
    """Non-autonomous Van der Pol oscillator with a stiff (-50 1/s) follower state."""
    return jnp.array([y[1], (1 - y[0] ** 2) * y[1] - y[0] + 0.3 * jnp.sin(2 * t),
                      -50.0 * (y[2] - jnp.cos(y[0]))])


Y0 = jnp.array([1.0, 0.5, 0.0])


def _solve(solver, dt0, controller=None, ts=None):
    return diffrax.diffeqsolve(
        diffrax.ODETerm(_f), solver, 0.0, 2.0, dt0, Y0, max_steps=100_000,
        stepsize_controller=controller or diffrax.ConstantStepSize(),
        saveat=diffrax.SaveAt(t1=True) if ts is None else diffrax.SaveAt(ts=ts))


@pytest.fixture(scope="module")
def reference():
    ts = jnp.linspace(0.0, 2.0, 21)
    tight = diffrax.PIDController(rtol=1e-13, atol=1e-13)
    return ts, _solve(diffrax.Tsit5(), 1e-3, tight, ts).ys


@pytest.mark.parametrize("jacobian_every", [1, 10**6])
def test_third_order_convergence(reference, jacobian_every):
    """Fixed steps h = 2/40 ... 2/320: the error falls as h^3, with the exact Jacobian every
    step (Rosenbrock) and with the t = 0 Jacobian for the whole run (the W-method property).
    Measured slopes: 2.97/2.99 (exact), 2.66/2.79 (frozen, approaching 3)."""
    ref = reference[1][-1]
    errs = [float(jnp.max(jnp.abs(_solve(ROS34PW2(jacobian_every), 2.0 / n).ys[-1] - ref)))
            for n in (40, 80, 160, 320)]
    slopes = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert 2.6 < slopes[-1] < 3.4, (errs, slopes)
    assert slopes[-2] > 2.5


def test_adaptive_accuracy_and_dense_output(reference):
    """Adaptive steps with cubic-Hermite dense output at 21 save times: error at the save
    times tracks the tolerance."""
    ts, ref = reference
    for rtol, bound in ((1e-6, 1e-4), (1e-9, 1e-7)):
        ys = _solve(ROS34PW2(), 1e-3, diffrax.PIDController(rtol=rtol, atol=rtol), ts).ys
        assert float(jnp.max(jnp.abs(ys - ref))) < bound


def test_stiff_linear_system_takes_large_steps():
    """y' = A y with eigenvalues -1e4 and -1 +- 2j: Tsit5 is held to h|lambda| < ~3.5
    (>= 1400 steps for 1 s), ROS34PW2 (L-stable) resolves the slow modes in few steps."""
    A = jnp.array([[-1e4, 0.0, 0.0], [0.0, -1.0, 2.0], [0.0, -2.0, -1.0]])
    exact = jax.scipy.linalg.expm(A) @ jnp.ones(3)

    def run(solver):
        return diffrax.diffeqsolve(diffrax.ODETerm(lambda t, y, a: A @ y), solver, 0.0, 1.0,
                                   1e-4, jnp.ones(3), max_steps=100_000,
                                   stepsize_controller=diffrax.PIDController(rtol=1e-6,
                                                                             atol=1e-9))
    ros, tsit = run(ROS34PW2(jacobian_every=1000)), run(diffrax.Tsit5())
    assert float(jnp.max(jnp.abs(ros.ys[-1] - exact))) < 1e-5
    assert int(tsit.stats["num_steps"]) > 1400
    assert int(ros.stats["num_steps"]) < int(tsit.stats["num_steps"]) / 5, (
        int(ros.stats["num_steps"]), int(tsit.stats["num_steps"]))


@pytest.mark.timeout(300)
def test_vmap_of_solves():
    """A batch of solves (different initial states) equals the solves one at a time; runs
    under a timeout (the batched LAPACK kernels deadlocked under vmap on this jaxlib)."""
    starts = jnp.stack([Y0, 2 * Y0, -Y0, Y0 + 0.1])

    def one(y0):
        return diffrax.diffeqsolve(diffrax.ODETerm(_f), ROS34PW2(), 0.0, 2.0, 1e-3, y0,
                                   stepsize_controller=diffrax.PIDController(rtol=1e-8,
                                                                             atol=1e-8)).ys[-1]
    batch = jax.jit(jax.vmap(one))(starts)
    single = jax.jit(one)(starts[2])
    assert np.allclose(batch[2], single, rtol=1e-6, atol=1e-8)


def test_argument_errors():
    with pytest.raises(ValueError, match="jacobian_every"):
        _solve(ROS34PW2(jacobian_every=0), 0.1)
    with pytest.raises(ValueError, match="1-D state"):
        diffrax.diffeqsolve(diffrax.ODETerm(lambda t, y, a: -y), ROS34PW2(), 0.0, 1.0, 0.1,
                            jnp.ones((2, 2)))


def test_gradients_through_the_solver():
    """d y(2)/d k of the follower state's rate k (fixed steps: the discrete solution
    is smooth in k) in forward mode (jacfwd, ForwardMode adjoint) and reverse mode (grad,
    checkpointed adjoint) against central differences."""

    def g(t, y, k):
        return jnp.array([y[1], (1 - y[0] ** 2) * y[1] - y[0] + 0.5 * y[2],
                          -k * (y[2] - jnp.cos(y[0]))])

    def final(k, adjoint):
        adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
        return diffrax.diffeqsolve(diffrax.ODETerm(g), ROS34PW2(jacobian_every=3), 0.0, 2.0,
                                   0.02, Y0, args=k, adjoint=adjoint,
                                   stepsize_controller=diffrax.ConstantStepSize()).ys[-1]

    k0, eps = 20.0, 1e-4
    fd = (final(k0 + eps, None) - final(k0 - eps, None)) / (2 * eps)
    fwd = jax.jacfwd(lambda k: final(k, diffrax.ForwardMode()))(jnp.array(k0))
    rev = jax.grad(lambda k: final(k, None)[2])(jnp.array(k0))
    assert np.all(np.abs(fd) > 5e-4), fd  # every component depends on k (~8e-4)
    assert np.allclose(fwd, fd, rtol=1e-6, atol=1e-12), (fwd, fd)
    assert abs(float(rev) - float(fd[2])) < 1e-6 * abs(float(fd[2]))
