import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, rel_err
from hypothesis import given, settings
from hypothesis import strategies as st

import motovg_jax as mv
from motovg_jax.analysis import frequency_response, simulate_compensator
from motovg_jax.control import (
    compensator_equilibrium,
    linear_compensator_ss,
    linearise_compensator,
    smooth_saturation,
    smooth_saturation_eq9,
)

OMEGAS = jnp.array([0.5, 3.0, 10.0, 27.5, 47.9, 200.0])


def test_k_of_s_values(comp):
    k = mv.control.compensator_frequency_response(comp, 27.5)
    assert abs(20 * np.log10(abs(complex(k))) - (-14.278)) < 1e-3
    assert abs(np.mod(np.angle(complex(k), deg=True), 360) - 112.736) < 1e-3
    # closed form at omega_n: kc / (2 zeta omega_n), real
    kn = complex(mv.control.compensator_frequency_response(comp, 10.0))
    assert abs(kn - (-5.0 / 10.0)) < 1e-15


def test_linear_realisation_equals_eq8(comp):
    g = frequency_response(*linear_compensator_ss(comp), OMEGAS)[:, 0, 0]
    k = mv.control.compensator_frequency_response(comp, OMEGAS)
    assert float(jnp.max(jnp.abs(g / k - 1))) < 1e-12


def test_full_block_small_signal_equals_k_when_limits_are_far(comp):
    """Inside the limits the anti-windup block is K(s): with the limits far away (so that the
    smooth saturation's slope is 1 to machine precision) the jacfwd linearisation of the
    complete block reproduces K(j omega) to 1e-9."""
    wide = mv.CompensatorParams(da_min_m=-10.0, da_max_m=10.0, va_min_m_s=-1e3, va_max_m_s=1e3)
    for r0 in (0.0, 0.3):
        g = frequency_response(*linearise_compensator(wide, r0), OMEGAS)[:, 0, 0]
        k = mv.control.compensator_frequency_response(wide, OMEGAS)
        assert float(jnp.max(jnp.abs(g / k - 1))) < 1e-9


def test_full_block_small_signal_at_paper_limits_is_explained(comp):
    """With the paper's limits (da0 = 15 mm is 10 mm from +25 mm, sc = 5000 1/m) eq (9) has
    slope sigma_d = 1 - 1.7e-6 at da0, which the back-calculation gain kd = 1e4 turns into a
    pole at -0.017 1/s: the block then deviates from K(j omega) by up to ~2.4e-3 (relative).
    Check the jacfwd linearisation against the analytic one built from the slopes."""
    y = compensator_equilibrium(comp, 0.0)
    A, B, C, D = linearise_compensator(comp, 0.0, y)
    sd = jax.grad(lambda x: smooth_saturation(x, comp.da_min_m, comp.da_max_m,
                                              comp.sc_d_per_m))(y[1])
    va_t = y[0]
    sv = jax.grad(lambda x: smooth_saturation(x, comp.va_min_m_s, comp.va_max_m_s,
                                              comp.sc_v_s_per_m))(va_t)
    tz, w2, kd, kv, kc = 2 * comp.zeta * comp.omega_rad_s, comp.omega_rad_s**2, comp.kd_per_s, \
        comp.kv_per_s, comp.kc
    a11 = -tz * sv - kv * (1 - sv)
    A_ref = jnp.array([[a11, -w2 * sd], [sv, -kd * (1 - sd)]])
    B_ref = jnp.array([[a11 * kc], [sv * kc]])
    C_ref = jnp.array([[0.0, sd]])
    assert np.allclose(A, A_ref, rtol=1e-10, atol=1e-10)  # 1 - sigma_d cancels to ~1e-12
    assert np.allclose(B, B_ref, rtol=1e-12)
    assert np.allclose(C, C_ref, rtol=1e-12) and float(D[0, 0]) == 0.0
    assert abs(1 - float(sd) - 1.7e-6) < 0.1e-6
    dev = jnp.abs(frequency_response(A, B, C, D, OMEGAS)[:, 0, 0]
                  / mv.control.compensator_frequency_response(comp, OMEGAS) - 1)
    assert 1e-5 < float(jnp.max(dev)) < 3e-3


