"""Physics checks that each state a law, a sign or an independent computation (no pinned
numbers): the MF-MC tyre against a NumPy transcription of docs/reference/tyre_mf_mc.md, the
relaxation length, the body points and the steering axis, the mass, the rear unit's damper
on both actuator paths, the compensator against eq (8) and its anti-windup, the measured
yaw rate's axes, the aerodynamic generalised forces, a cornering trim against Newton's
second law and the linearisation against central differences of the vector field.

benchmarks/mutants.py lists the source mutations these tests are meant to catch."""

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import motovg_jax as mv
from motovg_jax.analysis import linearise
from motovg_jax.models import Inputs, SELModel
from motovg_jax.models._sel import BODIES, TYRE_STATES

# ----------------------------------------------------------------------------- tyres
# MF-MC written out from docs/reference/tyre_mf_mc.md (NumPy, scalars). The sheet's Mz is
# the moment about the downward normal; the package returns the moment about +n (up), so
# its Mz is minus the sheet's (motovg_jax/forces/_tyre.py docstring, docs/model.md).


def _mf_mc_sheet(tyre, fz, kappa, alpha, gamma):
    """(Fx, Fy, Mz about +n, Kya) from the formulas of the reference sheet."""
    c = {k: float(v) for k, v in tyre.mf.items()}
    fz0 = float(tyre.nominal_load_N)
    r0 = float(tyre.crown_radius_m)
    atan, sin, cos, sqrt, exp, sgn = (np.arctan, np.sin, np.cos, np.sqrt, np.exp,
                                      np.sign)
    dfz = (fz - fz0) / fz0
    g = gamma
    # longitudinal, pure slip
    Dx = (c["pDx1"] + c["pDx2"] * dfz) * fz
    Ex = (c["pEx1"] + c["pEx2"] * dfz + c["pEx3"] * dfz**2) * (1 - c["pEx4"] * sgn(kappa))
    Kxk = fz * (c["pKx1"] + c["pKx2"] * dfz) * exp(c["pKx3"] * dfz)
    Bx = Kxk / (c["pCx1"] * Dx)
    Fx0 = Dx * sin(c["pCx1"] * atan(Bx * kappa - Ex * (Bx * kappa - atan(Bx * kappa))))
    # lateral, pure slip with camber
    Kya = (c["pKy1"] * fz0 * sin(c["pKy2"] * atan(fz / ((c["pKy3"] + c["pKy4"] * g**2) * fz0)))
           / (1 + c["pKy5"] * g**2))
    Dy = c["pDy1"] * fz * exp(c["pDy2"] * dfz) / (1 + c["pDy3"] * g**2)
    Ey = c["pEy1"] + c["pEy2"] * g**2 + c["pEy4"] * g * sgn(alpha)
    By = Kya / (c["pCy1"] * Dy)
    Kyg = (c["pKy6"] + c["pKy7"] * dfz) * fz
    Bg = Kyg / (c["pCy2"] * Dy)
    Eg = c["pEy5"]
    Fy0 = Dy * sin(c["pCy1"] * atan(By * alpha - Ey * (By * alpha - atan(By * alpha)))
                   + c["pCy2"] * atan(Bg * g - Eg * (Bg * g - atan(Bg * g))))
    # combined slip
    Bxa = c["rBx1"] * cos(atan(c["rBx2"] * kappa))
    Fx = cos(c["rCx1"] * atan(Bxa * alpha)) * Fx0
    Byk = c["rBy1"] * cos(atan(c["rBy2"] * (alpha - c["rBy3"])))
    wy = cos(c["rCy1"] * atan(Byk * kappa))
    Fy = wy * Fy0
    # aligning moment
    Kya0 = c["pKy1"] * fz0 * sin(c["pKy2"] * atan(fz / (c["pKy3"] * fz0)))
    Dy0 = c["pDy1"] * fz * exp(c["pDy2"] * dfz)
    By0 = Kya0 / (c["pCy1"] * Dy0)
    Fy00w = wy * Dy0 * sin(c["pCy1"] * atan(By0 * alpha - c["pEy1"]
                                            * (By0 * alpha - atan(By0 * alpha))))
    SHr = (c["qHz3"] + c["qHz4"] * dfz) * g
    Bt = (c["qBz1"] + c["qBz2"] * dfz) * (1 + c["qBz5"] * abs(g) + c["qBz6"] * g**2)
    Ct = c["qCz1"]
    Dt = fz * (r0 / fz0) * (c["qDz1"] + c["qDz2"] * dfz) * (1 + c["qDz3"] * abs(g)
                                                          + c["qDz4"] * g**2)
    Et = (c["qEz1"] + c["qEz2"] * dfz) * (1 + c["qEz5"] * g * (2 / np.pi) * atan(Bt * Ct * alpha))
    Br = c["qBz9"] + c["qBz10"] * By0 * c["pCy1"]
    Dr = (fz * r0 * ((c["qDz8"] + c["qDz9"] * dfz) * g + (c["qDz10"] + c["qDz11"] * dfz)
                     * g * abs(g)) / sqrt(1 + alpha**2))
    kk = Kxk * kappa / Kya0
    at = sgn(alpha) * sqrt(alpha**2 + kk**2)
    ar = sgn(alpha + SHr) * sqrt((alpha + SHr) ** 2 + kk**2)
    mz_sheet = (Dt * cos(Ct * atan(Bt * at - Et * (Bt * at - atan(Bt * at))))
                / sqrt(1 + alpha**2) * Fy00w - Dr * cos(atan(Br * ar)))
    return Fx, Fy, -mz_sheet, Kya


