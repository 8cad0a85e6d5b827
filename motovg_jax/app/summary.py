"""The comparison table of ``motovg reproduce``: our numbers beside the paper's, each row
with its tolerance or its criterion (fixed before the numbers, docs/compensator.md) and its
verdict, on both actuator paths for the controlled-machine rows; ``summary.md/json``."""

from pathlib import Path

import numpy as np

from ..geometry import swingarm_angle_nominal
from ..params import default_parameters
from ._criteria import (
    DA_BUILD_UP_S,
    DA_LAST_WINDOW_S,
    FIG6_WINDOW,
    HIGH_SPEED_M_S,
    LOW_SPEED_M_S,
    PAPER,
    PHASE_WINDOW_DEG,
    REDUCTION_WINDOW_PCT,
    WOBBLE_SLIGHT_REL,
    WOBBLE_UNAFFECTED_REL,
)
from .figure_studies import QUICK
from .io import write_json, write_text


def _row(name, ours, paper_key, unit, tol_rel=None, note=""):
    ref, source = PAPER[paper_key]
    diff = ours - ref
    rel = diff / abs(ref)
    verdict = ""
    if tol_rel is not None:
        verdict = "holds" if abs(rel) <= tol_rel else "does not hold"
    return {"quantity": name, "ours": ours, "paper": ref, "unit": unit, "diff": diff,
            "rel_diff_pct": 100 * rel, "tolerance_pct": None if tol_rel is None else 100 * tol_rel,
            "verdict": verdict, "paper_source": source, "note": note}


#: the note of the rows whose "paper" value is computed from eq (8), not printed
_DERIVED = ("the 'paper' value is DERIVED: eq (8) evaluated with the paper's kc, zeta, omega "
            "(the paper prints the formula and Fig. 7, not this number)")


def summary_rows(res: dict, params=None) -> list[dict]:
    params = default_parameters() if params is None else params
    th0 = float(swingarm_angle_nominal(params))
    rows = [
        _row("l at theta=0.0794, da=0", res["l_da0_m"], "l_da0_m", "m", 0.005),
        _row("l at theta=0.0794, da=30 mm", res["l_da30_m"], "l_da30_m", "m", 0.005),
        _row("dl/dtheta at theta=0.0794, da=0", res["dl_dtheta_da0"], "dl_dtheta_da0",
             "m/rad", 0.01),
        _row("dl/dtheta at theta=0.0794, da=30 mm", res["dl_dtheta_da30"], "dl_dtheta_da30",
             "m/rad", 0.01),
        _row("abs K(j27.5)", res["K_db_27_5"], "K_db_27_5", "dB", 0.001, _DERIVED),
        _row("phase K(j27.5)", res["K_phase_27_5"], "K_phase_27_5", "deg", 0.001, _DERIVED),
        _row("peak abs K (omega_n)", res["K_peak_db"], "K_peak_db", "dB", 0.001, _DERIVED),
        _row("rear unit free length (static calibration, provisional)", res["free_length_m"],
             "free_length_tum_m", "m", None,
             "not a paper number: TUM's value for comparison; fitted so theta=0.0794 at "
             "da=15 mm under the static 15 deg load, see docs/parameters.md"),
        _row("max abs Fa static, theta 0..0.2, abs da <= 30 mm", res["fa_max_abs_N"], "fa_range_N",
             "N", None, "Fig. 5's axis limit, only an order-of-magnitude check"),
    ]
    if "benchmark_worst_rel_err" in res:
        w = res["benchmark_worst_rel_err"]
        rows.append({"quantity": "benchmark bicycle eigenvalues 1-10 m/s, worst rel. error "
                     "(C = 1e5)", "ours": w, "paper": 0.0, "unit": "1", "diff": w,
                     "rel_diff_pct": None, "tolerance_pct": 0.5,
                     "verdict": "holds" if w < 5e-3 else "does not hold",
                     "paper_source": "Meijaard et al. 2007 Table 2 (engine validation)",
                     "note": "benchmark_bicycle.md"})
    if "weave_75" in res:
        rows += _loci_rows(res)
    if "forced" in res:
        rows += _forced_rows(res["forced"], res.get("forced_other"))
    if "design" in res:
        rows += _design_rows(res["design"])
    rows.append({"quantity": "nominal swing-arm angle (p11->p7 below x)", "ours": th0,
                 "paper": None, "unit": "rad", "diff": None, "rel_diff_pct": None,
                 "verdict": "", "paper_source": "reference sheet: 0.1158", "note": ""})
    rows.append({"quantity": "l(da) = l(-da) at theta=0.0794 (max abs difference)",
                 "ours": res["symmetry_max_abs_m"], "paper": 0.0, "unit": "m",
                 "diff": res["symmetry_max_abs_m"], "rel_diff_pct": None,
                 "verdict": (BY_CONSTRUCTION if res["symmetry_max_abs_m"] < 1e-12
                             else "does not hold"),
                 "paper_source": "text below eq (7)",
                 "note": "BY CONSTRUCTION: eq (2) depends on da only through da^2"})
    return rows


