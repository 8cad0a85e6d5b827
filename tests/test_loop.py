"""The one closed loop (analysis.feedback): K(s) as the paper writes it, any strictly proper
compensator by the characteristic equation, the refusal of a feed-through, and the
typed design variables."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import motovg_jax as mv
from motovg_jax.analysis import INPUT_NAMES, PlantMatrices, closed_loop_matrix, feedback
from motovg_jax.control import YAW_RATE_SIGN

NAMES = ("roll", "steer", "yaw_rate", "roll_rate", "steer_rate")


def _plant(seed=0):
    rng = np.random.default_rng(seed)
    n = len(NAMES)
    A = rng.normal(size=(n, n)) - 2.0 * np.eye(n)
    B = rng.normal(size=(n, len(INPUT_NAMES)))
    return PlantMatrices(A=jnp.asarray(A), B=jnp.asarray(B), state_names=NAMES,
                         input_names=INPUT_NAMES)


def _k_s_by_hand(lin, comp):
    """The paper's loop written out (states plant..., w, x = da - da0): da = x,
    da_dot = w + kc psi_dot, w' = -2 zeta omega (w + kc psi_dot) - omega^2 x,
    x' = w + kc psi_dot, psi_dot = YAW_RATE_SIGN * yaw_rate."""
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    n = A.shape[0]
    er = np.zeros(n)
    er[NAMES.index("yaw_rate")] = YAW_RATE_SIGN
    b_da, b_dd = B[:, INPUT_NAMES.index("da_m")], B[:, INPUT_NAMES.index("da_dot_m_s")]
    kc, tz, w2 = float(comp.kc), 2 * float(comp.zeta) * float(comp.omega_rad_s), \
        float(comp.omega_rad_s) ** 2
    top = np.concatenate([A + kc * np.outer(b_dd, er), b_dd[:, None], b_da[:, None]], axis=1)
    row_w = np.concatenate([-tz * kc * er, [-tz, -w2]])
    row_x = np.concatenate([kc * er, [1.0, 0.0]])
    return np.concatenate([top, row_w[None], row_x[None]])


@pytest.mark.parametrize("comp", [mv.CompensatorParams(),
                                  mv.CompensatorParams(kc=-3.3, zeta=0.71, omega_rad_s=13.7)])
def test_k_s_loop_equals_the_paper_written_out(comp):
    lin = _plant()
    expect = _k_s_by_hand(lin, comp)
    assert np.array_equal(np.asarray(closed_loop_matrix(lin, comp)), expect)
    assert np.array_equal(np.asarray(jax.jit(closed_loop_matrix)(lin, comp)), expect)
    loop = feedback(lin, comp)
    # the actuator's commands: da - da0 = x, da_dot = w + kc psi_dot
    z = np.random.default_rng(1).normal(size=expect.shape[0])
    psi = YAW_RATE_SIGN * z[NAMES.index("yaw_rate")]
    u = np.asarray(loop.C_u) @ z
    assert u[0] == z[-1] and abs(u[1] - (z[-2] + float(comp.kc) * psi)) < 1e-15


def test_any_strictly_proper_compensator_satisfies_the_characteristic_equation():
    """Every closed-loop eigenvalue s of a random plant with a random third-order K fed by
    the yaw rate and the roll rate solves det(I - K(s) G(s)) = 0, where G(s) maps
    da -> y with da_dot = s da (computed independently of feedback)."""
    lin = _plant(3)
    rng = np.random.default_rng(4)
    nc, meas = 3, ("yaw_rate", "roll_rate")
    Ak = rng.normal(size=(nc, nc)) - 3.0 * np.eye(nc)
    Bk = rng.normal(size=(nc, len(meas)))
    Ck = rng.normal(size=(1, nc))
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    b = B[:, [INPUT_NAMES.index("da_m"), INPUT_NAMES.index("da_dot_m_s")]]
    C = np.zeros((len(meas), len(NAMES)))
    for i, m in enumerate(meas):
        C[i, NAMES.index(m)] = YAW_RATE_SIGN if m == "yaw_rate" else 1.0
    loop = feedback(lin, (Ak, Bk, Ck, np.zeros((1, len(meas)))), measured=meas)
    ev = np.linalg.eigvals(np.asarray(loop.A))
    assert ev.size == len(NAMES) + nc
    for s in ev:
        G = C @ np.linalg.solve(s * np.eye(len(NAMES)) - A, b[:, 0] + s * b[:, 1])  # (p,)
        K = Ck @ np.linalg.solve(s * np.eye(nc) - Ak, Bk)  # (1, p)
        assert abs(1.0 - (K @ G)[0]) < 1e-8 * (1 + abs(K @ G)[0])