#: (load / nominal load, kappa, alpha rad, gamma rad): light and heavy loads, braking and
#: driving slip, both slip signs, both camber signs (camber kept away from 0, where the
#: package's smooth |gamma| differs from |gamma| by 1e-4 rad)
MF_POINTS = [(lf, k, a, g) for lf in (0.55, 1.0, 1.8) for k, a, g in (
    (0.0, 0.02, 0.3), (0.0, -0.06, -0.5), (0.03, 0.12, 0.15), (-0.05, 0.01, -0.05),
    (0.0, 0.0015, 0.7), (0.01, -0.2, 0.4))]


@pytest.mark.parametrize("which", ["front", "rear"])
def test_mf_mc_matches_the_reference_formulas(params, which):
    """Fx, Fy, the aligning moment Mz and K_ya of ``forces.mf_mc`` equal the reference
    sheet's formulas (docs/reference/tyre_mf_mc.md) written out here in NumPy, at loads
    below, at and above the nominal load, with and without longitudinal slip, camber of
    both signs. The aligning moment is compared to 1e-6 of the largest |Mz| of the tyre's
    points (its zero crossings make a relative test meaningless)."""
    tyre = getattr(params, f"{which}_tyre")
    fz0 = float(tyre.nominal_load_N)
    got, want = [], []
    for lf, k, a, g in MF_POINTS:
        got.append([float(x) for x in mv.forces.mf_mc(tyre, lf * fz0, k, a, g)])
        want.append(_mf_mc_sheet(tyre, lf * fz0, k, a, g))
    got, want = np.array(got), np.array(want)
    scale = np.abs(want).max(axis=0)
    err = np.abs(got - want) / scale
    assert err[:, 0].max() < 1e-9 and err[:, 1].max() < 1e-9, err[:, :2].max(axis=0)
    assert err[:, 2].max() < 1e-6, (err[:, 2].max(), np.argmax(err[:, 2]))
    assert err[:, 3].max() < 1e-12
    assert np.abs(want[:, 2]).min() > 1e-3 * scale[2]  # the points exercise Mz


