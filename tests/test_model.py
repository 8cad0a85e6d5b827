"""Validation of the multibody engine and the SEL model."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FREE_FLIGHT_STATE, strict_loads

import motovg_jax as mv
from motovg_jax.analysis import linearise, simulate, trim
from motovg_jax.models import Inputs, SELModel


def _state(model, values):
    y = jnp.zeros(len(model.state_names))
    for k, v in values.items():
        y = y.at[model.index(k)].set(v)
    return y


@pytest.fixture(scope="module")
def calibrated(params):
    return mv.analysis.calibrate_rear_free_length(params)[0]


@pytest.fixture(scope="module")
def jtrim():
    return eqx.filter_jit(trim)


@pytest.fixture(scope="module")
def jlin():
    return eqx.filter_jit(linearise)


def test_energy_conserved_in_free_flight(params):
    """No dissipation, tyres, aero or inputs: T + V constant to 1e-8 over 1 s."""
    m = SELModel(params, tyre_model="none", aero=False, dissipation=False,
                 rolling_resistance=False)
    sim = simulate(m, _state(m, FREE_FLIGHT_STATE), 1.0, jnp.linspace(0, 1, 11),
                   rtol=1e-11, atol=1e-12)

    def energy(y):
        q, nu = m.full_coordinates(y), m.full_speeds(y)
        return m.kinetic_energy(q, nu) + m.potential_energy(q)

    e = jax.vmap(energy)(sim.ys)
    assert float((e.max() - e.min()) / jnp.abs(e[0])) < 1e-8
    assert float(jnp.abs(sim["lean"] - sim["lean"][0]).max()) > 1e-3  # it did move


def test_momenta_conserved_without_gravity(params):
    p0 = mv.replace_values(params, {"environment.gravity": 0.0})
    m = SELModel(p0, tyre_model="none", aero=False, dissipation=False,
                 rolling_resistance=False, full_state=True)
    y0 = _state(m, {**FREE_FLIGHT_STATE, "yaw": 0.3, "x": 1.0})
    sim = simulate(m, y0, 1.0, jnp.linspace(0, 1, 6), rtol=1e-11, atol=1e-12)
    lin, ang = jax.vmap(lambda y: m.momenta(m.full_coordinates(y), m.full_speeds(y)))(sim.ys)
    assert float(jnp.abs(lin - lin[0:1]).max() / jnp.abs(lin[0]).max()) < 1e-8
    assert float(jnp.abs(ang - ang[0:1]).max() / jnp.abs(ang[0]).max()) < 1e-8


def test_static_loads(calibrated, jtrim):
    """At rest the normal loads carry the weight and split as the moment balance of the
    (deflected) body centres of mass about the contacts gives."""
    m = SELModel(calibrated)
    tr = jtrim(m, jnp.array(0.0), jnp.array(0.0), Inputs(da_m=0.015))
    assert float(tr.residual) < 1e-9
    q, nu = m.full_coordinates(tr.y), m.full_speeds(tr.y)
    ty = m.tyre_forces(q, nu, tr.y[21:25], jnp.zeros(2), jnp.zeros(2))
    mass, _ = m.masses_inertias()
    _, P = m.kinematics(q)
    w = float(jnp.sum(mass) * calibrated.gravity_m_s2)
    fr, ff = float(ty["rear"]["Fz"]), float(ty["front"]["Fz"])
    assert abs(fr + ff - w) < 1e-9 * w
    xr, xf = float(ty["rear"]["point"][0]), float(ty["front"]["point"][0])
    moment = float(jnp.sum(mass * calibrated.gravity_m_s2 * (P[:, 0] - xr)))
    assert abs(ff * (xf - xr) - moment) < 1e-9 * abs(moment)


def _blocks(lin):
    in_plane = ("z", "pitch", "swingarm_angle", "fork", "u", "w", "pitch_rate",
                "swingarm_rate", "rear_spin_rate", "fork_rate", "front_spin_rate")
    i = [k for k, n in enumerate(lin.state_names) if n in in_plane]
    o = [k for k, n in enumerate(lin.state_names) if n not in in_plane]
    return np.asarray(lin.A), i, o


@pytest.mark.parametrize("speed", [20.0, 75.0])
def test_in_plane_out_of_plane_decoupling(calibrated, jtrim, jlin, speed):
    m = SELModel(calibrated)
    tr = jtrim(m, jnp.array(speed), jnp.array(0.0), Inputs(da_m=0.015))
    A, i, o = _blocks(jlin(m, tr.y, tr.inputs))
    norm = np.linalg.norm(A)
    assert np.abs(A[np.ix_(i, o)]).max() < 1e-9 * norm
    assert np.abs(A[np.ix_(o, i)]).max() < 1e-9 * norm
    assert np.abs(A[np.ix_(o, o)]).max() > 1e-3 * norm  # the lateral block is not empty


def test_benchmark_bicycle_eigenvalues():
    """Capsize, weave and castor of Meijaard et al. (2007) at 1..10 m/s for the stiffest
    tyres (C = 1e5 1/rad) to the accuracy docs/model.md and the README claim, per mode, and
    each mode's error shrinks as 1/C (C = 1e3 -> 1e5 at 10 m/s).

    Measured at C = 1e5 (2026 parameter set, this engine): weave 1.40e-5 relative (4 m/s),
    castor 5.19e-5 relative (10 m/s), capsize 1.32e-5 1/s absolute (4 m/s). The bounds
    are those with a margin under 2x. Capsize gets an absolute bound: its eigenvalue
    crosses zero near 6 m/s (-0.00407 1/s), where an absolute error of 4.3e-6 1/s, smaller
    than at the other speeds, is 1.05e-3 relative; its absolute error is of the order of
    the weave's (1.40e-5 x |-1.43 + 3.08j| = 4.8e-5 1/s) at every speed. From C = 1e3 to
    1e5 at 10 m/s the weave and castor errors fell 99x and 96x, the capsize error 32x."""
    from motovg_jax.analysis import benchmark_bicycle_errors
    from motovg_jax.models._benchmark import BENCHMARK_EIGENVALUES

    def capsize_abs(r):
        lam = complex(r["capsize"][0], r["capsize"][1])
        return abs(lam - BENCHMARK_EIGENVALUES[r["speed_m_s"]][0])

    stiff = benchmark_bicycle_errors((1e5,), range(1, 11))
    assert [r["speed_m_s"] for r in stiff] == list(range(1, 11))
    assert all(r["trim_residual"] < 1e-7 for r in stiff)  # the trim convergence criterion
    weave = max(r["weave_rel_err"] for r in stiff)
    castor = max(r["castor_rel_err"] for r in stiff)
    capsize = max(capsize_abs(r) for r in stiff)
    assert weave < 2.5e-5, weave  # measured 1.40e-5
    assert castor < 1e-4, castor  # measured 5.19e-5
    assert capsize < 2.5e-5, capsize  # 1/s; measured 1.32e-5
    # convergence with growing stiffness: the error is the tyre compliance's, O(1/C)
    soft, = benchmark_bicycle_errors((1e3,), [10])
    hard, = (r for r in stiff if r["speed_m_s"] == 10)
    for mode, ratio in (("weave", 50.0), ("castor", 50.0), ("capsize", 16.0)):
        got = soft[f"{mode}_rel_err"] / hard[f"{mode}_rel_err"]
        assert got > ratio, (mode, got)


def test_tyre_signs(params):
    t = params.rear_tyre
    _, fy, mz, kya = mv.forces.mf_mc(t, 1600.0, 0.0, 0.02, 0.0)
    assert float(fy) > 0 and float(mz) < 0  # restoring force, aligning moment
    assert abs(float(kya) - 21.5e3) < 0.1e3  # reference sheet sanity number
    assert abs(float(mv.forces.relaxation_length(t, kya, 0.0)) - 0.21) < 0.005
    _, fy, _, _ = mv.forces.mf_mc(t, 1600.0, 0.0, 0.0, 0.2)
    assert float(fy) > 0  # camber thrust towards +e_lat for gamma > 0 (top leaning to +y)
    fx, _, _, _ = mv.forces.mf_mc(t, 1600.0, 0.05, 0.0, 0.0)
    assert float(fx) > 0


@pytest.mark.parametrize("gamma", [0.0, 0.3, -0.6])
def test_torus_contact_migration(gamma):
    axle = jnp.array([0.0, jnp.cos(gamma), -jnp.sin(gamma)])  # top leaning to +y for gamma>0
    g = mv.geometry.torus_contact(jnp.array([0.0, 0.0, 0.5]), axle, 0.2, 0.09)
    assert abs(float(g["camber"]) - gamma) < 1e-14
    knife = mv.geometry.torus_contact(jnp.array([0.0, 0.0, 0.5]), axle, 0.29, 0.0)
    # the contact migrates by r_c sin(gamma) relative to a knife-edge wheel of equal radius
    assert abs(float(g["point"][1] - knife["point"][1]) - 0.09 * np.sin(gamma)) < 1e-14
    assert abs(float(g["point"][1]) + 0.2 * np.sin(gamma)) < 1e-14
    assert abs(float(0.5 - g["point"][2]) - (0.2 * np.cos(gamma) + 0.09)) < 1e-14


@pytest.fixture(scope="module")
def sel(calibrated):
    return SELModel(calibrated)


@pytest.mark.parametrize("speed,solver", [(20.0, "tsit5"), (50.0, "tsit5"), (75.0, "tsit5"),
                                          pytest.param(20.0, "bdf", marks=pytest.mark.full)])
def test_trim_loops_hold_straight_running(sel, speed, solver):
    """From an approximate straight-running state (the trim solver's initial guess: static
    tyre sinkage, wheels rolling at V/R, feed-forward drive torque from drag and rolling
    resistance) the PI/PID trim loops hold speed
    within 1 % and roll within 0.1 deg for 5 s. At 20 m/s a lateral kick (steer rate
    0.05 rad/s) is added; at 50 and 75 m/s the start is upright, so roll stays zero by
    symmetry: the wobble mode of the current parameter set is unstable there (docs/model.md).
    The 20 m/s case runs with both the default Tsit5 and the BDF solver."""
    from motovg_jax.analysis._trim import feedforward_drive_torque, initial_guess
    from motovg_jax.control import TrimLoops

    y0 = initial_guess(sel, speed, 0.0)
    if speed == 20.0:
        y0 = y0.at[sel.index("steer_rate")].set(0.05)
    ctl = TrimLoops.for_model(sel, speed,
                              drive_torque0_Nm=feedforward_drive_torque(sel, speed))
    sim = simulate(sel, y0, 5.0, jnp.linspace(0, 5, 251), inputs=Inputs(da_m=0.015),
                   controller=ctl, controller_state0=jnp.zeros(2), max_steps=100_000,
                   solver=solver)
    u, roll = np.asarray(sim["u"]), np.degrees(np.asarray(sim["roll"]))
    assert np.abs(u / speed - 1).max() < 0.01
    assert np.abs(roll).max() < 0.1
    if speed == 20.0:
        assert np.abs(roll).max() > 1e-2  # the kick did excite the lateral dynamics
        assert np.abs(roll[-25:]).max() < 1e-3  # and the loops brought roll back


def test_max_steps_error_is_clear(sel):
    from motovg_jax.analysis._trim import initial_guess

    with pytest.raises(Exception, match="maximum number of solver steps"):
        simulate(sel, initial_guess(sel, 20.0), 1.0, max_steps=5).ys.block_until_ready()


def test_batched_simulation_under_vmap(sel, jtrim):
    tr = jtrim(sel, jnp.array(20.0), jnp.array(0.0), Inputs(da_m=0.015))
    torques = jnp.array([1.0, -2.0])

    def run(tq):
        inp = eqx.tree_at(lambda i: i.steer_torque_Nm, tr.inputs, tq)
        return simulate(sel, tr.y, 0.2, jnp.array([0.0, 0.2]), inputs=inp).ys[-1]

    batch = eqx.filter_vmap(run)(torques)
    single = run(torques[1])
    assert np.allclose(batch[1], single, rtol=1e-6, atol=1e-9)
    roll = batch[:, sel.index("roll")]
    assert float(roll[0]) * float(roll[1]) < 0  # opposite torques, opposite roll


def _bounce_against_tsit5(sel, jtrim, speed, t1, n_save, solver):
    """Simulate t1 s from the trim at ``speed`` with a 5 mm bounce offset with Tsit5 and
    with ``solver``; return both and the largest scaled difference."""
    tr = jtrim(sel, jnp.array(speed), jnp.array(0.0), Inputs(da_m=0.015))
    y0 = tr.y.at[sel.index("z")].add(0.005)
    ts = jnp.linspace(0.0, t1, n_save)
    a = simulate(sel, y0, t1, ts, inputs=tr.inputs)
    b = simulate(sel, y0, t1, ts, inputs=tr.inputs, solver=solver)
    scale = np.abs(np.asarray(a.ys)).max(axis=0) + 1e-6
    return y0, ts, a, b, (np.abs(np.asarray(b.ys) - np.asarray(a.ys)) / scale).max()


@pytest.mark.full
def test_rosenbrock_solver_matches_tsit5_at_low_speed(sel, jtrim):
    """At 5 m/s (wheel-spin/slip poles stiffen as 1/V) the Rosenbrock-W path agrees with
    Tsit5 and needs fewer steps (3 s from the trim with a 5 mm bounce offset). Its steps
    are accuracy-limited in the first second's transient (436 vs Tsit5's 349 there) and
    grow once it has decayed, while Tsit5 stays stability-limited (5 s: 453 vs 1711 steps,
    benchmarks/bench_model.py)."""
    y0, ts, a, b, rel = _bounce_against_tsit5(sel, jtrim, 5.0, 3.0, 61, "ros34pw2")
    assert rel < 1e-4, rel
    assert int(b.num_steps) < 0.6 * int(a.num_steps), (int(b.num_steps), int(a.num_steps))
    with pytest.raises(ValueError, match="solver"):
        simulate(sel, y0, 1.0, ts, solver="rk45")
    with pytest.raises(ValueError, match="jacobian_every"):
        simulate(sel, y0, 1.0, ts, solver="ros34pw2", jacobian_every=0)


@pytest.mark.full
def test_bdf_solver_matches_tsit5_at_high_speed(sel, jtrim):
    """At 75 m/s (Tsit5 stability-limited by the fast tyre/twist/slip poles) the BDF path
    agrees with Tsit5 and needs far fewer field evaluations (5 s from the trim with a 5 mm
    bounce offset, the benchmark's case: its steps are accuracy-limited in the first
    seconds' transient, 573 evaluations against Tsit5's 1207 over the first 2 s, and grow
    once it has decayed, while Tsit5 stays stability-limited), and rejects the options
    that only the diffrax solvers have."""
    y0, ts, a, b, rel = _bounce_against_tsit5(sel, jtrim, 75.0, 5.0, 51, "bdf")
    assert rel < 1e-4, rel
    assert int(b.stats["status"]) == 0
    tsit5_evals = 6 * int(a.num_steps) + 1
    bdf_evals = int(b.stats["nfev"]) + (len(sel.state_names) + 1) * int(b.stats["njev"])
    assert bdf_evals < tsit5_evals / 3, (bdf_evals, tsit5_evals)
    with pytest.raises(ValueError, match="constant_step_s"):
        simulate(sel, y0, 1.0, ts, solver="bdf", constant_step_s=1e-3)
    import diffrax

    with pytest.raises(ValueError, match="adjoint"):
        simulate(sel, y0, 1.0, ts, solver="bdf", adjoint=diffrax.ForwardMode())


@pytest.mark.full
def test_gradients_of_simulated_roll(calibrated, jtrim):
    """d roll(0.5 s)/d{x of p21, front pKy1, main-frame mass} after a 3 N m steer-torque
    step at 20 m/s, by forward-mode autodiff through diffrax, against central differences
    with one Richardson step (relative error below 2e-8)."""
    import diffrax

    m0 = SELModel(calibrated)
    tr = jtrim(m0, jnp.array(20.0), jnp.array(0.0), Inputs(da_m=0.015))
    inp = eqx.tree_at(lambda i: i.steer_torque_Nm, tr.inputs, jnp.array(3.0))
    p = calibrated

    def roll_at(th):
        pp = eqx.tree_at(
            lambda q: (q.points.p21, q.front_tyre.mf["pKy1"], q.bodies.main_frame.mass_kg),
            p, (p.points.p21.at[0].set(th[0]), th[1], th[2]))
        sim = simulate(SELModel(pp), tr.y, 0.5, jnp.array([0.0, 0.5]), inputs=inp,
                       adjoint=diffrax.ForwardMode(), rtol=1e-10, atol=1e-12)
        return sim.ys[-1, m0.index("roll")]

    th = jnp.array([p.points.p21[0], p.front_tyre.mf["pKy1"], p.bodies.main_frame.mass_kg])
    J = eqx.filter_jit(jax.jacfwd(roll_at))(th)
    f = eqx.filter_jit(roll_at)
    def cd(i, h):
        e = jnp.zeros(3).at[i].set(h)
        return (float(f(th + e)) - float(f(th - e))) / (2 * h)

    for i in range(3):
        # central differences at h = 1e-3 of the value with one Richardson step,
        # (4 D(h/2) - D(h)) / 3, error O(h^4). Plain differences at h are off by their
        # O(h^2) truncation, 1.02e-4, 1.0e-5, 1.4e-7 (p21 x, pKy1, mass); the combination by
        # 1.6e-9, 6.3e-9, 1.4e-11. What is left for pKy1 is the adaptive steps' noise: the
        # plain difference at h/5 departs from the h^2 scaling by 8.5e-9, i.e. about 3e-9
        # at h/2 (as 1/h), and the combination weighs D(h/2) by 4/3: the bound is 2e-8
        h = 1e-3 * abs(float(th[i]))
        fd = (4 * cd(i, h / 2) - cd(i, h)) / 3
        err = abs(float(J[i]) - fd) / abs(fd)
        assert err < 2e-8, (i, float(J[i]), fd, err)


_CALIBRATION_SCRIPT = """
import json, sys
import equinox as eqx, numpy as np
import motovg_jax as mv
from motovg_jax.analysis import calibrate_free_length_trim, trim_continuation
from motovg_jax.models import Inputs, SELModel
sel = SELModel(mv.analysis.calibrate_rear_free_length(mv.default_parameters())[0])
cal, info = calibrate_free_length_trim(sel)
roll, h = np.deg2rad(15.0), 1e-5
th = []
for dl in (h, -h):
    mm = eqx.tree_at(lambda q: q.params.rear_unit.free_length_m, cal,
                     cal.params.rear_unit.free_length_m + dl)
    th.append(float(trim_continuation(mm, 75.0, roll, Inputs(da_m=0.015))["swingarm_angle"]))
