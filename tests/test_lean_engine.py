"""The lean multibody engine against the reference (autodiff) engine: the vector field and
its Jacobian on random states, inputs and parameter sets, every model configuration the
engine serves, the joint tree's closed forms, and the size of the traced programs.

Both engines assemble M and h with one function (multibody._tree's
mass_matrix_and_bias_from_partials), so their agreement here checks the partial velocities
and accelerations, not the assembly: tests/test_equations_reference.py checks M and h of
both against Lagrange's equations by autodiff of the kinetic energy."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import motovg_jax as mv
from motovg_jax import multibody as mb
from motovg_jax.analysis import trim
from motovg_jax.models import Inputs, LinearTyre, SELModel
from motovg_jax.params import assemble_parameters, sample_parameters

pytestmark = pytest.mark.xdist_group("lean_engine")

#: max |lean - reference| / max |reference|, per field and per Jacobian: round-off (the
#: two engines order their sums differently). Measured worst 1.6e-12 (a sampled parameter
#: set, jax 0.10.2 with numpy 2.4.6 and scipy 1.17.1); 1e-12 had held on an earlier install
TOL = 5e-12


@eqx.filter_jit
def _field_and_jacobian(model, y, inputs):
    f = lambda z: model.vector_field(0.0, z, inputs)  # noqa: E731
    return f(y), jax.jacfwd(f)(y)


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _pair(params, **kw):
    return SELModel(params, **kw), SELModel(params, engine="reference", **kw)


@pytest.fixture(scope="module")
def trims():
    """Trims of the calibrated machine at 75 m/s, 15 deg and 30 m/s, 30 deg, as
    ``{state name: value}``."""
    model = SELModel(mv.calibrated_parameters())
    out = []
    for v, roll in ((75.0, 15.0), (30.0, 30.0)):
        tr = trim(model, v, np.deg2rad(roll))
        out.append(dict(zip(model.state_names, np.asarray(tr.y), strict=True)))
    return out


def _random_state(model, rng, trim_state, spread=0.02):
    """``trim_state`` in ``model``'s layout (states it lacks at zero) with every state
    perturbed: speeds and tyre-lag states by ``spread`` relative (and 0.5 1/s or m/s
    absolute on the rates), coordinates by a quarter of that (with a 1 cm or 10 mrad
    floor), so that both tyres stay loaded."""
    y = np.array([trim_state.get(n, 0.0) for n in model.state_names])
    coord = np.array([n in model.position_states for n in model.state_names])
    scale = np.where(coord, 0.25 * (0.01 + np.abs(y)), 0.1 + np.abs(y))
    y = y + spread * rng.standard_normal(y.size) * scale
    for name in model.state_names:
        if name.endswith("_rate") or name in ("v", "w"):
            y[model.index(name)] += 0.5 * rng.standard_normal()
    return jnp.asarray(y)


def _random_inputs(rng):
    return Inputs(steer_torque_Nm=5.0 * rng.standard_normal(),
                  drive_torque_Nm=50.0 * rng.standard_normal(),
                  da_m=0.01 * rng.standard_normal(), da_dot_m_s=0.2 * rng.standard_normal())


def test_field_and_jacobian_equal_the_reference_on_random_states_and_parameter_sets(trims):
    base = mv.calibrated_parameters()
    draws = sample_parameters(base, 3, seed=7)
    sets = [base] + [assemble_parameters({k: np.asarray(v)[i] for k, v in
                                          draws.values.items()}) for i in range(draws.n)]
    rng = np.random.default_rng(0)
    worst = [0.0, 0.0]
    for k, params in enumerate(sets):
        lean, ref = _pair(params)
        for j in range(3):
            y = _random_state(lean, rng, trims[j % 2], spread=0.02 * (1 + j))
            inp = _random_inputs(rng)
            fl, Jl = _field_and_jacobian(lean, y, inp)
            fr, Jr = _field_and_jacobian(ref, y, inp)
            assert np.all(np.isfinite(np.asarray(fr))) and np.all(np.isfinite(np.asarray(Jr)))
            e = (_rel(fl, fr), _rel(Jl, Jr))
            worst = [max(worst[0], e[0]), max(worst[1], e[1])]
            assert e[0] < TOL and e[1] < TOL, (k, j, e)
    print(f"largest relative difference: field {worst[0]:.2e}, Jacobian {worst[1]:.2e}")


@pytest.mark.full
@pytest.mark.parametrize("kw", [
    {"locked": ("lean", "twist"), "full_state": True, "drive_reaction": "swing_arm"},
    {"tyre_model": "linear", "aero": False, "rolling_resistance": False,
     "linear_tyre": LinearTyre(jnp.asarray(15.0), jnp.asarray(12.0), jnp.asarray(0.1))},
    {"tyre_model": "none", "dissipation": False, "full_state": True},
    {"actuator_path": "unit"},
], ids=["locked-full-state-hub-drive", "linear-tyre", "free-flight", "unit-path"])
def test_every_configuration_equals_the_reference(kw, trims):
    lean, ref = _pair(mv.calibrated_parameters(), **kw)
    rng = np.random.default_rng(1)
    y = _random_state(lean, rng, trims[0])
    inp = _random_inputs(rng)
    fl, Jl = _field_and_jacobian(lean, y, inp)
    fr, Jr = _field_and_jacobian(ref, y, inp)
    assert _rel(fl, fr) < TOL and _rel(Jl, Jr) < TOL
    if lean.has_tyres:
        np.testing.assert_allclose(lean.lag_rates(y), ref.lag_rates(y), rtol=TOL)


@pytest.mark.full
def test_road_forcing_equals_the_reference(trims):
    """Under a road profile (height and slope under each wheel from the distance states)."""
    def road(s, args):
        return 0.01 * jnp.sin(2.0 * s + args)

    lean, ref = _pair(mv.calibrated_parameters(), road=road)
    rng = np.random.default_rng(2)
    y = _random_state(lean, rng, trims[1]).at[lean.index("rear_distance")].set(3.0)
    f = lambda m: m.vector_field(0.0, y, _random_inputs(np.random.default_rng(3)),  # noqa: E731
                                 jnp.asarray(0.3))
    assert _rel(jax.jit(lambda: f(lean))(), jax.jit(lambda: f(ref))()) < TOL


def test_tree_kinematics_against_autodiff_of_a_pendulum_chain():
    """A planar double pendulum on a slider: the closed forms of the joint tree equal the
    autodiff of the positions (velocities, partial velocities, accelerations)."""
    tree = mb.JointTree(parent=(-1, 0, 1), revolute=(False, True, True))
    L1, L2 = 0.7, 0.4

    def geometry(q):
        e_y = jnp.array([0.0, 1.0, 0.0])
        o1 = jnp.array([q[0], 0.0, 0.0])
        o2 = o1 + L1 * jnp.array([jnp.sin(q[1]), 0.0, -jnp.cos(q[1])])
        tip = o2 + L2 * jnp.array([jnp.sin(q[1] + q[2]), 0.0, -jnp.cos(q[1] + q[2])])
        axes = jnp.stack([jnp.array([1.0, 0.0, 0.0]), -e_y, -e_y])  # x towards z: about -y
        return axes, jnp.stack([o1, o1, o2]), jnp.stack([o2, tip])

    q = jnp.array([0.3, 0.5, -0.8])
    qd = jnp.array([1.2, -0.7, 2.1])
    axes, origins, pts = geometry(q)
    tk = mb.tree_kinematics(tree, axes, origins, pts, (1, 2), qd)
    pos = lambda q_: geometry(q_)[2]  # noqa: E731
    J = jax.jacfwd(pos)(q)
    v, a = jax.jvp(lambda q_: jax.jvp(pos, (q_,), (qd,))[1], (q,), (qd,))
    np.testing.assert_allclose(tk["J"], J, atol=1e-14)
    np.testing.assert_allclose(tk["v"], v, atol=1e-14)
    np.testing.assert_allclose(tk["a"], a, atol=1e-13)
    np.testing.assert_allclose(tk["w"][2], [0.0, -(qd[1] + qd[2]), 0.0], atol=1e-15)
    np.testing.assert_allclose(tk["alpha"], 0.0, atol=1e-15)


def test_tree_kinematics_against_autodiff_of_a_gimbal_with_a_slider():
    """A 3-D chain whose axes turn (yaw about z, then roll about the turned x, then a
    slide along the rolled y): the closed forms, the axis-rate terms and the angular
    accelerations included, equal the autodiff of positions and rotations."""
    tree = mb.JointTree(parent=(-1, 0, 1), revolute=(True, True, False))
    ex, ey, ez = jnp.eye(3)
    u, r1, pa = jnp.array([0.1, 0.2, 0.5]), jnp.array([0.3, 0.0, 0.0]), jnp.array([0.2, 0.4, 0.1])

    def rotations(q):
        R1 = mb.rot_z(q[0])
        return R1, R1 @ mb.rot_x(q[1])

    def geometry(q):
        R1, R2 = rotations(q)
        o1 = R1 @ r1
        axes = jnp.stack([ez, R1 @ ex, R2 @ ey])
        pts = jnp.stack([R1 @ pa, o1 + R2 @ (u + q[2] * ey)])
        return axes, jnp.stack([jnp.zeros(3), o1, o1]), pts

    q = jnp.array([0.7, -0.4, 0.05])
    qd = jnp.array([1.3, 2.2, -0.6])
    axes, origins, pts = geometry(q)
    tk = mb.tree_kinematics(tree, axes, origins, pts, (0, 2), qd)
    pos = lambda q_: geometry(q_)[2]  # noqa: E731
    v, a = jax.jvp(lambda q_: jax.jvp(pos, (q_,), (qd,))[1], (q,), (qd,))
    np.testing.assert_allclose(tk["J"], jax.jacfwd(pos)(q), atol=1e-14)
    np.testing.assert_allclose(tk["v"], v, atol=1e-14)
    np.testing.assert_allclose(tk["a"], a, atol=1e-13)

    def omegas(q_):
        Rs = rotations(q_)
        dRs = jax.jvp(rotations, (q_,), (qd,))[1]
        return jnp.stack([mb.vee(dR @ R.T) for R, dR in zip(Rs, dRs, strict=True)])

    w, dw = jax.jvp(omegas, (q,), (qd,))
    np.testing.assert_allclose(tk["w"][:2], w, atol=1e-14)
    np.testing.assert_allclose(tk["w"][2], w[1], atol=1e-14)
    np.testing.assert_allclose(tk["alpha"][:2], dw, atol=1e-13)
    assert float(jnp.max(jnp.abs(dw))) > 1.0  # the axis-rate term is exercised


def test_kinematics_equal_the_reference_at_large_angles():
    """Eagerly, at coordinates far from any trim (every angle, yaw and both spins
    included, within +-0.6 rad) and random speeds: the lean engine's mass matrix, bias,
    partial velocities and contact kinematics equal the reference engine's."""
    model = SELModel(mv.calibrated_parameters())
    rng = np.random.default_rng(5)
    q = jnp.asarray(rng.uniform(-0.6, 0.6, 13)).at[7].add(0.08).at[11].set(0.01)
    nu = jnp.asarray(rng.standard_normal(13) * 3.0).at[0].set(30.0)
    k = model.lean_kinematics(q, nu)
    m, inertia = model.masses_inertias()
    M, h, (Jv, Jw) = mb.mass_matrix_and_bias(model.kinematics_factored, model.qdot, m,
                                              inertia, q, nu, return_partials=True)
    for a, b in ((k["M"], M), (k["h"], h), (k["partials"][0], Jv), (k["partials"][1], Jw)):
        assert _rel(a, b) < TOL
    geo, dgeo = jax.jvp(model.wheel_geometry, (q,), (model.qdot(q, nu),))
    c = k["contact"]
    for i, w in enumerate(("rear", "front")):
        assert _rel(c["centre"][i], geo[w]["centre"]) < TOL
        assert _rel(c["centre_velocity"][i], dgeo[w]["centre"]) < TOL
        assert _rel(c["axle_rate"][i], dgeo[w]["axle"]) < TOL


