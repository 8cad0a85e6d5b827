"""The paper criteria and the summary's verdict functions on synthetic inputs with known
answers: each on both sides of its tolerance or window (app/summary.py, app/_criteria.py),
and the phase the compensator must add (C1) against an independent computation."""

import copy
from types import SimpleNamespace

import numpy as np
import pytest

from motovg_jax.analysis import phase_needed_at_mode
from motovg_jax.app import _criteria as cr
from motovg_jax.app.summary import (
    BY_CONSTRUCTION,
    TOLERANCES,
    _forced_criteria,
    _forced_rows,
    _loci_criteria,
    _row,
    summary_rows,
)
from motovg_jax.control import YAW_RATE_SIGN

HOLDS, FAILS = "holds", "does not hold"


# ----------------------------------------------------------------- tolerance rows
@pytest.mark.parametrize("key, tol", [("l_da0_m", 0.005), ("dl_dtheta_da0", 0.01),
                                      ("K_db_27_5", 0.001), ("weave_75", 0.05)])
def test_tolerance_rows_on_both_sides(key, tol):
    ref = cr.PAPER[key][0]
    for side in (+1, -1):
        assert _row("x", ref * (1 + side * 0.999 * tol), key, "-", tol)["verdict"] == HOLDS
        assert _row("x", ref * (1 + side * 1.001 * tol), key, "-", tol)["verdict"] == FAILS


def _res():
    """A minimal results dict for summary_rows: the static rows and the open-loop loci
    rows (no controlled-machine rows: no ``other`` path)."""
    P = {k: v[0] for k, v in cr.PAPER.items()}
    return {"l_da0_m": P["l_da0_m"], "l_da30_m": P["l_da30_m"],
            "dl_dtheta_da0": P["dl_dtheta_da0"], "dl_dtheta_da30": P["dl_dtheta_da30"],
            "K_db_27_5": P["K_db_27_5"], "K_phase_27_5": P["K_phase_27_5"],
            "K_peak_db": P["K_peak_db"], "free_length_m": 0.35, "fa_max_abs_N": 300.0,
            "symmetry_max_abs_m": 0.0, "benchmark_worst_rel_err": 1e-4,
            "weave_75": complex(-0.5, 27.5), "wobble_75": complex(-2.0, 47.9),
            "theta_trim_75_15": P["theta_trim"], "weave_range": (9.0, 27.5),
            "wobble_range": (48.0, 56.0), "weave_range_speeds_m_s": (7.0, 75.0),
            "wobble_range_speeds_m_s": (75.0, 7.0),
            "identification": {"rear_unit.free_length": 0.35, "tyre.x": 1.0}}


def test_header_lists_every_tolerance_the_rows_use():
    rows = summary_rows(_res())
    tols = {r["tolerance_pct"] for r in rows if r.get("tolerance_pct") is not None}
    assert len(tols) >= 5
    for t in tols:
        assert any(x.startswith(f"{t:g} %:") for x in TOLERANCES), (t, TOLERANCES)


def test_range_rows_label_each_end_and_derived_rows_say_so():
    rows = {r["quantity"]: r for r in summary_rows(_res())}
    weave = rows["weave frequency range 7-75 m/s, 15 deg (rad/s)"]["note"]
    wobble = rows["wobble frequency range 7-75 m/s, 15 deg (rad/s)"]["note"]
    assert "the lower end (at 7 m/s) held out; the upper end (at 75 m/s) FITTED" in weave
    assert "the lower end (at 75 m/s) FITTED; the upper end (at 7 m/s) held out" in wobble
    for q in ("abs K(j27.5)", "phase K(j27.5)", "peak abs K (omega_n)"):
        assert "DERIVED" in rows[q]["note"]
    # without an identification only the free length is fitted: both ends held out
    r2 = _res()
    r2["identification"] = {}
    rows2 = {r["quantity"]: r for r in summary_rows(r2)}
    assert "FITTED" not in rows2["weave frequency range 7-75 m/s, 15 deg (rad/s)"]["note"]
    # the label follows the speed at which each end occurs
    r3 = _res()
    r3["wobble_range_speeds_m_s"] = (60.0, 7.0)
    rows3 = {r["quantity"]: r for r in summary_rows(r3)}
    assert "FITTED" not in rows3["wobble frequency range 7-75 m/s, 15 deg (rad/s)"][
        "note"].split("; identified")[0]
    sym = rows["l(da) = l(-da) at theta=0.0794 (max abs difference)"]
    assert sym["verdict"] == BY_CONSTRUCTION and "BY CONSTRUCTION" in sym["note"]


@pytest.mark.parametrize("mode, ref", [("weave", (9.0, 27.5)), ("wobble", (48.0, 56.0))])
@pytest.mark.parametrize("end", [0, 1])
@pytest.mark.parametrize("side", [+1, -1])
@pytest.mark.parametrize("k, holds", [(0.999, True), (1.001, False)])
def test_range_row_each_end_within_5_percent(mode, ref, end, side, k, holds):
    r = _res()
    ends = list(ref)
    ends[end] = ref[end] * (1 + side * k * 0.05)
    r[f"{mode}_range"] = tuple(ends)
    rows = {x["quantity"]: x for x in summary_rows(r)}
    assert rows[f"{mode} frequency range 7-75 m/s, 15 deg (rad/s)"]["verdict"] == (
        HOLDS if holds else FAILS)


