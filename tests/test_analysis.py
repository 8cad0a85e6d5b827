"""Trim, linearisation, mode tracking, grids, gradients and the analysis CLI.

Compiled programs are shared: every 69-speed single-roll sweep (the tests, `motovg sweep`,
`motovg modes`, `motovg nyquist`) is the same compiled program.
"""


import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import strict_loads

import motovg_jax as mv
from motovg_jax.analysis import (
    closed_loop_matrix,
    damping_ratio,
    grid_modes,
    linearise,
    mode_eigenvalue,
    point_line,
    stack_models,
    sweep_grid,
    sweep_parameter_sets,
    track_modes,
    trim_continuation,
    trim_unknowns,
)
from motovg_jax.analysis._trim_sim import compare_trims, trim_by_simulation
from motovg_jax.app.cli import main
from motovg_jax.forces import ACTUATOR_PATHS
from motovg_jax.models import DEFAULT_ACTUATOR_PATH, Inputs, SELModel

SPEEDS = np.linspace(7.0, 75.0, 69)
ROLL15 = np.deg2rad(15.0)


@pytest.fixture(scope="session")
def model():
    return SELModel(mv.calibrated_parameters())


@pytest.fixture(scope="session")
def line15(model):
    return sweep_grid(model, SPEEDS, [ROLL15])


@pytest.fixture(scope="session")
def modes15(model, line15):
    return grid_modes(line15, model.params)


@pytest.fixture(scope="session")
def jlin():
    return eqx.filter_jit(linearise)


@pytest.mark.parametrize("speed,roll_deg", [(75.0, 15.0), (30.0, 15.0), (50.0, 45.0)])
def test_trim_residual_and_calibrated_theta(model, speed, roll_deg):
    tr = trim_continuation(model, speed, np.deg2rad(roll_deg), Inputs(da_m=0.015))
    assert float(tr.residual) < 1e-9
    assert float(tr["u"]) == speed and abs(float(tr["roll"]) - np.deg2rad(roll_deg)) < 1e-15
    if (speed, roll_deg) == (75.0, 15.0):  # the calibration target of the shipped file
        assert abs(float(tr["swingarm_angle"]) - 0.0794) < 1e-9


@pytest.mark.timeout(900)
@pytest.mark.parametrize("speed,roll_deg", [(30.0, 15.0), (30.0, 30.0), (30.0, 45.0)])
def test_trim_agrees_with_simulation_with_trim_loops(model, speed, roll_deg):
    """The paper's method: run the PI/PID trim loops from a neighbouring trim (3 deg less
    roll, 1 m/s slower, the loops' feed-forward torques not the trim's) for 30 s; the
    settled state equals the Newton trim to 1e-6 in every state (|dy| / (1 + |y|)).
    Conditions where every mode is stable (wobble is unstable above ~41 m/s with this
    parameter set, so 75 m/s cannot settle: docs/analysis.md)."""
    roll = np.deg2rad(roll_deg)
    tr = trim_continuation(model, speed, roll, Inputs(da_m=0.015))
    start = trim_continuation(model, speed, roll - np.deg2rad(3.0), Inputs(da_m=0.015))
    y0 = start.y.at[model.index("u")].set(speed - 1.0)
    sim = trim_by_simulation(model, speed, roll, y0, Inputs(da_m=0.015), t1_s=30.0)
    d = compare_trims(model, tr, sim)
    assert d["max_scaled_diff"] < 1e-6, d
    assert d["steer_torque_diff_Nm"] < 1e-6 and d["drive_torque_diff_Nm"] < 1e-4, d
    # and it did move: the start was far from the trim
    assert float(jnp.max(jnp.abs(y0 - tr.y))) > 1e-2


def test_grid_equals_point_by_point(model, line15, jlin):
    assert bool(np.all(np.asarray(line15.converged)))
    assert float(np.max(np.asarray(line15.residual))) < 1e-8
    comp = mv.CompensatorParams()
    for k in (0, 40, 68):
        tr = trim_continuation(model, SPEEDS[k], ROLL15, Inputs(da_m=0.015))
        assert np.allclose(np.asarray(tr.y), np.asarray(line15.y[0, k]), rtol=1e-7, atol=1e-8)
        lin = jlin(model, tr.y, tr.inputs)
        for ev_grid, A in ((line15.eig_nominal[0, k], lin.A),
                           (line15.eig_controlled[0, k], closed_loop_matrix(lin, comp))):
            ev = np.linalg.eigvals(np.asarray(A))
            eg = np.asarray(ev_grid)
            d = max(np.min(np.abs(eg - x)) / max(1.0, abs(x)) for x in ev)
            assert d < 1e-6, (k, d)


