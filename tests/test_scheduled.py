"""The scheduled family (docs/design.md "The scheduled family"): the Bernstein schedule,
the linearisation of the scheduled loop against the Jacobian of the nonlinear loop (the
coupling through the measured speed and roll in a turn), the design layer's chained
Jacobian against central differences, and the scheduled compensator in the grid programs
and the forced run (a constant schedule is the fixed K(s))."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import motovg_jax as mv
from motovg_jax import control as C
from motovg_jax import design as D
from motovg_jax.models import Inputs, SELModel

RNG_COEFFS = 7


def _random_coeffs(seed=RNG_COEFFS, degrees=(1, 2)):
    rng = np.random.default_rng(seed)
    shp = (degrees[0] + 1, degrees[1] + 1)
    return np.stack([rng.uniform(-8, 8, shp), rng.uniform(0.3, 1.0, shp),
                     rng.uniform(5, 20, shp), rng.uniform(0.005, 0.02, shp)])


def test_schedule_basis_is_a_partition_of_unity_and_stays_in_the_hull():
    s = C.Schedule(jnp.asarray(_random_coeffs()))
    rng = np.random.default_rng(0)
    c = np.asarray(s.coeffs)
    for _ in range(20):
        v = rng.uniform(20, 75)
        r = rng.uniform(*C.SCHEDULE_ROLL_RANGE_RAD)
        assert float(jnp.sum(s.weights(v, r))) == pytest.approx(1.0, abs=1e-14)
        vals = np.asarray(s(v, r))
        assert np.all(vals >= c.min(axis=(1, 2)) - 1e-12)
        assert np.all(vals <= c.max(axis=(1, 2)) + 1e-12)
    # the corners are interpolated
    assert np.allclose(np.asarray(s(20.0, C.SCHEDULE_ROLL_RANGE_RAD[0])), c[:, 0, 0])
    assert np.allclose(np.asarray(s(75.0, C.SCHEDULE_ROLL_RANGE_RAD[1])), c[:, -1, -1])


def test_schedule_slopes_match_autodiff_and_vanish_for_a_constant_schedule():
    s = C.Schedule(jnp.asarray(_random_coeffs()))
    v, r = 41.3, 0.55
    ad = np.stack(jax.jacfwd(s.__call__, argnums=(0, 1))(v, r), axis=-1)
    assert np.allclose(np.asarray(s.slopes(v, r)), ad, rtol=1e-12, atol=1e-14)
    k = C.Schedule.constant([-5.0, 0.5, 10.0, 0.015])
    assert np.all(np.asarray(k.slopes(v, r)) == 0.0)
    assert np.allclose(np.asarray(k(v, r)), [-5.0, 0.5, 10.0, 0.015], rtol=1e-15)


def test_schedule_and_compensator_errors():
    with pytest.raises(ValueError, match="coeffs"):
        C.Schedule(jnp.zeros((3, 2, 3)))
    bad = _random_coeffs()
    bad[1, 0, 1] = 0.0
    with pytest.raises(ValueError, match="zeta coefficient must be positive"):
        C.ScheduledCompensator(C.Schedule(jnp.asarray(bad)), C.CompensatorParams())
    bad = _random_coeffs()
    bad[3, 1, 2] = 0.03
    with pytest.raises(ValueError, match=r"da0_m coefficient must lie in \(-0.025, 0.025\)"):
        C.ScheduledCompensator(C.Schedule(jnp.asarray(bad)), C.CompensatorParams())
    with pytest.raises(ValueError, match="degrees"):
        D.ScheduledFamily(degrees=(1, -1))
    with pytest.raises(ValueError, match="shape"):
        D.SCHEDULED_FAMILY.check(np.zeros(5))
    th = D.SCHEDULED_FAMILY.constant()
    th[0] = 13.0
    with pytest.raises(ValueError, match=r"kc_m_rad\[0,0\]=13 not in \[-12, 12\]"):
        D.SCHEDULED_FAMILY.check(th)


def test_local_linearisation_has_the_coupling_of_the_docs():
    """B columns of the linear scheduled compensator at a trim, by the formulas of
    docs/design.md: yaw rate (-2 zeta omega kc, kc), speed and roll
    (-2 zeta omega r0 dkc + omega^2 dda0, r0 dkc) with r0 the paper's yaw rate."""
    names = ("u", "roll", "yaw_rate")
    y = jnp.array([50.0, 0.4, -0.07])
    p = C.CompensatorParams(kc=-3.0, zeta=0.4, omega_rad_s=12.0, da0_m=0.01)
    loc = C.LocalSchedule(p, jnp.array([0.02, -1.5]), jnp.array([1e-4, 0.006]))
    A, B, Cm, Dm = loc.at_trim(names, y).state_space()
    r0 = C.YAW_RATE_SIGN * -0.07
    tz, w2 = 2 * 0.4 * 12.0, 144.0
    expect = np.array([[-tz * -3.0, -tz * r0 * 0.02 + w2 * 1e-4, -tz * r0 * -1.5 + w2 * 0.006],
                       [-3.0, r0 * 0.02, r0 * -1.5]])
    assert np.allclose(np.asarray(B), expect, rtol=1e-14)
    assert np.allclose(np.asarray(A), np.asarray(C.linear_compensator_ss(p)[0]))
    assert loc.at_trim(names, y).measured == ("yaw_rate", "u", "roll")
    # a fixed compensator closes the loop as it is
    assert C.compensator_at(p, names, y) is p


