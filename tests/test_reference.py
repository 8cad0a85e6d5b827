"""The full-state reference (design/_reference.py): the LQR sweep's closed loop and demand
on a one-mode plant with known answers, the demand against an independent time-domain
run, and the front's bookkeeping on synthetic sweeps."""

import dataclasses

import numpy as np
import pytest

from motovg_jax import design as D
from motovg_jax.design._reference import _point_sweep

OMEGA_N, ZETA_N = 10.0, 0.02  # the toy "weave": rad/s, damping ratio


B_RATE = 0.3  # the toy's actuator-rate input (as the damper sees da_dot on `unit`)
# the toy's actuator force: F0 + g . (y, y', d, d') (the swing-arm angle and rate are the
# toy's y and y', states 0 and 1)
FORCE = (40.0, np.array([200.0, 3.0, -500.0, 20.0]), 0, 1)


def _toy():
    """x = (y, y'), y'' + 2 zeta w y' + w^2 y = d + B_RATE d' + road: the actuator
    displacement d and its rate as forces, the road as a force."""
    A = np.array([[0.0, 1.0], [-OMEGA_N**2, -2 * ZETA_N * OMEGA_N]])
    B = np.array([[0.0, 0.0, 0.0], [1.0, B_RATE, 0.0]])  # columns: da_m, da_dot_m_s, other
    lam, V = np.linalg.eig(A)
    k = int(np.argmax(lam.imag))
    lw = np.linalg.inv(V)[k] * np.max(np.abs(V[:, k]))
    return A, B, ("da_m", "da_dot_m_s", "x"), lam[k], lw


def test_lqr_sweep_on_one_mode():
    A, B, names, lam, lw = _toy()
    q = np.logspace(-4, 6, 21)
    rho = np.array([1e-2, 1e4])
    b_road = np.array([0.0, 1.0 + 0j])
    out = _point_sweep(A, B, names, lam, lw, lam, b_road, q, rho, 7.0, FORCE)
    zeta, _, da, va, fpk, pw = out
    assert np.all(np.isfinite(out))
    # the lightest weights leave the open loop: its damping and almost no demand
    assert zeta[1, 0] == pytest.approx(ZETA_N, abs=1e-4) and da[1, 0] < 1e-5
    # more weight on the mode: more damping and more demand, for every travel weight
    assert np.all(np.diff(zeta, axis=1) > -1e-9) and zeta[0, -1] > 0.3
    # (the d amplitude at the road's frequency need not rise monotonically, but it grows
    # by orders of magnitude from the lightest weight to the heaviest)
    assert da[0, -1] > 1e4 * da[0, 0]
    # heavier travel weight: less d amplitude at the same q
    assert np.all(da[1] <= da[0] + 1e-12)
    # one sinusoid: the rate amplitude is the road's frequency times the d amplitude
    np.testing.assert_allclose(va, 7.0 * da, rtol=1e-12)
    assert np.all(fpk >= FORCE[0]) and np.allclose(pw, fpk * va, rtol=1e-14)


def test_demand_against_a_time_domain_run():
    """The d amplitude of the LQR loop under a sinusoidal road, by the phasor, against the
    amplitude a time-domain run of the same closed loop settles to."""
    import scipy.integrate
    import scipy.linalg

    A, B, names, lam, lw = _toy()
    q, rho, w = np.array([30.0]), np.array([1.0]), 7.0
    b_road = np.array([0.0, 1.0 + 0j])
    out = _point_sweep(A, B, names, lam, lw, lam, b_road, q, rho, w, FORCE)
    da, fpk = out[2][0, 0], out[4][0, 0]
    # the same loop built here: z = (y, y', d), v = d'
    Ah = np.zeros((3, 3))
    Ah[:2, :2], Ah[:2, 2] = A, B[:, 0]
    bh = np.array([[0.0], [B_RATE], [1.0]])  # d' = v drives the plant through B_RATE too
    Q = np.zeros((3, 3))
    Q[:2, :2] = q[0] * np.real(np.outer(lw.conj(), lw)) + 1e-9 * np.eye(2)
    Q[2, 2] = rho[0]
    K = bh.T @ scipy.linalg.solve_continuous_are(Ah, bh, Q, np.eye(1))
    Acl = Ah - bh @ K
    sol = scipy.integrate.solve_ivp(
        lambda t, z: Acl @ z + np.array([0.0, np.cos(w * t), 0.0]), (0.0, 60.0),
        np.zeros(3), max_step=0.01, rtol=1e-9, atol=1e-12, dense_output=True)
    t = np.linspace(50.0, 60.0, 20001)
    z = sol.sol(t)
    d = z[2]
    assert (d.max() - d.min()) / 2 == pytest.approx(da, rel=1e-4)
    # the force proxy: F0 plus the amplitude of the force's oscillating part
    f1 = FORCE[1] @ np.vstack([z[0], z[1], d, -(K @ z)[0]])
    assert FORCE[0] + (f1.max() - f1.min()) / 2 == pytest.approx(fpk, rel=1e-4)


