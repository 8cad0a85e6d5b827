"""The variable-order BDF integrator: step-for-step agreement with
scipy's BDF, accuracy against an exact solution, stiff steps, forward-mode derivatives,
vmap and the failure messages. The SEL-model cross-check against Tsit5 is in
test_model.py."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from motovg_jax.analysis import MAX_STEPS, SUCCESS, bdf_solve


def _robertson(t, y, args):
    return jnp.stack([-0.04 * y[0] + 1e4 * y[1] * y[2],
                      0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] ** 2, 3e7 * y[1] ** 2])


def _vdp(t, y, mu):
    """Forced Van der Pol oscillator (non-autonomous)."""
    return jnp.stack([y[1], mu * (1 - y[0] ** 2) * y[1] - y[0] + 0.3 * jnp.sin(2 * t)])


@pytest.mark.parametrize("jacobian", ["fd", "ad"])
@pytest.mark.parametrize("case", ["robertson", "vdp"])
def test_matches_scipy_bdf_step_for_step(case, jacobian):
    """Same algorithm as scipy.integrate.BDF: the same number of evaluations, Jacobians and
    matrix factorisations, and the same solution to round-off."""
    f, y0, t1, args, rtol, atol = {
        "robertson": (_robertson, [1.0, 0.0, 0.0], 40.0, None, 1e-6, 1e-10),
        "vdp": (_vdp, [2.0, 0.0], 20.0, 5.0, 1e-8, 1e-10)}[case]
    ts = np.linspace(0.0, t1, 41)
    ys, st = jax.jit(lambda y: bdf_solve(f, 0.0, t1, y, args, ts, rtol=rtol, atol=atol,
                                         jacobian=jacobian))(jnp.array(y0))
    ref = solve_ivp(lambda t, y: np.asarray(f(t, jnp.asarray(y), args)), (0.0, t1), y0,
                    method="BDF", rtol=rtol, atol=atol, t_eval=ts,
                    jac=lambda t, y: np.asarray(jax.jacfwd(lambda z: f(t, z, args))(
                        jnp.asarray(y))))
    assert int(st.status) == SUCCESS
    assert (int(st.nfev), int(st.njev), int(st.nlu)) == (ref.nfev, ref.njev, ref.nlu)
    scale = np.abs(ref.y).max(axis=1)
    assert np.max(np.abs(np.asarray(ys) - ref.y.T) / scale) < 1e-8


def test_accuracy_follows_the_tolerance():
    """Harmonic oscillator (exact solution): the global error falls with rtol and stays
    within a small multiple of it; the orders climb to 5 on this smooth problem."""
    w = 3.0

    def f(t, y, a):
        return jnp.stack([y[1], -w * w * y[0]])

    ts = jnp.linspace(0.0, 4.0, 81)
    exact = np.stack([np.cos(w * ts), -w * np.sin(w * ts)], axis=1)
    errs, steps = [], []
    for rtol in (1e-4, 1e-6, 1e-8):
        ys, st = bdf_solve(f, 0.0, 4.0, jnp.array([1.0, 0.0]), None, ts, rtol=rtol,
                           atol=rtol * 1e-2)
        errs.append(float(np.abs(np.asarray(ys) - exact).max()))
        steps.append(int(st.num_accepted))
    assert errs[0] > 10 * errs[1] > 100 * errs[2], errs
    assert all(e < 500 * r for e, r in zip(errs, (1e-4, 1e-6, 1e-8))), errs
    # order 5 at 1e-8: 100x tighter costs far less than the 100x steps of order 1
    assert steps[2] < 4 * steps[1], steps


def test_stiff_linear_system_takes_large_steps():
    """Poles at -1e4 and -1 1/s: the step follows the slow mode (an explicit method would
    need > 1e4 steps for 10 s)."""
    A = jnp.array([[-1e4, 0.0], [1.0, -1.0]])
    ts = jnp.linspace(0.0, 10.0, 11)
    ys, st = bdf_solve(lambda t, y, a: A @ y, 0.0, 10.0, jnp.array([1.0, 1.0]), None, ts,
                       rtol=1e-6, atol=1e-10)
    exact = np.stack([np.exp(-1e4 * ts), np.exp(-ts) * (1 + 1 / (1e4 - 1))
                      - np.exp(-1e4 * ts) / (1e4 - 1)], axis=1)
    assert int(st.num_steps) < 400, int(st.num_steps)
    assert np.abs(np.asarray(ys) - exact).max() < 2e-5


def test_forward_mode_derivative_matches_central_differences():
    """d y(T)/d mu by jax.jvp through the loop (step sequence held fixed) against central
    differences of whole solves."""
    ts = jnp.array([0.0, 3.0])

    def final(mu):
        return bdf_solve(_vdp, 0.0, 3.0, jnp.array([2.0, 0.0]), mu, ts, rtol=1e-10,
                         atol=1e-12)[0][-1]

    mu, h = 2.0, 1e-4
    _, tangent = jax.jvp(final, (jnp.array(mu),), (jnp.array(1.0),))
    fd = (final(mu + h) - final(mu - h)) / (2 * h)
    assert np.allclose(np.asarray(tangent), np.asarray(fd), rtol=1e-5, atol=1e-7), (
        tangent, fd)


def test_vmap_matches_single_solves():
    ts = jnp.linspace(0.0, 5.0, 11)

    def run(mu):
        return bdf_solve(_vdp, 0.0, 5.0, jnp.array([2.0, 0.0]), mu, ts, rtol=1e-7,
                         atol=1e-9)

    mus = jnp.array([0.5, 2.0, 8.0])
    batch, st = jax.jit(jax.vmap(run))(mus)
    for i, mu in enumerate(mus):
        single, st1 = run(mu)
        assert np.allclose(batch[i], single, rtol=1e-10, atol=1e-12)
        assert int(st.num_steps[i]) == int(st1.num_steps)


def test_failures_and_argument_errors():
    ts = jnp.linspace(0.0, 40.0, 5)
    y0 = jnp.array([1.0, 0.0, 0.0])
    with pytest.raises(Exception, match="maximum number of steps"):
        jax.block_until_ready(bdf_solve(_robertson, 0.0, 40.0, y0, None, ts, max_steps=5)[0])
    ys, st = bdf_solve(_robertson, 0.0, 40.0, y0, None, ts, max_steps=5, throw=False)
    assert int(st.status) == MAX_STEPS and int(st.num_steps) == 5
    assert np.all(np.isfinite(np.asarray(ys)))
    with pytest.raises(ValueError, match="jacobian"):
        bdf_solve(_robertson, 0.0, 1.0, y0, None, ts, jacobian="exact")
    with pytest.raises(ValueError, match="y0"):
        bdf_solve(_robertson, 0.0, 1.0, y0[None, :], None, ts)
    with pytest.raises(ValueError, match="max_steps"):
        bdf_solve(_robertson, 0.0, 1.0, y0, None, ts, max_steps=0)
    with pytest.raises(ValueError, match="t1"):
        bdf_solve(_robertson, 1.0, 0.5, y0, None, ts)
    with pytest.raises(ValueError, match="ts"):
        bdf_solve(_robertson, 0.0, 1.0, y0, None, ts)


def test_reverse_mode_is_refused_with_jax_message():
    """The documented limit: jax.grad cannot pass the while_loop (forward mode works)."""
    def final(a):
        return bdf_solve(lambda t, y, k: -k * y, 0.0, 1.0, jnp.ones(2), a,
                         jnp.array([0.0, 1.0]))[0][-1, 0]

    with pytest.raises(ValueError, match="Reverse-mode differentiation"):
        jax.grad(final)(1.0)
    assert np.isclose(float(jax.jacfwd(final)(1.0)), -np.exp(-1.0), rtol=1e-4)