def test_family_local_map_and_constant_schedule():
    F = D.SCHEDULED_FAMILY
    assert len(F.vector_names) == 24 and F.free == F.vector_names
    th = np.asarray(_random_coeffs()).ravel()
    v, r = 33.0, 0.61
    s = F.schedule(th)
    d = np.asarray(s.slopes(v, r))
    direct = np.concatenate([np.asarray(s(v, r)), d[0], d[3]])
    assert np.allclose(F.local_map(v, r) @ th, direct, rtol=1e-13, atol=1e-15)
    x = D.design_vector(kc_m_rad=-4.0, zeta=0.3, omega_rad_s=17.0, da0_m=0.012)
    vals = F.values(F.constant(x), [25.0, 70.0], [0.3, 0.7])
    assert np.allclose(vals, [[-4.0, 0.3, 17.0, 0.012]] * 2, rtol=1e-14)
    lo, hi = F.bounds_arrays()
    assert lo.shape == (24,) and np.all(lo[18:] == 0.0) and np.all(hi[18:] == 0.020)


@pytest.fixture(scope="module")
def model():
    return SELModel(mv.calibrated_parameters())


def test_linear_scheduled_loop_is_the_jacobian_of_the_nonlinear_loop(model):
    """The closed loop of :func:`analysis.feedback` with the scheduled compensator's
    linearisation has the eigenvalues of jacfwd of the nonlinear loop (the Fig. 8 block
    with its parameters read at the state, saturations made sharp) at the trim, to 1e-9;
    without the coupling terms (slopes set to 0) they differ by far more."""
    from motovg_jax.analysis import feedback, linearise

    base = C.CompensatorParams(sc_d_per_m=1e9, sc_v_s_per_m=1e9)
    sc = C.ScheduledCompensator(C.Schedule(jnp.asarray(_random_coeffs(1))), base)
    v, r = 60.0, np.deg2rad(35.0)
    tr = mv.trim_continuation(model, v, r, Inputs(da_m=float(sc.offset_at(v, r))))
    names = model.state_names
    lin = linearise(model, tr.y, tr.inputs)
    ev_lin = np.linalg.eigvals(np.asarray(feedback(lin, C.compensator_at(sc, names, tr.y)).A))
    loc = sc.local(v, r)
    no_coupling = C.LocalSchedule(loc.params, jnp.zeros(2), jnp.zeros(2))
    ev_nc = np.linalg.eigvals(np.asarray(feedback(lin, no_coupling.at_trim(names, tr.y)).A))
    keep = np.array([i for i, n in enumerate(names) if n not in ("rear_distance",
                                                                 "front_distance")])
    yaw = names.index("yaw_rate")

    def field(z):
        y = jnp.asarray(tr.y).at[keep].set(z[:-2])
        c = z[-2:]
        blk = C.block_at(sc, names, y)
        rr = C.YAW_RATE_SIGN * y[yaw]
        out = C.compensator_outputs(blk, c, rr)
        inp = eqx.tree_at(lambda i: (i.da_m, i.da_dot_m_s), tr.inputs,
                          (out.da_m, out.da_dot_m_s))
        return jnp.concatenate([model.vector_field(0.0, y, inp)[keep],
                                C.compensator_vector_field(blk, c, rr)])

    c0 = C.compensator_equilibrium(C.block_at(sc, names, tr.y), C.YAW_RATE_SIGN * tr.y[yaw])
    z0 = jnp.concatenate([jnp.asarray(tr.y)[keep], c0])
    ev_nl = np.linalg.eigvals(np.asarray(jax.jacfwd(field)(z0)))

    def gap(a, b):
        return max(float(np.min(np.abs(b - x))) for x in a)

    assert gap(ev_lin, ev_nl) < 1e-9
    assert gap(ev_nc, ev_nl) > 1e-4


POINTS = [(75.0, np.deg2rad(15.0)), (65.0, np.deg2rad(30.0))]


