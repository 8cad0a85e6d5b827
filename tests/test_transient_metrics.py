"""The forced transient's smooth metrics (analysis.window_decay_rate, time_near_limit) on
synthetic signals with known answers, against the step-counting and extrema-fitting
metrics they smooth (analysis.actuator_metrics, decay_time), and their derivatives
against central differences."""

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from motovg_jax.analysis import (
    actuator_metrics,
    decay_time,
    time_near_limit,
    weave_band_decay_rate,
    window_decay_rate,
)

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


# ------------------------------------------------- the weave band's envelope
T5 = np.linspace(0.0, 5.0, 10001)


def test_weave_band_decay_rate_of_a_damped_sinusoid():
    """A damped sinusoid at omega: sigma to 2e-4 1/s at any phase (the cut's sidelobe)."""
    for sigma, omega in ((0.5, 22.0), (1.2, 27.5), (2.3, 33.0)):
        for phase in (0.0, 1.3, 2.9):
            x = _damped(sigma, omega, phase, T5)
            est = float(weave_band_decay_rate(T5, x, omega))
            assert abs(est - sigma) < 2e-4, (sigma, omega, phase, est)


def test_weave_band_decay_rate_ignores_other_modes():
    """The weave (sigma 1.0 at 27 rad/s) with a slow mode three times its size (0.3 1/s at
    3 rad/s), a wobble (2 1/s at 48 rad/s) and an offset: the weave's sigma to 5e-3, where
    the energy windows read the mixture."""
    x = (0.04 + _damped(1.0, 27.0, 0.4, T5) + 3.0 * _damped(0.3, 3.0, 1.0, T5)
         + _damped(2.0, 48.0, 2.0, T5))
    est = float(weave_band_decay_rate(T5, x, 27.0, x_ref=0.04))
    assert abs(est - 1.0) < 5e-3, est
    mixed = float(window_decay_rate(T5, x, (1.65, 2.65), 0.25, 0.04))
    assert abs(mixed - 1.0) > 0.3  # the energy is the slow mode's


def test_weave_band_decay_rate_gradients_and_errors():
    def f(p):
        return weave_band_decay_rate(T5, _damped(p[0], p[1], p[2], T5), p[3])

    p0 = jnp.array([1.1, 27.5, 0.7, 27.5])
    g = np.asarray(jax.grad(f)(p0))
    h = 1e-5
    fd = np.array([(float(f(p0.at[k].add(h))) - float(f(p0.at[k].add(-h)))) / (2 * h)
                   for k in range(4)])
    np.testing.assert_allclose(g, fd, atol=1e-6)
    assert abs(g[0] - 1.0) < 1e-3
    with pytest.raises(ValueError, match="centres_s"):
        weave_band_decay_rate(T5, T5, 27.0, centres_s=(0.5, 2.0))
    with pytest.raises(ValueError, match="centres_s"):
        weave_band_decay_rate(T, T, 27.0)  # a 2.5 s run: the second window does not fit