def test_front_bookkeeping():
    """``best_at``: per point the best damping over the weights within the budget, the open
    loop's where none is; ``worst_at`` its minimum; ``front`` non-decreasing."""
    zw = np.array([[[0.03, 0.05, 0.08]], [[0.02, 0.04, 0.09]]])  # [point, rho, q]
    da = np.array([[[0.01, 0.05, 0.2]], [[0.02, 0.03, 0.1]]])
    zb = np.full_like(zw, 0.03)  # the wobble untouched (open loop 0.03)
    ref = D.FullStateReference(speeds_m_s=np.array([75.0, 60.0]),
                               rolls_rad=np.deg2rad([15.0, 45.0]), da0_m=0.02,
                               q=np.array([1.0, 10.0, 100.0]), rho=np.array([1.0]),
                               zeta0=np.array([0.025, 0.015]), zeta_weave=zw,
                               zeta_wobble=zb, da_amp_m=da, va_amp_m_s=da,
                               zeta_wobble0=np.array([0.03, 0.03]))
    np.testing.assert_allclose(ref.best_at(0.005), [0.025, 0.015])  # nothing fits
    np.testing.assert_allclose(ref.best_at(0.05), [0.05, 0.04])
    assert ref.worst_at(0.05) == 0.04 and ref.worst_at(1.0) == 0.08
    f = ref.front([0.0, 0.02, 0.05, 0.1, 0.2])
    assert np.all(np.diff(f) >= 0)
    s = ref.summary([0.05])
    assert s["front"][0]["worst_at"]["roll_deg"] == pytest.approx(45.0)
    assert s["open_loop_worst_weave_zeta"] == 0.015
    # a weight that drops the wobble more than the margin does not count
    zb2 = zb.copy()
    zb2[0, 0, 1] = 0.03 - 0.0021
    ref2 = dataclasses.replace(ref, zeta_wobble=zb2)
    np.testing.assert_allclose(ref2.best_at(0.05), [0.03, 0.04])
    zb2[0, 0, 1] = 0.03 - 0.0019
    np.testing.assert_allclose(dataclasses.replace(ref, zeta_wobble=zb2).best_at(0.05),
                               [0.05, 0.04])
    # the other budgets: a weight within the d budget but over another does not count
    va = np.array([[[0.1, 0.5, 2.0]], [[0.1, 0.2, 1.0]]])
    fpk = np.array([[[100.0, 200.0, 900.0]], [[100.0, 150.0, 300.0]]])
    ref3 = dataclasses.replace(ref, va_amp_m_s=va, force_peak_N=fpk, power_peak_W=fpk * va)
    np.testing.assert_allclose(ref3.best_at(1.0), [0.08, 0.09])  # only d budgeted
    np.testing.assert_allclose(ref3.best_at(1.0, 0.3), [0.03, 0.04])
    np.testing.assert_allclose(ref3.best_at(1.0, 0.05), [0.025, 0.015])  # nothing fits
    np.testing.assert_allclose(ref3.best_at(1.0, force_budget_N=250.0), [0.05, 0.04])
    np.testing.assert_allclose(ref3.best_at(1.0, power_budget_W=50.0), [0.03, 0.04])
    np.testing.assert_allclose(
        ref3.front([{"budget_m": 1.0, "rate_budget_m_s": 0.3},
                    {"budget_m": 1.0, "rate_budget_m_s": 1.0}]), [0.03, 0.05])
    s3 = ref3.summary([{"budget_m": 1.0, "rate_budget_m_s": 0.3, "force_budget_N": 1e3,
                        "power_budget_W": 1e3}])
    assert s3["budgeted"] == ["da_amp_m", "va_amp_m_s", "force_peak_N", "power_peak_W"]
    assert s3["front"][0]["budget_va_amp_m_s"] == 0.3
    assert ref3.summary([1.0])["budgeted"] == ["da_amp_m"]
    with pytest.raises(ValueError, match="rate_budget_m_s"):
        ref3.best_at(1.0, float("nan"))
    with pytest.raises(ValueError, match="force_peak_N"):
        ref.best_at(1.0, force_budget_N=1.0)  # no force recorded
    with pytest.raises(ValueError, match="budget_m"):
        ref3.front([{"rate_budget_m_s": 1.0}])
    # several offsets: the sweeps side by side along the weight axis, each with its own
    # open-loop wobble; the best over them per point
    two = dataclasses.replace(
        ref3, zeta_weave=np.concatenate([zw, zw[:, :, ::-1] * 0.5], axis=1),
        zeta_wobble=np.concatenate([zb, zb - 0.01], axis=1),
        da_amp_m=np.concatenate([da, da], axis=1), va_amp_m_s=np.concatenate([va, va], 1),
        force_peak_N=np.concatenate([fpk, fpk], 1), power_peak_W=np.concatenate([fpk, fpk], 1),
        rho=np.array([1.0]), zeta_wobble0=np.array([[0.03, 0.03], [0.03, 0.02]]))
    # point 0: the second offset's wobble drops 0.01 below its open loop (does not count);
    # point 1: its open loop is 0.02, so its 0.02 wobble counts (0.5 x the reversed weave)
    np.testing.assert_allclose(two.best_at(0.05), [0.05, 0.045])