@pytest.fixture(scope="module")
def problem(model):
    return D.DesignProblem.at_points(model, POINTS, family=D.SCHEDULED_FAMILY,
                                     forcing_index=0, actuator_limits="relative",
                                     forced_weave=False, wobble_margin=0.03)


@pytest.mark.full
@pytest.mark.xdist_group("compile_heavy")
def test_constant_schedule_is_the_fixed_design(problem):
    """A constant schedule's outputs are the fixed K(s)'s (1e-9 relative), and its
    Jacobian summed over the nodes of a parameter is the fixed design's column."""
    F = problem.family
    x = D.design_vector(kc_m_rad=-6.0, zeta=0.4, omega_rad_s=14.0, da0_m=0.012)
    fixed = D.DesignProblem(problem.model, problem.spec, problem.cfg,
                            problem.swingarm_ref).evaluate(x)
    ev = problem.evaluate(F.constant(x))
    scale = np.maximum(np.abs(fixed.outputs), 1e-12)
    assert np.max(np.abs(ev.outputs - fixed.outputs) / scale) < 1e-9
    summed = ev.jacobian.reshape(len(POINTS), 8, 4, 6).sum(-1)
    cols = fixed.jacobian[:, :, [D.DESIGN_VARS.index(v) for v in D.COMPENSATOR_VARS]]
    assert np.allclose(summed, cols, rtol=1e-7, atol=1e-9 * np.max(np.abs(cols)))


@pytest.mark.full
@pytest.mark.xdist_group("compile_heavy")
def test_scheduled_jacobian_matches_central_differences(problem):
    """Every coefficient's Jacobian column (the 8 local values' forward-mode Jacobian
    chained with the basis; the coupling's dependence on the trim's yaw rate included) at
    a non-constant schedule against central differences of the outputs (weave, wobble
    and compensator damping, swing-arm angle, the four proxies), relative 1e-4 of each
    output's scale (measured: 5e-9; the issue's bar is 1e-4, held here to 1e-6)."""
    F = problem.family
    th = _random_coeffs(3).ravel()
    th[:6] = np.clip(th[:6], -6.0, 6.0)
    ev = problem.evaluate(th)
    sp = problem.spec.moved_to(ev)
    scale = np.maximum(np.max(np.abs(ev.outputs), axis=0), 1e-12)
    lo, hi = F.bounds_arrays()
    worst = 0.0
    for k in range(len(th)):
        h = 1e-5 * (hi[k] - lo[k])
        tp, tm = th.copy(), th.copy()
        tp[k] += h
        tm[k] -= h
        op = F.evaluate(tp, problem.model, sp, problem.cfg, problem.swingarm_ref).outputs
        om = F.evaluate(tm, problem.model, sp, problem.cfg, problem.swingarm_ref).outputs
        fd = (op - om) / (2 * h)
        err = np.max(np.abs(fd - ev.jacobian[:, :, k]) / scale * (hi[k] - lo[k]))
        worst = max(worst, err)
    assert worst < 1e-6, worst


@pytest.mark.full
@pytest.mark.xdist_group("compile_heavy")
def test_grid_and_forced_run_take_a_schedule(model):
    """On the grid program a constant schedule gives the fixed K(s)'s eigenvalues, and a
    non-constant one trims every point at its scheduled offset and closes the loop with
    its linearisation there (the eigenvalues of the pipeline at that trim); the forced run
    of a constant schedule is the fixed K(s)'s run."""
    from motovg_jax.analysis import feedback, linearise

    k = C.CompensatorParams(kc=-6.0, zeta=0.4, omega_rad_s=14.0, da0_m=0.012)
    const = C.ScheduledCompensator(C.Schedule.constant([-6.0, 0.4, 14.0, 0.012]), k)
    speeds, roll = np.array([60.0, 75.0]), np.deg2rad(35.0)
    g_k = mv.sweep_grid(model, speeds, [roll], 0.012, k)
    g_c = mv.sweep_grid(model, speeds, [roll], 0.0, const)
    for a, b in ((g_k.eig_controlled, g_c.eig_controlled), (g_k.eig_nominal, g_c.eig_nominal)):
        assert np.max(np.abs(np.sort_complex(np.asarray(a).ravel())
                             - np.sort_complex(np.asarray(b).ravel()))) < 1e-8
    sc = C.ScheduledCompensator(C.Schedule(jnp.asarray(_random_coeffs(2))), k)
    g_s = mv.sweep_grid(model, speeds, [roll], 0.0, sc)
    for j, v in enumerate(speeds):
        assert float(g_s.y[0, j, model.index("u")]) == pytest.approx(v)
        tr = mv.trim_continuation(model, float(v), roll,
                                  Inputs(da_m=float(sc.offset_at(v, roll))))
        lin = linearise(model, tr.y, tr.inputs)
        ev = np.linalg.eigvals(np.asarray(
            feedback(lin, C.compensator_at(sc, model.state_names, tr.y)).A))
        got = np.asarray(g_s.eig_controlled[0, j])
        assert max(float(np.min(np.abs(got - e))) for e in ev) < 1e-6
    f_k = mv.forced_pair(model, comp=k)
    f_c = mv.forced_pair(model, comp=const)
    yk, yc = np.asarray(f_k[2]["yaw_rate"]), np.asarray(f_c[2]["yaw_rate"])
    # two programs, two adaptive step sequences (rtol 1e-7): measured 1.1e-7 of the peak
    assert np.max(np.abs(yk - yc)) < 1e-6 * np.max(np.abs(yk))
    assert f_c[0]["ctl_half_time_s"] == pytest.approx(f_k[0]["ctl_half_time_s"], rel=1e-6)