@pytest.mark.parametrize("which", ["front", "rear"])
@pytest.mark.parametrize("load", [0.6, 1.0, 1.5])
def test_cornering_and_camber_stiffness_are_the_slopes_at_zero(params, which, load):
    """Magic Formula: the slope of Fy at zero slip is the cornering stiffness K_ya
    (B C D = K) and the slope in camber at zero camber is the camber stiffness
    K_yg = (pKy6 + pKy7 dfz) Fz (docs/reference/tyre_mf_mc.md), both positive: a slip angle
    gives a restoring force and camber gives a force towards the lean."""
    tyre = getattr(params, f"{which}_tyre")
    fz = load * float(tyre.nominal_load_N)
    dfz = load - 1.0
    c = {k: float(v) for k, v in tyre.mf.items()}
    fy = lambda a, g: mv.forces.mf_mc(tyre, fz, 0.0, a, g)[1]  # noqa: E731
    kya = float(mv.forces.mf_mc(tyre, fz, 0.0, 0.0, 0.0)[3])
    _, _, _, kya_sheet = _mf_mc_sheet(tyre, fz, 0.0, 0.0, 0.0)
    h = 1e-5
    slope_a = (float(fy(h, 0.0)) - float(fy(-h, 0.0))) / (2 * h)
    slope_g = (float(fy(0.0, 1e-3 + h)) - float(fy(0.0, 1e-3 - h))) / (2 * h)
    assert kya > 0 and slope_a > 0
    assert abs(kya - kya_sheet) < 1e-12 * kya_sheet
    assert abs(slope_a - kya_sheet) < 1e-5 * kya_sheet
    kyg = (c["pKy6"] + c["pKy7"] * dfz) * fz
    assert slope_g > 0
    assert abs(slope_g - kyg) < 2e-3 * kyg  # at 1 mrad: within 0.2 % of the slope at zero


@pytest.mark.parametrize("which", ["front", "rear"])
def test_relaxation_length_is_its_formula(params, which):
    """sigma = K_ya (c1 + c2 V + c3 V^2) (docs/reference/tyre_mf_mc.md), with K_ya from the
    sheet's formula: at the nominal load and at 0, 20 and 60 m/s."""
    tyre = getattr(params, f"{which}_tyre")
    fz = float(tyre.nominal_load_N)
    kya = _mf_mc_sheet(tyre, fz, 0.0, 0.0, 0.2)[3]
    c1, c2, c3 = (float(getattr(tyre, f"relax_c{i}")) for i in (1, 2, 3))
    for v in (0.0, 20.0, 60.0):
        got = float(mv.forces.relaxation_length(tyre, kya, v))
        assert abs(got - kya * (c1 + c2 * v + c3 * v * v)) < 1e-12, (v, got)


# ------------------------------------------------------------- bodies and kinematics
def _state(model, values):
    y = jnp.zeros(len(model.state_names))
    for k, v in values.items():
        y = y.at[model.index(k)].set(v)
    return y


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _rodrigues(axis, a):
    k = np.asarray(axis, dtype=float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def _xz(p):
    p = np.asarray(p, dtype=float)
    return np.array([p[0], 0.0, p[1]])


def test_body_points_follow_their_joints(params):
    """Centres of mass from the joints of docs/model.md and docs/conventions.md, built here
    with rotation matrices: the rider's upper body leans about the x axis through p9; the
    swing arm turns about p11, increasing theta turning it from +x towards +z (wheel down);
    the front frame and the fork turn about the steering axis through p2, which leans back
    from the vertical by the caster, d = (-sin eps, 0, cos eps), positive steer turning the
    front to the left; the fork slides up that axis by its compression. Main frame at the
    origin, upright."""
    m = SELModel(params)
    lean, theta, steer, fork = 0.2, 0.09, 0.3, 0.012
    y = _state(m, {"lean": lean, "swingarm_angle": theta, "steer": steer, "fork": fork})
    _, P = m.kinematics(m.full_coordinates(y))
    P = {b: np.asarray(P[i]) for i, b in enumerate(BODIES)}
    pts = params.points
    eps = float(params.geometry.caster_rad)
    d = np.array([-math.sin(eps), 0.0, math.cos(eps)])
    p2, p9, p11 = _xz(pts.p2), _xz(pts.p9), _xz(pts.p11)
    th0 = math.atan2(float(pts.p11[1] - pts.p7[1]), float(pts.p11[0] - pts.p7[0]))
    c, s = math.cos(theta - th0), math.sin(theta - th0)
    r_sa = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])  # x towards z
    R_st = _rodrigues(d, steer)
    want = {
        "main_frame": _xz(pts.p8),
        "rider_upper": p9 + _rot_x(lean) @ (_xz(pts.p10) - p9),
        "swing_arm": p11 + r_sa @ (_xz(pts.p14) - p11),
        "rear_wheel": p11 + r_sa @ (_xz(pts.p7) - p11),
        "front_frame": p2 + R_st @ (_xz(pts.p3) - p2),
        "front_unsprung": p2 + R_st @ (_xz(pts.p5) + fork * d - p2),
        "front_wheel": p2 + R_st @ (_xz(pts.p6) + fork * d - p2),
    }
    for b in BODIES:
        assert np.abs(P[b] - want[b]).max() < 1e-14, (b, P[b], want[b])
    # the steer turned the front wheel's centre to the left of the plane of symmetry
    assert P["front_wheel"][1] > 0.0