def test_mode_names_stable_along_69_speeds(model, line15, modes15):
    nom, ctl = modes15["nominal"][0], modes15["controlled"][0]
    for name in ("weave", "wobble", "capsize", "rider lean", "frame twist"):
        assert name in nom, name
        assert np.all(np.isfinite(nom[name])), name
    # every point names exactly one eigenvalue pair weave and one wobble
    for names in modes15["names_nominal"][0]:
        assert names.count("weave") == 2 and names.count("wobble") == 2
    # continuity along 1 m/s steps: steps below 2.5 rad/s (the wobble moves ~1.8 rad/s per
    # m/s at 7-12 m/s) and no isolated jump (second differences below 0.5; a one-point
    # glitch of size d gives ~2d)
    for name in ("weave", "wobble"):
        for tab in (nom, ctl):
            assert np.max(np.abs(np.diff(tab[name]))) < 2.5, name
            assert np.max(np.abs(np.diff(tab[name], 2))) < 0.5, name
    # the weave frequency rises with speed (paper: 9 -> 27.5 rad/s over 7 -> 75 m/s)
    w = np.abs(nom["weave"].imag)
    assert w[0] < 12 and w[-1] > 20
    # naming does not depend on the reference point of the tracking
    en, vn = np.asarray(line15.eig_nominal[0]), np.asarray(line15.vec_nominal[0])
    t2, _ = track_modes(en, vn, line15.lin_state_names, model.params, ref_index=40)
    for name in ("weave", "wobble"):
        assert np.allclose(t2[name], nom[name]), name
    # the controlled loop keeps the plant modes and adds the compensator's pair
    assert "compensator" in ctl
    assert np.max(np.abs(ctl["wobble"] - nom["wobble"]) / np.abs(nom["wobble"])) < 0.1


def test_weave_and_wobble_at_75_15_reported(modes15):
    """Not a paper-agreement test (see the reproduce summary): the named modes at the
    design point are where the bands say they are."""
    weave, wobble = modes15["nominal"][0]["weave"][-1], modes15["nominal"][0]["wobble"][-1]
    assert 15 < weave.imag < 35 and 35 < wobble.imag < 70


def test_compensator_acts_on_the_paper_yaw_rate(line15):
    """SEL's axes have z down: a steady turn at positive roll (leaning right) has a positive
    yaw rate there and a negative one in ours (z up). K(s) acts on the paper's yaw rate,
    psi_dot = YAW_RATE_SIGN * yaw_rate = -yaw_rate: the compensator's da row of the closed
    loop reads the yaw-rate state with the gain kc * YAW_RATE_SIGN (docs/compensator.md)."""
    from motovg_jax.analysis import Linearisation
    from motovg_jax.control import YAW_RATE_SIGN

    assert YAW_RATE_SIGN == -1.0
    assert np.all(np.asarray(line15["yaw_rate"][0]) < 0)  # right turns at +15 deg
    assert np.all(np.asarray(line15["roll"][0]) > 0)
    n = line15.A.shape[-1]
    lin = Linearisation(A=line15.A[0, -1], B=line15.B[0, -1], C=jnp.zeros((0, n)),
                        D=jnp.zeros((0, 8)), state_names=line15.lin_state_names,
                        input_names=line15.input_names)
    comp = mv.CompensatorParams()
    acl = np.asarray(closed_loop_matrix(lin, comp))
    r = line15.lin_state_names.index("yaw_rate")
    assert acl[-1, r] == pytest.approx(float(comp.kc) * YAW_RATE_SIGN, rel=1e-15)
    assert np.count_nonzero(acl[-1, :n]) == 1


def test_default_set_meets_the_identification_targets(modes15):
    """The shipped default set (reconstructed + calibration + identification) meets the
    identification protocol's targets at the design point: weave and wobble frequencies
    within 5 % of the paper's 27.5 and 47.9 rad/s and the wobble stable (docs/parameters.md,
    "Identification"; the paper's numbers, not our output)."""
    weave, wobble = modes15["nominal"][0]["weave"][-1], modes15["nominal"][0]["wobble"][-1]
    assert abs(abs(weave.imag) / 27.5 - 1) < 0.05
    assert abs(abs(wobble.imag) / 47.9 - 1) < 0.05
    assert weave.real < 0 and wobble.real <= -0.1  # the protocol's stability margin


