"""Road-forced simulation, decay-time estimator, actuator metrics, gradients."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import motovg_jax as mv
from motovg_jax.analysis import trim, trim_continuation
from motovg_jax.analysis._forced import (
    actuator_metrics,
    decay_time,
    forced_simulation,
    sine_road,
)
from motovg_jax.models import Inputs, SELModel

T_SHORT = 1.0  # s: the forcing (0.623 s) and a little decay; the studies run 5 s


@pytest.fixture(scope="module")
def setup():
    model = SELModel(mv.calibrated_parameters())
    tr = trim_continuation(model, 75.0, np.deg2rad(15.0), Inputs(da_m=0.015))
    run = eqx.filter_jit(lambda tr, c: forced_simulation(model, tr, c, t1_s=T_SHORT,
                                                         n_save=501))
    return model, tr, run


@pytest.mark.parametrize("sigma", [0.9, 1.5, 3.0])
def test_decay_time_recovers_synthetic_damped_sinusoid(sigma):
    t = np.arange(0.0, 5.0, 1e-3)
    x = 0.3 + 0.02 * np.exp(-sigma * t) * np.sin(27.7 * t + 0.4)
    d = decay_time(t, x, 0.623, x_ref=0.3)
    assert abs(d["half_time_s"] - np.log(2) / sigma) < 0.01 * np.log(2) / sigma
    assert d["n_peaks"] > 10
    with pytest.raises(ValueError, match="extrema"):
        decay_time(t[:100], x[:100], 0.623)


def test_sine_road_profile():
    args = (0.005, 17.0, 2.75)
    s = jnp.array([-1.0, 0.0, 17.0 / 4, 2.75 * 17.0, 60.0])
    h = np.asarray(sine_road(s, args))
    assert np.allclose(h, [0.0, 0.0, 0.005, -0.005, -0.005], atol=1e-15)


def test_forced_runs_deterministic_and_within_limits(setup):
    model, tr, run = setup
    comp = mv.CompensatorParams()
    a = run(tr, comp)
    b = run(tr, comp)
    assert np.array_equal(np.asarray(a["yaw_rate"]), np.asarray(b["yaw_rate"]))
    m = actuator_metrics(a, comp)
    # the smooth saturation keeps da inside +-25 mm; the velocity command inside 1.15 m/s
    assert m["da_peak_m"] <= 0.025 + 1e-12 and m["va_peak_m_s"] <= 1.15 + 1e-12
    assert m["va_peak_m_s"] > 0.1  # the loop did act
    u = run(tr, None)
    assert np.all(np.asarray(u["da_m"]) == 0.015)
    # the road did excite the yaw rate, and the rear wheel met the profile later
    r = np.asarray(u["yaw_rate"]) - float(tr["yaw_rate"])
    assert np.max(np.abs(r)) > 1e-3
    rr, rf = np.asarray(u["road_rear_m"]), np.asarray(u["road_front_m"])
    t = np.asarray(u["t_s"])
    first = lambda h: t[np.flatnonzero(np.abs(h) > 1e-6)[0]]  # noqa: E731
    assert 0.015 < first(rr) - first(rf) < 0.025  # ~1.4 m / 75 m/s


@pytest.mark.full
@pytest.mark.xdist_group("compile_heavy")  # see tests/conftest.py
@pytest.mark.timeout(900)
def test_gradient_of_forced_objective_matches_central_differences(setup):
    """J = integral of the squared yaw-rate deviation over the last 0.3 s of a 0.9 s
    forced, controlled run started from the trim at da0 (re-solved for each da0);
    d J / d (kc, zeta, omega, da0) by forward mode through diffrax and the trim vs central
    differences with one Richardson step, on both actuator paths (one compiled program:
    the damper coupling is an input)."""
    model, tr, _ = setup
    r0 = float(tr["yaw_rate"])
    base = mv.CompensatorParams()

    def J(x, kappa):
        m = SELModel(model.params, damper_coupling=kappa)
        c = eqx.tree_at(lambda c: (c.kc, c.zeta, c.omega_rad_s, c.da0_m), base,
                        (x[0], x[1], x[2], x[3]))
        tr_c = trim(m, 75.0, np.deg2rad(15.0), Inputs(da_m=x[3]), y_guess=tr.y,
                    check_result=False)  # the start moves with da0 (implicit derivative)
        out = forced_simulation(m, tr_c, c, t1_s=0.9, n_save=181, constant_step_s=1e-4,
                                adjoint=diffrax.ForwardMode())
        e = (out["yaw_rate"] - r0)[120:]
        return jnp.sum(0.5 * (e[1:] ** 2 + e[:-1] ** 2)) * (out["t_s"][1] - out["t_s"][0])

    x0 = jnp.array([base.kc, base.zeta, base.omega_rad_s, base.da0_m])
    f = eqx.filter_jit(J)
    jac = eqx.filter_jit(jax.jacfwd(J))

    def cd(i, h, kappa):
        e = jnp.zeros(4).at[i].set(h)
        return (float(f(x0 + e, kappa)) - float(f(x0 - e, kappa))) / (2 * h)

    # fixed solver steps (1e-4 s: the saturated compensator's back-calculation pole is
    # near -1e4 1/s) so that the discrete solution is smooth in x. Central differences with
    # one Richardson step, (4 D(h/2) - D(h)) / 3, error O(h^4). 'unit' (eq 7 as printed):
    # plain differences at h were up to 1.4e-6 off (kc; O(h^2) truncation), the combination
    # 2.3e-8, 2.3e-8, 2.7e-8, 1.4e-8 for (kc, zeta, omega, da0); the bound is 1e-7.
    # 'spring' (the default): the combination 9.2e-7, 7.0e-8, 3.0e-8, 3.8e-9 at the steps
    # below. There the paper's kc is close to stationary for J (dJ/dkc = 2.9e-6, against
    # -1.5e-4 for zeta) and the difference for kc has an absolute floor of 2.7e-12 at every
    # step from 1e-4 to 3e-4 (8.8e-7 at 3e-4), about 2e-10 of J: its bound is absolute,
    # 1e-11, the others' relative, 1e-7
    cases = {1.0: ((1e-4, 1e-5, 1e-4, 1e-6), (None, None, None, None)),
             0.0: ((1e-4, 1e-4, 1e-3, 1e-5), (1e-11, None, None, None))}
    for k, (steps, absolute) in cases.items():
        kappa = jnp.asarray(k)  # an array: one compiled program for both paths
        g = np.asarray(jac(x0, kappa))
        for i, (h, a) in enumerate(zip(steps, absolute, strict=True)):
            fd = (4 * cd(i, h / 2, kappa) - cd(i, h, kappa)) / 3
            if a is None:
                err = abs(fd - g[i]) / abs(g[i])
                assert err < 1e-7, (k, i, g[i], fd, err)
            else:
                assert abs(fd - g[i]) < a, (k, i, g[i], fd)


@pytest.mark.full
@pytest.mark.timeout(900)
def test_blended_compensator_in_the_forced_run(setup):
    """The blended compensator drives the same saturating block: with gains (kc, 0, 0) its
    forced run is the paper K(s)'s to the solver's tolerance (rtol 1e-7: the two compiled
    programs round differently and the adaptive steps follow; measured 6.6e-8 on the yaw
    rate of about 0.03 rad/s); with roll- and steer-rate gains it acts
    (its roll- and steer-rate channels change the actuator history); at the trim (a steady
    turn, constant rates) the actuator starts where K(s)'s does (the zero at s = 0 in every
    channel)."""
    from motovg_jax.analysis._forced import forced_simulation
    from motovg_jax.control import BlendedCompensator

    model, tr, run = setup
    base = mv.CompensatorParams()
    a = run(tr, base)
    same = BlendedCompensator(gains=jnp.array([-5.0, 0.0, 0.0]), base=base)
    run_b = eqx.filter_jit(lambda tr, c: forced_simulation(model, tr, c, t1_s=T_SHORT,
                                                           n_save=501))
    b = run_b(tr, same)
    for k in ("yaw_rate", "roll", "da_m", "va_m_s"):
        ref = np.asarray(a[k])
        np.testing.assert_allclose(np.asarray(b[k]), ref, rtol=0,
                                   atol=1e-5 * np.max(np.abs(ref)))
    other = BlendedCompensator(gains=jnp.array([-1.0, 0.5, -0.3]), base=base)
    yaw_only = BlendedCompensator(gains=jnp.array([-1.0, 0.0, 0.0]), base=base)
    c, d = run_b(tr, other), run_b(tr, yaw_only)
    # the same starting actuator position as K(s) (its block's equilibrium, 7.9 um below
    # da0 by the smooth saturation): the blend's zero at s = 0 adds nothing in a steady turn
    assert abs(float(c["da_m"][0]) - float(a["da_m"][0])) < 1e-12
    # the roll- and steer-rate channels act in the nonlinear loop
    assert np.max(np.abs(np.asarray(c["da_m"]) - np.asarray(d["da_m"]))) > 1e-4


@pytest.mark.full
@pytest.mark.xdist_group("compile_heavy")  # see tests/conftest.py
@pytest.mark.timeout(900)
def test_transient_objective_gradient_through_the_saturations(setup):
    """The weave band's decay rate of the controlled 3.7 s forced run (the paper's design,
    which rides both limits; analysis.transient_objectives, trim re-solved for da0) and
    the times within 1 % of the displacement and velocity limits (the ODE's quadrature
    states, the transient protocol's constraints): their derivatives along a direction in
    (kc, zeta, omega, da0) by forward mode through diffrax against central differences
    with one Richardson step at h = 0.00625, 0.003125 of the direction, relative 1e-4
    (plain differences along it: benchmarks/bench_transient.py, docs/forced.md; at
    h = 0.05, 0.025 the limit times' differences had not converged, 5e-4 off: their
    integrand is a smooth step 25 um wide in d). Fixed steps of 1e-4 s (see the test
    above)."""
    model, tr, _ = setup
    base = mv.CompensatorParams()
    weave = 27.08  # the paper design's closed-loop weave frequency there, rad/s
    names = ("weave_sigma_1_s", "time_at_da_limit_s", "time_at_va_limit_s")

    def J(x, adjoint=None):
        c = eqx.tree_at(lambda c: (c.kc, c.zeta, c.omega_rad_s, c.da0_m), base,
                        (x[0], x[1], x[2], x[3]))
        tr_c = trim(model, 75.0, np.deg2rad(15.0), Inputs(da_m=x[3]), y_guess=tr.y,
                    check_result=False)
        o = mv.analysis.transient_objectives(model, tr_c, c, weave, constant_step_s=1e-4,
                                             adjoint=adjoint)
        return jnp.stack([o[k] for k in names])

    x0 = jnp.array([base.kc, base.zeta, base.omega_rad_s, base.da0_m])
    d = jnp.array([0.3, -0.02, 0.4, 0.0005])
    f = eqx.filter_jit(J)
    v0, tangent = eqx.filter_jit(
        lambda x: jax.jvp(lambda z: J(z, diffrax.ForwardMode()), (x,), (d,)))(x0)
    v0, tangent = np.asarray(v0), np.asarray(tangent)
    assert 0.5 < v0[0] < 2.0  # a decaying weave (half time 0.35-1.4 s)
    assert v0[1] > 0.3 and v0[2] > 0.05  # the run rides both limits

    def cd(h):
        return (np.asarray(f(x0 + h * d)) - np.asarray(f(x0 - h * d))) / (2 * h)

    rich = (4 * cd(0.003125) - cd(0.00625)) / 3
    rel = np.abs(tangent - rich) / np.abs(rich)
    for k, v, t, r, e in zip(names, v0, tangent, rich, rel, strict=True):
        print(f"{k} {v:.6f}; derivative {t:.8f}, Richardson {r:.8f}, relative {e:.1e}")
    assert np.all(rel < 1e-4), (tangent, rich)
