"""Design optimisation: gradients (forward-mode output Jacobian and reverse-mode
loss gradient) vs central differences at three random feasible designs for every design
variable, the optimiser, the landscape cross-check, errors.

The tests that compile the design programs (2-3 min and 7-8 GB each while compiling) are
marked ``heavy``: the long tier executes them in two fresh interpreters
(:func:`test_heavy_design_tests_in_a_fresh_process`).
In a long-lived xdist worker, compiling the reverse-mode program (value_and_grad through
the trim) segfaulted jaxlib 0.10.2's CPU compiler (backend_compile_and_load), as the
calibration test's value_and_grad-of-trim program had aborted before (tests/test_model.py);
in a fresh process both compile. Run them directly with ``pytest -m heavy -n0
tests/test_design.py`` (about 25 min; in two processes, see the runner test)."""


import numpy as np
import pytest
from helpers import strict_loads

import motovg_jax as mv
from motovg_jax import app as motovg_app
from motovg_jax import design as D
from motovg_jax.analysis import linearise
from motovg_jax.models import SELModel

POINTS = [(75.0, np.deg2rad(15.0)), (65.0, np.deg2rad(30.0))]
# trims that may fail among the gradient test's random draws: none did (0 of 24); a
# failure inside the design box is a point where the optimiser would meet NaN outputs
MAX_FAILED_DRAWS = 0


#: the heavy tests' loss configuration (see ``problem``)
FIXTURE_CFG = {"actuator_limits": "relative", "forced_weave": False, "wobble_margin": 0.03}


@pytest.fixture(scope="module")
def problem():
    model = SELModel(mv.calibrated_parameters())
    spec = D.spec_at_points(model, POINTS)
    # the actuator limits relative to the paper design's proxies, so that the paper design
    # and the random designs around it are feasible starts (with the absolute limits the
    # paper design exceeds the travel); the outputs and their derivatives do not depend
    # on the choice, the absolute terms of the loss are checked in test_absolute_limits
    # (these tests check gradients, the optimiser's mechanics and the programs, not the
    # default protocol: the configuration they were written for, without the design-point
    # constraint and with the 0.03 wobble margin, keeps enough random draws feasible)
    cfg, sref = D.make_config(model, spec, forcing_index=0, **FIXTURE_CFG)
    return model, spec, cfg, sref


def _continued(model, spec, cfg, sref, x):
    """Evaluate at x with the references moved onto x's own eigenvalues (two passes)."""
    import equinox as eqx
    import jax.numpy as jnp

    ev = D.evaluate_design(x, model, spec, cfg, sref)
    sp = eqx.tree_at(lambda s: (s.refs, s.y), spec,
                     (jnp.asarray(ev.eigenvalues), jnp.asarray(ev.trim_y)))
    return D.evaluate_design(x, model, sp, cfg, sref), sp


@pytest.mark.timeout(1800)
@pytest.mark.heavy
def test_gradients_match_central_differences(problem):
    model, spec, cfg, sref = problem
    lo, hi = D.bounds_arrays()
    # three random designs that satisfy every constraint (bounds and g <= 0); up to 60
    # draws (with the identified parameter set 2 of the first 20 are feasible). A draw whose
    # trim fails is skipped, but counted: the trims must converge across the design box
    # (measured: 0 of the 24 draws it takes failed; MAX_FAILED_DRAWS)
    designs, failed, drawn = [], [], 0
    blend = [D.DESIGN_VARS.index(k) for k in D.BLEND_VARS]
    for x in D.random_designs(60, seed=0):
        drawn += 1
        # the blend gains at a tenth of the spread (+-0.6 m/rad, non-zero, so that their
        # derivatives are checked too): at the full +-6 m/rad few draws keep the actuator
        # within the paper design's proxies
        x[blend] *= 0.1
        x = np.clip(x, lo + 2e-4 * (hi - lo), hi - 2e-4 * (hi - lo))  # room for the steps
        try:
            ev, sp = _continued(model, spec, cfg, sref, x)
        except ValueError as e:  # a trim failed at this draw
            failed.append(f"draw {drawn}: {str(e)[:120]}")
            continue
        if ev.feasible:
            designs.append((x, ev, sp))
        if len(designs) == 3:
            break
    print(f"draws: {drawn}, trims failed: {len(failed)}")
    assert len(failed) <= MAX_FAILED_DRAWS, (drawn, failed)
    assert len(designs) == 3, (drawn, failed)
    assert not np.allclose(designs[0][0], designs[1][0])
    worst = worst_rev = 0.0
    worst_by_output = [0.0] * len(D.OUTPUT_NAMES)
    for x, ev, sp in designs:
        assert np.all(np.isfinite(ev.outputs))
        # the reverse-mode gradient of the loss (one backward pass, all variables)
        er = D.evaluate_design(x, model, sp, cfg, sref, mode="reverse")
        assert er.jacobian is None
        np.testing.assert_allclose(er.outputs, ev.outputs, rtol=1e-10, atol=1e-12)
        assert er.loss == pytest.approx(ev.loss, rel=1e-10)
        for v in range(len(D.DESIGN_VARS)):
            # central differences with one Richardson step (error O(h^4)): near a close
            # pair of modes (the compensator pole meets the rider-lean mode at some random
            # designs) plain O(h^2) differences were off by 5e-5 at h = 1e-4 of the range
            def cd(h):
                xp, xm = np.array(x), np.array(x)
                xp[v] += h
                xm[v] -= h
                ep = D.evaluate_design(xp, model, sp, cfg, sref)
                em = D.evaluate_design(xm, model, sp, cfg, sref)
                # the same mode was followed on both sides
                assert np.allclose(ep.eigenvalues, ev.eigenvalues, rtol=1e-2)
                return (ep.loss - em.loss) / (2 * h), (ep.outputs - em.outputs) / (2 * h)

            h = 1e-4 * (hi[v] - lo[v])
            (l1, o1), (l2, o2) = cd(h), cd(h / 2)
            fd_loss, fd_out = (4 * l2 - l1) / 3, (4 * o2 - o1) / 3
            e_loss = abs(ev.grad[v] - fd_loss) / max(abs(fd_loss), 1e-6)
            # every output (damping ratios, ride height, actuator proxies); relative to
            # each output's scale
            for o in range(len(D.OUTPUT_NAMES)):
                ref = np.max(np.abs(fd_out[:, o]))
                if ref < 1e-8 * max(1.0, np.max(np.abs(ev.outputs[:, o]))):
                    assert np.max(np.abs(ev.jacobian[:, o, v])) < 1e-6
                    continue
                e = np.max(np.abs(ev.jacobian[:, o, v] - fd_out[:, o])) / ref
                worst = max(worst, e)
                worst_by_output[o] = max(worst_by_output[o], e)
                assert e < 1e-5, (D.DESIGN_VARS[v], D.OUTPUT_NAMES[o], e)
            assert e_loss < 1e-5, (D.DESIGN_VARS[v], ev.grad[v], fd_loss)
            e_rev = abs(er.grad[v] - fd_loss) / max(abs(fd_loss), 1e-6)
            worst_rev = max(worst_rev, e_rev)
            assert e_rev < 1e-5, (D.DESIGN_VARS[v], "reverse", er.grad[v], fd_loss)
    print(f"worst relative error over 3 designs x {len(D.DESIGN_VARS)} variables x "
          f"{len(D.OUTPUT_NAMES)} outputs: {worst:.2e}; "
          f"reverse-mode loss gradient: {worst_rev:.2e}; by output: " +
          ", ".join(f"{n} {e:.1e}" for n, e in zip(D.OUTPUT_NAMES, worst_by_output,
                                                   strict=True)))
    # the optimiser in reverse mode walks the forward-mode path to round-off (one step from
    # the last design, on the programs compiled above: a further reverse-mode compile in
    # this process ran out of mapped memory in jaxlib's CPU compiler)
    _, hf = D.optimise(model, sp, cfg, sref, x0=x, free=D.COMPENSATOR_VARS, steps=1,
                       progress=False, jacobian_free=D.DESIGN_VARS)
    _, hr = D.optimise(model, sp, cfg, sref, x0=x, free=D.COMPENSATOR_VARS, steps=1,
                       progress=False, mode="reverse")
    assert hr[1]["x"] != hr[0]["x"]
    for k in D.DESIGN_VARS:
        assert hr[1]["x"][k] == pytest.approx(hf[1]["x"][k], rel=1e-7, abs=1e-12)