def test_kinetic_and_potential_energy_count_every_mass(params):
    """Pure translation of the whole machine at (u, v, w) has kinetic energy
    1/2 M (u^2 + v^2 + w^2), and raising it by dz adds M g dz of potential energy, with M
    the sum of the parameter file's body masses."""
    m = SELModel(params)
    mass = sum(float(getattr(params.bodies, b).mass_kg) for b in BODIES)
    g = float(params.gravity_m_s2)
    u, v, w = 12.0, -1.5, 0.7
    y = _state(m, {"roll": 0.3, "steer": 0.1, "u": u, "v": v, "w": w})
    q, nu = m.full_coordinates(y), m.full_speeds(y)
    t = float(m.kinetic_energy(q, nu))
    assert abs(t - 0.5 * mass * (u * u + v * v + w * w)) < 1e-12 * t
    dz = 0.25
    dv = float(m.potential_energy(q.at[2].add(dz)) - m.potential_energy(q))
    assert abs(dv - mass * g * dz) < 1e-10 * mass * g * dz


def test_aerodynamic_generalised_forces(params):
    """Drag -q C_D A along the heading and lift +q C_L A up, both at p1, and a nose-up
    pitching moment q C_P A (docs/model.md), q = 1/2 rho u^2: their generalised forces by
    hand (the main frame pitched nose-down and raised, so that p1 has lever arms in x and z;
    positive pitch is nose-down, a rotation about +y)."""
    on, off = SELModel(params), SELModel(params, aero=False)
    u, z, pitch = 40.0, 0.3, 0.05
    y = _state(on, {"z": z, "pitch": pitch, "u": u})
    q, nu = on.full_coordinates(y), on.full_speeds(y)
    dq = np.asarray(on.generalised_forces(q, nu, Inputs())
                    - off.generalised_forces(q, nu, Inputs()))
    a = params.aero
    qd = 0.5 * float(a.air_density_kg_m3) * u * u
    F = np.array([-qd * float(a.drag_area_m2), 0.0, qd * float(a.lift_area_m2)])
    c, s = math.cos(pitch), math.sin(pitch)
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about +y: x towards -z
    r = R @ _xz(params.points.p1)  # p1 relative to the main-frame origin
    assert r[2] < 0.0  # pitched nose-down: p1 (on the ground line) below the origin
    want = np.zeros(13)
    want[0], want[2] = F[0], F[2]  # u (forward), w (up) speeds of the origin
    want[5] = np.cross(r, F)[1] - qd * float(a.pitch_area_m3)  # nose-up = about -y
    scale = np.abs(want).max()
    assert np.abs(dq - want).max() < 1e-12 * scale, (dq, want)


def test_front_tyre_camber_thrust_points_into_the_turn(params):
    """Rolled to the right (positive roll, docs/model.md) and running straight with the
    wheels rolling without slip, each tyre's steady lateral force points to the right
    (-y): camber thrust towards the side the machine leans to."""
    m = SELModel(params)
    u = 20.0
    pr, pf = params.rear_tyre, params.front_tyre
    y = _state(m, {"roll": 0.4, "u": u, "z": -0.015,
                   "swingarm_angle": mv.geometry.swingarm_angle_nominal(params),
                   "rear_spin_rate": u / float(pr.rim_radius_m + pr.crown_radius_m),
                   "front_spin_rate": u / float(pf.rim_radius_m + pf.crown_radius_m)})
    q, nu = m.full_coordinates(y), m.full_speeds(y)
    ty = m.tyre_forces(q, nu, jnp.zeros(4), jnp.zeros(2), jnp.zeros(2))
    g = m.wheel_geometry(q)
    for w in ("rear", "front"):
        assert float(ty[w]["Fz"]) > 200.0  # on the ground
        assert abs(float(ty[w]["alpha"])) < 1e-3  # no sideslip: pure camber
        assert float(ty[w]["camber"]) < 0  # leaning right: top towards -e_lat
        lateral = float(ty[w]["Fy_ss"]) * np.asarray(g[w]["e_lat"])
        assert lateral[1] < -0.05 * float(ty[w]["Fz"]), (w, lateral)


