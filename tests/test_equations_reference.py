"""Independent references for the equations of motion and the power balance.

1. **Lagrange's equations by autodiff of the kinetic energy.** The kinetic energy is
   written here from the bodies' rotations and centre-of-mass positions alone
   (``SELModel.kinematics``), T = sum 1/2 m |p_dot|^2 + 1/2 w . (R I R^T) w with
   [w]x = R_dot R^T; the mass matrix in the coordinate rates is M_q = d^2 T / d q_dot^2 and
   the velocity terms b_q = (d/dq dT/dq_dot) q_dot - dT/dq. With q_dot = W(q) nu, Kane's
   equations in the speeds nu are Lagrange's projected by W: M = W^T M_q W and
   h = W^T (M_q W_dot nu + b_q). Nothing here uses the engines' partial velocities, the
   joint tree or the assembly of M and h; both engines are compared with it.
2. **The power balance with dissipation on.** Along the model's vector field, at random
   loaded states, d(T + V)/dt equals the sum of the powers of the non-conservative forces,
   each written here from the parameters and the kinematics on its own: the input torques
   (from the bodies' angular velocities about the steering axis and the axle),
   each joint damper (-c q_dot^2), the rear damper (-c r dl/dtheta theta_dot, r the
   damper's stroke rate on the actuator path), the tyres' contact forces at the wheels'
   material points (the normal force k rho + c rho_dot from the parameters, the lateral and
   aligning lags, the longitudinal force, the rolling resistance), the aerodynamic force and
   pitching moment, and the actuator's work on the spring (dV/dda da_dot).
3. **The relaxation law of the tyre lags**: d(lag)/dt = (steady - lag) V / sigma.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import motovg_jax as mv
from motovg_jax.models import Inputs, SELModel

ENGINES = ("lean", "reference")


def _vee(S):
    return jnp.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)


def _body_motion(model, q, qd):
    """Rotations R (7, 3, 3), positions P (7, 3), their velocities and the angular
    velocities w (7, 3), by one forward derivative of the kinematics along ``qd``."""
    (R, P), (Rd, Pd) = jax.jvp(model.kinematics, (q,), (qd,))
    w = _vee(jnp.matmul(Rd, jnp.swapaxes(R, -1, -2)))
    return R, P, Pd, w


def _kinetic_energy_q(model, q, qd):
    m, inertia = model.masses_inertias()
    R, _, Pd, w = _body_motion(model, q, qd)
    Iw = jnp.matmul(jnp.matmul(R, inertia), jnp.swapaxes(R, -1, -2))
    return 0.5 * jnp.sum(m * jnp.sum(Pd * Pd, -1)) + 0.5 * jnp.sum(
        w * jnp.einsum("bij,bj->bi", Iw, w))


def lagrange_M_h(model, q, nu):
    """Kane's M and h in the speeds from Lagrange's equations (module docstring, 1)."""
    qd = model.qdot(q, nu)
    T = lambda q_, qd_: _kinetic_energy_q(model, q_, qd_)  # noqa: E731
    Mq = jax.hessian(T, argnums=1)(q, qd)
    p_of = lambda q_: jax.grad(T, argnums=1)(q_, qd)  # noqa: E731
    bq = jax.jvp(p_of, (q,), (qd,))[1] - jax.grad(T, argnums=0)(q, qd)
    W = jax.jacfwd(model.qdot, argnums=1)(q, nu)
    Wd_nu = jax.jvp(lambda q_: model.qdot(q_, nu), (q,), (qd,))[1]
    return W.T @ Mq @ W, W.T @ (Mq @ Wd_nu + bq)


def _engine_M_h(model, q, nu):
    if model.engine == "lean":
        k = model.lean_kinematics(q, nu)
        return k["M"], k["h"]
    m, inertia = model.masses_inertias()
    M, h = mv.multibody.mass_matrix_and_bias(model.kinematics_factored, model.qdot, m,
                                             inertia, q, nu)
    return M, h


def _random_q_nu(params, rng):
    m = SELModel(params)
    q = np.asarray(m.nominal_coordinates())
    q = q + rng.uniform(-1, 1, 13) * np.array(
        [5, 5, 0.2, 3.0, 0.6, 0.1, 0.1, 0.1, 6.0, 0.01, 0.4, 0.03, 6.0])
    nu = rng.uniform(-1, 1, 13) * np.array(
        [30, 3, 1, 1, 2, 1, 1, 2, 100, 0.5, 3, 0.5, 100])
    nu[0] += 30.0
    return jnp.asarray(q), jnp.asarray(nu)


@pytest.mark.parametrize("engine", ENGINES)
def test_mass_matrix_and_velocity_terms_are_lagranges(params, engine):
    """M and h of both engines against Lagrange's equations by autodiff of T (module
    docstring, 1), at 4 random states: agreement to 1e-12 of their scale (measured 3e-15)."""
    model = SELModel(params, engine=engine)
    ref = jax.jit(lambda q, nu: lagrange_M_h(model, q, nu))
    eng = jax.jit(lambda q, nu: _engine_M_h(model, q, nu))
    rng = np.random.default_rng(7)
    worst_M = worst_h = 0.0
    for _ in range(4):
        q, nu = _random_q_nu(params, rng)
        (Ml, hl), (Me, he) = ref(q, nu), eng(q, nu)
        worst_M = max(worst_M, float(jnp.abs(Ml - Me).max() / jnp.abs(Ml).max()))
        worst_h = max(worst_h, float(jnp.abs(hl - he).max() / jnp.abs(hl).max()))
        assert float(jnp.abs(hl).max()) > 1.0  # the velocity terms are exercised
    print(f"Lagrange, {engine} engine: worst relative residual M {worst_M:.1e}, "
          f"h {worst_h:.1e}")
    assert worst_M < 1e-12, worst_M
    assert worst_h < 1e-12, worst_h


# ------------------------------------------------------------------ power balance
def _loaded_state(model, rng, da_m):
    """A random state (full_state model) with both tyres pressed into the flat road by
    3-12 mm, random lags, and the inputs."""
    n = len(model.state_names)
    y = np.zeros(n)
    q0 = np.asarray(model.nominal_coordinates())
    dq = rng.uniform(-1, 1, 13) * np.array(
        [5, 5, 0.0, 3.0, 0.5, 0.004, 0.05, 0.03, 6.0, 0.005, 0.2, 0.01, 6.0])
    q = q0 + dq
    # lower the machine until the shallower tyre is pressed in by 3 mm
    g = model.wheel_geometry(jnp.asarray(q))
    pen = np.array([float(g[w]["penetration"]) for w in ("rear", "front")])
    q[2] += pen.min() - 0.003 - rng.uniform(0, 0.006)
    nu = rng.uniform(-1, 1, 13) * np.array(
        [3, 1, 0.2, 0.5, 1, 0.3, 1, 1, 5, 1, 2, 0.5, 5])
    nu[0] += 25.0
    nu[8] += nu[0] / 0.31
    nu[12] += nu[0] / 0.30
    y[:13], y[13:26] = q, nu
    y[26:30] = rng.uniform(-1, 1, 4) * np.array([400, 20, 300, 10])
    inputs = Inputs(steer_torque_Nm=rng.uniform(-20, 20), drive_torque_Nm=rng.uniform(0, 80),
                    da_m=da_m, da_dot_m_s=rng.uniform(-0.5, 0.5))
    return jnp.asarray(y), inputs


def _steering_axis(p):
    """The steering axis in the front frame's axes: up, leaning back by the caster."""
    eps = p.geometry.caster_rad
    return jnp.stack([-jnp.sin(eps), 0.0 * eps, jnp.cos(eps)])