def test_equilibrium(comp):
    for r0 in (0.0, 0.25, -0.4):
        y = compensator_equilibrium(comp, r0)
        assert float(jnp.max(jnp.abs(mv.control.compensator_vector_field(comp, y, r0)))) < 1e-12
        out = mv.control.compensator_outputs(comp, y, r0)
        assert abs(float(out.da_m) - 0.015) < 2e-5  # microns off da0 (saturation defect)


def test_equilibrium_at_the_top_of_the_omega_range():
    """At omega = 1e4 rad/s (the CLI's bound) dw/dt's terms are ~omega^2 da ~ 1e6, so an
    absolute residual of 1e-10 is below their rounding: the equilibrium is still found,
    with the balance measured as a displacement (dw/dt / omega^2)."""
    from motovg_jax.control import CompensatorParams

    p = CompensatorParams(kc=30.8, zeta=3.5, omega_rad_s=9996.0, da0_m=-0.0193)
    y = compensator_equilibrium(p, 0.0)
    f = mv.control.compensator_vector_field(p, y, 0.0)
    assert float(jnp.abs(f[0])) / 9996.0**2 < 1e-10 and float(jnp.abs(f[1])) < 1e-10
    assert abs(float(mv.control.compensator_outputs(p, y, 0.0).da_m) + 0.0193) < 2e-5


def test_saturation_equals_eq9():
    x = jnp.linspace(-1.0, 1.0, 20001)
    for lo, hi, sc in ((-0.025, 0.025, 5000.0), (-1.15, 1.15, 5000.0), (-0.01, 0.03, 300.0)):
        a = smooth_saturation(x, lo, hi, sc)
        b = smooth_saturation_eq9(x, lo, hi, sc)
        assert float(jnp.max(jnp.abs(a - b))) < 1e-15


@settings(max_examples=300, deadline=None)
@given(
    x=st.floats(-1e6, 1e6, allow_nan=False),
    lo=st.floats(-2.0, 0.0, exclude_max=True),
    width=st.floats(1e-3, 3.0),
    sc=st.floats(10.0, 1e5),
)
def test_property_saturation_bounds(x, lo, width, sc):
    hi = lo + width
    y = float(smooth_saturation(x, lo, hi, sc))
    ulp = 4 * np.finfo(np.float64).eps * max(abs(lo), abs(hi))  # rounding of the combination
    assert lo - ulp <= y <= hi + ulp


def test_saturation_grad_is_smooth():
    g = jax.vmap(jax.grad(lambda x: smooth_saturation(x, -0.025, 0.025, 5000.0)))(
        jnp.linspace(-0.05, 0.05, 1001)
    )
    assert bool(jnp.all(jnp.isfinite(g))) and float(g.min()) > -1e-3 and float(g.max()) < 1.01


def _multisine(t, a):
    amp, freq, phase = a
    return jnp.sum(amp * jnp.sin(freq * t + phase))


TS = jnp.linspace(0.0, 0.8, 161)


@settings(max_examples=12, deadline=None)
@given(
    amp=st.lists(st.floats(0.0, 2.0), min_size=3, max_size=3),
    freq=st.lists(st.floats(0.5, 60.0), min_size=3, max_size=3),
    phase=st.lists(st.floats(0.0, 6.3), min_size=3, max_size=3),
)
def test_property_outputs_stay_within_limits(comp, amp, freq, phase):
    """For arbitrary bounded yaw-rate inputs (|r| <= 6 rad/s, 0.5-60 rad/s) the displacement
    stays within +-25 mm and the velocity within +-1.15 m/s."""
    args = tuple(jnp.asarray(v) for v in (amp, freq, phase))
    _, out = simulate_compensator(comp, _multisine, TS, args)
    assert float(jnp.max(out.da_m)) <= 0.025 and float(jnp.min(out.da_m)) >= -0.025
    assert float(jnp.max(jnp.abs(out.va_m_s))) <= 1.15