def test_failed_points_are_flagged_not_raised(model, line15):
    """59.9 deg is beyond what the tyres can hold: those points report converged=False and
    NaN eigenvalues, without an exception (same compiled program); the failed line does not
    change its neighbour (the 15 deg line is bit for bit the 69-speed line's last five
    points, as in the test below), and every output says so: the loci's JSON (strict: the
    values are null) carries a status per point."""
    from motovg_jax.analysis import loci_data, root_loci
    from motovg_jax.app.io import dumps

    loci = root_loci(model, SPEEDS[-5:], [ROLL15, np.deg2rad(59.9)])
    good, bad = loci["lines"]
    np.testing.assert_array_equal(np.asarray(good.y[0]), np.asarray(line15.y[0, -5:]))
    np.testing.assert_array_equal(np.asarray(good.eig_nominal[0]),
                                  np.asarray(line15.eig_nominal[0, -5:]))
    conv = np.asarray(bad.converged[0])
    assert not conv.any()  # no speed holds 59.9 deg
    assert np.all(np.isnan(np.asarray(bad.eig_nominal[0])))
    assert loci["nominal"][1] == {} and "weave" in loci["nominal"][0]
    data = strict_loads(dumps(loci_data(loci)))
    assert data["status"] == [["converged"] * 5, ["not converged"] * 5]
    assert data["converged"] == [[True] * 5, [False] * 5]
    assert all(v is None or v >= 1e-7 for v in data["residual"][1])  # NaN -> null
    assert data["lines"][1]["nominal"] == {}


def test_every_number_of_speeds_runs_one_program(model, line15):
    """The grid runs one compiled program of SEGMENT continuation steps whatever the number
    of speeds: a 5-speed line after the 69-speed one compiles nothing (no
    backend compile over 0.5 s), and its trims are the 69-speed line's last five, bit for
    bit (the same path: roll steps at 75 m/s, then down)."""
    from helpers import BackendCompiles

    from motovg_jax.analysis._grid import SEGMENT

    assert SEGMENT < len(SPEEDS)  # the 69-speed line ran in several segments
    with BackendCompiles() as c:
        short = sweep_grid(model, SPEEDS[-5:], [ROLL15])
    assert c.big(0.5) == 0, c.times
    np.testing.assert_array_equal(np.asarray(short.y[0]), np.asarray(line15.y[0, -5:]))
    np.testing.assert_array_equal(np.asarray(short.converged), True)


@pytest.mark.full
def test_parameter_set_sweep_equals_single_sweeps(model, line15):
    soft = eqx.tree_at(lambda m: m.params.twist.stiffness_Nm_per_rad, model,
                       0.5 * model.params.twist.stiffness_Nm_per_rad)
    both = sweep_parameter_sets(stack_models([model, soft]), SPEEDS, [ROLL15])
    single_soft = sweep_grid(soft, SPEEDS, [ROLL15])
    for i, ref in ((0, line15), (1, single_soft)):
        assert np.allclose(np.asarray(both.y[i]), np.asarray(ref.y), rtol=1e-9, atol=1e-10)
        assert np.allclose(np.sort_complex(np.asarray(both.eig_nominal[i]).ravel()),
                           np.sort_complex(np.asarray(ref.eig_nominal).ravel()), rtol=1e-7,
                           atol=1e-7)
    # the two parameter sets do differ
    assert not np.allclose(np.asarray(both.eig_nominal[0]), np.asarray(both.eig_nominal[1]))
    # a poisoned set (NaN twist stiffness: every trim fails) never changes its neighbour's
    # results: set 0 is bit for bit the same as beside the soft set (the same program)
    nan = eqx.tree_at(lambda m: m.params.twist.stiffness_Nm_per_rad, model,
                      jnp.asarray(jnp.nan))
    pois = sweep_parameter_sets(stack_models([model, nan]), SPEEDS, [ROLL15])
    for f in ("y", "eig_nominal", "eig_controlled", "converged", "residual", "A", "B"):
        np.testing.assert_array_equal(np.asarray(getattr(pois, f)[0]),
                                      np.asarray(getattr(both, f)[0]), err_msg=f)
    assert not np.asarray(pois.converged[1]).any()  # its status: every point failed
    assert np.all(np.isnan(np.asarray(pois.eig_nominal[1])))