@pytest.mark.full
@pytest.mark.xdist_group("compile_heavy")
def test_derivative_rule_carries_the_trim_into_a_scheduled_linearisation(model):
    """d(weave eigenvalue)/d(da0) through the pipeline's rule against central differences
    (each a fresh trim) with a steep roll slope of kc (300 m/rad per rad): the coupling
    column r0 dkc moves with the trim's yaw rate, whose tangent the rule must carry into
    the compensator's part (without it the derivative is off by 4e-4 here; with it
    within 3e-9)."""
    v, r = 60.0, np.deg2rad(35.0)
    tr = mv.trim_continuation(model, v, r, Inputs(da_m=0.012))
    p = C.CompensatorParams(kc=-6.0, zeta=0.4, omega_rad_s=14.0, da0_m=0.012)
    ref = -1.3283 + 23.413j  # the weave at this point (kc -6, zeta 0.4, omega 14)

    def lam(da0):
        c = C.LocalSchedule(p, jnp.array([0.0, 300.0]), jnp.array([0.0, 0.0]))
        return mv.mode_eigenvalue(model, c, da0, v, r, tr.y, ref)

    f = jax.jit(lam)
    tangent = jax.jit(lambda d: jax.jvp(lam, (d,), (1.0,))[1])(0.012)
    h = 1e-5
    fd = (f(0.012 + h) - f(0.012 - h)) / (2 * h)
    assert abs(complex(tangent) - complex(fd)) < 1e-6 * abs(complex(fd))


@pytest.mark.parametrize("extra, match", [
    (["--starts", "2"], "it does not take --starts"),
    (["--method", "adam"], "it does not take --method adam"),
    (["--actuator-limits", "absolute"], "it does not take --actuator-limits absolute"),
])
def test_optimise_scheduled_takes_the_default_protocol_only(tmp_path, capsys, extra, match):
    from motovg_jax.app.cli import main

    assert main(["optimise", "--study", "scheduled", "--out", str(tmp_path / "o"),
                 *extra]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1


def test_optimise_scheduled_start_must_be_a_ks_summary(tmp_path, capsys):
    import json

    from motovg_jax.app.cli import main

    p = tmp_path / "blended_summary.json"
    p.write_text(json.dumps({"study": "blended", "optimised": {"x": {}}}))
    assert main(["optimise", "--study", "scheduled", "--out", str(tmp_path / "o"),
                 "--start", str(p)]) == 2
    assert "must be the compensator_summary.json of a K(s) study" in capsys.readouterr().err


def test_compensator_mode_damping_reads_participation_not_position():
    """A plant oscillator (zeta 0.3, 8 rad/s) beside a compensator oscillator (zeta 0.1,
    2 rad/s), weakly coupled: the compensator's mode is found by its participation in the
    last two states whatever the states' scales, and a mode without such a share is
    not counted."""
    def osc(z, w):
        return np.array([[0.0, 1.0], [-w * w, -2 * z * w]])

    A = np.zeros((4, 4))
    A[:2, :2], A[2:, 2:] = osc(0.3, 8.0), osc(0.1, 2.0)
    A[0, 2] = A[2, 1] = 0.05
    S = np.diag([1.0, 1.0, 1e4, 1e4])  # scale the compensator's states
    ev, V = np.linalg.eig(S @ A @ np.linalg.inv(S))
    shares = np.asarray(mv.analysis.compensator_shares(V))
    assert np.sum(shares > 0.5) == 2  # the compensator's pair
    assert D.compensator_mode_damping(ev, V) == pytest.approx(0.1, abs=2e-3)
    # decoupled real poles: only the last state's mode is the compensator's (zeta 1)
    ev3, V3 = np.linalg.eig(np.diag([-1.0, -2.0, -3.0]))
    assert D.compensator_mode_damping(ev3, V3, n_compensator=1) == pytest.approx(1.0)
    assert D.compensator_mode_damping(np.array([np.nan, 1.0]), np.eye(2)) is None