# ------------------------------------------------------------------ rear unit
@pytest.mark.parametrize("path", ["unit", "spring"])
def test_model_rear_damper_on_each_actuator_path(params, path):
    """The swing-arm generalised force of the model's rear unit: the damper is stroked at
    dl/dtheta theta_dot + dl/dda da_dot on the ``unit`` path (eq (7) as printed) and at
    dl/dtheta theta_dot alone on ``spring`` (docs/conventions.md), with dl/dtheta and
    dl/dda by central differences of eq (2); its part of the moment dissipates
    (M_damper theta_dot < 0)."""
    m = SELModel(params, actuator_path=path)
    theta, da, thd, dad = 0.085, 0.015, 0.6, -0.35
    y = _state(m, {"swingarm_angle": theta, "swingarm_rate": thd})
    q = m.full_coordinates(y)

    def q7(theta_dot, da_dot):
        yy = y.at[m.index("swingarm_rate")].set(theta_dot)
        return float(m.coordinate_forces(q, m.full_speeds(yy),
                                         Inputs(da_m=da, da_dot_m_s=da_dot))[7])

    sl = mv.geometry.spring_length
    h = 1e-6
    lt = float(sl(params, theta + h, da) - sl(params, theta - h, da)) / (2 * h)
    ld = float(sl(params, theta, da + h) - sl(params, theta, da - h)) / (2 * h)
    c = float(params.rear_unit.damping_Ns_per_m)
    static = q7(0.0, 0.0)
    swing = q7(thd, 0.0) - static
    actuator = q7(0.0, dad) - static
    assert abs(swing - (-c * lt * lt * thd)) < 1e-6 * abs(c * lt * lt * thd)
    assert swing * thd < 0  # the damper takes energy out of the swing arm's motion
    want = -c * lt * ld * dad if path == "unit" else 0.0
    assert abs(actuator - want) < 1e-6 * abs(c * lt * ld * dad), (path, actuator, want)
    assert abs(ld + da / float(sl(params, theta, da))) < 1e-8  # eq (4), by hand


# ----------------------------------------------------------------- compensator
def _k_eq8(w, kc=-5.0, zeta=0.5, wn=10.0):
    """K(j w) of eq (8) with the paper's values, written out."""
    s = 1j * np.asarray(w, dtype=float)
    return kc * s / (s * s + 2 * zeta * wn * s + wn * wn)


def test_compensator_block_small_signal_is_eq8_by_hand():
    """The anti-windup block of Fig. 8 linearised (limits far away, so the saturations are
    the identity) and the linear realisation both equal eq (8),
    K(s) = kc s / (s^2 + 2 zeta omega_n s + omega_n^2) with the paper's kc = -5, zeta = 0.5,
    omega_n = 10: no DC gain (a washout), the real value kc / (2 zeta omega_n) = -0.5 m/(rad/s)
    at omega_n (phase 180 deg), kc / (j omega) far above it."""
    wide = mv.CompensatorParams(da_min_m=-10.0, da_max_m=10.0, va_min_m_s=-1e3,
                                va_max_m_s=1e3)
    assert (float(wide.kc), float(wide.zeta), float(wide.omega_rad_s)) == (-5.0, 0.5, 10.0)
    w = np.array([1e-3, 0.5, 3.0, 10.0, 27.5, 1e3])
    want = _k_eq8(w)
    for ss in (mv.control.linearise_compensator(wide, 0.0),
               mv.control.linear_compensator_ss(wide)):
        got = np.asarray(mv.analysis.frequency_response(*ss, jnp.asarray(w)))[:, 0, 0]
        assert np.abs(got / want - 1).max() < 1e-9, (got, want)
        # washout: K(j w) -> kc j w / omega_n^2 as w -> 0 (no DC gain)
        assert abs(got[0] - (-5.0) * 1j * 1e-3 / 100.0) < 1e-4 * abs(got[0])
        assert abs(got[3] - (-0.5)) < 1e-9  # at omega_n: real, phase 180 deg
        # kc / (j w) far above omega_n, to first order in 2 zeta omega_n / w = 1 %
        assert abs(got[-1] - (-5.0) / (1j * 1e3)) < 2e-2 * abs(got[-1])