def test_grid_input_errors(model):
    with pytest.raises(ValueError, match="speeds_m_s"):
        sweep_grid(model, [20.0, 10.0], [ROLL15])
    with pytest.raises(ValueError, match="rolls_rad"):
        sweep_grid(model, SPEEDS, [np.deg2rad(70.0)])
    with pytest.raises(ValueError, match="no converged point"):
        track_modes(np.full((3, 2), np.nan + 0j), np.zeros((3, 2, 2)), ("a", "b"),
                    model.params)


@pytest.mark.full
@pytest.mark.timeout(900)
def test_weave_damping_gradients_match_central_differences(model, line15, modes15):
    """d zeta_weave (controlled, 75 m/s, 15 deg) / d (kc, zeta, omega, da0, x of p13)
    by forward mode through trim (implicit function) + jacfwd + eigvals, vs central
    differences: relative error below 1e-5."""
    comp = mv.CompensatorParams()
    lam_ref = modes15["controlled"][0]["weave"][-1]
    y_guess = line15.y[0, -1]
    p13 = model.params.points.p13

    def zeta(x):
        c = eqx.tree_at(lambda c: (c.kc, c.zeta, c.omega_rad_s), comp, (x[0], x[1], x[2]))
        mm = eqx.tree_at(lambda q: q.params.points.p13, model, p13.at[0].set(x[4]))
        return damping_ratio(mode_eigenvalue(mm, c, x[3], 75.0, ROLL15, y_guess, lam_ref))

    x0 = jnp.array([comp.kc, comp.zeta, comp.omega_rad_s, 0.015, p13[0]])
    f = eqx.filter_jit(zeta)
    g = np.asarray(eqx.filter_jit(jax.jacfwd(zeta))(x0))
    assert abs(float(f(x0)) - float(damping_ratio(lam_ref))) < 1e-9
    steps = [1e-4, 1e-5, 1e-3, 1e-6, 1e-5]  # ~1e-5 of each variable's scale
    for i, h in enumerate(steps):
        e = jnp.zeros(5).at[i].set(h)
        fd = (float(f(x0 + e)) - float(f(x0 - e))) / (2 * h)
        assert abs(fd - g[i]) < 1e-5 * abs(g[i]), (i, g[i], fd)
    assert np.all(np.abs(g) > 1e-4)  # every variable moves the weave damping


