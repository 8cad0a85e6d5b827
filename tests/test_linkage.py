import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import TOL, central_difference, fd_grad_leaf, rel_err
from hypothesis import given, settings
from hypothesis import strategies as st

import motovg_jax as mv
from motovg_jax.forces import rear_suspension
from motovg_jax.geometry import dl0_dtheta, dl_dda, linkage_positions

THETA = jnp.linspace(0.0, 0.2, 21)


def test_closure_residual(lp):
    res = mv.geometry.linkage_closure_residual(lp, THETA)
    assert float(jnp.max(res)) < TOL["exact"]


def test_nominal_geometry_is_recovered(lp):
    th0 = mv.geometry.swingarm_angle_nominal(lp)
    assert abs(float(th0) - 0.1158) < 2e-4  # reference sheet quotes 0.1158 (we get 0.11569)
    pos = linkage_positions(lp, th0)
    for name in ("p20", "p21", "p22"):
        assert np.allclose(np.array(pos[name]), np.asarray(getattr(lp, name)), atol=1e-14)
    assert abs(float(mv.geometry.spring_length_l0(lp, th0)) - 0.3135) < 1e-4  # reference sheet


def test_values_near_trim(lp):
    """Fig. 4 neighbourhood: l in 0.298-0.303 m, dl/dtheta in 0.310-0.320 m/rad."""
    assert 0.298 < float(mv.geometry.spring_length(lp, 0.0794, 0.0)) < 0.303
    assert 0.310 < float(mv.geometry.leverage_ratio(lp, 0.0794, 0.0)) < 0.320


def test_linkage_is_progressive(lp):
    lt = np.asarray(mv.geometry.leverage_ratio(lp, THETA, 0.0))
    assert np.all(np.diff(lt) < 0)  # leverage grows towards bump (small theta)


@pytest.mark.parametrize("theta", [0.02, 0.0794, 0.15])
@pytest.mark.parametrize("da", [0.0, 0.015, -0.025])
def test_leverage_ratio_matches_finite_difference(lp, theta, da):
    ad = mv.geometry.leverage_ratio(lp, theta, da)
    fd = central_difference(lambda t: mv.geometry.spring_length(lp, t, da), theta, scale=0.1)
    assert rel_err(ad, fd) < TOL["fd_rel"]
    # eq (3) is (l0/l) dl0/dtheta; also the full autodiff derivative of eq (2)
    g = jax.grad(lambda t: mv.geometry.spring_length(lp, t, da))(jnp.float64(theta))
    assert rel_err(ad, g) < 1e-13


@pytest.mark.parametrize("da", [-0.03, -0.01, 0.0, 0.015, 0.03])
def test_dl_dda_eq4(lp, da):
    theta = 0.0794
    g = jax.grad(lambda d: mv.geometry.spring_length(lp, theta, d))(jnp.float64(da))
    fd = central_difference(lambda d: mv.geometry.spring_length(lp, theta, d), da, scale=0.01)
    assert abs(float(g) - fd) < 1e-9
    assert abs(float(g) - float(dl_dda(lp, theta, da))) < 1e-15


def test_da_symmetry_and_zero_slope(lp):
    da = jnp.linspace(0.0, 0.03, 7)
    l_pos = mv.geometry.spring_length(lp, 0.0794, da)
    l_neg = mv.geometry.spring_length(lp, 0.0794, -da)
    assert float(jnp.max(jnp.abs(l_pos - l_neg))) == 0.0
    assert float(dl_dda(lp, 0.0794, 0.0)) == 0.0
    assert float(jax.grad(lambda d: mv.geometry.spring_length(lp, 0.0794, d))(0.0)) == 0.0


def test_eq2_exact(lp):
    da = jnp.linspace(-0.03, 0.03, 13)
    l0 = mv.geometry.spring_length_l0(lp, 0.0794)
    l = mv.geometry.spring_length(lp, 0.0794, da)
    assert float(jnp.max(jnp.abs(l**2 + da**2 - l0**2))) < 1e-15


@pytest.mark.parametrize("da", [0.0, 0.015, 0.03])
def test_virtual_work(params, da):
    """M delta theta = Fs delta l for the static spring force (delta l by finite difference)."""
    theta, h = 0.0794, 1e-6
    st_ = rear_suspension(params, theta, da)
    sl = mv.geometry.spring_length
    dl = float(sl(params, theta + h, da) - sl(params, theta - h, da))
    assert rel_err(float(st_.moment_Nm) * 2 * h, float(st_.spring_force_N) * dl) < 1e-8


