"""The forced transient's smooth metrics (analysis.window_decay_rate, time_near_limit) on
synthetic signals with known answers, against the step-counting and extrema-fitting
metrics they smooth (analysis.actuator_metrics, decay_time), and their derivatives
against central differences."""

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from motovg_jax.analysis import actuator_metrics, decay_time, time_near_limit, window_decay_rate

T = np.linspace(0.0, 2.5, 5001)
CENTRES, WIDTH = (0.9, 1.8), 0.15


def _damped(sigma, omega, phase, t=T):
    return 0.3 * jnp.exp(-sigma * t) * jnp.sin(omega * t + phase)


@pytest.mark.parametrize("sigma", [0.4, 0.85, 1.6])
@pytest.mark.parametrize("omega", [20.0, 27.5, 34.0])
def test_window_decay_rate_of_a_damped_sinusoid(sigma, omega):
    """sigma recovered to 1e-6 1/s at any phase and frequency of the weave band; its half
    time agrees with decay_time's extrema fit to 0.5 %."""
    for phase in (0.0, 1.1, 2.7):
        x = _damped(sigma, omega, phase)
        est = float(window_decay_rate(T, x, CENTRES, WIDTH, 0.0))
        assert abs(est - sigma) < 1e-6, (sigma, omega, phase, est)
    d = decay_time(T, np.asarray(x), 0.6, x_ref=0.0)
    assert abs(np.log(2) / est / d["half_time_s"] - 1) < 5e-3


def test_window_decay_rate_of_two_modes_lies_between_their_rates():
    x = _damped(0.5, 27.0, 0.3) + 0.5 * _damped(2.0, 45.0, 1.0)
    est = float(window_decay_rate(T, x, CENTRES, WIDTH, 0.0))
    assert 0.5 < est < 2.0


def test_window_decay_rate_offset_and_errors():
    x = 0.07 + _damped(0.9, 27.5, 0.4)
    assert abs(float(window_decay_rate(T, x, CENTRES, WIDTH, 0.07)) - 0.9) < 1e-6
    with pytest.raises(ValueError, match="centres_s"):
        window_decay_rate(T, x, (0.2, 1.8), WIDTH, 0.0)  # first window starts before 0
    with pytest.raises(ValueError, match="centres_s"):
        window_decay_rate(T, x, (1.8, 0.9), WIDTH, 0.0)


def test_window_decay_rate_gradient_against_central_differences():
    """d(estimate)/d(sigma, omega, phase) of the synthetic signal by autodiff against
    central differences: 1, 0, 0 to 1e-6."""
    def f(p):
        return window_decay_rate(T, _damped(p[0], p[1], p[2]), CENTRES, WIDTH, 0.0)

    p0 = jnp.array([0.85, 27.5, 0.7])
    g = np.asarray(jax.grad(f)(p0))
    h = 1e-5
    fd = np.array([(float(f(p0.at[k].add(h))) - float(f(p0.at[k].add(-h)))) / (2 * h)
                   for k in range(3)])
    np.testing.assert_allclose(g, fd, atol=1e-6)
    np.testing.assert_allclose(g, [1.0, 0.0, 0.0], atol=1e-5)


@pytest.mark.parametrize("amp", [1.2, 2.0, 4.0])
def test_time_near_limit_counts_what_actuator_metrics_counts(amp):
    """A sinusoid of amp x the limit clipped at the limit: the smooth count within 2 ms of
    the step count and of the exact time (the fraction of each period where
    |amp sin| >= 0.99)."""
    L = 0.025
    t = np.linspace(0.0, 2.0, 20001)
    x = np.clip(amp * L * np.sin(2 * np.pi * 3.0 * t), -L, L)
    run = {"t_s": t, "da_m": x, "va_m_s": 0 * t, "actuator_force_N": 0 * t,
           "actuator_power_W": 0 * t}
    comp = SimpleNamespace(da_min_m=-L, da_max_m=L, va_min_m_s=-1.15, va_max_m_s=1.15)
    step = actuator_metrics(run, comp)["time_at_da_limit_s"]
    smooth = float(time_near_limit(t, x, L))
    exact = 2.0 * (1.0 - 2.0 * np.arcsin(0.99 / amp) / np.pi)
    assert abs(smooth - step) < 2e-3 and abs(smooth - exact) < 2e-3, (smooth, step, exact)
    # differentiable in the samples: d/d(amp) by autodiff against central differences
    f = lambda a: time_near_limit(  # noqa: E731
        t, L * jnp.tanh(a * jnp.sin(2 * jnp.pi * 3.0 * t)), L)
    h = 1e-4
    fd = (float(f(amp + h)) - float(f(amp - h))) / (2 * h)
    assert abs(float(jax.grad(f)(amp)) - fd) < 1e-4 * max(1.0, abs(fd))