def _windowed_sine(t, a):
    amp, freq, t_off = a
    return jnp.where(t < t_off, amp * jnp.sin(freq * t), 0.0)


def test_anti_windup_keeps_the_block_out_of_windup(comp):
    """Back-calculation (Fig. 8): with a yaw rate large enough to saturate the actuator's
    velocity, the unsaturated velocity va~ stays within the back-calculation band of the
    saturated one (|va~ - va| <= max |d(kc r)/dt| / kv plus the block's own acceleration,
    a few cm/s) instead of winding up, and once the input stops (after one period, where
    the yaw rate is back at zero: K(s) feeds it through to va~) the displacement returns
    to da0 as the washout's free response, e^(-zeta omega_n t) = e^(-5 t): 1.5 s later it is
    within 0.2 mm of da0 (from a 40 mm excursion)."""
    amp, freq = 3.0, 10.0
    t_off = 2 * math.pi / freq
    ts = jnp.linspace(0.0, 2.5, 501)
    _, out = mv.analysis.simulate_compensator(comp, _windowed_sine, ts,
                                              (amp, freq, t_off))
    va, va_t, da = (np.asarray(x) for x in (out.va_m_s, out.va_tilde_m_s, out.da_m))
    assert np.abs(va).max() > 0.99 * float(comp.va_max_m_s)  # it did saturate
    tz = 2 * float(comp.zeta) * float(comp.omega_rad_s)
    band = (abs(float(comp.kc)) * amp * freq + tz * float(comp.va_max_m_s)
            + float(comp.omega_rad_s) ** 2 * 0.05) / float(comp.kv_per_s)
    assert np.abs(va_t - va).max() < band, (np.abs(va_t - va).max(), band)
    late = np.asarray(ts) > t_off + 1.5
    assert np.abs(da[late] - float(comp.da0_m)).max() < 2e-4


def test_compensator_measures_the_yaw_rate_about_sels_downward_axis(params, comp):
    """K(s) acts on the paper's yaw rate, in SEL's axes with z down (docs/compensator.md,
    "Sign of the yaw rate"): psi_dot = omega . (0, 0, -1), omega the main frame's angular
    velocity from the model's kinematics. The closed loop's actuator rate reads it with
    K(s)'s high-frequency gain kc: d(da_dot)/d(yaw_rate state) = kc psi_dot per unit
    yaw-rate state."""
    m = SELModel(params)
    y = _state(m, {"roll": 0.3, "steer": 0.05, "u": 20.0, "yaw_rate": 1.0})
    q, nu = m.full_coordinates(y), m.full_speeds(y)
    _, omega = mv.multibody.body_velocities(m.kinematics_factored, m.qdot, q, nu)
    psi_dot = float(np.asarray(omega[0]) @ np.array([0.0, 0.0, -1.0]))
    names = tuple(n for n in m.state_names if n not in mv.models.ROAD_STATES)
    n = len(names)
    rng = np.random.default_rng(0)
    plant = mv.analysis.PlantMatrices(A=jnp.asarray(rng.normal(size=(n, n))),
                                      B=jnp.asarray(rng.normal(size=(n, 8))),
                                      state_names=names,
                                      input_names=mv.analysis.INPUT_NAMES)
    cl = mv.analysis.feedback(plant, comp)
    r = names.index("yaw_rate")
    assert float(cl.C_u[1, r]) == pytest.approx(float(comp.kc) * psi_dot, rel=1e-14)
    assert np.count_nonzero(np.asarray(cl.C_u[1, :n])) == 1


# ----------------------------------------------------- cornering trim, linearisation
@pytest.fixture(scope="module")
def turn():
    model = SELModel(mv.calibrated_parameters(), actuator_path="unit")
    tr = mv.analysis.trim_continuation(model, 30.0, np.deg2rad(15.0), Inputs(da_m=0.015))
    return model, tr