#: each end of the frequency-range rows: within 5 % of the paper's
RANGE_TOL = 0.05
#: the speed of the identification's target frequencies (75 m/s, 15 deg)
FITTED_SPEED_M_S = 75.0


def _within(x, ref, tol):
    return bool(np.isfinite(x)) and abs(x - ref) <= tol * abs(ref)


def _claim(name, ours, paper, holds, source, note=""):
    return {"quantity": name, "ours": ours, "paper": paper, "unit": "-", "diff": None,
            "rel_diff_pct": None, "tolerance_pct": None,
            "verdict": "holds" if holds else "does not hold", "paper_source": source,
            "note": note}


def _loci_rows(res):
    """Rows for §IV-A (Figs 6, 9-11). Held out: everything except theta at trim (fitted)."""
    identified = bool(res.get("identification"))
    if identified:
        fitted = "FITTED (an identification target, docs/parameters.md), not a check"
        ident = ("identified: " + ", ".join(k for k in res["identification"]
                                             if k != "rear_unit.free_length")
                 + " to the 75 m/s, 15 deg weave and wobble frequencies and a stable wobble")
    else:
        fitted = "held out (only the rear free length is fitted, to theta at trim)"

    def ends(mode):
        """Which end of a range row is a fitted point (the 75 m/s, 15 deg frequencies are
        identification targets), from the speed at which each end occurs."""
        if not identified:
            return "both ends " + fitted
        sp = res.get(f"{mode}_range_speeds_m_s")
        if sp is None:
            return "the ends' speeds not recorded; " + ident
        lab = [f"the {which} end (at {v:g} m/s) "
               + ("FITTED" if v == FITTED_SPEED_M_S else "held out")
               for which, v in zip(("lower", "upper"), sp, strict=True)]
        return "; ".join(lab) + "; " + ident

    wv, wb = res["weave_75"], res["wobble_75"]
    rows = [
        _row("weave frequency, 75 m/s 15 deg", abs(wv.imag), "weave_75", "rad/s", 0.05,
             f"real part {wv.real:+.2f} 1/s; {fitted}"),
        _row("wobble frequency, 75 m/s 15 deg", abs(wb.imag), "wobble_75", "rad/s", 0.05,
             f"real part {wb.real:+.2f} 1/s ({'UNSTABLE' if wb.real > 0 else 'stable'}); "
             f"{fitted}"),
        _row("theta at trim, 75 m/s 15 deg, da0 = 15 mm", res["theta_trim_75_15"],
             "theta_trim", "rad", 1e-6, "FITTED (the calibration target), not a check"),
    ]
    lo, hi = res["weave_range"]
    rows.append(_claim("weave frequency range 7-75 m/s, 15 deg (rad/s)", f"{lo:.1f}-{hi:.1f}",
                       "9-27.5", _within(lo, 9.0, RANGE_TOL) and _within(hi, 27.5, RANGE_TOL),
                       "§IV-A, Fig. 9", f"5 % tolerance on each end; {ends('weave')}"))
    lo, hi = res["wobble_range"]
    rows.append(_claim("wobble frequency range 7-75 m/s, 15 deg (rad/s)", f"{lo:.1f}-{hi:.1f}",
                       "48-56", _within(lo, 48.0, RANGE_TOL) and _within(hi, 56.0, RANGE_TOL),
                       "§IV-A, Fig. 9",
                       f"5 % tolerance on each end; {ends('wobble')}"))
    return rows + _controlled_loci_rows(res)