def test_moment_with_rates_eq7(params):
    theta, da, thd, dad = 0.0794, 0.015, 0.7, -0.4
    st_ = rear_suspension(params, theta, da, thd, dad)
    # l_dot from the time derivative of l(theta(t), da(t)) by finite difference along a path
    f = lambda t: mv.geometry.spring_length(params, theta + thd * t, da + dad * t)  # noqa: E731
    ldot = central_difference(f, 0.0, scale=1e-2)
    assert abs(float(st_.l_dot_m_s) - ldot) < 1e-9
    fs = mv.forces.rear_unit_force(params, st_.l_m, ldot)
    assert rel_err(st_.moment_Nm, fs * st_.dl_dtheta_m_per_rad) < 1e-7
    assert rel_err(st_.actuator_power_W, st_.actuator_force_N * dad) < 1e-14


@pytest.mark.parametrize("kappa", [0.0, 1.0, 0.3])
def test_actuator_path_damper_coupling(params, kappa):
    """The damper coupling kappa (docs/compensator.md, "The actuator path"), from the
    parameters by hand: the damper is stroked at dl/dtheta theta_dot + kappa dl/dda da_dot,
    the spring at the full rate of l; M = (spring + damper force) dl/dtheta; the actuator
    carries the spring force and kappa times the damper force (eq 5)."""
    theta, da, thd, dad = 0.0794, 0.015, 0.7, -0.4
    ru = params.rear_unit
    k, c, free = (float(x) for x in (ru.stiffness_N_per_m, ru.damping_Ns_per_m,
                                      ru.free_length_m))
    l0 = float(mv.geometry.spring_length_l0(params, theta))
    l = np.sqrt(l0**2 - da**2)  # eq (2)
    h = 1e-6
    sl0 = mv.geometry.spring_length_l0
    dl0 = float(sl0(params, theta + h) - sl0(params, theta - h)) / (2 * h)
    lt, ld = l0 / l * dl0, -da / l  # eqs (3), (4)
    rate = lt * thd + kappa * ld * dad
    f_spring, f_damper = k * (free - l), -c * rate
    st_ = rear_suspension(params, theta, da, thd, dad, kappa)
    assert rel_err(st_.damper_rate_m_s, rate) < 1e-8
    assert rel_err(st_.l_dot_m_s, lt * thd + ld * dad) < 1e-8  # the spring sees it all
    assert rel_err(st_.damper_force_N, f_damper) < 1e-8
    # forces that nearly cancel: errors relative to the size of the parts
    scale = (abs(f_spring) + abs(f_damper)) * lt
    assert abs(float(st_.moment_Nm) - (f_spring + f_damper) * lt) < 1e-8 * scale
    fa = (f_spring + kappa * f_damper) * da / l
    assert abs(float(st_.actuator_force_N) - fa) < 1e-8 * scale * da / l / lt
    assert abs(float(st_.actuator_power_W) - fa * dad) < 1e-8 * scale * da / l / lt * abs(dad)
    if kappa == 1.0:  # eq (7) as written: M = f(l, l_dot) dl/dtheta
        assert rel_err(st_.moment_Nm, mv.forces.rear_unit_force(params, l, lt * thd + ld * dad) * lt
                       ) < 1e-8
    if kappa == 0.0:  # the damper does not see the actuator: M independent of da_dot
        assert float(st_.moment_Nm) == float(rear_suspension(params, theta, da, thd, 0.0,
                                                             0.0).moment_Nm)
    # the default is eq (7) as written
    assert float(rear_suspension(params, theta, da, thd, dad).moment_Nm) == float(
        rear_suspension(params, theta, da, thd, dad, 1.0).moment_Nm)


def test_gradient_wrt_damper_coupling(params):
    """d(M, Fa)/d kappa against central differences, at both ends and inside."""
    for kappa in (0.0, 0.5, 1.0):
        for field in ("moment_Nm", "actuator_force_N"):
            def f(kp, field=field):
                return getattr(rear_suspension(params, 0.0794, 0.015, 0.7, -0.4, kp), field)

            assert rel_err(jax.grad(f)(kappa), central_difference(f, kappa, scale=0.1)
                           ) < 1e-7, (kappa, field)