def test_joint_tree_refuses_a_bad_structure():
    with pytest.raises(ValueError, match="parent"):
        mb.JointTree(parent=(-1, 2, 0), revolute=(True, True, True))
    with pytest.raises(ValueError, match="equal lengths"):
        mb.JointTree(parent=(-1, 0), revolute=(True,))
    with pytest.raises(ValueError, match="engine"):
        SELModel(mv.default_parameters(), engine="sympy")


def test_the_lean_field_and_jacobian_are_a_third_of_the_reference(trims):
    """StableHLO op counts (deterministic, not a timing): the lean field and its Jacobian
    are at most a third of the reference engine's."""
    import re

    params = mv.calibrated_parameters()
    lean, ref = _pair(params)
    y = _random_state(lean, np.random.default_rng(4), trims[0])
    op = re.compile(r"=\s*\"?(stablehlo|chlo)\.|^\s*\"?(stablehlo|chlo)\.")

    def ops(model, jac):
        f = lambda m, z: m.vector_field(0.0, z)  # noqa: E731
        g = (lambda m, z: jax.jacfwd(lambda x: f(m, x))(z)) if jac else f
        text = eqx.filter_jit(g).lower(model, y).as_text()
        return sum(1 for line in text.splitlines() if op.search(line))

    for jac in (False, True):
        n_lean, n_ref = ops(lean, jac), ops(ref, jac)
        assert 3 * n_lean <= n_ref, (jac, n_lean, n_ref)