#: The criteria of docs/compensator.md ("The actuator path"), fixed before the numbers.
















def _ctl_row(number, name, paper, source, main, other, note=""):
    """A controlled-machine row: ``main`` and ``other`` are (path, text, holds); ``number``
    the protocol's criterion (None: a row outside it)."""
    return {"quantity": name if number is None else f"{number}: {name}", "ours": main[1],
            "paper": paper, "unit": "-", "diff": None, "rel_diff_pct": None, "tolerance_pct": None,
            "verdict": "holds" if main[2] else "does not hold", "paper_source": source,
            "note": note, "actuator_path": main[0], "other_path": other[0],
            "other_ours": other[1],
            "other_verdict": "holds" if other[2] else "does not hold"}


def _loci_criteria(d):
    """C1-C8 of one actuator path: {number: (text, holds)}."""
    ph, g = d["phase_needed"], d["G_at_weave"]
    (r0, r1), (i0, i1) = FIG6_WINDOW
    out = {
        "C1": (f"{ph:.1f} deg (K(s) has {d['K_phase_at_weave']:.1f})",
               PHASE_WINDOW_DEG[0] <= ph <= PHASE_WINDOW_DEG[1]),
        "C2": (f"G = {g.real:+.2f} {g.imag:+.2f}j (|G| {abs(g):.2f})",
               r0 <= g.real <= r1 and i0 <= g.imag <= i1),
    }
    for c, r in (("C3", 15), ("C5", 30)):
        nb, nt = d[f"weave_better_{r}"]
        out[c] = (f"{nb} of {nt} speeds", nb == nt and nt > 0)
    for c, r in (("C4", 15), ("C6", 30)):
        ch = d[f"wobble_max_rel_change_{r}"]
        out[c] = (f"max |d zeta|/zeta {100 * ch:.1f} %", ch <= WOBBLE_UNAFFECTED_REL)
    nb, nt = d["weave_better_high_45"]
    out["C7"] = (f"{nb} of {nt} speeds >= {HIGH_SPEED_M_S:g} m/s", nb == nt and nt > 0)
    lo, rest = d["wobble_low_min_rel_45"], d["wobble_rest_max_rel_45"]
    out["C8"] = (f"<= {LOW_SPEED_M_S:g} m/s: largest decrease {-100 * lo:.1f} % "
                 f"({'stable' if d['wobble_low_ctl_stable_45'] else 'UNSTABLE'}); above: "
                 f"max |change| {100 * rest:.1f} %",
                 lo < 0 and -lo <= WOBBLE_SLIGHT_REL and d["wobble_low_ctl_stable_45"]
                 and rest <= WOBBLE_UNAFFECTED_REL)
    return out