@pytest.mark.parametrize("da", [0.005, 0.015, -0.02, 0.03])
def test_actuator_force_eq5_against_force_balance(params, da):
    """Direct planar force balance of the p13-p21 assembly (paper Fig. 2).

    The bearing reaction Fb acts along p13 -> p21 (unit e_b); the spring force Fs acts along
    the unit axis p13 -> p21' (e_s, at angle beta = asin(da/l0) to e_b) and the actuator
    force Fa along the slide (e_a, perpendicular to e_s). Solve Fb e_b = Fs e_s + Fa e_a for
    (Fb, Fa) and compare with eq (5) Fa = Fs da/l and with eq (6) Fb = Fs l0/l.
    """
    theta = 0.0794
    l0 = float(mv.geometry.spring_length_l0(params, theta))
    l = float(mv.geometry.spring_length(params, theta, da))
    fs = 2000.0
    pos = linkage_positions(params, theta)
    p13 = np.asarray(params.points.p13)
    p21 = np.array([float(pos["p21"][0]), float(pos["p21"][1])])
    e_b = (p21 - p13) / np.linalg.norm(p21 - p13)
    beta = np.arcsin(da / l0)
    rot = np.array([[np.cos(beta), -np.sin(beta)], [np.sin(beta), np.cos(beta)]])
    e_s = rot @ e_b
    e_a = np.array([-e_s[1], e_s[0]])
    # p21' = p13 + l e_s is then at distance |da| from p21 along the slide direction
    p21p = p13 + l * e_s
    assert abs(np.linalg.norm(p21p - p21) - abs(da)) < 1e-14
    assert abs(np.dot(p21p - p21, e_s)) < 1e-14
    sol = np.linalg.solve(np.column_stack([e_b, -e_a]), fs * e_s)
    fb, fa = sol
    assert rel_err(abs(fa), abs(float(mv.forces.actuator_force_static(fs, l, da)))) < 1e-12
    assert rel_err(fb, fs * l0 / l) < 1e-12


def test_gradient_wrt_point_coordinates(params):
    """d(leverage ratio)/d(point coordinates) against central finite differences."""
    def f(p):
        return mv.geometry.leverage_ratio(p, 0.0794, 0.015)

    g = jax.grad(f)(params)
    for name in ("p13", "p19", "p20", "p21", "p22", "p11", "p7"):
        ad = np.asarray(getattr(g.points, name))
        fd = fd_grad_leaf(
            f, params, lambda p, n=name: getattr(p.points, n),
            lambda p, v, n=name: eqx.tree_at(lambda q: getattr(q.points, n), p, v),
            scale=0.3,
        )
        assert np.allclose(ad, fd, rtol=1e-6, atol=1e-8), (name, ad, fd)


def test_gradient_of_moment_wrt_rear_unit(params):
    def f(k):
        p = eqx.tree_at(lambda q: q.rear_unit.stiffness_N_per_m, params, k)
        return mv.forces.suspension_moment(p, 0.0794, 0.015, 0.3, 0.1)

    k0 = float(params.rear_unit.stiffness_N_per_m)
    assert rel_err(jax.grad(f)(k0), central_difference(f, k0)) < 1e-6


def test_errors_outside_assembly_range(lp):
    for bad in (0.6, 2.5, -0.3):
        with pytest.raises(ValueError, match="cannot assemble"):
            mv.geometry.spring_length_l0(lp, bad)
    with pytest.raises(ValueError, match=r"\|da\| < l0"):
        mv.geometry.spring_length(lp, 0.0794, 0.4)
    with pytest.raises(ValueError, match="cannot assemble"):
        mv.geometry.spring_length_l0(lp, jnp.array([0.1, 0.7]))


def test_errors_under_jit(lp):
    f = eqx.filter_jit(mv.geometry.spring_length)
    assert np.isfinite(float(f(lp, 0.0794, 0.015)))
    with pytest.raises(Exception, match="cannot assemble"):
        f(lp, 2.5, 0.0).block_until_ready()
    with pytest.raises(Exception, match=r"\|da\| < l0"):
        f(lp, 0.0794, 0.5).block_until_ready()


def test_assembly_range_is_connected(lp):
    th = jnp.linspace(-2 * np.pi + 0.01, 2 * np.pi - 0.01, 2001)
    ok = np.asarray(mv.geometry.linkage_assembly_margin(lp, th)) > 0
    idx = np.flatnonzero(ok)
    assert np.all(np.diff(idx) == 1)  # one interval, the one containing the nominal angle
    lo, hi = float(th[idx[0]]), float(th[idx[-1]])
    assert lo < 0.0 and hi > 0.2


@settings(max_examples=60, deadline=None)
@given(theta=st.floats(0.0, 0.2), da=st.floats(-0.03, 0.03))
def test_property_linkage(lp, theta, da):
    assert float(mv.geometry.linkage_closure_residual(lp, theta)) < TOL["exact"]
    l0 = float(mv.geometry.spring_length_l0(lp, theta))
    l = float(mv.geometry.spring_length(lp, theta, da))
    assert l <= l0 and l == float(mv.geometry.spring_length(lp, theta, -da))
    assert 0.28 < float(mv.geometry.leverage_ratio(lp, theta, da)) < 0.34
    assert float(dl0_dtheta(lp, theta)) > 0