@pytest.mark.parametrize("err, holds", [(4.99e-3, True), (5.01e-3, False)])
def test_benchmark_row(err, holds):
    r = _res()
    r["benchmark_worst_rel_err"] = err
    (row,) = [x for x in summary_rows(r) if x["quantity"].startswith("benchmark bicycle")]
    assert row["verdict"] == (HOLDS if holds else FAILS)


# --------------------------------------------------------------------- C1-C8
def _loci(**kw):
    d = {"phase_needed": 130.0, "K_phase_at_weave": 112.7, "G_at_weave": complex(0.5, -0.5),
         "weave_better_15": (69, 69), "weave_better_30": (69, 69),
         "wobble_max_rel_change_15": 0.05, "wobble_max_rel_change_30": 0.05,
         "weave_better_high_45": (26, 26), "wobble_low_min_rel_45": -0.2,
         "wobble_low_ctl_stable_45": True, "wobble_rest_max_rel_45": 0.05}
    d.update(kw)
    return d


def test_c1_to_c8_hold_on_the_nominal_synthetic_case():
    assert all(v[1] for v in _loci_criteria(_loci()).values())


@pytest.mark.parametrize("c, kw, holds", [
    ("C1", {"phase_needed": cr.PHASE_WINDOW_DEG[0]}, True),
    ("C1", {"phase_needed": cr.PHASE_WINDOW_DEG[0] - 0.1}, False),
    ("C1", {"phase_needed": cr.PHASE_WINDOW_DEG[1]}, True),
    ("C1", {"phase_needed": cr.PHASE_WINDOW_DEG[1] + 0.1}, False),
    ("C2", {"G_at_weave": complex(1.99, 0.99)}, True),
    ("C2", {"G_at_weave": complex(2.01, 0.0)}, False),
    ("C2", {"G_at_weave": complex(-0.99, -0.99)}, True),
    ("C2", {"G_at_weave": complex(0.0, -1.01)}, False),
    ("C2", {"G_at_weave": complex(-1.01, 0.0)}, False),
    ("C2", {"G_at_weave": complex(0.0, 1.01)}, False),
    ("C3", {"weave_better_15": (68, 69)}, False),
    ("C3", {"weave_better_15": (0, 0)}, False),  # no speed: not "all"
    ("C5", {"weave_better_30": (68, 69)}, False),
    ("C5", {"weave_better_30": (0, 0)}, False),
    ("C7", {"weave_better_high_45": (0, 0)}, False),
    ("C6", {"wobble_max_rel_change_30": cr.WOBBLE_UNAFFECTED_REL}, True),
    ("C4", {"wobble_max_rel_change_15": cr.WOBBLE_UNAFFECTED_REL}, True),
    ("C4", {"wobble_max_rel_change_15": cr.WOBBLE_UNAFFECTED_REL + 1e-4}, False),
    ("C6", {"wobble_max_rel_change_30": cr.WOBBLE_UNAFFECTED_REL + 1e-4}, False),
    ("C7", {"weave_better_high_45": (25, 26)}, False),
    ("C8", {"wobble_low_min_rel_45": -cr.WOBBLE_SLIGHT_REL}, True),
    ("C8", {"wobble_low_min_rel_45": -cr.WOBBLE_SLIGHT_REL - 1e-4}, False),  # not slight
    ("C8", {"wobble_low_min_rel_45": 0.01}, False),  # no decrease at low speed
    ("C8", {"wobble_low_min_rel_45": 0.0}, False),
    ("C8", {"wobble_low_ctl_stable_45": False}, False),
    ("C8", {"wobble_rest_max_rel_45": cr.WOBBLE_UNAFFECTED_REL + 1e-4}, False),
])
def test_each_loci_criterion_on_both_sides(c, kw, holds):
    out = _loci_criteria(_loci(**kw))
    assert out[c][1] is holds or bool(out[c][1]) == holds, (c, kw, out[c])
    # the others are untouched
    assert all(v[1] for k, v in out.items() if k != c)


# -------------------------------------------------------------------- C9-C11
def _forced(**kw):
    a = {"first_time_at_da_limit_s": 0.2, "last_time_at_da_limit_s": 2.0,
         "time_at_da_limit_s": 0.6, "va_peak_m_s": 1.15, "va_limit_m_s": 1.15,
         "da_peak_m": 0.025}
    f = {"unc_half_time_s": 0.74, "ctl_half_time_s": 0.47, "actuator": a,
         "actuator_path": "spring", "unc_finite": True, "unc_sigma_1_s": 0.9}
    for k, v in kw.items():
        (a if k in a else f)[k] = v
    return f