def _controlled_loci_rows(res):
    """C1-C8 (docs/compensator.md, "The actuator path") on both actuator paths."""
    if "other" not in res:
        return []
    a, b = _loci_criteria(res), _loci_criteria(res["other"])
    pa, pb = res["actuator_path"], res["other"]["actuator_path"]
    lo, hi = PHASE_WINDOW_DEG
    spec = [
        ("C1", "phase the compensator must add at the weave, 75 m/s 15 deg", "about +130 deg",
         "§III, Fig. 6", f"holds in [{lo:g}, {hi:g}] deg; first-order residue"),
        ("C2", "G(j omega_weave) inside Fig. 6's axes", "real -1..2, imag -1..1",
         "§III, Fig. 6", "rad/s of yaw rate per m of da"),
        ("C3", "controlled weave better damped (zeta) at all speeds, 15 deg", "all",
         "§IV-A, Fig. 9", ""),
        ("C4", "wobble essentially unaffected, 15 deg", "unaffected", "§IV-A, Fig. 9",
         f"holds if |d zeta|/zeta <= {100 * WOBBLE_UNAFFECTED_REL:g} % at every speed"),
        ("C5", "controlled weave better damped at all speeds, 30 deg", "all",
         "§IV-A, Fig. 10", ""),
        ("C6", "wobble retains its behaviour, 30 deg", "unaffected", "§IV-A, Fig. 10",
         "as C4"),
        ("C7", "controlled weave better damped at high speed (>= 50 m/s), 45 deg",
         "all high speeds", "§IV-A, Fig. 11", ""),
        ("C8", "wobble slightly destabilised at low speed, unaffected elsewhere, 45 deg",
         "slightly less damped at low speed", "§IV-A, Fig. 11",
         f"holds if some decrease at <= {LOW_SPEED_M_S:g} m/s, none beyond "
         f"{100 * WOBBLE_SLIGHT_REL:g} %, stable, and C4's bound above"),
    ]
    return [_ctl_row(c, name, paper, src, (pa, *a[c]), (pb, *b[c]), note)
            for c, name, paper, src, note in spec]


def _forced_criteria(f):
    """C9-C11 of one actuator path's forced pair, and the controlled half time."""
    tu, tc = f.get("unc_half_time_s", float("nan")), f.get("ctl_half_time_s", float("nan"))
    red = 100 * (1 - tc / tu) if np.isfinite(tu) and np.isfinite(tc) and tu > 0 else None
    a = f["actuator"]
    lo, hi = REDUCTION_WINDOW_PCT
    t_lo, t_hi = DA_LAST_WINDOW_S
    first, last = a["first_time_at_da_limit_s"], a["last_time_at_da_limit_s"]
    return {
        "half": (f"{tc:.3g}", np.isfinite(tc) and abs(tc - 0.47) <= 0.047),
        "C9": ("-" if red is None else f"{red:.0f} % ({tu:.3g} -> {tc:.3g} s)",
               red is not None and lo <= red <= hi),
        "C10": (f"first at the da limit {first:.2f} s, last {last:.2f} s "
                f"({a['time_at_da_limit_s']:.2f} s there in all)",
                first <= DA_BUILD_UP_S and t_lo <= last <= t_hi),
        "C11": (f"peak {a['va_peak_m_s']:.3f} m/s",
                0.99 * a["va_limit_m_s"] <= a["va_peak_m_s"] <= a["va_limit_m_s"] + 1e-9),
    }