def test_cornering_trim_obeys_newtons_second_law(turn):
    """A steady turn at 30 m/s and 15 deg roll: the trim holds the roll it was asked for,
    turns to the right (negative yaw rate in z-up axes for positive roll), the tyre lags sit
    at their steady values, and the external forces (tyres, gravity on the parameter
    file's masses, drag and lift) equal the total mass times the bodies' centripetal
    accelerations, sum_b m_b (r z x v_b), with every body moving on a circle at the yaw
    rate r."""
    model, tr = turn
    p = model.params
    assert float(tr["u"]) == 30.0
    assert abs(float(tr["roll"]) - np.deg2rad(15.0)) < 1e-15
    r = float(tr["yaw_rate"])
    assert r < 0
    q, nu = model.full_coordinates(tr.y), model.full_speeds(tr.y)
    lag = tr.y[jnp.array([model.index(n) for n in TYRE_STATES])]
    ty = model.tyre_forces(q, nu, lag, jnp.zeros(2), jnp.zeros(2))
    for w in ("rear", "front"):
        assert abs(float(ty[w]["Fy"] - ty[w]["Fy_ss"])) < 1e-6 * float(ty[w]["Fz"])
        assert abs(float(ty[w]["Mz"] - ty[w]["Mz_ss"])) < 1e-6 * float(ty[w]["Fz"])
    v, _ = mv.multibody.body_velocities(model.kinematics_factored, model.qdot, q, nu)
    mass = np.array([float(getattr(p.bodies, b).mass_kg) for b in BODIES])
    weight = mass.sum() * float(p.gravity_m_s2)
    ma = np.cross(np.array([0.0, 0.0, r]), mass @ np.asarray(v))
    a = p.aero
    qd = 0.5 * float(a.air_density_kg_m3) * float(tr["u"]) ** 2
    forces = (np.asarray(ty["rear"]["force"]) + np.asarray(ty["front"]["force"])
              + np.array([-qd * float(a.drag_area_m2), 0.0,
                          qd * float(a.lift_area_m2) - weight]))
    assert np.abs(ma).max() > 0.2 * weight  # a real turn: 0.27 g lateral
    assert np.abs(forces - ma).max() < 1e-8 * weight, (forces, ma)


def test_linearisation_matches_central_differences(turn):
    """Columns of A and B of ``linearise`` at the cornering trim against central
    differences of the model's vector field in the states and in each actuator and torque
    input, about the trim's own inputs."""
    model, tr = turn
    lin = eqx.filter_jit(linearise)(model, tr.y, tr.inputs)
    vf = eqx.filter_jit(lambda m, y, inp: m.vector_field(0.0, y, inp))
    keep = jnp.array([model.index(n) for n in lin.state_names])
    f0 = np.asarray(vf(model, tr.y, tr.inputs)[keep])
    for name in ("roll", "steer", "swingarm_angle", "yaw_rate", "steer_rate", "u",
                 "front_Fy", "rear_Mz"):
        h = 1e-6 * max(1.0, abs(float(tr[name])))
        e = jnp.zeros_like(tr.y).at[model.index(name)].set(h)
        fd = np.asarray(vf(model, tr.y + e, tr.inputs)[keep]
                        - vf(model, tr.y - e, tr.inputs)[keep]) / (2 * h)
        col = np.asarray(lin.A[:, lin.state(name)])
        assert np.abs(fd - col).max() < 1e-6 * np.abs(col).max(), name
    for name in ("steer_torque_Nm", "drive_torque_Nm", "da_m", "da_dot_m_s"):
        x0 = getattr(tr.inputs, name)
        h = 1e-6 * max(1.0, abs(float(x0)))
        side = [eqx.tree_at(lambda i: getattr(i, name), tr.inputs, x0 + s * h)
                for s in (1.0, -1.0)]
        fd = np.asarray(vf(model, tr.y, side[0])[keep] - vf(model, tr.y, side[1])[keep]) / (
            2 * h)
        col = np.asarray(lin.B[:, lin.input(name)])
        assert np.abs(fd - col).max() < 1e-6 * np.abs(col).max(), name
    assert np.abs(f0).max() < 1e-6  # about an equilibrium