info["fd"] = (th[0] - th[1]) / (2 * h)
print(json.dumps({k: v for k, v in info.items() if k != "newton_history"}))
"""


@pytest.mark.full
@pytest.mark.timeout(900)
def test_free_length_calibration_against_full_trim():
    """The full-trim calibration puts theta at 0.0794 rad at 75 m/s, 15 deg, da = 15 mm,
    its implicit-function derivative d theta / d free length matches central differences of
    two independent trims, and it reproduces the shipped calibration file.

    Runs in a fresh interpreter: compiling the value_and_grad-of-trim program late in the
    long test process aborted inside jaxlib 0.10.2's CPU compiler (Fatal Python error:
    Aborted, no message; the same program compiles fine in a fresh process; docs/roadmap.md).
    """
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _CALIBRATION_SCRIPT], capture_output=True,
                         text=True, timeout=850)
    assert out.returncode == 0, out.stderr[-2000:]
    info = strict_loads(out.stdout.strip().splitlines()[-1])
    assert abs(info["theta_rad"] - 0.0794) < 1e-9
    assert 0.32 < info["free_length_m"] < 0.36
    assert abs(info["fd"] - info["dtheta_dfree_length_rad_per_m"]) < 1e-5 * abs(info["fd"])
    shipped = mv.params.read_calibration()["rear_unit.free_length"]["value"]
    assert abs(info["free_length_m"] - shipped) < 1e-9


def test_generalised_forces_two_paths_agree(sel):
    """Cross-check: forces assembled from the mass-matrix partial velocities equal the
    virtual-power (reverse-mode) assembly, away from any symmetry."""
    from motovg_jax import multibody as mb
    from motovg_jax.analysis._trim import initial_guess

    m = sel
    y = (initial_guess(m, 30.0, 0.2).at[m.index("steer_rate")].set(0.3)
         .at[m.index("rear_Fy")].set(100.0).at[m.index("v")].set(0.5))
    q, nu = m.full_coordinates(y), m.full_speeds(y)
    inp = Inputs(steer_torque_Nm=2.0, drive_torque_Nm=50.0, da_m=0.015, da_dot_m_s=0.1)
    ty = m.tyre_forces(q, nu, y[21:25], jnp.zeros(2), jnp.zeros(2))
    mass, inertia = m.masses_inertias()
    _, _, part = mb.mass_matrix_and_bias(m.kinematics, m.qdot, mass, inertia, q, nu,
                                         return_partials=True)
    q1 = m.generalised_forces(q, nu, inp, ty)
    q2 = m.generalised_forces(q, nu, inp, ty, part)
    assert float(jnp.max(jnp.abs(q1 - q2))) < 1e-10 * float(jnp.max(jnp.abs(q1)))


def test_small_products_and_factored_kinematics(sel):
    """The broadcast small products equal ``@``; the closed-form Rz Rx Ry equals the
    product of the three rotations; the factored kinematics (R_main, R_rel) gives the same
    rotations, velocities and mass matrix as the plain (R, P) form."""
    from motovg_jax import multibody as mb
    from motovg_jax.analysis._trim import initial_guess

    rng = np.random.default_rng(3)
    a, b, x = (jnp.asarray(rng.normal(size=s)) for s in ((4, 3, 5), (4, 5, 2), (4, 5)))
    np.testing.assert_allclose(mb.mm(a, b), a @ b, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(mb.mv(a, x), jnp.einsum("bij,bj->bi", a, x), rtol=1e-14,
                               atol=1e-14)
    ang = jnp.asarray(rng.normal(size=3))
    np.testing.assert_allclose(mb.rot_zxy(*ang),
                               mb.rot_z(ang[0]) @ mb.rot_x(ang[1]) @ mb.rot_y(ang[2]),
                               atol=1e-15)
    m = sel
    y = (initial_guess(m, 30.0, 0.3).at[m.index("steer_rate")].set(0.3)
         .at[m.index("twist")].set(0.01).at[m.index("pitch_rate")].set(0.2)
         .at[m.index("v")].set(0.5))
    q, nu = m.full_coordinates(y), m.full_speeds(y)
    R0, rel, P = m.kinematics_factored(q)
    R, P2 = m.kinematics(q)
    np.testing.assert_allclose(R, jnp.einsum("ij,bjk->bik", R0, rel), atol=1e-15)
    np.testing.assert_allclose(P, P2, atol=1e-15)
    v1, w1 = mb.body_velocities(m.kinematics, m.qdot, q, nu)
    v2, w2 = mb.body_velocities(m.kinematics_factored, m.qdot, q, nu)
    np.testing.assert_allclose(v1, v2, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(w1, w2, rtol=1e-13, atol=1e-13)
    # against vee(R_dot R^T) with the full product, the textbook definition
    Rd = jax.jvp(lambda qq: m.kinematics(qq)[0], (q,), (m.qdot(q, nu),))[1]
    np.testing.assert_allclose(w1, mb.vee(Rd @ jnp.swapaxes(R, -1, -2)), atol=1e-13)
    mass, inertia = m.masses_inertias()
    M1, h1 = mb.mass_matrix_and_bias(m.kinematics, m.qdot, mass, inertia, q, nu)
    M2, h2 = mb.mass_matrix_and_bias(m.kinematics_factored, m.qdot, mass, inertia, q, nu)
    np.testing.assert_allclose(M1, M2, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(h1, h2, rtol=1e-12, atol=1e-11)
    np.testing.assert_allclose(M1, M1.T, atol=1e-12)