def _forced_rows(f, f_other=None):
    """Rows for §IV-B (Figs 12, 13): the uncontrolled half time (the same machine on both
    actuator paths) and C9-C11 on both paths."""
    src = "§IV-B, Figs 12-13"
    note = ("75 m/s, 15 deg, 5 mm at 27.7 rad/s for 2.75 cycles; the run does not decay "
            "(a growing mode dominates it)" if not (
                f["unc_finite"] and f["unc_sigma_1_s"] > 0) else
            "75 m/s, 15 deg, 5 mm at 27.7 rad/s for 2.75 cycles")
    tu = f.get("unc_half_time_s", float("nan"))
    a = f["actuator"]
    rows = [
        _claim("weave half-amplitude decay time, uncontrolled (s)", f"{tu:.3g}", "0.74",
               np.isfinite(tu) and abs(tu - 0.74) <= 0.074, src,
               note + "; the nominal machine, the same on both actuator paths"),
        dict(_claim("actuator displacement within +-25 mm",
                    f"peak {1e3 * a['da_peak_m']:.2f} mm", "clipped at 25 mm",
                    a["da_peak_m"] <= 0.025 + 1e-9, src,
                    "BY CONSTRUCTION: the smooth saturation's bound (both paths); a check "
                    "of the saturation, not of the paper"),
             verdict=BY_CONSTRUCTION if a["da_peak_m"] <= 0.025 + 1e-9 else "does not hold"),
    ]
    if f_other is None:
        return rows
    a, b = _forced_criteria(f), _forced_criteria(f_other)
    pa, pb = f["actuator_path"], f_other["actuator_path"]
    lo, hi = REDUCTION_WINDOW_PCT
    t_lo, t_hi = DA_LAST_WINDOW_S
    spec = [
        ("half", "weave half-amplitude decay time, controlled (s)", "0.47", src,
         "10 % tolerance"),
        ("C9", "decay-time reduction by control", "about 36 % (0.74 -> 0.47 s)", src,
         f"holds in [{lo:g}, {hi:g}] %"),
        ("C10", "da builds up in 0.2 s, clipped at +-25 mm until about 2 s", "~0.2 s, ~2 s",
         src, f"holds if at the limit (within 1 %) by {DA_BUILD_UP_S:g} s and last there in "
              f"[{t_lo:g}, {t_hi:g}] s"),
        ("C11", "actuator velocity confined to +-1.15 m/s", "reaches, never exceeds", src,
         "holds if the peak is within 1 % below the limit; 'never exceeds' holds by "
         "construction (the smooth saturation), so the row tests 'reaches'"),
    ]
    out = []
    for c, name, paper, source, nt in spec:
        out.append(_ctl_row(None if c == "half" else c, name, paper, source, (pa, *a[c]),
                            (pb, *b[c]), nt))
    return rows + out


#: the verdict of a row that holds by construction of the model (not counted as a check)
BY_CONSTRUCTION = "holds (by construction)"

#: the families of the main job's design studies and their labels
_FAMILIES = (("compensator", "K(s) optimum"), ("blended", "blended optimum"),
             ("scheduled", "scheduled optimum"))