@pytest.mark.parametrize("c, kw, holds", [
    ("half", {"ctl_half_time_s": 0.47 * 1.099}, True),
    ("half", {"ctl_half_time_s": 0.47 + 0.0471}, False),
    ("half", {"ctl_half_time_s": 0.47 * 0.901}, True),
    ("half", {"ctl_half_time_s": 0.47 - 0.0471}, False),
    ("half", {"ctl_half_time_s": float("nan")}, False),
    ("C9", {"ctl_half_time_s": 0.74 * (1 - 0.2401)}, True),
    ("C9", {"ctl_half_time_s": 0.74 * (1 - 0.2399)}, False),
    ("C9", {"ctl_half_time_s": 0.74 * (1 - 0.4799)}, True),
    ("C9", {"ctl_half_time_s": 0.74 * (1 - 0.4801)}, False),
    ("C9", {"unc_half_time_s": float("nan")}, False),
    ("C10", {"first_time_at_da_limit_s": cr.DA_BUILD_UP_S}, True),
    ("C10", {"first_time_at_da_limit_s": cr.DA_BUILD_UP_S + 0.01}, False),
    ("C10", {"last_time_at_da_limit_s": cr.DA_LAST_WINDOW_S[0] - 0.01}, False),
    ("C10", {"last_time_at_da_limit_s": cr.DA_LAST_WINDOW_S[1]}, True),
    ("C10", {"last_time_at_da_limit_s": cr.DA_LAST_WINDOW_S[1] + 0.01}, False),
    ("C11", {"va_peak_m_s": 0.99 * 1.15}, True),
    ("C11", {"va_peak_m_s": 0.989 * 1.15}, False),  # never reaches the limit
])
def test_each_forced_criterion_on_both_sides(c, kw, holds):
    out = _forced_criteria(_forced(**kw))
    assert bool(out[c][1]) == holds, (c, kw, out[c])


def test_rows_that_hold_by_construction_are_labelled():
    f = _forced()
    rows = {r["quantity"]: r for r in _forced_rows(f, copy.deepcopy(f))}
    r = rows["actuator displacement within +-25 mm"]
    assert r["verdict"] == BY_CONSTRUCTION and "BY CONSTRUCTION" in r["note"]
    assert "by construction" in rows["C11: actuator velocity confined to +-1.15 m/s"]["note"]
    f2 = _forced(da_peak_m=0.0251)
    rows = {r["quantity"]: r for r in _forced_rows(f2)}
    assert rows["actuator displacement within +-25 mm"]["verdict"] == FAILS


# ------------------------------------------------- C1: the phase, independently
def _closed_loop_eigenvalue(A, b_da, b_dadot, r, k, lam0):
    """The eigenvalue near ``lam0`` of the plant with the feedback da = k y (y the
    paper's yaw rate, state r times YAW_RATE_SIGN) and da_dot = k y_dot: solved from
    (I - k s b_dadot e_r^T) x_dot = (A + k s b_da e_r^T) x, k complex allowed."""
    n = A.shape[0]
    e = np.zeros(n)
    e[r] = YAW_RATE_SIGN
    Acl = np.linalg.solve(np.eye(n) - k * np.outer(b_dadot, e), A + k * np.outer(b_da, e))
    ev = np.linalg.eigvals(Acl)
    return ev[np.argmin(np.abs(ev - lam0))]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_phase_needed_against_the_perturbed_closed_loop(seed):
    """The phase of phase_needed_at_mode (a left-eigenvector residue) against the
    derivative of the closed loop's eigenvalue by central differences in a real gain, and
    against the eigenvalue moved by a small complex gain of that phase: it moves left, its
    frequency unchanged to first order."""
    rng = np.random.default_rng(seed)
    n = 6
    names = ("v", "yaw_rate", "roll", "roll_rate", "steer", "steer_rate")
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, 4))
    lin = SimpleNamespace(A=A, B=B, state_names=names,
                          input_names=("steer_torque_Nm", "drive_torque_Nm", "da_m",
                                       "da_dot_m_s"))
    ev, V = np.linalg.eig(A)
    k0 = int(np.argmax(ev.imag))  # an oscillatory mode
    assert ev[k0].imag > 0.1
    lam = ev[k0]
    phi = phase_needed_at_mode(lin, lam, V[:, k0])
    r = names.index("yaw_rate")
    b_da, b_dadot = B[:, 2], B[:, 3]
    eps = 1e-6
    res = (_closed_loop_eigenvalue(A, b_da, b_dadot, r, eps, lam)
           - _closed_loop_eigenvalue(A, b_da, b_dadot, r, -eps, lam)) / (2 * eps)
    phi_fd = np.mod(np.rad2deg(np.pi - np.angle(res)), 360.0)
    d = abs((phi - phi_fd + 180.0) % 360.0 - 180.0)
    assert d < 1e-5, (phi, phi_fd)
    g = 1e-4 / abs(res)
    moved = _closed_loop_eigenvalue(A, b_da, b_dadot, r, g * np.exp(1j * np.deg2rad(phi)),
                                    lam) - lam
    assert moved.real < -0.9e-4
    assert abs(moved.imag) < 1e-3 * abs(moved.real)