def power_terms(model, y, inputs):
    """The non-conservative powers (W) at ``y``, each from the parameters and the
    kinematics on its own (module docstring, 2), and the normal loads (N)."""
    p = model.params
    q, nu, lag = y[:13], y[13:26], y[26:30]
    qd = model.qdot(q, nu)
    R, P, Pd, w = _body_motion(model, q, qd)
    out = {}
    # the steering torque acts between the front frame and the main frame about the
    # steering axis, the drive torque between the rear wheel and its reaction body (the
    # main frame, or the swing arm for a hub motor) about the wheel's axle
    steer_axis = R[4] @ _steering_axis(p)
    out["steer torque"] = inputs.steer_torque_Nm * jnp.dot(steer_axis, w[4] - w[0])
    reaction = 0 if model.drive_reaction == "main_frame" else 2
    out["drive torque"] = inputs.drive_torque_Nm * jnp.dot(R[3][:, 1], w[3] - w[reaction])
    out["lean damper"] = -p.lean.damping_Nms_per_rad * qd[6] ** 2
    out["twist damper"] = -p.twist.damping_Nms_per_rad * qd[9] ** 2
    out["steering damper"] = -p.steering_damper.damping_Nms_per_rad * qd[10] ** 2
    out["fork damper"] = -p.fork.damping_Ns_per_m * qd[11] ** 2

    # rear unit: eq (1) from the linkage, eq (2) written out here
    def length(theta, da):
        l0 = mv.geometry.spring_length_l0(p, theta)
        return jnp.sqrt(l0 * l0 - da * da)

    l, (l_theta, l_da) = length(q[7], inputs.da_m), jax.grad(length, argnums=(0, 1))(
        q[7], jnp.asarray(inputs.da_m, dtype=float))
    ru = p.rear_unit
    stroke = l_theta * qd[7] + model.damper_coupling * l_da * inputs.da_dot_m_s
    out["rear damper"] = -ru.damping_Ns_per_m * stroke * (l_theta * qd[7])
    # the actuator's work on the spring, d/dt of 1/2 k (L - l)^2 at fixed theta
    out["actuator on the spring"] = (-ru.stiffness_N_per_m * (ru.free_length_m - l)
                                     * l_da * inputs.da_dot_m_s)
    # aerodynamics: drag and lift at p1 on the main frame, pitching moment nose-up
    a = p.aero
    qdyn = 0.5 * a.air_density_kg_m3 * nu[0] ** 2
    fwd = jnp.stack([jnp.cos(q[3]), jnp.sin(q[3]), 0.0 * q[3]])
    p1 = jnp.array([p.points.p1[0], 0.0, p.points.p1[1]])
    v_p1 = jax.jvp(lambda q_: q_[0:3] + model.kinematics(q_)[0][0] @ p1, (q,), (qd,))[1]
    f_aero = -qdyn * a.drag_area_m2 * fwd + qdyn * a.lift_area_m2 * jnp.array([0.0, 0, 1])
    out["aero force"] = jnp.dot(f_aero, v_p1)
    out["aero pitching moment"] = jnp.dot(-qdyn * a.pitch_area_m3 * R[0][:, 1], w[0])
    # tyres, at the wheels' material points at the contact
    geo, dgeo = jax.jvp(model.wheel_geometry, (q,), (qd,))
    loads = {}
    for k, (wh, body, tyre) in enumerate((("rear", 3, p.rear_tyre),
                                          ("front", 6, p.front_tyre))):
        g = geo[wh]
        v_mat = Pd[body] + jnp.cross(w[body], g["point"] - P[body])
        rho, rho_dot = g["penetration"], dgeo[wh]["penetration"]
        fz_spring, fz_damper = tyre.radial_stiffness_N_per_m * rho, (
            tyre.radial_damping_Ns_per_m * rho_dot)
        vn = jnp.dot(g["normal"], v_mat)
        out[f"{wh} tyre radial spring"] = fz_spring * vn
        out[f"{wh} tyre radial damper"] = fz_damper * vn
        t = model.tyre_forces(q, nu, lag, jnp.zeros(2), jnp.zeros(2))[wh]
        out[f"{wh} tyre longitudinal"] = t["Fx"] * jnp.dot(g["e_long"], v_mat)
        out[f"{wh} tyre lateral (lag)"] = lag[2 * k] * jnp.dot(g["e_lat"], v_mat)
        out[f"{wh} tyre aligning (lag)"] = lag[2 * k + 1] * jnp.dot(g["normal"], w[body])
        speed = jnp.dot(Pd[body], g["e_long"])
        vref = jnp.sqrt(speed * speed + 1e-4)
        rr = ((tyre.rolling_c0 + tyre.rolling_c2 * speed**2) * (fz_spring + fz_damper)
              * jnp.linalg.norm(g["arm"]) * speed / vref)
        out[f"{wh} rolling resistance"] = -rr * jnp.dot(g["axle"], w[body])
        loads[wh] = (fz_spring + fz_damper, t["Fz"], vn, rho_dot)
    return out, loads