@pytest.mark.timeout(1800)
@pytest.mark.heavy
def test_reverse_program_loads_from_the_cache(problem):
    """The reverse-mode design program (150 000 StableHLO ops) in a fresh interpreter: the
    runner below executes this test after the gradient test's process compiled and stored
    the program, so here it is loaded from the shared persistent cache. With XLA's new CPU
    fusion emitters that load segfaulted (stack overflow in jaxlib's recursive object
    loading; motovg_jax._xla_flags). Its loss and gradient equal the forward-mode ones."""
    import jax

    hits, on = [], [False]
    jax.monitoring.register_event_listener(
        lambda ev, **kw: hits.append(ev) if on[0] and ev.endswith("/cache_hits") else None)
    model, spec, cfg, sref = problem
    x = D.design_vector()
    on[0] = True  # count the loads of the reverse-mode call only
    er = D.evaluate_design(x, model, spec, cfg, sref, mode="reverse")
    on[0] = False
    ev = D.evaluate_design(x, model, spec, cfg, sref)
    assert er.loss == pytest.approx(ev.loss, rel=1e-10)
    np.testing.assert_allclose(er.grad, ev.grad, rtol=1e-7, atol=1e-12 * np.max(np.abs(ev.grad)))
    print(f"programs loaded from the persistent cache: {len(hits)}")  # by the reverse call


@pytest.mark.timeout(1800)
@pytest.mark.heavy
def test_one_program_for_every_number_of_points(problem):
    """The design programs are per-point: after the 2-point spec, a 1-point spec
    (its second point) compiles no program (no backend compile over 1 s) in forward and
    in reverse mode, and gives the 2-point spec's outputs and Jacobian row, bit for bit."""
    import jax
    from helpers import BackendCompiles

    model, spec, cfg, sref = problem
    x = D.design_vector()
    ev = D.evaluate_design(x, model, spec, cfg, sref)
    D.evaluate_design(x, model, spec, cfg, sref, mode="reverse")
    one = jax.tree.map(lambda a: a[1:], spec)
    cfg1, _ = D.make_config(model, one, forcing_index=0, **FIXTURE_CFG)
    with BackendCompiles() as c:
        e1 = D.evaluate_design(x, model, one, cfg1, sref[1:])
        r1 = D.evaluate_design(x, model, one, cfg1, sref[1:], mode="reverse")
    assert c.big(1.0) == 0, c.times
    np.testing.assert_array_equal(e1.outputs[0], ev.outputs[1])
    np.testing.assert_array_equal(e1.jacobian[0], ev.jacobian[1])
    assert r1.loss == pytest.approx(e1.loss, rel=1e-10)