def test_blended_compensator_is_k1_times_the_gains():
    """The blended compensator: each channel's transfer function is g_i s / (s^2 +
    2 zeta omega s + omega^2) (evaluated from its state space against the formula); with
    gains (kc, 0, 0) its closed loop is the paper's K(s) loop bit for bit; its closed loop
    on a random plant solves det(I - K(s) G(s)) = 0 with the measurement signs; a gain
    vector of the wrong length is refused."""
    from motovg_jax.control import BlendedCompensator

    base = mv.CompensatorParams(kc=-5.0, zeta=0.4, omega_rad_s=12.0)
    g = np.array([-3.0, 1.5, -0.7])
    comp = BlendedCompensator(gains=jnp.asarray(g), base=base)
    Ak, Bk, Ck, Dk = (np.asarray(m) for m in comp.state_space())
    assert np.all(Dk == 0) and comp.measured == ("yaw_rate", "roll_rate", "steer_rate")
    for s in (0.3j, 7.0 + 20.0j, 25.0j):
        K = Ck @ np.linalg.solve(s * np.eye(2) - Ak, Bk)
        np.testing.assert_allclose(K[0], g * s / (s * s + 2 * 0.4 * 12.0 * s + 144.0),
                                   rtol=1e-12)
    lin = _plant(5)
    paper = BlendedCompensator(gains=jnp.array([-5.0, 0.0, 0.0]), base=base)
    np.testing.assert_array_equal(np.asarray(feedback(lin, paper).A),
                                  np.asarray(feedback(lin, base).A))
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    b = B[:, [INPUT_NAMES.index("da_m"), INPUT_NAMES.index("da_dot_m_s")]]
    C = np.zeros((3, len(NAMES)))
    for i, m in enumerate(comp.measured):
        C[i, NAMES.index(m)] = YAW_RATE_SIGN if m == "yaw_rate" else 1.0
    for s in np.linalg.eigvals(np.asarray(feedback(lin, comp).A)):
        G = C @ np.linalg.solve(s * np.eye(len(NAMES)) - A, b[:, 0] + s * b[:, 1])
        K = Ck @ np.linalg.solve(s * np.eye(2) - Ak, Bk)
        assert abs(1.0 - (K @ G)[0]) < 1e-8 * (1 + abs(K @ G)[0])
    with pytest.raises(ValueError, match="`gains` must have shape \\(3,\\)"):
        BlendedCompensator(gains=jnp.zeros(2), base=base)
    # the nonlinear loop's drive: the same signed blend as the linear loop's measurement
    from motovg_jax.analysis._loop import measurement_matrix
    from motovg_jax.control import compensator_drive

    block, idx, w = compensator_drive(comp, NAMES)
    C = np.asarray(measurement_matrix(NAMES, comp.measured))
    row = np.zeros(len(NAMES))
    row[list(idx)] = np.asarray(w)
    np.testing.assert_array_equal(row, g @ C)
    assert float(block.kc) == 1.0 and float(block.zeta) == 0.4
    block, idx, w = compensator_drive(base, NAMES)
    assert block is base and idx == (NAMES.index("yaw_rate"),)
    assert float(w[0]) == YAW_RATE_SIGN


def test_feed_through_and_mismatched_matrices_are_refused():
    lin = _plant()
    Ak, Bk, Ck = -np.eye(2), np.ones((2, 1)), np.ones((1, 2))
    with pytest.raises(ValueError, match="strictly proper"):
        feedback(lin, (Ak, Bk, Ck, np.ones((1, 1))))
    with pytest.raises(ValueError, match="do not fit"):
        feedback(lin, (Ak, np.ones((2, 2)), Ck, np.zeros((1, 2))))
    with pytest.raises(ValueError, match="unknown state"):
        feedback(lin, (Ak, Bk, Ck, np.zeros((1, 1))), measured=("pitch_rate",))


def test_design_variables_are_read_by_name():
    D = mv.design
    x = D.design_vector(kc_m_rad=-4.0, p21_dz_m=0.003)
    d = D.DesignVariables.from_vector(x)
    assert float(d.kc_m_rad) == -4.0 and float(d.p21_dz_m) == 0.003
    assert np.array_equal(np.asarray(d.vector()), x)
    assert tuple(D.DesignVariables.__dataclass_fields__) == D.DESIGN_VARS
    with pytest.raises(ValueError, match="shape"):
        D.DesignVariables.from_vector(np.zeros(3))


def test_box_projection_is_an_optax_transform():
    """Chained after Adam, the step lands every parameter on its clip to [0, 1], the same
    numbers as clipping by hand."""
    import optax

    opt = optax.chain(optax.adam(0.3), mv.design.project_to_box(0.0, 1.0))
    u = jnp.array([0.05, 0.5, 0.98])
    state = opt.init(u)
    g = jnp.array([1.0, -1.0, -1.0])
    upd, _ = opt.update(g, state, u)
    raw, _ = optax.adam(0.3).update(g, optax.adam(0.3).init(u))
    assert np.array_equal(np.asarray(optax.apply_updates(u, upd)),
                          np.clip(np.asarray(u) + np.asarray(raw), 0.0, 1.0))
    with pytest.raises(ValueError, match="parameters"):
        opt.update(g, state)
