"""The main job's design rows (app/summary.py): each criterion of the default protocol,
per family, on synthetic study summaries, just inside and just outside its threshold."""

import copy

import pytest

from motovg_jax.app.summary import _design_rows


def _summary(worst=0.04, wobble=-0.0015, demand=0.10, t_lim=0.5, half=0.6):
    prox = {"da_amp_m": demand, "va_amp_m_s": 2.0, "force_peak_N": 900.0,
            "power_peak_W": 2000.0}
    paper = {"x": {"kc_m_rad": -5.0},
             "verification": {"worst_weave_zeta": 0.0281, "worst_weave_zeta_uncontrolled": 0.0222,
                              "wobble_margin_min": -0.0018, "of": 207,
                              "worst_weave_at": {"roll_deg": 45.0, "speed_m_s": 75.0}},
             "proxies_max": dict(prox, da_amp_m=0.105),
             "forced": {"actuator": {"time_at_da_limit_s": 0.62, "da_peak_m": 0.025,
                                     "va_peak_m_s": 1.15},
                        "ctl_half_time_s": 0.656, "unc_half_time_s": 0.822}}
    opt = {"x": {"kc_m_rad": -4.0},
           "verification": {"worst_weave_zeta": worst, "wobble_margin_min": wobble,
                            "worst_weave_at": {"roll_deg": 45.0, "speed_m_s": 75.0}},
           "proxies_max": prox,
           "forced": {"actuator": {"time_at_da_limit_s": t_lim, "da_peak_m": 0.025,
                                   "va_peak_m_s": 1.15},
                      "ctl_half_time_s": half}}
    return {"actuator_path": "spring", "actuator_limits": {"mode": "envelope"},
            "config": {"wobble_margin": 0.002}, "paper": paper, "optimised": opt}


def _verdicts(**kw):
    d = {"compensator": _summary(**kw), "blended": _summary()}
    rows = _design_rows(d)
    return {r["quantity"].split(":", 1)[1].strip(): r["verdict"] for r in rows
            if r["quantity"].startswith("K(s) optimum")}


@pytest.mark.parametrize("kw, key, holds", [
    ({"worst": 0.0282}, "worst-case weave damping", True),
    ({"worst": 0.0280}, "worst-case weave damping", False),   # below the paper's 0.0281
    ({"wobble": -0.0019}, "wobble damping at most 0.", True),
    ({"wobble": -0.0021}, "wobble damping at most 0.", False),  # margin 0.002
    ({"demand": 0.105}, "linear actuator demand (l", True),
    ({"demand": 0.1051}, "linear actuator demand (l", False),  # over the paper's 105 mm
    ({"t_lim": 0.62}, "nonlinear forced run 75 m", True),
    ({"t_lim": 0.63}, "nonlinear forced run 75 m", False),
    ({"half": 0.655}, "nonlinear forced run: yaw", True),
    ({"half": 0.657}, "nonlinear forced run: yaw", False),     # slower than the paper's
    ({"half": float("nan")}, "nonlinear forced run: yaw", False),
])
def test_each_criterion_on_both_sides(kw, key, holds):
    v = _verdicts(**kw)
    (name,) = [k for k in v if k.startswith(key)]
    assert v[name] == ("holds" if holds else "does not hold"), v


def test_front_rows():
    d = {"compensator": _summary(), "blended": _summary()}
    row = {"budget_da_amp_m": 0.105, "opt_grid_worst_weave_zeta": 0.040, "feasible": True,
           "fraction_of_reference": 0.8}
    d["front"] = {"ratios": [1.0], "no_control_opt_grid_worst_weave_zeta": 0.0222,
                  "families": {"compensator": [row],
                               "blended": [dict(row, opt_grid_worst_weave_zeta=0.0395)]},
                  "reference": {"front": [{"budget_da_amp_m": 0.105, "worst_weave_zeta": 0.0444,
                                           "worst_at": {"roll_deg": 15.0, "speed_m_s": 75.0}}]}}
    rows = [r for r in _design_rows(d) if r["quantity"].startswith("Pareto front")]
    assert len(rows) == 1 and rows[0]["verdict"] == "holds"  # 0.040 >= 0.9 x 0.0444
    assert "80% of the reference's gain" in rows[0]["ours"]
    d2 = copy.deepcopy(d)
    d2["front"]["families"]["compensator"][0]["opt_grid_worst_weave_zeta"] = 0.0399
    d2["front"]["families"]["blended"][0]["opt_grid_worst_weave_zeta"] = 0.0399
    rows = [r for r in _design_rows(d2) if r["quantity"].startswith("Pareto front")]
    assert rows[0]["verdict"] == "does not hold"  # 0.0399 < 0.03996
    # an infeasible front point (it holds its start) does not count, however high
    d2["front"]["families"]["blended"][0].update(opt_grid_worst_weave_zeta=0.06,
                                                 feasible=False)
    rows = [r for r in _design_rows(d2) if r["quantity"].startswith("Pareto front")]
    assert rows[0]["verdict"] == "does not hold" and "infeasible" in rows[0]["ours"]