def _design_rows(d):
    """Design-study rows: each family's optimum against the paper's design and no control,
    all in our model, on the actuator path of the studies, by the criteria of the default
    protocol (docs/design.md "The default protocol"): one row per criterion and family."""
    fams = [(k, lab, d[k]) for k, lab in _FAMILIES if k in d]
    p = fams[0][2]["paper"]
    rows = []
    for _key, lab, s_ in fams:
        lim = s_.get("actuator_limits", {}).get("mode", "-")
        src = (f"design study (beyond the paper; our model for every design, actuator path "
               f"{s_.get('actuator_path', '-')}, demand budget '{lim}': "
               + ("equal demand over the envelope" if lim == "envelope" else
                  "docs/design.md") + ")")
        o = s_["optimised"]
        ver, pv = o["verification"], p["verification"]
        w, wp, wn = (ver["worst_weave_zeta"], pv["worst_weave_zeta"],
                     pv["worst_weave_zeta_uncontrolled"])
        rows.append(_claim(f"{lab}: worst-case weave damping ratio, 15-45 deg x 20-75 m/s "
                           f"({pv['of']} points), above the paper design's and no control's",
                           f"{w:.4f} (at {ver['worst_weave_at']['roll_deg']:g} deg, "
                           f"{ver['worst_weave_at']['speed_m_s']:g} m/s)",
                           f"paper design {wp:.4f}, no control {wn:.4f}",
                           w > wp and w > wn, src,
                           "optimised on the optimisation grid, verified on all points with "
                           "fresh trims"))
        m = s_["config"]["wobble_margin"]
        rows.append(_claim(f"{lab}: wobble damping at most {m:.4g} below the uncontrolled "
                           "machine's (least margin over the grid)",
                           f"{ver['wobble_margin_min']:+.4f}",
                           f"paper design {pv['wobble_margin_min']:+.4f}",
                           ver["wobble_margin_min"] >= -m - 1e-9, src))
        if "proxies_max" in o and lim == "envelope":
            ok = all(o["proxies_max"][k] <= p["proxies_max"][k] * (1 + 1e-6)
                     for k in p["proxies_max"])
            fmt = lambda q: (f"da {1e3 * q['da_amp_m']:.1f} mm, da_dot "  # noqa: E731
                             f"{q['va_amp_m_s']:.3f} m/s, force {q['force_peak_N']:.0f} N, "
                             f"power {q['power_peak_W']:.0f} W")
            rows.append(_claim(f"{lab}: linear actuator demand (largest over the "
                               "optimisation grid) within the paper design's",
                               fmt(o["proxies_max"]), "paper design " + fmt(p["proxies_max"]),
                               ok, src, "steady state of the 5 mm / 27.7 rad/s road, linear "
                               "loop: the budget of the comparison"))
        if "forced" in o:
            fa, fpa = o["forced"]["actuator"], p["forced"]["actuator"]
            rows.append(_claim(f"{lab}: nonlinear forced run 75 m/s 15 deg: no more time at "
                               "the da limit than the paper design",
                               f"{fa['time_at_da_limit_s']:.3f} s "
                               f"(peak {1e3 * fa['da_peak_m']:.2f} mm, "
                               f"{fa['va_peak_m_s']:.3f} m/s)",
                               f"paper design {fpa['time_at_da_limit_s']:.3f} s",
                               fa["time_at_da_limit_s"] <= fpa["time_at_da_limit_s"] + 1e-9,
                               src, "saturating Fig. 8 compensator"))
            h, hp, hn = (o["forced"]["ctl_half_time_s"], p["forced"]["ctl_half_time_s"],
                         p["forced"]["unc_half_time_s"])
            ok = all(v is not None and np.isfinite(v) for v in (h, hp, hn)) and h < min(hp, hn)
            rows.append(_claim(f"{lab}: nonlinear forced run: yaw-rate half time below the "
                               "paper design's and no control's",
                               _num(h, "s"), f"paper design {_num(hp, 's')}, no control "
                               f"{_num(hn, 's')}", ok, src))
    rows += _front_rows(d.get("front"))
    for r in rows:  # the design studies run on one actuator path only
        r["other_ours"], r["other_verdict"] = "not computed", ""
    xs = lambda x: ", ".join(f"{k}={v:.4g}" for k, v in x.items())  # noqa: E731
    rows.append({"quantity": "optimised designs",
                 "ours": "; ".join(f"{lab}: {xs(s_['optimised']['x'])}" for _, lab, s_ in fams),
                 "paper": xs(p["x"]), "unit": "-", "diff": None, "rel_diff_pct": None,
                 "tolerance_pct": None, "verdict": "", "paper_source": "design study",
                 "note": "docs/design.md", "other_ours": "not computed", "other_verdict": ""})
    return rows


def _front_rows(front):
    """One row per demand budget of the Pareto fronts: the best family's worst case on the
    optimisation grid within 90 % of the full-state reference's (the design issue's goal),
    with each family's fraction of the reference's gain over no control."""
    if not front or "reference" not in front:
        return []
    out = []
    fams = front["families"]
    lab = {"compensator": "K(s)", "blended": "blended", "scheduled": "scheduled"}
    held = ("d, rate, force and power budgets"
            if len(front["reference"].get("budgeted", [])) == 4 else "d budget alone")
    src = ("design study (beyond the paper; Pareto fronts at equal demand budgets, "
           f"full-state LQR reference on the optimisation grid, held to the {held})")
    for k, rr in enumerate(front["reference"]["front"]):
        zr = rr["worst_weave_zeta"]
        # an infeasible front point holds its start (a neighbour's optimum): not a result
        best = max((fams[f][k]["opt_grid_worst_weave_zeta"] for f in fams
                    if fams[f][k]["feasible"]), default=-np.inf)
        def cell(f):
            r = fams[f][k]
            fr = r.get("fraction_of_reference")
            return (f"{lab.get(f, f)} {r['opt_grid_worst_weave_zeta']:.4f} ("
                    + ("n/a" if fr is None else f"{fr:.0%}") + " of the reference's gain"
                    + ("" if r["feasible"] else ", infeasible") + ")")

        txt = "; ".join(cell(f) for f in fams)
        out.append(_claim(f"Pareto front, d budget {1e3 * rr['budget_da_amp_m']:.0f} mm "
                          f"({front['ratios'][k]:g} x the paper design's demand): best family "
                          "within 90 % of the full-state reference's worst case", txt,
                          f"reference {zr:.4f} (worst at {rr['worst_at']['roll_deg']:g} deg, "
                          f"{rr['worst_at']['speed_m_s']:g} m/s); no control "
                          f"{front['no_control_opt_grid_worst_weave_zeta']:.4f}",
                          best >= 0.9 * zr, src, "worst case over the optimisation grid"))
    return out