def energy_rate(model, y, inputs):
    """d(T + V)/dt along the model's vector field (T and V: the model's own energies)."""
    yd = model.vector_field(0.0, y, inputs)
    q, nu = y[:13], y[13:26]

    def E(q_, nu_, da):
        return model.kinetic_energy(q_, nu_) + model.potential_energy(
            q_, eqx.tree_at(lambda i: i.da_m, inputs, da))

    gq, gnu, gda = jax.grad(E, argnums=(0, 1, 2))(q, nu, jnp.asarray(inputs.da_m, float))
    return jnp.dot(gq, yd[:13]) + jnp.dot(gnu, yd[13:26]) + gda * inputs.da_dot_m_s


@pytest.mark.parametrize("engine, path, reaction", [
    ("lean", "spring", "main_frame"), ("lean", "unit", "main_frame"),
    ("reference", "spring", "main_frame"), ("reference", "unit", "main_frame"),
    ("lean", "spring", "swing_arm")])
def test_power_balance_with_dissipation(params, engine, path, reaction):
    """d(T + V)/dt = the sum of the element powers (module docstring, 2), at 3 random
    loaded states per case with random torques, da and da_dot: to 1e-11 of the largest
    element's power (measured 4e-14). Every damper is exercised; each one's power is <= 0,
    except the rear damper's on the ``unit`` path, where the actuator strokes it too and
    can push power through it into the machine (there its own dissipation, -c r^2 with r
    the stroke rate, is what is <= 0)."""
    model = SELModel(params, full_state=True, engine=engine, actuator_path=path,
                     drive_reaction=reaction)
    lhs_f = jax.jit(lambda y, i: energy_rate(model, y, i))
    rhs_f = jax.jit(lambda y, i: power_terms(model, y, i))
    rng = np.random.default_rng(11 if path == "spring" else 12)
    worst = 0.0
    for da in (0.012, -0.008, 0.02):
        y, inputs = _loaded_state(model, rng, da)
        terms, loads = rhs_f(y, inputs)
        for wh, (fz_here, fz_model, vn, rho_dot) in loads.items():
            # the loaded region, where the smooth clip at zero is the identity
            assert float(fz_here) > 300.0, (wh, float(fz_here))
            assert abs(float(fz_here - fz_model)) < 1e-9 * float(fz_here)
            # the contact's material point approaches the road as the penetration grows
            assert abs(float(vn + rho_dot)) < 1e-9 * (1.0 + abs(float(rho_dot)))
        lhs, rhs = float(lhs_f(y, inputs)), sum(float(v) for v in terms.values())
        scale = max(abs(float(v)) for v in terms.values())
        worst = max(worst, abs(lhs - rhs) / scale)
        assert abs(lhs - rhs) < 1e-11 * scale, (lhs, rhs, {k: float(v) for k, v in
                                                          terms.items()})
        for k, v in terms.items():
            if "damper" in k:
                if not (k == "rear damper" and path == "unit"):
                    assert float(v) <= 0.0, (k, float(v))
                assert abs(float(v)) > 1e-6, (k, float(v))  # exercised
    print(f"power balance, {engine} engine, {path}, {reaction}: worst residual {worst:.1e} "
          "of the largest element's power")