def _four_bar_by_newton(lp, theta):
    """p21 at swing-arm angle ``theta`` from the linkage's bar lengths alone (paper Fig. 1),
    by Newton's method on the four closure equations in (p20, p21), continued from the
    nominal geometry in small steps of theta so that it stays on the assembled branch.
    The swing arm (p22, p7) turns rigidly about p11 by theta - theta_nominal."""
    P = {n: np.asarray(getattr(lp, n), dtype=float) for n in
         ("p7", "p11", "p13", "p19", "p20", "p21", "p22")}

    def about_p11(p, dth):
        c, s = np.cos(dth), np.sin(dth)
        return P["p11"] + np.array([[c, -s], [s, c]]) @ (p - P["p11"])

    th0 = np.arctan2(P["p11"][1] - P["p7"][1], P["p11"][0] - P["p7"][0])
    # the rotation sense is theta's (docs/conventions.md): p11 -> p7 is then theta below x
    q7 = about_p11(P["p7"], theta - th0)
    assert abs(np.arctan2(P["p11"][1] - q7[1], P["p11"][0] - q7[0]) - theta) < 1e-14
    bars = [("p19", "p20"), ("p22", "p20"), ("p19", "p21"), ("p20", "p21")]
    length2 = [float(np.sum((P[a] - P[b]) ** 2)) for a, b in bars]
    u = np.concatenate([P["p20"], P["p21"]])
    for dth in np.linspace(0.0, theta - th0, 41)[1:]:
        fixed = {"p19": P["p19"], "p22": about_p11(P["p22"], dth)}
        for _ in range(30):
            pos = {**fixed, "p20": u[:2], "p21": u[2:]}
            r = np.array([np.sum((pos[a] - pos[b]) ** 2) - L for (a, b), L in
                          zip(bars, length2, strict=True)])
            J = np.zeros((4, 4))
            for k, (a, b) in enumerate(bars):
                d = 2 * (pos[a] - pos[b])
                for name, sign in ((a, 1.0), (b, -1.0)):
                    if name in ("p20", "p21"):
                        j = 0 if name == "p20" else 2
                        J[k, j:j + 2] += sign * d
            u = u - np.linalg.solve(J, r)
        assert np.abs(r).max() < 1e-15
    # the rocker p19-p20-p21 turned, it was not mirrored
    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    assert (np.sign(cross(u[:2] - P["p19"], u[2:] - P["p19"]))
            == np.sign(cross(P["p20"] - P["p19"], P["p21"] - P["p19"])))
    return u[2:]


@pytest.mark.parametrize("theta", [0.0, 0.0794, 0.2])
def test_spring_length_by_construction(lp, theta):
    """Eqs (1)-(2) against the mechanism of paper §II-B and Fig. 2, built here with vectors.

    p21 comes from :func:`_four_bar_by_newton` (not the library's closed-form circle
    intersection). The new part turns in the bearing at p21 and carries the flat slide; the
    spring/damper unit runs from p13 to its lower end p21', which slides by da from p21; the
    slide is perpendicular to the unit (the actuator force Fa acts across the unit, Fig. 2).
    So the angle p13-p21'-p21 is a right angle: p21' lies on the circle with diameter
    p13-p21 (Thales) and on the circle of radius |da| about p21. Their intersection,
    constructed explicitly, gives the unit length |p13 - p21'|; it must equal
    ``spring_length(points, theta, da)`` to 1e-14 m (at da = 0 that is eq (1) alone;
    measured: at most 1.7e-16 m over the 12 cases)."""
    q21 = _four_bar_by_newton(lp, theta)
    p13 = np.asarray(lp.p13, dtype=float)
    centre, radius = 0.5 * (p13 + q21), 0.5 * np.linalg.norm(q21 - p13)
    for da in (0.0, 0.015, -0.025, 0.03):
        # circle-circle intersection: circle B about p21 (radius |da|) and circle A about
        # the midpoint; p21 lies on A, so the centres are `radius` apart
        e = (centre - q21) / radius  # unit vector p21 -> centre
        a = da**2 / (2 * radius)  # along e, from p21, to the chord through both points
        h = np.sqrt(max(da**2 - a**2, 0.0))
        n = np.array([-e[1], e[0]])  # e turned by 90 deg; the side follows the sign of da
        p21p = q21 + a * e + np.sign(da) * h * n
        # the construction: p21' on both circles, the slide p21 -> p21' across the unit
        assert abs(np.linalg.norm(p21p - q21) - abs(da)) < 1e-15
        assert abs(np.linalg.norm(p21p - centre) - radius) < 1e-15
        assert abs(np.dot(p21p - q21, p21p - p13)) < 1e-15
        l = np.linalg.norm(p21p - p13)
        assert abs(float(mv.geometry.spring_length(lp, theta, da)) - l) < 1e-14, (theta, da, l)