def _num(v, unit):
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.3f} {unit}"


def _fmt(x, unit):
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.5g}"
    return str(x)


#: every tolerance the rows use, as the header lists them (a test checks that each row's
#: tolerance is among them)
TOLERANCES = (
    "0.5 %: lengths read from Fig. 4 (the printed axes' resolution)",
    "1 %: slopes read from Fig. 4",
    "0.1 %: numbers derived from eq (8) (the 'paper' value computed, not printed)",
    "5 %: frequencies read from §IV-A: the 75 m/s, 15 deg weave and wobble, and each end of "
    "the 7-75 m/s ranges",
    "10 %: half-amplitude decay times read from §IV-B (0.74 s, 0.47 s)",
    "0.0001 %: theta at trim, the calibration's target (a check of the fit, not of the paper)",
    "0.5 %: the benchmark bicycle's worst relative eigenvalue error (Meijaard et al. 2007)",
    "1e-12 m: the symmetry l(da) = l(-da)",
    "C1-C11: the windows in each row's note (app/_criteria.py)",
    "design rows: the default protocol's criteria (docs/design.md, \"The default protocol\")",
)


def write_summary(out_dir, rows, quick=False):
    out_dir = Path(out_dir)
    write_json(out_dir / "summary.json", rows, indent=1)
    lines = ["# motovg_jax reproduction summary (Evangelou, IEEE CCA 2010)", ""]
    if quick:
        lines += [f"**Quick run** (`--quick`: {QUICK}): small grids and few optimiser steps;",
                  "the root-locus ranges and the design rows are those of the small grids,",
                  "not the paper's. Run `motovg reproduce` without `--quick` for the record.",
                  ""]
    paths = sorted({(r["actuator_path"], r["other_path"]) for r in rows
                    if "other_path" in r})
    main, other = paths[0] if paths else ("-", "-")
    lines += [
        "Verdicts: 'holds' when |diff| is within the row's tolerance (column 'tol %' or",
        "its note), each chosen before the numbers:",
        "",
        *[f"- {t}" for t in TOLERANCES],
        "",
        f"'{BY_CONSTRUCTION}': what the model has by construction (the actuator's saturation,",
        "eq (2)'s symmetry in da), not a check. Rows C1-C11 are the controlled-machine",
        "statements of the paper with the",
        "criteria fixed before the numbers (docs/compensator.md, \"The actuator path\"); they",
        f"are computed on both actuator paths: 'ours' on `{main}` (the figures), the last two",
        f"columns on `{other}` (figures in actuator_path_{other}/). Other rows do not depend",
        "on the path.",
        "",
        "| quantity | ours | paper | unit | diff % | tol % | verdict | paper source / note "
        f"| ours, `{other}` | verdict, `{other}` |",
        "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        pct = "-" if r["rel_diff_pct"] is None else f"{r['rel_diff_pct']:+.2f}"
        tol = "-" if r.get("tolerance_pct") is None else f"{r['tolerance_pct']:.2g}"
        src = r["paper_source"] + (f"; {r['note']}" if r["note"] else "")
        cells = [r["quantity"], _fmt(r["ours"], r["unit"]), _fmt(r["paper"], r["unit"]),
                 r["unit"], pct, tol, r["verdict"], src,
                 _fmt(r["other_ours"], "") if "other_ours" in r else "same",
                 r.get("other_verdict", "")]
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    text = "\n".join(lines) + "\n"
    write_text(out_dir / "summary.md", text)
    return text