def _run(capsys, *argv):
    rc = main(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_cli_trim_json(capsys):
    rc, out, _ = _run(capsys, "trim", "--speed", "75", "--roll", "15", "--json")
    assert rc == 0
    d = strict_loads(out)
    assert d["residual"] < 1e-9
    assert abs(d["state"]["swingarm_angle"] - 0.0794) < 1e-9
    assert d["drive_torque_Nm"] > 0
    assert d["actuator_path"] == DEFAULT_ACTUATOR_PATH
    # the other path: recorded, and the trim (da_dot = 0) is the same machine
    other = next(p for p in ACTUATOR_PATHS if p != DEFAULT_ACTUATOR_PATH)
    rc, out, _ = _run(capsys, "trim", "--speed", "75", "--roll", "15", "--json",
                      "--actuator-path", other)
    e = strict_loads(out)
    assert rc == 0 and e["actuator_path"] == other
    assert e["state"] == d["state"]
    rc, out, err = _run(capsys, "trim", "--speed", "75", "--actuator-path", "damper")
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "`--actuator-path` must be one of ['spring', 'unit'], got 'damper'" in err


@pytest.fixture(scope="session")
def line15_other(model):
    """The 15 deg line on the actuator path that is not the default (the same compiled
    program as ``line15``: the damper coupling is an array of the model)."""
    other = next(p for p in ACTUATOR_PATHS if p != model.actuator_path)
    return sweep_grid(SELModel(model.params, actuator_path=other), SPEEDS, [ROLL15])


def test_gradient_wrt_model_damper_coupling(model, line15):
    """The model's damper coupling is differentiable: d(vector field)/d kappa by forward
    mode against central differences, at a trimmed state with the actuator moving
    (da_dot = 0.3 m/s), at both ends and inside; and zero with the actuator at rest."""
    y, k = line15.y[0, -1], -1

    def field(kappa, da_dot):
        m = SELModel(model.params, damper_coupling=kappa)
        inp = Inputs(steer_torque_Nm=line15.steer_torque_Nm[0, k],
                     drive_torque_Nm=line15.drive_torque_Nm[0, k], da_m=0.015,
                     da_dot_m_s=da_dot)
        return m.vector_field(0.0, y, inp)

    f = jax.jit(field)
    df = jax.jit(lambda kappa, dd: jax.jvp(lambda q: field(q, dd), (kappa,), (1.0,))[1])
    h = 1e-3
    for kappa in (0.0, 0.5, 1.0):
        fd = (np.asarray(f(kappa + h, 0.3)) - np.asarray(f(kappa - h, 0.3))) / (2 * h)
        ad = np.asarray(df(kappa, 0.3))
        assert np.max(np.abs(ad)) > 1.0, kappa  # the damper does feel the actuator
        assert np.max(np.abs(ad - fd)) < 1e-7 * np.max(np.abs(ad)), kappa
    assert float(np.max(np.abs(np.asarray(df(0.5, 0.0))))) == 0.0


def test_actuator_path_input_columns(model, line15, line15_other):
    """Each actuator path pinned by a physical fact computed here from the parameters: with
    'spring' the da_dot column of B is zero; with 'unit', B_da_dot = tau B_da row by row,
    tau = c / (k + Fs / l) (both act through the suspension moment only: dM/d da_dot =
    -c dl/dda dl/dtheta, dM/d da = -(k + Fs / l) dl/dda dl/dtheta, eqs 2-4 and 7). The
    nominal machine (trim, A, B_da) is the same on both."""
    lines = {model.actuator_path: line15,
             next(p for p in ACTUATOR_PATHS if p != model.actuator_path): line15_other}
    u, sp = lines["unit"], lines["spring"]
    i_da, i_dd = u.input_names.index("da_m"), u.input_names.index("da_dot_m_s")
    assert np.all(np.asarray(u.converged)) and np.all(np.asarray(sp.converged))
    np.testing.assert_array_equal(np.asarray(u.y), np.asarray(sp.y))
    np.testing.assert_array_equal(np.asarray(u.A), np.asarray(sp.A))
    np.testing.assert_array_equal(np.asarray(u.B[..., i_da]), np.asarray(sp.B[..., i_da]))
    assert float(np.max(np.abs(np.asarray(sp.B[..., i_dd])))) == 0.0
    ru = model.params.rear_unit
    k, c, free = (float(x) for x in (ru.stiffness_N_per_m, ru.damping_Ns_per_m,
                                      ru.free_length_m))
    theta = np.asarray(u["swingarm_angle"][0])
    for j in (0, 34, 68):
        l = float(mv.geometry.spring_length(model.params, theta[j], 0.015))
        tau = c / (k + k * (free - l) / l)
        b_da, b_dd = np.asarray(u.B[0, j, :, i_da]), np.asarray(u.B[0, j, :, i_dd])
        assert np.max(np.abs(b_da)) > 1.0
        assert np.max(np.abs(b_dd - tau * b_da)) < 1e-9 * np.max(np.abs(b_dd)), j
    assert 0.17 < tau < 0.18  # docs/compensator.md: 0.176 s at 75 m/s, 15 deg
    np.testing.assert_allclose(np.asarray(u.eig_nominal), np.asarray(sp.eig_nominal))
    assert np.max(np.abs(np.asarray(u.eig_controlled) - np.asarray(sp.eig_controlled))) > 0.1


def test_cli_set_overrides_a_parameter(capsys):
    """--set KEY=VALUE changes the set the command uses (and says so): a stiffer rear unit
    holds the swing arm further from the bump stop at the same free length, i.e. theta
    rises above the calibrated 0.0794 rad; errors name the key, exit 2, no traceback."""
    rc, out, _ = _run(capsys, "trim", "--speed", "75", "--roll", "15", "--json",
                      "--set", "rear_unit.stiffness=70000")
    d = strict_loads(out)
    assert rc == 0 and d["residual"] < 1e-9
    assert d["state"]["swingarm_angle"] > 0.0794 + 1e-3
    assert "rear_unit.stiffness=70000.0" in d["parameters"]
    for bad, msg in (("twist.stifness=1", "unknown parameter key 'twist.stifness'"),
                     ("twist.stiffness=abc", "'twist.stiffness' must be one number"),
                     ("points.p13=0.4", "'points.p13' must be X,Z"),
                     ("twist.stiffness=-1", "'twist.stiffness' = -1.0 N m/rad: must be > 0")):
        rc, out, err = _run(capsys, "trim", "--speed", "75", "--roll", "15", "--set", bad)
        assert rc == 2 and msg in err and "Traceback" not in err and out == "", (bad, err)


def test_cli_trim_error_names_condition(capsys):
    rc, _, err = _run(capsys, "trim", "--speed", "30", "--roll", "59.9")
    assert rc == 1 and "30.0 m/s" in err and "59.9 deg" in err and "residual" in err  # failed
    rc, _, err = _run(capsys, "trim", "--speed", "300", "--roll", "15")
    assert rc == 2 and "--speed" in err


def test_cli_modes_sweep_nyquist(capsys, tmp_path, modes15):
    rc, out, _ = _run(capsys, "modes", "--speed", "75", "--roll", "15", "--json")
    assert rc == 0
    d = strict_loads(out)
    names = {m["name"]: m for m in d["modes"]}
    w = modes15["nominal"][0]["weave"][-1]
    assert abs(names["weave"]["imag_rad_s"] - w.imag) < 1e-6
    assert abs(names["weave"]["frequency_hz"] - w.imag / (2 * np.pi)) < 1e-6
    assert "wobble" in names and "damping_ratio" in names["wobble"]
    rc, out, _ = _run(capsys, "modes", "--speed", "75", "--roll", "15", "--route", "fused",
                      "--json")  # the other route: the same modes
    assert rc == 0
    for m in strict_loads(out)["modes"]:
        assert abs(m["real_1_s"] - names[m["name"]]["real_1_s"]) < 1e-9, m["name"]
        assert abs(m["imag_rad_s"] - names[m["name"]]["imag_rad_s"]) < 1e-9, m["name"]
    rc, out, _ = _run(capsys, "modes", "--speed", "75", "--roll", "15", "--controlled",
                      "--json")
    assert rc == 0 and "compensator" in {m["name"] for m in strict_loads(out)["modes"]}
    rc, out, _ = _run(capsys, "sweep", "--roll", "15", "--n", "69", "--out",
                      str(tmp_path / "sw"), "--json")
    assert rc == 0
    s = strict_loads(out)
    assert s["converged"] == 69
    for f in ("sweep.json", "sweep.npz", "root_loci.png"):
        assert (tmp_path / "sw" / f).stat().st_size > 0
    with np.load(tmp_path / "sw" / "sweep.npz") as z:  # written through a file handle
        assert z["converged"].shape == (1, 69) and z["eig_nominal_roll0"].shape[0] == 69
    assert (tmp_path / "sw" / "root_loci.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((tmp_path / "sw").glob(".*.tmp"))  # no temporary file left behind
    data = strict_loads((tmp_path / "sw" / "sweep.json").read_text())
    assert data["status"] == [["converged"] * 69]  # a status per point
    assert np.allclose(data["lines"][0]["nominal"]["weave"]["im"],
                       modes15["nominal"][0]["weave"].imag)
    # the summary's count of speeds where K(s) damps the weave better, recomputed from the
    # written eigenvalues, and the wobble's largest relative change of damping ratio
    ln = data["lines"][0]
    lam = {(c, m): np.array(ln[c][m]["re"]) + 1j * np.array(ln[c][m]["im"])
           for c in ("nominal", "controlled") for m in ("weave", "wobble")}
    z = {k: -v.real / np.abs(v) for k, v in lam.items()}
    better = int(np.sum(z["controlled", "weave"] > z["nominal", "weave"]))
    assert s["K_improves_weave_15deg"] == f"{better} of 69"
    dz = np.abs(z["controlled", "wobble"] / z["nominal", "wobble"] - 1)
    assert abs(s["wobble_max_rel_zeta_change_15deg"] - dz.max()) < 1e-12
    assert data["actuator_path"] == s["actuator_path"] == DEFAULT_ACTUATOR_PATH
    rc, out, _ = _run(capsys, "nyquist", "--speed", "75", "--roll", "15", "--out",
                      str(tmp_path / "ny" / "fig6.png"), "--json")
    assert rc == 0
    n = strict_loads(out)
    assert (tmp_path / "ny" / "fig6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "ny" / "fig6.csv").read_text().startswith("omega_rad_s,G_re,")
    csv = np.loadtxt(tmp_path / "ny" / "fig6.csv", delimiter=",", skiprows=1)
    assert csv.shape[1] == 5 and np.all(np.isfinite(csv))
    assert 0 <= n["phase_needed_deg"] < 360
    assert abs(n["weave_imag_rad_s"] - w.imag) < 1e-6


def _matched(a, b):
    """max over the points of |a - nearest b| for two eigenvalue arrays (points, n)."""
    return max(np.max(np.min(np.abs(x[:, None] - y[None, :]), axis=1))
               for x, y in zip(a, b, strict=True))


#: The real modes whose names the tracking decides by exact ties on the 15 deg line below
#: 51 m/s (where two of them meet and form a complex pair): reversing the order of eig's
#: eigenvalues swaps capsize / speed at 7-51 m/s, front wheel hop / rear lateral lag at
#: 7-35 m/s and rear wheel hop / rear drive line at 7-33 m/s (docs/analysis.md)
TIED = ("capsize", "speed", "front wheel hop", "rear wheel hop", "rear drive line",
        "rear lateral lag")


def _same_lines(model, k, f, tied=()):
    """Two GridResults are the same line: trims, A, B, eigenvalues, names and named modes;
    the modes in ``tied`` must agree as a set at every point (their names may swap where
    the tracking ties)."""
    assert np.all(np.asarray(k.converged)) and np.all(np.asarray(f.converged))
    assert k.y.shape == f.y.shape
    for name in ("y", "steer_torque_Nm", "drive_torque_Nm", "A", "B"):
        a, b = np.asarray(getattr(k, name)), np.asarray(getattr(f, name))
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b)), name
    for name in ("eig_nominal", "eig_controlled"):
        a, b = np.asarray(getattr(k, name))[0], np.asarray(getattr(f, name))[0]
        assert _matched(a, b) <= 1e-9 * np.max(np.abs(b)), name
    assert np.max(np.asarray(k.residual)) < 1e-7
    gk, gf = grid_modes(k, model.params), grid_modes(f, model.params)
    for kind in ("names_nominal", "names_controlled"):  # the same names at every point
        assert ([sorted(n) for n in gk[kind][0]] == [sorted(n) for n in gf[kind][0]]), kind
    for kind in ("nominal", "controlled"):
        tk, tf = gk[kind][0], gf[kind][0]
        assert set(tk) == set(tf), kind
        for mode, lam in tf.items():
            if mode not in tied:
                assert np.max(np.abs(tk[mode] - lam)) < 1e-9, (kind, mode)
        group = [m for m in tied if m in tf]
        if group:
            a, b = (np.sort(np.stack([t[m] for m in group]), axis=0) for t in (tk, tf))
            assert np.max(np.abs(a - b)) < 1e-9, (kind, group)


def test_point_line_routes_agree(model, line15):
    """The kernel route (one compiled point kernel, Newton on the host) and the fused route
    (the grid's segment program) give the same lines: trims, A, B, eigenvalues and the mode
    names, on the tracking line of 75 m/s and on the 7 -> 75 m/s line of Fig. 9."""
    k = point_line(model, 75.0, ROLL15, route="kernel")
    f = point_line(model, 75.0, ROLL15, route="fused")
    assert k.y.shape == (1, 69, len(model.state_names))
    _same_lines(model, k, f)  # 75-76 m/s: no ties, every name checked
    _same_lines(model, sweep_grid(model, SPEEDS, [ROLL15], route="kernel"), line15,
                tied=TIED)
    for call in (lambda: point_line(model, 75.0, ROLL15, route="fast"),
                 lambda: sweep_grid(model, SPEEDS, [ROLL15], route="fast"),
                 lambda: mv.root_loci(model, SPEEDS, [ROLL15], route="fast")):
        with pytest.raises(ValueError, match="`route` must be one of"):
            call()


def test_point_line_routes_flag_the_same_failures(model, capsys):
    """Failures by both routes: at 56 deg on an 18-speed 7 -> 75 m/s line the tyres hold
    the middle speeds only (7 m/s and 67-75 m/s fail, the continuation carrying the last
    good trim past them); both routes flag the same points, agree on the converged ones,
    and give a failed point the same values (NaN trim and eigenvalues, A = -I, B = 0 and
    the eigenvectors of that plant). At 59.9 deg no trim of the 30 -> 75 m/s tracking line
    holds, and ``motovg modes`` exits 1 naming the point."""
    speeds = np.linspace(7.0, 75.0, 18)
    k, f = (sweep_grid(model, speeds, [np.deg2rad(56.0)], route=r) for r in ("kernel", "fused"))
    ok = np.asarray(f.converged[0])
    np.testing.assert_array_equal(np.asarray(k.converged[0]), ok)
    assert 0 < ok.sum() < ok.size and not ok[0] and not ok[-1]  # a mixed line
    for name in ("y", "steer_torque_Nm", "drive_torque_Nm", "A", "B"):
        a, b = np.asarray(getattr(k, name))[0], np.asarray(getattr(f, name))[0]
        assert np.max(np.abs(a[ok] - b[ok])) <= 1e-9 * np.max(np.abs(b[ok])), name
    for name in ("steer_torque_Nm", "drive_torque_Nm", "residual"):
        assert np.all(np.isnan(np.asarray(getattr(k, name))[0][~ok])), name
        assert np.all(np.isnan(np.asarray(getattr(f, name))[0][~ok])), name
    unknowns = [model.index(n) for n in trim_unknowns(model)]  # NaN; speed, roll held
    for r in (k, f):
        assert np.all(np.isnan(np.asarray(r.y)[0][~ok][:, unknowns]))
    for name in ("y", "A", "B", "vec_nominal", "vec_controlled"):
        a, b = np.asarray(getattr(k, name))[0], np.asarray(getattr(f, name))[0]
        np.testing.assert_allclose(a[~ok], b[~ok], rtol=0, atol=1e-12, equal_nan=True,
                                   err_msg=name)
    for name in ("eig_nominal", "eig_controlled"):
        a, b = np.asarray(getattr(k, name))[0], np.asarray(getattr(f, name))[0]
        assert np.all(np.isnan(a[~ok])) and np.all(np.isnan(b[~ok])), name
        assert _matched(a[ok], b[ok]) <= 1e-9 * np.max(np.abs(b[ok])), name
    for route in ("kernel", "fused"):
        res = point_line(model, 30.0, np.deg2rad(59.9), route=route)
        assert not np.any(np.asarray(res.converged)), route
        assert np.all(np.isnan(np.asarray(res.eig_nominal))), route
        assert np.all(np.isnan(np.asarray(res.eig_controlled))), route
    rc, out, err = _run(capsys, "modes", "--speed", "30", "--roll", "59.9")
    assert rc == 1 and out == "" and "30.0 m/s" in err and "did not converge" in err
    assert "Traceback" not in err


def _const_road(s, h):
    return jnp.zeros_like(s) + (0.0 if h is None else h)


def test_linearisation_road_inputs_and_outputs(model, line15):
    """The road columns of B against a central difference of the vector field under a road
    raised under both wheels; C selects the named outputs."""
    import dataclasses

    m = dataclasses.replace(model, road=_const_road)
    y, k = line15.y[0, -1], -1
    inp = Inputs(steer_torque_Nm=line15.steer_torque_Nm[0, k],
                 drive_torque_Nm=line15.drive_torque_Nm[0, k], da_m=0.015)
    lin = eqx.filter_jit(linearise)(m, y, inp, ("yaw_rate", "roll"), 0.0)
    keep = [m.index(n) for n in lin.state_names]
    f = jax.jit(lambda h: m.vector_field(0.0, y, inp, h)[jnp.array(keep)])
    h = 1e-6
    fd = (np.asarray(f(h)) - np.asarray(f(-h))) / (2 * h)
    both = np.asarray(lin.B[:, lin.input("rear_road_m")] + lin.B[:, lin.input("front_road_m")])
    assert np.max(np.abs(fd - both)) < 1e-5 * np.max(np.abs(both))
    assert np.max(np.abs(both)) > 1.0  # the road does push the machine
    assert lin.C.shape == (2, len(lin.state_names)) and lin.D.shape == (2, 8)
    assert float(lin.C[lin.output("roll"), lin.state("roll")]) == 1.0
    with pytest.raises(ValueError, match="outputs"):
        linearise(m, y, inp, ("no_such_state",))


@pytest.mark.full
@pytest.mark.timeout(900)
def test_cli_force_json_strict_with_status(capsys, tmp_path):
    """``motovg force --json``: strict JSON (a half time that is not finite is null, and the
    status beside it says why), the run files written atomically and readable."""
    out = tmp_path / "force"
    rc, text, err = _run(capsys, "force", "--speed", "75", "--roll", "15", "--out", str(out),
                         "--json")
    assert rc == 0, err
    d = strict_loads(text)
    for tag in ("unc", "ctl"):
        status = d[f"{tag}_half_time_status"]
        assert status in ("decaying", "not decaying", "too few peaks") or status.startswith(
            "run failed"), status
        assert (d[f"{tag}_half_time_s"] is None) == (status != "decaying"), (tag, d)
        assert d[f"{tag}_finite"] is True
    assert d["ctl_half_time_status"] == "decaying"  # K(s) damps the forced weave (§IV-B)
    for f in ("uncontrolled.npz", "controlled.npz"):
        with np.load(out / f) as z:
            assert z["t_s"].ndim == 1 and np.all(np.isfinite(z["yaw_rate"]))
    for f in ("fig12_forced_response.png", "fig13_actuator.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))