def test_block_tracks_k_in_time_domain_for_small_input(comp):
    """A small input keeps the block linear: da - da0 matches the linear K(s) simulation."""
    import diffrax

    amp = 0.02
    args = (jnp.array([amp, 0.0, 0.0]), jnp.array([27.5, 1.0, 1.0]), jnp.zeros(3))
    ts = jnp.linspace(0.0, 1.0, 201)
    y_eq = compensator_equilibrium(comp, 0.0)
    _, out = simulate_compensator(comp, _multisine, ts, args, y0=y_eq)
    da_eq = mv.control.compensator_outputs(comp, y_eq, 0.0).da_m
    A, B, C, _ = linear_compensator_ss(comp)

    def vf(t, x, a):
        return A @ x + B[:, 0] * _multisine(t, a)

    sol = diffrax.diffeqsolve(diffrax.ODETerm(vf), diffrax.Tsit5(), 0.0, 1.0, 1e-4,
                              jnp.zeros(2), args, saveat=diffrax.SaveAt(ts=ts),
                              stepsize_controller=diffrax.PIDController(rtol=1e-10, atol=1e-12))
    lin = sol.ys[:, 1]
    err = jnp.max(jnp.abs((out.da_m - da_eq) - lin))
    assert float(err) < 3e-3 * float(jnp.max(jnp.abs(lin)))  # within the slope defect


@pytest.mark.parametrize("name", ["kc", "zeta", "omega_rad_s", "da0_m"])
def test_gradients_of_simulated_displacement(comp, name):
    """d da(t=0.5 s)/d{kc, zeta, omega, da0} through diffrax against central differences."""
    args = (jnp.array([0.03, 0.0, 0.0]), jnp.array([27.5, 1.0, 1.0]), jnp.zeros(3))
    ts = jnp.array([0.0, 0.5])  # 0.03 rad/s keeps da within 6 mm of da0: unsaturated

    def f(v):
        c = eqx.tree_at(lambda q: getattr(q, name), comp, jnp.asarray(v, dtype=jnp.float64))
        return simulate_compensator(c, _multisine, ts, args, rtol=1e-11, atol=1e-13)[1].da_m[-1]

    v0 = float(getattr(comp, name))
    ad = jax.grad(f)(v0)
    fd = central_difference(f, v0, scale=max(abs(v0), 0.01))
    assert rel_err(ad, fd) < 1e-5, (ad, fd)


@pytest.mark.parametrize("name", ["kc", "zeta", "omega_rad_s"])
def test_gradients_of_frequency_response(comp, name):
    def f(v):
        c = eqx.tree_at(lambda q: getattr(q, name), comp, jnp.asarray(v, dtype=jnp.float64))
        return jnp.abs(mv.control.compensator_frequency_response(c, 27.5))

    v0 = float(getattr(comp, name))
    assert rel_err(jax.grad(f)(v0), central_difference(f, v0)) < 1e-7


def test_vmap_over_compensator_params(comp):
    kcs = jnp.linspace(-8.0, -2.0, 4)
    batch = jax.vmap(lambda k: eqx.tree_at(lambda q: q.kc, comp, k))(kcs)
    k = jax.vmap(lambda c: mv.control.compensator_frequency_response(c, 27.5))(batch)
    assert np.allclose(np.abs(k), np.abs(kcs) * abs(complex(
        mv.control.compensator_frequency_response(comp, 27.5))) / 5.0)


@pytest.mark.parametrize(
    "kwargs,msg",
    [
        ({"zeta": -0.5}, r"zeta=\.\.\.\)` must be positive, got -0.5"),
        ({"omega_rad_s": 0.0}, "omega_rad_s"),
        ({"da0_m": 0.03}, "strictly inside"),
        ({"kd_per_s": -1.0}, "non-negative"),
        ({"va_min_m_s": 2.0}, "va_min < va_max"),
        ({"kc": float("nan")}, "finite"),
    ],
)
def test_parameter_errors(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        mv.CompensatorParams(**kwargs)


def test_state_shape_error(comp):
    with pytest.raises(ValueError, match="trailing shape"):
        mv.control.compensator_vector_field(comp, jnp.zeros(3), 0.0)


def test_compensator_params_can_be_built_inside_jit():
    """Constructing the parameters from constants inside a traced function must not trip
    the eager validation (jnp ops under a trace return tracers)."""

    @jax.jit
    def f(kc):
        c = mv.CompensatorParams(kc=kc)
        d = mv.CompensatorParams()
        return c.kc + d.zeta

    assert float(f(-5.0)) == -4.5
    with pytest.raises(ValueError, match="zeta"):
        mv.CompensatorParams(zeta=-1.0)