@pytest.mark.timeout(1800)
@pytest.mark.heavy
def test_point_jvp_in_model_parameters(problem):
    """The hand-written JVP of point_outputs (implicit trim tangent, eigenvalue
    perturbation, second-order directional derivatives; docs/design.md "Tangents") also
    holds for model parameters that are not design variables: one direction moving the
    steering damper, the front frame's mass, the front tyre's cornering coefficient pKy1 and
    the steering-head point p2 together, against Richardson central differences."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    from motovg_jax.control import CompensatorParams

    model, spec, cfg, sref = problem
    comp = CompensatorParams()
    x = D.design_vector(kc_m_rad=-6.0, da0_m=0.01, p13_dz_m=0.005)

    def leaves(m):
        q = m.params
        return (q.steering_damper.damping_Nms_per_rad, q.bodies.front_frame.mass_kg,
                q.front_tyre.mf["pKy1"], q.points.p2)

    base = leaves(model)
    direction = (base[0] * 0.2, base[1] * 0.1, base[2] * 0.05, np.array([0.01, -0.02]))

    def at(e, i):
        m = eqx.tree_at(leaves, model, tuple(b + e * d for b, d in
                                             zip(base, direction, strict=True)))
        return D.point_outputs(x, m, comp, spec.speeds_m_s[i], spec.rolls_rad[i], spec.y[i],
                               spec.refs[i])[0]

    # arrays, not Python scalars, so that each program compiles once (floats are static)
    f0 = eqx.filter_jit(at)
    jvp0 = eqx.filter_jit(lambda e, i: jax.jvp(lambda ee: at(ee, i), (e,),
                                               (jnp.ones_like(e),))[1])

    def f(e, i):
        return f0(jnp.asarray(e, dtype=jnp.float64), i)

    def jvp(e, i):
        return jvp0(jnp.asarray(e, dtype=jnp.float64), i)

    for i in map(np.int32, range(spec.n_points)):  # an array index: one program
        t = np.asarray(jvp(0.0, i))

        def cd(h, i=i):
            return (np.asarray(f(h, i)) - np.asarray(f(-h, i))) / (2 * h)

        h = 1e-3
        fd = (4 * cd(h / 2) - cd(h)) / 3
        assert np.all(np.isfinite(t))
        for o in (0, 1, 2, 3, 4, 5, 6, 7):
            e = abs(t[o] - fd[o]) / max(abs(fd[o]), 1e-6 * max(1.0, abs(float(f(0.0, i)[o]))))
            assert e < 1e-5, (i, D.OUTPUT_NAMES[o], t[o], fd[o])


@pytest.mark.timeout(1800)
@pytest.mark.heavy
def test_compensator_mode_is_the_one_its_states_dominate(problem):
    """The compensator-mode output (docs/design.md "The compensator mode"): at a slow,
    lightly damped compensator (omega 2.5 rad/s, zeta 0.12) it is the damping ratio of the
    closed-loop eigenvalue whose participation factors lie mostly in the compensator's two
    states (recomputed here by NumPy from a fresh trim and linearisation), which the
    followed reference (named at the paper's design) misses; its derivatives in zeta and
    omega against Richardson central differences."""
    import jax.numpy as jnp

    from motovg_jax.analysis import closed_loop_matrix
    from motovg_jax.analysis._trim import trim
    from motovg_jax.control import CompensatorParams

    model, spec, cfg, sref = problem
    assert spec.compensator_mode == "dominant"
    x = D.design_vector(zeta=0.12, omega_rad_s=2.5)
    ev = D.evaluate_design(x, model, spec, cfg, sref)
    m, c = D.apply_design(model, CompensatorParams(), jnp.asarray(x))
    j = D.OUTPUT_NAMES.index("zeta_compensator")
    for i, (v, r) in enumerate(POINTS):
        tr = trim(m, v, r, mv.models.Inputs(da_m=float(c.da0_m)), y_guess=ev.trim_y[i])
        A = np.asarray(closed_loop_matrix(linearise(m, tr.y, tr.inputs), c))
        lam, V = np.linalg.eig(A)
        pf = np.abs(np.linalg.inv(V).T * V)
        share = pf[-2:].sum(axis=0) / pf.sum(axis=0)
        k = np.argmax(share)
        assert share[k] > 0.9, share[k]
        assert ev.outputs[i, j] == pytest.approx(-lam[k].real / abs(lam[k]), abs=1e-9)
        assert ev.outputs[i, j] < 0.2  # the pole the constraint is there to see
    followed = D.GridSpec(speeds_m_s=spec.speeds_m_s, rolls_rad=spec.rolls_rad, y=spec.y,
                          refs=spec.refs, zeta_wobble_nominal=spec.zeta_wobble_nominal,
                          compensator_mode="followed")
    ef = D.evaluate_design(x, model, followed, cfg, sref)
    np.testing.assert_allclose(ef.outputs[:, :2], ev.outputs[:, :2], rtol=1e-12)
    assert np.all(ef.outputs[:, j] > ev.outputs[:, j] + 0.05)  # it watched another mode
    with pytest.raises(ValueError, match="compensator_mode"):
        D.GridSpec(speeds_m_s=spec.speeds_m_s, rolls_rad=spec.rolls_rad, y=spec.y,
                   refs=spec.refs, zeta_wobble_nominal=spec.zeta_wobble_nominal,
                   compensator_mode="nearest")
    for name in ("zeta", "omega_rad_s"):
        vi = D.DESIGN_VARS.index(name)

        def cd(h, vi=vi):
            xp, xm = np.array(x), np.array(x)
            xp[vi] += h
            xm[vi] -= h
            op = D.evaluate_design(xp, model, spec, cfg, sref).outputs[:, j]
            om = D.evaluate_design(xm, model, spec, cfg, sref).outputs[:, j]
            return (op - om) / (2 * h)

        h = 1e-4 * max(1.0, abs(x[vi]))
        fd = (4 * cd(h / 2) - cd(h)) / 3
        e = np.max(np.abs(ev.jacobian[:, j, vi] - fd)) / np.max(np.abs(fd))
        assert e < 1e-5, (name, ev.jacobian[:, j, vi], fd)


@pytest.mark.timeout(1800)
@pytest.mark.heavy
def test_compensator_variables_do_not_move_the_trim(problem):
    model, spec, cfg, sref = problem
    ev = D.evaluate_design(D.design_vector(), model, spec, cfg, sref)
    j = D.OUTPUT_NAMES.index("swingarm_angle_rad")
    loop = [D.DESIGN_VARS.index(k) for k in ("kc_m_rad", "zeta", "omega_rad_s") + D.BLEND_VARS]
    assert np.max(np.abs(ev.jacobian[:, j, loop])) < 1e-12  # the gains, zeta, omega
    assert np.min(np.abs(ev.jacobian[:, j, 3])) > 1e-3  # da0 moves it


@pytest.mark.timeout(1800)
@pytest.mark.heavy
def test_landscape_agrees_with_the_design_program(problem):
    model, spec, cfg, sref = problem
    kcs, oms = np.array([-6.0, -4.0]), np.array([8.0, 12.0])
    ev = D.evaluate_design(D.design_vector(), model, spec, cfg, sref)
    from motovg_jax.analysis._trim import trim

    As, Bs = [], []
    for i, (v, r) in enumerate(POINTS):
        tr = trim(model, v, r, mv.models.Inputs(da_m=0.015), y_guess=ev.trim_y[i])
        lin = linearise(model, tr.y, tr.inputs)
        names = (lin.state_names, lin.input_names)
        As.append(np.asarray(lin.A))
        Bs.append(np.asarray(lin.B))
    land = D.kc_omega_landscape(np.stack(As), np.stack(Bs), ev.eigenvalues[:, 0],
                                *names, kcs, oms)
    for a, kc in enumerate(kcs):
        for b, om in enumerate(oms):
            x = D.design_vector(kc_m_rad=kc, omega_rad_s=om)
            e = D.evaluate_design(x, model, spec, cfg, sref)
            np.testing.assert_allclose(land["zeta"][a, b], e.outputs[:, 0], rtol=1e-8)
            assert land["worst"][a, b] == pytest.approx(e.worst_weave_zeta, rel=1e-8)
    assert np.all(land["ambiguity"] < 0.5)


@pytest.mark.timeout(1800)
@pytest.mark.heavy
def test_optimise_improves_and_records_history(problem, tmp_path):
    model, spec, cfg, sref = problem
    # jacobian_free: reuse the 8-direction program compiled by the gradient test
    best, hist = D.optimise(model, spec, cfg, sref, free=D.COMPENSATOR_VARS, steps=4,
                            progress=False, jacobian_free=D.DESIGN_VARS)
    assert len(hist) == 5
    assert [h["iteration"] for h in hist] == list(range(5))
    # the first projected step descends; the returned design is the best feasible iterate,
    # never worse than the (feasible) paper design. On the default actuator path the later
    # fixed-size steps trade the actuator-proxy penalty (the paper design sits on those
    # constraints: their references are its own proxies) against the weave, and the loss
    # ends above its start (measured -0.04133 -> -0.04227 -> ... -> -0.04094)
    assert hist[1]["loss"] < hist[0]["loss"], [h["loss"] for h in hist]
    feasible = [h["worst_weave_zeta"] for h in hist if h["max_violation"] <= 0.0]
    assert hist[0]["max_violation"] <= 0.0 and best.worst_weave_zeta == max(feasible)
    for h in hist:  # geometry held at the paper's values in the compensator study
        assert h["x"]["p13_dx_m"] == 0.0 and h["x"]["p21_dz_m"] == 0.0
    lo, hi = D.bounds_arrays()
    assert np.all(best.x >= lo) and np.all(best.x <= hi)
    motovg_app.history_to_json(hist, tmp_path / "h.json", {"seed": 0})
    back = strict_loads((tmp_path / "h.json").read_text())
    assert back["history"][2]["x"]["kc_m_rad"] == pytest.approx(hist[2]["x"]["kc_m_rad"])
    # deterministic: a second run gives the same iterates
    _, hist2 = D.optimise(model, spec, cfg, sref, free=D.COMPENSATOR_VARS, steps=2,
                          progress=False, jacobian_free=D.DESIGN_VARS)
    assert hist2[2]["x"] == hist[2]["x"]
    # optimise(mode="reverse") is checked in the gradient test, on its compiled program
    with pytest.raises(ValueError, match="`mode`"):
        D.optimise(model, spec, cfg, sref, steps=1, progress=False, mode="adjoint")


def test_soft_min_bounds():
    z = np.array([0.05, 0.08, 0.2, 0.051])
    s = float(D.soft_min(z, 0.003))
    assert z.min() <= s <= z.min() + 0.003 * np.log(z.size)
    assert float(D.weighted_mean(z)) == pytest.approx(z.mean())


def test_structural_errors():
    with pytest.raises(ValueError, match="kc_m_rad=13"):
        D.check_design(D.design_vector(kc_m_rad=13.0))
    D.check_design(D.design_vector(kc_m_rad=4.0))  # either sign of the gain
    with pytest.raises(ValueError, match="`actuator_limits`"):
        D.LossConfig(actuator_limits="soft")
    with pytest.raises(ValueError, match="unknown design variable"):
        D.design_vector(kc=1.0)
    with pytest.raises(ValueError, match="shape"):
        D.check_design(np.zeros(3))
    with pytest.raises(ValueError, match="`free`"):
        D.optimise(None, None, None, None, free=("mass",), steps=1, progress=False)
    with pytest.raises(ValueError, match="`steps`"):
        D.optimise(None, None, None, None, steps=0, progress=False)
    with pytest.raises(ValueError, match="`mode`"):
        D.evaluate_design(D.design_vector(), None, None, None, None, mode="central")
    with pytest.raises(ValueError, match="`free`"):
        D.plant_directions(("mass",))
    assert D.plant_directions(D.COMPENSATOR_VARS) == (3,)
    with pytest.raises(ValueError, match="`family`"):
        motovg_app.run_study("everything", "/tmp/unused")
    with pytest.raises(ValueError, match="`family`"):
        motovg_app.run_study(42, "/tmp/unused")
    with pytest.raises(ValueError, match="`solver`"):
        motovg_app.run_study("compensator", "/tmp/unused", solver="slsqp")
    with pytest.raises(ValueError, match="`starts`"):
        motovg_app.run_study("compensator", "/tmp/unused", starts=65)
    with pytest.raises(ValueError, match="`starts` for a scheduled"):
        motovg_app.run_study("scheduled", "/tmp/unused", starts=2)
    with pytest.raises(ValueError, match="`starts` must map"):
        motovg_app.run_study("compensator", "/tmp/unused", starts={"a": D.design_vector()})
    with pytest.raises(ValueError, match="minimax"):
        motovg_app.run_study("scheduled", "/tmp/unused", solver=D.Adam())
    with pytest.raises(ValueError, match="omega"):
        D.kc_omega_landscape(np.zeros((1, 2, 2)), np.zeros((1, 2, 8)), np.zeros(1),
                             ("a", "yaw_rate"), mv.analysis.INPUT_NAMES, [-5.0], [-1.0])


def test_absolute_limits():
    """The absolute actuator constraints: travel |da0| + |da - da0| against 25 mm and the
    rate against 1.15 m/s at the forced point, normalised by 5 %; the loss's gradient in
    the outputs and in x (da0 enters the travel) against central differences."""
    import jax.numpy as jnp

    cfg = D.LossConfig(forcing_index=1, force_ref_N=100.0, power_ref_W=50.0,
                       actuator_limits="absolute")
    spec = D.GridSpec(speeds_m_s=jnp.array([60.0, 75.0]), rolls_rad=jnp.array([0.3, 0.3]),
                      y=jnp.zeros((2, 3)), refs=jnp.zeros((2, 3), complex),
                      zeta_wobble_nominal=jnp.array([0.05, 0.05]))
    out = np.array([[0.03, 0.06, 0.4, 0.08, 0.0, 0.0, 0.0, 0.0],
                    [0.04, 0.06, 0.4, 0.08, 0.012, 0.5, 90.0, 40.0]])
    for da0, travel in ((0.015, 0.027), (-0.005, 0.017)):
        x = D.design_vector(da0_m=da0)
        g = D.constraint_values(jnp.asarray(out), jnp.asarray(x), spec, cfg, jnp.full(2, 0.08))
        assert float(g["actuator_travel"][0]) == pytest.approx((travel / 0.025 - 1) / 0.05,
                                                               rel=1e-6)
        assert float(g["actuator_speed"][0]) == pytest.approx((0.5 / 1.15 - 1) / 0.05)
        assert float(g["actuator_force"][0]) == pytest.approx((0.9 - 1) / 0.05)
    rel = D.LossConfig(forcing_index=1, actuator_limits="relative", da_ref_m=0.024,
                       va_ref_m_s=1.0, force_ref_N=100.0, power_ref_W=50.0)
    g = D.constraint_values(jnp.asarray(out), jnp.asarray(x), spec, rel, jnp.full(2, 0.08))
    assert float(g["actuator_travel"][0]) == pytest.approx((0.5 - 1) / 0.05)
    # the loss's gradients (pure jnp) against central differences
    x = D.design_vector(da0_m=0.012)
    loss, g_out, g_x = D._loss.loss_and_grads(jnp.asarray(out), jnp.asarray(x), spec, cfg,
                                              jnp.full(2, 0.08))
    f = lambda o, xx: float(D.design_loss(jnp.asarray(o), jnp.asarray(xx), spec, cfg,  # noqa: E731
                                          jnp.full(2, 0.08)))
    h = 1e-6  # m: the travel term is steep (800 per m before the softplus)
    e = np.zeros_like(x)
    e[3] = h
    assert float(g_x[3]) == pytest.approx((f(out, x + e) - f(out, x - e)) / (2 * h), rel=1e-4)
    assert float(g_x[3]) > 0  # more offset, less travel left: a worse loss
    eo = np.zeros_like(out)
    eo[1, 4] = h
    assert float(g_out[1, 4]) == pytest.approx((f(out + eo, x) - f(out - eo, x)) / (2 * h),
                                               rel=1e-4)


def test_default_protocol_configuration():
    """The default protocol's configuration (docs/design.md "The default protocol"): the
    envelope demand budget, the design-point constraint, the 0.002 wobble margin and the
    mirror-free offset box [0, 20] mm."""
    cfg = D.LossConfig()
    assert (cfg.actuator_limits, cfg.forced_weave, cfg.wobble_margin) == (
        "envelope", True, 0.002)
    assert D.BOUNDS["da0_m"] == (0.0, 0.020)
    lo, hi = D.bounds_arrays()
    xp = D.design_vector()
    assert np.all((lo <= xp) & (xp <= hi))  # the baseline is inside the design space
    with pytest.raises(ValueError, match="da0_m=-0.005 not in"):
        D.check_design(D.design_vector(da0_m=-0.005))


def test_envelope_limits():
    """``actuator_limits="envelope"``: each proxy at *every* point against its budget
    (normalised by 5 %); a demand over the budget away from the forced point is a
    violation that the forced-point-only ``"relative"`` mode does not see."""
    import jax.numpy as jnp

    spec = D.GridSpec(speeds_m_s=jnp.array([60.0, 75.0]), rolls_rad=jnp.array([0.3, 0.3]),
                      y=jnp.zeros((2, 3)), refs=jnp.zeros((2, 3), complex),
                      zeta_wobble_nominal=jnp.array([0.05, 0.05]))
    out = jnp.array([[0.03, 0.06, 0.4, 0.08, 0.015, 0.4, 80.0, 30.0],
                     [0.04, 0.06, 0.4, 0.08, 0.010, 0.6, 90.0, 45.0]])
    x, sref = jnp.asarray(D.design_vector()), jnp.full(2, 0.08)
    ref = dict(forcing_index=1, da_ref_m=0.012, va_ref_m_s=0.5, force_ref_N=100.0,
               power_ref_W=50.0)
    g = D.constraint_values(out, x, spec, D.LossConfig(**ref), sref)
    np.testing.assert_allclose(g["actuator_travel"], [(0.015 / 0.012 - 1) / 0.05,
                                                      (0.010 / 0.012 - 1) / 0.05])
    np.testing.assert_allclose(g["actuator_speed"], [(0.4 / 0.5 - 1) / 0.05,
                                                     (0.6 / 0.5 - 1) / 0.05])
    np.testing.assert_allclose(g["actuator_force"], [-4.0, -2.0])
    np.testing.assert_allclose(g["actuator_power"], [(0.6 - 1) / 0.05, (0.9 - 1) / 0.05])
    assert float(g["actuator_travel"][0]) > 0  # over budget at 60 m/s ...
    rel = D.constraint_values(out, x, spec, D.LossConfig(**ref, actuator_limits="relative"),
                              sref)
    assert rel["actuator_travel"].shape == (1,) and float(rel["actuator_travel"][0]) < 0
    # ratios scale the budget
    g2 = D.constraint_values(out, x, spec, D.LossConfig(**ref, da_ratio=2.0), sref)
    np.testing.assert_allclose(g2["actuator_travel"], [(0.015 / 0.024 - 1) / 0.05,
                                                       (0.010 / 0.024 - 1) / 0.05])


def test_make_config_baseline_feasible(monkeypatch):
    """``make_config``: with the envelope budget the references are the paper design's
    largest proxies over the grid; the wobble margin is raised to the paper design's own
    largest drop where that exceeds 0.002 (``baseline_feasible``), so that the paper's
    design is feasible (every g <= 0) at its own demand; without it, it is not."""
    import jax.numpy as jnp

    from motovg_jax.design import _optimise

    spec, _, _ = _analytic_problem(monkeypatch)
    spec = D.GridSpec(speeds_m_s=spec.speeds_m_s, rolls_rad=spec.rolls_rad, y=spec.y,
                      refs=spec.refs, zeta_wobble_nominal=jnp.array([0.07, 0.05]))
    cfg, sref = D.make_config(None, spec, forcing_index=1)
    assert cfg.actuator_limits == "envelope"
    assert cfg.wobble_margin == pytest.approx(0.07 - 0.06, abs=1e-11)  # the paper's drop
    xp = D.design_vector()
    ev = _optimise.evaluate_design(xp, None, spec, cfg, sref)  # the analytic stand-in
    assert ev.feasible and ev.max_violation <= 0
    strict, _ = D.make_config(None, spec, forcing_index=1, baseline_feasible=False)
    assert strict.wobble_margin == 0.002
    assert not _optimise.evaluate_design(xp, None, spec, strict, sref).feasible


def test_forced_weave_constraint():
    """``forced_weave``: the weave damping at the forced point (and only there) at least the
    reference, normalised by 0.01; absent unless asked for; the loss gradient in that
    output against central differences, and it pushes the forced point's damping up."""
    import dataclasses

    import jax.numpy as jnp

    spec = D.GridSpec(speeds_m_s=jnp.array([60.0, 75.0]), rolls_rad=jnp.array([0.3, 0.3]),
                      y=jnp.zeros((2, 3)), refs=jnp.zeros((2, 3), complex),
                      zeta_wobble_nominal=jnp.array([0.05, 0.05]))
    out = jnp.array([[0.01, 0.06, 0.4, 0.08, 0.002, 0.1, 50.0, 5.0],
                     [0.03, 0.06, 0.4, 0.08, 0.002, 0.1, 50.0, 5.0]])
    x, sref = jnp.asarray(D.design_vector(da0_m=0.0)), jnp.full(2, 0.08)
    base = D.LossConfig(forcing_index=1, force_ref_N=100.0, power_ref_W=50.0,
                        forced_weave=False)
    assert "forced_weave" not in D.constraint_values(out, x, spec, base, sref)
    cfg = dataclasses.replace(base, forced_weave=True, forced_weave_ref=0.035)
    g = D.constraint_values(out, x, spec, cfg, sref)
    assert float(g["forced_weave"][0]) == pytest.approx((0.035 - 0.03) / 0.01)
    # the 60 m/s point's 0.01 is below the reference but is not the forced point
    assert g["forced_weave"].shape == (1,)
    _, g_out, _ = D._loss.loss_and_grads(out, x, spec, cfg, sref)
    _, g_out0, _ = D._loss.loss_and_grads(out, x, spec, base, sref)
    f = lambda o: float(D.design_loss(jnp.asarray(o), x, spec, cfg, sref))  # noqa: E731
    h, e = 1e-6, np.zeros(out.shape)
    e[1, 0] = h
    assert float(g_out[1, 0]) == pytest.approx((f(out + e) - f(out - e)) / (2 * h), rel=1e-5)
    assert float(g_out[1, 0]) < float(g_out0[1, 0])  # more damping there lowers the loss more
    assert float(g_out[0, 0]) == pytest.approx(float(g_out0[0, 0]))


def test_stop_rule_and_starts():
    """The stationarity test's two conditions and the step budget; the projected gradient
    at the box's faces; the multi-start's starts; the choice of the best start."""
    from motovg_jax.design._optimise import _stop_reason

    rule = D.StopRule(gtol=1e-4, ftol=1e-4, window=3)
    assert _stop_reason(rule, 5e-5, [0.02], 0, 50) == "projected_gradient"
    merit = [-np.inf, -np.inf, 0.02100, 0.02101, 0.02105, 0.02106]
    assert [_stop_reason(rule, 1.0, merit, k, 50) for k in range(6)] == [
        None, None, None, None, None, "worst_case_stalled"]  # +6e-5 over 3 steps at k = 5
    assert _stop_reason(rule, 1.0, [0.0] * 8, 7, 7) == "worst_case_stalled"
    assert _stop_reason(None, 0.0, [0.0] * 8, 7, 7) == "max_steps"
    assert _stop_reason(None, 0.0, [0.0] * 8, 6, 7) is None
    # the loss still falling (violations being reduced): not stalled
    assert _stop_reason(rule, 1.0, merit, 5, 50, [0.0, -0.1, -0.2, -0.3, -0.4, -0.5]) is None
    assert _stop_reason(rule, 1.0, merit, 5, 50, [0.0, -0.1, -0.2, -0.2, -0.2, -0.20005]) \
        == "worst_case_stalled"
    with pytest.raises(ValueError, match="StopRule"):
        D.StopRule(window=0)
    # at a face the outward component is no step: only the inward/interior ones count
    u = np.array([0.0, 1.0, 0.5])
    assert D.projected_gradient_norm(u, [1e-3, -1e-3, 2e-5]) == pytest.approx(2e-5)
    assert D.projected_gradient_norm(u, [-1e-3, 0.0, 0.0]) == pytest.approx(1e-3)
    st = D.start_designs(D.COMPENSATOR_VARS, n_random=3, seed=1)
    assert list(st) == ["paper", "no_control", "random_0", "random_1", "random_2"]
    assert st["no_control"][0] == 0.0
    np.testing.assert_array_equal(st["paper"], D.design_vector())
    lo, hi = D.bounds_arrays()
    for k in ("random_0", "random_1", "random_2"):
        assert np.all(st[k] >= lo) and np.all(st[k] <= hi)
        np.testing.assert_array_equal(st[k][4:], 0.0)  # the geometry is not free
        assert not np.array_equal(st[k][:4], st["paper"][:4])
    again = D.start_designs(D.COMPENSATOR_VARS, n_random=3, seed=1)
    assert all(np.array_equal(st[k], again[k]) for k in st)
    kcs = [D.start_designs(D.COMPENSATOR_VARS, 2, seed=s)[f"random_{i}"][0]
           for s in range(10) for i in range(2)]
    assert min(kcs) < 0 < max(kcs)  # the random starts draw both signs of kc

    class Ev:
        def __init__(self, z, ok):
            self.worst_weave_zeta, self.feasible = z, ok

    rs = [D.StartResult("a", st["paper"], Ev(0.05, False), []),
          D.StartResult("b", st["paper"], Ev(0.03, True), []),
          D.StartResult("c", st["paper"], None, None, "trim failed"),
          D.StartResult("d", st["paper"], Ev(0.04, True), [])]
    assert D.best_start(rs).name == "d"
    with pytest.raises(ValueError, match="no start reached a feasible design"):
        D.best_start(rs[:1] + rs[2:3])


def test_robust_aggregation_and_report():
    """The robust objective's aggregation (means of loss, gradient and worst case; the
    largest constraint value over the sets) and the held-out statistics (a failed design
    counts as not better; a design that failed everywhere reports NaN, not an error)."""

    def ev(z, loss, g, viol):
        return D.DesignEvaluation(
            x=np.zeros(10), outputs=None, jacobian=None, eigenvalues=None, trim_y=None,
            loss=loss, grad=np.asarray(g, dtype=float),
            constraints={"wobble": np.array([viol, -1.0])}, worst_weave_zeta=z,
            soft_worst_weave_zeta=z - 0.001)

    r = D.RobustEvaluation(x=np.zeros(10), sets=[ev(0.02, -0.02, [1.0, 0.0], -0.5),
                                                 ev(0.04, -0.04, [3.0, 2.0], 0.2)])
    assert r.worst_weave_zeta == pytest.approx(0.03) and r.loss == pytest.approx(-0.03)
    np.testing.assert_allclose(r.grad, [2.0, 1.0])
    np.testing.assert_allclose(r.constraints["wobble"], [0.2, -1.0])
    assert r.max_violation == pytest.approx(0.2) and not r.feasible
    np.testing.assert_allclose(r.worst_per_set, [0.02, 0.04])
    rep = D.RobustReport(
        worst={"no_control": np.array([0.01, 0.02, np.nan, 0.03]),
               "a": np.array([0.02, np.nan, 0.05, 0.01]),
               "dead": np.full(4, np.nan)},
        stable={"no_control": np.array([1, 1, 0, 1], bool), "a": np.array([1, 0, 1, 1], bool),
                "dead": np.zeros(4, bool)}, reference="no_control")
    s = rep.summary()
    # reference finite on 3 sets; "a" better on set 0 only (failed on set 1, worse on 3)
    assert s["a"]["p_better_than_no_control"] == pytest.approx(1 / 3)
    assert s["a"]["p_stable"] == 0.75 and s["a"]["n"] == 3
    assert s["dead"]["n"] == 0 and np.isnan(s["dead"]["mean"])
    assert s["dead"]["p_better_than_no_control"] == 0.0
    assert "p_weave_stable" not in s["a"]  # the names were not checked
    # with the names checked: the weave's and the wobble's stability apart, renamed sets
    b = np.array([1, 0, 1, 1], bool)
    rep = D.RobustReport(
        worst=rep.worst, stable=rep.stable, reference="no_control",
        worst_followed=rep.worst, renamed={k: np.array([0, 3, 0, 1]) for k in rep.worst},
        wobble_renamed={k: np.zeros(4, int) for k in rep.worst},
        weave_stable={k: b for k in rep.worst},
        wobble_stable={k: ~b for k in rep.worst})
    s = rep.summary()
    assert s["a"]["p_weave_stable"] == 0.75 and s["a"]["p_wobble_stable"] == 0.25
    assert s["a"]["n_sets_weave_renamed"] == 2 and s["a"]["n_sets_wobble_renamed"] == 0


def test_study_grids():
    """The studies' grids: the default (207 verification points, 21 optimised) and the
    quick one; a grid whose optimisation speeds do not end at the forced 75 m/s condition,
    or are not increasing, is refused."""
    for g, n, m in ((D.DEFAULT_GRID, 69, 7), (D.QUICK_GRID, 12, 4)):
        assert len(g.speeds_m_s) == n and len(g.opt_speed_index) == m
        assert g.speeds_m_s[g.opt_speed_index[-1]] == 75.0
    with pytest.raises(ValueError, match="`opt_speed_index`.*ending at its last \\(11\\)"):
        D.StudyGrid(np.linspace(20.0, 75.0, 12), (0, 4, 8))
    with pytest.raises(ValueError, match="`opt_speed_index`"):
        D.StudyGrid(np.linspace(20.0, 75.0, 12), (4, 0, 11))


def test_public_names_resolve():
    assert all(hasattr(D, n) for n in D.__all__)
    assert {"grid_outputs", "continuation_of", "optimise", "DesignVariables"} <= set(D.__all__)
    # the studies that write files belong to the application
    assert callable(motovg_app.run_study) and callable(motovg_app.run_landscape)


@pytest.mark.timeout(1500)
@pytest.mark.heavy
def test_default_protocol_beats_the_paper_and_no_control(tmp_path):
    """The default protocol (docs/design.md "The default protocol") on the small grid
    (12 optimisation points, 36 verification points): from the paper's design and from no
    control, the K(s) minimax stops on its KKT test at a feasible design whose worst-case
    weave damping, verified with fresh trims, is above both the paper design's and no
    control's, with the wobble within its margin and every linear demand within the
    paper design's at every optimisation point (equal demand)."""
    s = motovg_app.run_study("compensator", tmp_path, grid=D.QUICK_GRID, starts=0,
                             solver=D.SLSQP(steps=10, stop=D.StopRule()), forced=False,
                             progress=False)
    assert s["method"] == "slsqp" and s["actuator_limits"]["mode"] == "envelope"
    assert s["config"]["forced_weave"] and s["config"]["wobble_margin"] >= 0.002
    assert s["convergence"]["stop_reason"] == "kkt"
    p, o = s["paper"], s["optimised"]
    assert p["opt_grid_max_violation"] <= D.FEASIBILITY_TOL
    assert o["opt_grid_max_violation"] <= D.FEASIBILITY_TOL
    w, wp, w0 = (o["verification"]["worst_weave_zeta"], p["verification"]["worst_weave_zeta"],
                 p["verification"]["worst_weave_zeta_uncontrolled"])
    print(f"default protocol, small grid: optimum {w:.4f}, paper {wp:.4f}, no control {w0:.4f}")
    assert w > wp and w > w0
    assert o["verification"]["wobble_margin_min"] >= -s["config"]["wobble_margin"] - 1e-9
    for k, v in p["proxies_max"].items():
        assert o["proxies_max"][k] <= v * (1 + 1e-6), k
    assert o["x"]["da0_m"] >= 0.0  # the box holds no mirror image


@pytest.mark.full
@pytest.mark.xdist_group("compile_heavy")  # see tests/conftest.py
@pytest.mark.timeout(5100)
def test_heavy_design_tests_in_a_fresh_process():
    """The ``heavy`` tests of this file in three fresh interpreters (see the module
    docstring), one after the other: the gradient test alone (forward and reverse programs),
    the transient minimax and the mode names, then the rest. All five in one interpreter
    ran out of jaxlib's CPU code memory ("LLVM
    compilation error: Cannot allocate memory", then a segfault) compiling the fourth large
    program, at 11 GB RSS of 24 GB."""
    import os
    import re
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    here = str(Path(__file__).resolve())
    base = [sys.executable, "-m", "pytest", "-o", "addopts=", "-q", "-s", "-m", "heavy", "-p",
            "no:cacheprovider", here, "-k"]
    grad = "test_gradients_match_central_differences"
    own = "test_transient_minimax_step or test_mode_names_along_the_grid"
    for sel, n, timeout in ((grad, 1, 1700), (own, 2, 1500),
                            (f"not {grad} and not ({own})", 8, 1800)):
        r = subprocess.run(base + [sel], capture_output=True, text=True, timeout=timeout,
                           cwd=root)
        tail = r.stdout[-6000:] + r.stderr[-3000:]
        print(tail)
        assert r.returncode == 0, tail
        assert f"{n} passed" in r.stdout, tail
        if sel == grad:
            assert "worst relative error" in r.stdout, tail
        elif sel == own:
            assert "transient minimax: sigma_w" in r.stdout, tail
        else:  # the reverse program came from the cache (when the cache is on)
            m = re.search(r"programs loaded from the persistent cache: (\d+)", r.stdout)
            assert m, tail
            assert os.environ.get("MOTOVG_NO_CACHE") or int(m.group(1)) >= 1, tail


@pytest.mark.timeout(1500)
@pytest.mark.heavy
def test_transient_minimax_step(problem):
    """The transient protocol's minimax (docs/design.md "The transient protocol") on the
    fixture's two points, from the paper's design: the time-at-limit bounds are the
    paper's own run's; one trust region later each row holds the forced run's values and
    violations, the accepted iterate is feasible on every constraint, linear and
    transient, and its forced-run decay rate is above the paper's."""
    model, spec, cfg, sref = problem
    prob = D.DesignProblem(model, spec, cfg, sref, D.KS_FAMILY)
    tp, paper = prob.with_transient(worst_zeta_min=None)
    names = D.TRANSIENT_NAMES
    obj = tp.transient
    assert obj.time_at_da_limit_max_s == paper[names.index("time_at_da_limit_s")] > 0.3
    assert obj.time_at_va_limit_max_s == paper[names.index("time_at_va_limit_s")] > 0.05
    assert obj.worst_zeta_min is None and paper[-1] < 1e-9  # the trim residual
    _, hist = tp.optimise(solver=D.SLSQP(steps=2, stop=None))
    for row in hist:
        assert set(row["transient"]) == set(names) | {"weave_half_time_s"}
        assert set(row["transient_violations"]) == {"time_at_da_limit", "time_at_va_limit"}
        assert row["max_violation"] >= max(row["transient_violations"].values())
    # the start is the paper's design: its own limits (within the adaptive run's noise)
    r0 = hist[0]["transient"]
    assert abs(r0["time_at_da_limit_s"] - obj.time_at_da_limit_max_s) < 1e-4
    best = max((r for r in hist if r["feasible"]), key=lambda r: -r["loss"])
    print(f"transient minimax: sigma_w {r0['weave_sigma_1_s']:.4f} -> "
          f"{best['transient']['weave_sigma_1_s']:.4f} 1/s in {len(hist) - 1} regions")
    assert best["transient"]["weave_sigma_1_s"] > r0["weave_sigma_1_s"] + 1e-3
    assert best["transient"]["time_at_da_limit_s"] <= obj.time_at_da_limit_max_s + 1e-9


@pytest.mark.timeout(1200)
@pytest.mark.heavy
def test_mode_names_along_the_grid_and_per_set_references(problem):
    """``design.mode_names_along``: the paper design's followed weave and wobble are the
    shape-named ones at every point (status "kept", the same eigenvalues), and with the
    two swapped both are "renamed"; ``robust_sets``' references are the paper design's
    on the drawn machine ("per_set": the design-point weave, the demand budget, the
    wobble margin, under which the paper's design is feasible there) or the nominal ones
    ("nominal")."""
    import dataclasses

    model, spec, cfg, sref = problem
    x = D.design_vector()
    ev = D.evaluate_design(x, model, spec, cfg, sref)
    names = D.mode_names_along(model, x, ev, spec)
    for k, col in (("weave", 0), ("wobble", 1)):
        assert list(names[k][0]) == ["kept"] * spec.n_points, (k, names[k])
        np.testing.assert_allclose(names[k][1], ev.eigenvalues[:, col], rtol=1e-9)
    sw = D.mode_names_along(model, x, dataclasses.replace(
        ev, eigenvalues=ev.eigenvalues[:, [1, 0, 2]]), spec)
    assert list(sw["weave"][0]) == list(sw["wobble"][0]) == ["renamed"] * spec.n_points
    models = D.sample_models(model, mv.sample_parameters(model.params, 1, seed=3))
    per = D.robust_sets(model, spec, cfg, sref, models)[0]
    nom = D.robust_sets(model, spec, cfg, sref, models, references="nominal")[0]
    assert nom.cfg.forced_weave_ref == cfg.forced_weave_ref
    on_it = D.evaluate_design(x, per.model, per.spec, per.cfg, per.swingarm_ref)
    k = cfg.forcing_index
    print(f"design-point weave reference: nominal {cfg.forced_weave_ref:.5f}, drawn "
          f"machine {float(per.cfg.forced_weave_ref):.5f}")
    assert float(per.cfg.forced_weave_ref) == pytest.approx(on_it.outputs[k, 0], abs=1e-9)
    assert abs(float(per.cfg.forced_weave_ref) - cfg.forced_weave_ref) > 1e-5
    # every re-derived reference holds the paper's design on the drawn machine feasible
    for g in ("wobble", "actuator_travel", "actuator_speed", "actuator_force",
              "actuator_power"):
        assert np.max(on_it.constraints[g]) <= 1e-9, (g, on_it.constraints[g])
    assert float(per.cfg.da_ref_m) != cfg.da_ref_m


def _analytic_problem(monkeypatch, limits="relative", da0_gain=0.0):
    """An analytic stand-in for the design pipeline on 2 points, for the minimax driver:
    zeta_1 = 0.03 + 0.002 (omega - 10), zeta_2 = 0.05 - 0.002 (omega - 10) - 0.001 zeta_s
    (the worst case peaks where they cross), both + 0.0005 kc + ``da0_gain`` da0, and the
    travel proxy 0.002 |kc| against the relative reference 0.01 (|kc| <= 5 active) or, with
    ``limits="absolute"``, |da0| + 0.002 |kc| against 25 mm."""
    import jax.numpy as jnp

    from motovg_jax.design import _optimise

    spec = D.GridSpec(speeds_m_s=jnp.array([60.0, 75.0]), rolls_rad=jnp.array([0.3, 0.3]),
                      y=jnp.zeros((2, 3)), refs=jnp.zeros((2, 3), complex),
                      zeta_wobble_nominal=jnp.array([0.05, 0.05]))
    cfg = D.LossConfig(forcing_index=1, actuator_limits=limits, da_ref_m=0.01,
                       va_ref_m_s=1.0, force_ref_N=100.0, power_ref_W=50.0)
    iw, iz, ik, i0 = (D.DESIGN_VARS.index(v)
                      for v in ("omega_rad_s", "zeta", "kc_m_rad", "da0_m"))
    calls = []

    def fake(x, model, sp, cf, sref, forcing=None, comp=None, free=D.DESIGN_VARS,
             mode="forward"):
        x = np.asarray(x, float)
        calls.append(x.copy())
        w, z, kc = x[iw], x[iz], x[ik]
        out = np.zeros((2, 8))
        out[:, 0] = [0.03 + 0.002 * (w - 10) + 0.0005 * kc,
                     0.05 - 0.002 * (w - 10) - 0.001 * z + 0.0005 * kc]
        out[:, 0] += da0_gain * x[i0]
        out[:, 1], out[:, 2], out[:, 3] = 0.06, 0.5, 0.08
        out[:, 4] = 0.002 * np.sqrt(kc**2 + 1e-12)
        out[:, 5], out[:, 6], out[:, 7] = 0.1, 10.0, 1.0
        jac = np.zeros((2, 8, len(D.DESIGN_VARS)))
        jac[:, 0, iw] = [0.002, -0.002]
        jac[:, 0, iz] = [0.0, -0.001]
        jac[:, 0, ik] = 0.0005
        jac[:, 0, i0] = da0_gain
        jac[:, 4, ik] = 0.002 * kc / np.sqrt(kc**2 + 1e-12)
        g = {k: np.asarray(v) for k, v in D.constraint_values(
            jnp.asarray(out), jnp.asarray(x), sp, cf, jnp.full(2, 0.08)).items()}
        return D.DesignEvaluation(
            x=x, outputs=out, jacobian=jac, eigenvalues=np.zeros((2, 3), complex),
            trim_y=np.zeros((2, 3)), loss=0.0, grad=np.zeros_like(x), constraints=g,
            worst_weave_zeta=float(out[:, 0].min()),
            soft_worst_weave_zeta=float(out[:, 0].min()))

    monkeypatch.setattr(_optimise, "evaluate_design", fake)
    return spec, cfg, calls


def test_minimax_finds_the_constrained_crossing(monkeypatch):
    """SLSQP on the epigraph: the worst case of two crossing lines, raised by kc up to the
    travel constraint, ends at the analytic optimum (omega at the crossing, zeta at its
    lower bound, kc = +5) with the KKT stop, feasible; each row says its trust radius."""
    import jax.numpy as jnp

    spec, cfg, calls = _analytic_problem(monkeypatch)
    free = ("kc_m_rad", "zeta", "omega_rad_s")
    x0 = D.design_vector(kc_m_rad=0.0, zeta=0.5, omega_rad_s=8.0)
    best, hist = D.optimise(None, spec, cfg, jnp.full(2, 0.08), x0=x0, free=free,
                            steps=40, method="slsqp", progress=False)
    z_lo = D.BOUNDS["zeta"][0]
    # crossing: 0.03 + 0.002 d = 0.05 - 0.002 d - 0.001 z_lo  ->  d = (0.02 - 0.001 z) / 0.004
    d = (0.02 - 0.001 * z_lo) / 0.004
    assert best.feasible
    assert best.x[D.DESIGN_VARS.index("kc_m_rad")] == pytest.approx(5.0, abs=2e-3)
    assert best.x[D.DESIGN_VARS.index("zeta")] == pytest.approx(z_lo, abs=1e-6)
    assert best.x[D.DESIGN_VARS.index("omega_rad_s")] == pytest.approx(10 + d, abs=1e-3)
    assert best.worst_weave_zeta == pytest.approx(0.03 + 0.002 * d + 0.0025, abs=2e-6)
    conv = D.convergence(hist)
    assert conv["stop_reason"] == "kkt" and conv["converged"] and conv["stationary"]
    assert all("learning_rate" in r and r["learning_rate"] > 0 for r in hist)
    assert hist[-1]["kkt_residual"] <= 1e-2 < hist[0]["kkt_residual"]
    assert len(calls) > 2


def test_minimax_absolute_travel_and_infeasible_start(monkeypatch):
    """Absolute limits, where the offset da0 enters the travel through x directly (the
    constraint's d/dx): damping rises with kc (0.0005 per m/rad) and with da0 (0.0667 per
    m), the travel |da0| + 0.002 |kc| <= 25 mm; per metre of travel kc is worth more (0.25
    against 0.0667), so the optimum is kc at its bound (12) and da0 = 25 - 24 = 1 mm.
    From an infeasible start (kc = 12, da0 = 10 mm: 34 mm of travel) the driver first
    restores feasibility."""
    import jax.numpy as jnp

    spec, cfg, _ = _analytic_problem(monkeypatch, limits="absolute", da0_gain=0.0667)
    free = ("kc_m_rad", "da0_m")
    x0 = D.design_vector(kc_m_rad=12.0, da0_m=0.01, omega_rad_s=15.0)
    best, hist = D.optimise(None, spec, cfg, jnp.full(2, 0.08), x0=x0, free=free,
                            steps=40, method="slsqp", progress=False)
    assert hist[0]["max_violation"] > 0
    assert best.feasible and D.convergence(hist)["stop_reason"] == "kkt"
    assert best.x[D.DESIGN_VARS.index("kc_m_rad")] == pytest.approx(12.0, abs=1e-6)
    assert best.x[D.DESIGN_VARS.index("da0_m")] == pytest.approx(0.001, abs=1e-5)


def test_make_config_references(monkeypatch):
    """``make_config`` takes the actuator references and the design-point weave reference
    from the paper design's outputs at the forced point (columns 4-7 and 0)."""
    import jax.numpy as jnp

    spec, _, calls = _analytic_problem(monkeypatch)
    cfg, sref = D.make_config(None, spec, forcing_index=1, forced_weave=True)
    xp = D.design_vector()
    kc, w = xp[D.DESIGN_VARS.index("kc_m_rad")], xp[D.DESIGN_VARS.index("omega_rad_s")]
    z = xp[D.DESIGN_VARS.index("zeta")]
    assert cfg.forced_weave and cfg.forced_weave_ref == pytest.approx(
        0.05 - 0.002 * (w - 10) - 0.001 * z + 0.0005 * kc)
    assert cfg.da_ref_m == pytest.approx(0.002 * abs(kc))
    assert (cfg.va_ref_m_s, cfg.force_ref_N, cfg.power_ref_W) == (0.1, 10.0, 1.0)
    assert np.allclose(np.asarray(sref), 0.08)
    del jnp, calls


def test_minimax_refusals(monkeypatch):
    import jax.numpy as jnp

    spec, cfg, _ = _analytic_problem(monkeypatch)
    with pytest.raises(ValueError, match="`method` must be one of"):
        D.optimise(None, spec, cfg, jnp.full(2, 0.08), method="bfgs")
    with pytest.raises(ValueError, match="needs mode='forward' and no `robust`"):
        D.optimise(None, spec, cfg, jnp.full(2, 0.08), method="slsqp", mode="reverse")
    with pytest.raises(ValueError, match="`trust_radius` and `max_radius`"):
        D.optimise_minimax(None, spec, cfg, jnp.full(2, 0.08), trust_radius=0.5,
                           max_radius=0.2)
    with pytest.raises(ValueError, match="`jacobian_free` must contain every variable"):
        D.optimise(None, spec, cfg, jnp.full(2, 0.08), free=("kc_m_rad", "da0_m"),
                   jacobian_free=("kc_m_rad",), method="slsqp")


def test_minimax_constraint_jacobian_against_differences():
    """The minimax driver's constraint Jacobians (autodiff of the pure-jnp constraints, in
    the outputs and in x) against central differences, on the envelope, relative and
    absolute limits with the design-point constraint."""
    import jax.numpy as jnp

    from motovg_jax.design._minimax import _constraints_and_jacobian

    spec = D.GridSpec(speeds_m_s=jnp.array([60.0, 75.0]), rolls_rad=jnp.array([0.3, 0.3]),
                      y=jnp.zeros((2, 3)), refs=jnp.zeros((2, 3), complex),
                      zeta_wobble_nominal=jnp.array([0.05, 0.05]))
    rng = np.random.default_rng(3)
    out = np.abs(rng.normal(0.05, 0.02, (2, 8)))
    out[:, 4:] = [0.012, 0.5, 90.0, 40.0]
    x = D.design_vector(da0_m=0.012)
    sref = jnp.full(2, 0.08)
    for limits in ("envelope", "relative", "absolute"):
        cfg = D.LossConfig(forcing_index=1, actuator_limits=limits, da_ref_m=0.02,
                           va_ref_m_s=1.0, force_ref_N=100.0, power_ref_W=50.0,
                           forced_weave=True, forced_weave_ref=0.04)
        g, d_out, d_x = (np.asarray(a) for a in _constraints_and_jacobian(
            jnp.asarray(out), jnp.asarray(x), spec, cfg, sref))
        f = lambda o, xx: np.asarray(_constraints_and_jacobian(  # noqa: E731
            jnp.asarray(o), jnp.asarray(xx), spec, cfg, sref)[0])
        h = 1e-7
        for p, o in ((1, 0), (0, 1), (1, 3), (1, 4), (0, 4), (1, 6), (0, 7)):
            e = np.zeros_like(out)
            e[p, o] = h
            fd = (f(out + e, x) - f(out - e, x)) / (2 * h)
            np.testing.assert_allclose(d_out[:, p, o], fd, rtol=1e-6, atol=1e-6)
        e = np.zeros_like(x)
        e[D.DESIGN_VARS.index("da0_m")] = h
        fd = (f(out, x + e) - f(out, x - e)) / (2 * h)
        np.testing.assert_allclose(d_x[:, D.DESIGN_VARS.index("da0_m")], fd, rtol=1e-6,
                                   atol=1e-6)
        assert g.shape == (d_out.shape[0],)


def test_demand_front_on_the_analytic_problem(monkeypatch):
    """``demand_front``: at each demand ratio the travel budget r x 0.01 binds
    (0.002 |kc| <= 0.01 r, so kc = 5 r), the worst case rises with the budget, every point
    stops on its KKT test, and each budget after the pivot starts at its neighbour's
    optimum (continuation)."""
    import jax.numpy as jnp

    spec, cfg, _ = _analytic_problem(monkeypatch, limits="envelope")
    free = ("kc_m_rad", "zeta", "omega_rad_s")
    x0 = D.design_vector(kc_m_rad=0.0, zeta=0.5, omega_rad_s=8.0)
    pts = D.demand_front(None, spec, cfg, jnp.full(2, 0.08), (2.0, 0.5, 1.0, 2.4), x0=x0,
                         free=free, steps=40)
    assert [p.ratio for p in pts] == [0.5, 1.0, 2.0, 2.4]
    ik = D.DESIGN_VARS.index("kc_m_rad")
    for p in pts:
        assert p.feasible and D.convergence(p.history)["stop_reason"] == "kkt"
        assert p.budget_da_amp_m == pytest.approx(0.01 * p.ratio)
        assert p.best.x[ik] == pytest.approx(5.0 * p.ratio, abs=3e-3)
    z = [p.best.worst_weave_zeta for p in pts]
    assert z[0] < z[1] < z[2] < z[3]
    np.testing.assert_allclose(np.diff(z), [0.0005 * 2.5, 0.0005 * 5.0, 0.0005 * 2.0],
                               atol=5e-6)
    # continuation: the r = 2 and r = 0.5 runs start where the r = 1 run ended
    def start(p):
        return np.array([p.history[0]["x"][k] for k in D.DESIGN_VARS])

    np.testing.assert_allclose(start(pts[2]), pts[1].best.x)
    np.testing.assert_allclose(start(pts[3]), pts[2].best.x)  # chained, not from the pivot
    np.testing.assert_allclose(start(pts[0]), pts[1].best.x)
    assert pts[1].summary()["opt_grid_worst_weave_zeta"] == pytest.approx(z[1])
    with pytest.raises(ValueError, match="actuator_limits='envelope'"):
        D.demand_front(None, spec, dataclasses_replace(cfg, "relative"), jnp.full(2, 0.08),
                       (1.0,), x0=x0, free=free)
    with pytest.raises(ValueError, match="`ratios` must be finite and > 0"):
        D.demand_front(None, spec, cfg, jnp.full(2, 0.08), (1.0, -1.0), x0=x0, free=free)


def dataclasses_replace(cfg, limits):
    import dataclasses

    return dataclasses.replace(cfg, actuator_limits=limits)


def test_problem_solver_and_family_objects(monkeypatch):
    """``DesignProblem`` with a solver object gives what the functions give on the same
    problem (the analytic stand-in): the SLSQP minimax, Adam's steps, the multi-start's
    four starts and the front; a new family is a ``Family``."""
    import jax.numpy as jnp

    spec, cfg, _ = _analytic_problem(monkeypatch, limits="envelope")
    fam = D.Family("test", ("kc_m_rad", "zeta", "omega_rad_s"))
    prob = D.DesignProblem(None, spec, cfg, jnp.full(2, 0.08), fam)
    x0 = D.design_vector(kc_m_rad=0.0, zeta=0.5, omega_rad_s=8.0)
    best, hist = prob.optimise(x0, D.SLSQP(steps=40))
    ref, _ = D.optimise(None, spec, cfg, jnp.full(2, 0.08), x0=x0, free=fam.free, steps=40,
                        method="slsqp", progress=False, stop=D.StopRule())
    np.testing.assert_allclose(best.x, ref.x)
    assert D.convergence(hist)["stop_reason"] == "kkt"
    _, ha = prob.optimise(x0, D.Adam(steps=3, stop=None))
    assert len(ha) == 4 and ha[-1]["stop_reason"] == "max_steps"
    runs = prob.multistart(n_random=1, solver=D.SLSQP(steps=40))
    assert [r.name for r in runs] == ["paper", "no_control", "random_0"]
    assert all(r.error is None and r.best.feasible for r in runs)
    front = prob.front((1.0, 2.0), x0=x0, solver=D.SLSQP(steps=40))
    assert [p.ratio for p in front] == [1.0, 2.0]
    assert front[0].best.x[D.DESIGN_VARS.index("kc_m_rad")] == pytest.approx(5.0, abs=3e-3)
    with pytest.raises(ValueError, match="pass an SLSQP solver"):
        prob.front((1.0,), solver=D.Adam())
    assert D.STUDIES == {k: f.free for k, f in D.FAMILIES.items()}
    assert D.FAMILIES["blended"].free[-2:] == D.BLEND_VARS


def test_feasibility_tolerance():
    """A design on its constraints up to round-off (the default protocol's baseline, g = 0,
    evaluated by another compiled program) is feasible; one over them by 1e-6 is not."""
    def ev(g):
        return D.DesignEvaluation(
            x=D.design_vector(), outputs=np.zeros((1, 8)), jacobian=None,
            eigenvalues=np.zeros((1, 3), complex), trim_y=np.zeros((1, 3)), loss=0.0,
            grad=np.zeros(len(D.DESIGN_VARS)), constraints={"wobble": np.array([g])},
            worst_weave_zeta=0.0, soft_worst_weave_zeta=0.0)

    assert ev(0.0).feasible and ev(3e-15).feasible
    assert not ev(1e-6).feasible