def test_tyre_lags_relax_towards_the_steady_forces(params):
    """d(lag)/dt of the vector field = (steady - lag) V / sigma for the four lag states,
    at random loaded states (V the contact's smooth forward speed, sigma the relaxation
    length, both as the tyre reports them)."""
    model = SELModel(params, full_state=True)
    f = jax.jit(lambda y, i: (model.vector_field(0.0, y, i),
                              model.tyre_forces(y[:13], y[13:26], y[26:30], jnp.zeros(2),
                                                jnp.zeros(2))))
    rng = np.random.default_rng(5)
    for _ in range(3):
        y, inputs = _loaded_state(model, rng, 0.01)
        yd, t = f(y, inputs)
        want = []
        for k, wh in enumerate(("rear", "front")):
            rate = t[wh]["vref"] / t[wh]["sigma"]
            assert float(rate) > 0.0
            want += [(t[wh]["Fy_ss"] - y[26 + 2 * k]) * rate,
                     (t[wh]["Mz_ss"] - y[27 + 2 * k]) * rate]
        want = jnp.stack(want)
        np.testing.assert_allclose(np.asarray(yd[26:30]), np.asarray(want), rtol=1e-12,
                                   atol=1e-9)
        # the lags move towards the steady forces
        assert float(jnp.min(yd[26:30] * (want / jnp.abs(want)))) > 0.0
