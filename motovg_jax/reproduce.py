"""Figure studies and the reproduction summary (``motovg reproduce``).

Each ``run_*`` function computes one figure's data through the public API, writes
``<name>.json`` (+ ``<name>.csv``) and ``<name>.png`` into ``out_dir`` and returns the
numbers that go into the summary table. The scripts in ``studies/`` are thin wrappers.
"""



from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ._io import write_json, write_text
from .analysis import (  # noqa: I001
    calibrate_rear_free_length,
    compensator_bode,
    forced_pair,  # noqa: F401  (reproduce.forced_pair: kept for callers)
    suspension_grid,
)
from .control import CompensatorParams, compensator_frequency_response
from .geometry import leverage_ratio, spring_length, swingarm_angle_nominal
from .params import default_parameters

THETA_TRIM_RAD = 0.0794  # the paper's '+' point (Figs 3, 5): swing-arm angle at trim
DA_TRIM_M = 0.015  # da0

#: Numbers stated in, or read from, the paper (and where each comes from). Readings from
#: figures are approximate (to the resolution of the printed axes).
PAPER = {
    "l_da0_m": (0.301, "Fig. 4, l at theta = 0.0794, da = 0 (read)"),
    "l_da30_m": (0.2995, "Fig. 4, l at theta = 0.0794, da = +-30 mm (read)"),
    "dl_dtheta_da0": (0.314, "Fig. 4, dl/dtheta at da = 0 (read)"),
    "dl_dtheta_da30": (0.316, "Fig. 4, dl/dtheta at da = +-30 mm (read)"),
    "K_db_27_5": (-14.28, "eq (8) with kc=-5, zeta=0.5, omega=10 at 27.5 rad/s"),
    "K_phase_27_5": (112.74, "eq (8) at 27.5 rad/s (== -247.26 deg)"),
    "K_peak_db": (-6.02, "eq (8): |K(j omega_n)| = |kc|/(2 zeta omega_n), Fig. 7 peak"),
    "free_length_tum_m": (0.3467, "TUM MBSim (SEL-derived) unloaded length; SEL not public"),
    "weave_75": (27.5, "§IV-A: weave 27.5 rad/s at 75 m/s, 15 deg"),
    "wobble_75": (47.9, "§IV-A: wobble 47.9 rad/s at 75 m/s, 15 deg"),
    "phase_needed": (130.0, "§III: phase compensation ~+130 deg at weave"),
    "theta_trim": (0.0794, "Figs 3, 5: swing-arm angle at the 75 m/s, 15 deg trim"),
    "fa_range_N": (500.0, "Fig. 5 axis range +-500 N over theta 0..0.2, |da| <= 30 mm"),
}


def _write(out_dir: Path, name: str, data: dict, columns: dict | None = None, fig=None):
    """``<name>.json`` (strict JSON: non-finite numbers null), ``<name>.csv`` and
    ``<name>.png``, each written atomically (``motovg_jax._io``)."""
    from ._io import save_figure, write_csv, write_json

    write_json(out_dir / f"{name}.json", data, indent=1)
    if columns:
        keys = list(columns)
        rows = zip(*(np.asarray(columns[k]).ravel() for k in keys), strict=True)
        write_csv(out_dir / f"{name}.csv", keys, rows)
    if fig is not None:
        save_figure(fig, out_dir / f"{name}.png", dpi=120)
        import matplotlib.pyplot as plt

        plt.close(fig)


def _long_columns(theta, da, fields: dict):
    tt, dd = np.meshgrid(np.asarray(theta), np.asarray(da))
    cols = {"theta_rad": tt, "da_m": dd}
    cols.update({k: np.asarray(v) for k, v in fields.items()})
    return cols


def run_fig3(out_dir, params=None):
    """Fig. 3: l and dl/dtheta vs theta in [0.05, 0.11] rad for da = 0, 10, 20, 30 mm."""
    from .plots import plot_spring_vs_theta

    params = default_parameters() if params is None else params
    theta = jnp.linspace(0.05, 0.11, 121)
    da = jnp.array([0.0, 0.01, 0.02, 0.03])
    g = suspension_grid(params, theta, da)
    mark = {
        "theta_rad": THETA_TRIM_RAD,
        "da_m": DA_TRIM_M,
        "l_m": float(spring_length(params, THETA_TRIM_RAD, DA_TRIM_M)),
        "dl_dtheta_m_per_rad": float(leverage_ratio(params, THETA_TRIM_RAD, DA_TRIM_M)),
    }
    data = {"theta_rad": theta, "da_m": da, "l_m": g.l_m,
            "dl_dtheta_m_per_rad": g.dl_dtheta_m_per_rad, "mark": mark}
    cols = _long_columns(theta, da, {"l_m": g.l_m, "dl_dtheta_m_per_rad": g.dl_dtheta_m_per_rad})
    _write(Path(out_dir), "fig03_spring_length_vs_theta", data, cols, plot_spring_vs_theta(data))
    return {"fig3_mark_l_m": mark["l_m"], "fig3_mark_dl_dtheta": mark["dl_dtheta_m_per_rad"]}


def run_fig4(out_dir, params=None):
    """Fig. 4: l and dl/dtheta vs da in [-30, 30] mm at theta = 0.0794 rad."""
    from .plots import plot_spring_vs_da

    params = default_parameters() if params is None else params
    da = jnp.linspace(-0.03, 0.03, 121)
    g = suspension_grid(params, jnp.array([THETA_TRIM_RAD]), da)
    l, lt = g.l_m[:, 0], g.dl_dtheta_m_per_rad[:, 0]
    ref = {"da_m": [-0.03, 0.0, 0.03],
           "l_m": [PAPER["l_da30_m"][0], PAPER["l_da0_m"][0], PAPER["l_da30_m"][0]],
           "dl_dtheta_m_per_rad": [PAPER["dl_dtheta_da30"][0], PAPER["dl_dtheta_da0"][0],
                                   PAPER["dl_dtheta_da30"][0]]}  # fmt: skip
    data = {"theta_rad": THETA_TRIM_RAD, "da_m": da, "l_m": l, "dl_dtheta_m_per_rad": lt,
            "paper_reading": ref}
    cols = {"da_m": da, "l_m": l, "dl_dtheta_m_per_rad": lt}
    _write(Path(out_dir), "fig04_spring_length_vs_da", data, cols, plot_spring_vs_da(data))
    i0, i30 = 60, 120
    return {"l_da0_m": float(l[i0]), "l_da30_m": float(l[i30]),
            "dl_dtheta_da0": float(lt[i0]), "dl_dtheta_da30": float(lt[i30]),
            "symmetry_max_abs_m": float(jnp.max(jnp.abs(l - l[::-1])))}


def run_fig5(out_dir, params=None):
    """Fig. 5: static actuation force vs theta in [0, 0.2] rad, da = -30..30 mm, with the
    provisional (static-balance) rear-unit free length."""
    from .plots import plot_actuator_force

    params = default_parameters() if params is None else params
    cal, info = calibrate_rear_free_length(params, THETA_TRIM_RAD, DA_TRIM_M)
    theta = jnp.linspace(0.0, 0.2, 201)
    da = jnp.array([-0.03, -0.02, -0.01, 0.0, 0.01, 0.02, 0.03])
    g = suspension_grid(cal, theta, da)
    mk = suspension_grid(cal, jnp.array([THETA_TRIM_RAD]), jnp.array([DA_TRIM_M]))
    mark = {"theta_rad": THETA_TRIM_RAD, "da_m": DA_TRIM_M,
            "actuator_force_N": float(mk.actuator_force_N[0, 0]),
            "spring_force_N": float(mk.spring_force_N[0, 0])}
    data = {"theta_rad": theta, "da_m": da, "actuator_force_N": g.actuator_force_N,
            "spring_force_N": g.spring_force_N, "free_length_m": info["free_length_m"],
            "calibration": info, "mark": mark}
    cols = _long_columns(theta, da, {"actuator_force_N": g.actuator_force_N,
                                     "spring_force_N": g.spring_force_N})
    _write(Path(out_dir), "fig05_actuator_force", data, cols, plot_actuator_force(data))
    return {"free_length_m": info["free_length_m"], "fa_mark_N": mark["actuator_force_N"],
            "fs_mark_N": mark["spring_force_N"],
            "fa_max_abs_N": float(jnp.max(jnp.abs(g.actuator_force_N)))}


def run_fig7(out_dir, comp=None):
    """Fig. 7: Bode plot of K(s), 1-100 rad/s (phase shown in [90, 270] deg as the paper)."""
    from .plots import plot_bode

    comp = CompensatorParams() if comp is None else comp
    w = jnp.logspace(0, 2, 201)
    mag, ph = compensator_bode(comp, w)
    ph360 = jnp.mod(ph, 360.0)
    k = compensator_frequency_response(comp, 27.5)
    mark = {"omega_rad_s": 27.5, "magnitude_db": float(20 * jnp.log10(jnp.abs(k))),
            "phase_deg": float(jnp.mod(jnp.rad2deg(jnp.angle(k)), 360.0))}
    data = {"omega_rad_s": w, "magnitude_db": mag, "phase_deg": ph360,
            "phase_deg_unwrapped": ph, "mark": mark,
            "title": "Fig. 7 (motovg_jax): K(s) = kc s/(s²+2ζωs+ω²)"}
    cols = {"omega_rad_s": w, "magnitude_db": mag, "phase_deg": ph360}
    _write(Path(out_dir), "fig07_compensator_bode", data, cols, plot_bode(data))
    peak = compensator_frequency_response(comp, comp.omega_rad_s)
    return {"K_db_27_5": mark["magnitude_db"], "K_phase_27_5": mark["phase_deg"],
            "K_peak_db": float(20 * jnp.log10(jnp.abs(peak)))}


def run_benchmark_bicycle(out_dir):
    """The benchmark bicycle on the SEL engine: eigenvalue errors vs Meijaard et al. 2007."""
    from .analysis import benchmark_bicycle_errors, benchmark_table

    rows = benchmark_bicycle_errors()
    table = benchmark_table(rows)
    out = Path(out_dir)
    _write(out, "benchmark_bicycle", {"rows": rows})
    write_text(out / "benchmark_bicycle.md", table)
    stiff = [r for r in rows if r["stiffness_per_rad"] == max(x["stiffness_per_rad"]
                                                               for x in rows)]
    worst = max(max(r[f"{n}_rel_err"] for n in ("capsize", "weave", "castor")) for r in stiff)
    return {"benchmark_table": table, "benchmark_worst_rel_err": worst}


def run_root_loci(out_dir, params=None, n_speeds=69):
    """Figs 9, 10, 11: root loci 7 -> 75 m/s at 15, 30 and 45 deg, nominal (x) and with the
    linear compensator K(s) (o), modes named and tracked (analysis.root_loci); Fig. 6: the
    da -> yaw-rate Nyquist diagram at 75 m/s, 15 deg. The default set
    (``calibrated_parameters()``: the reconstructed file + the free-length calibration +
    the identification, when present; ``parameter_set`` in the results says which)."""
    from .analysis import loci_data, nyquist_data, root_loci
    from .models import SELModel
    from .params import (
        calibrated_parameters,
        identification_file,
        parameter_set_description,
        read_calibration,
    )
    from .plots import plot_nyquist, plot_root_loci

    params = calibrated_parameters() if params is None else params
    model = SELModel(params)
    speeds = np.linspace(7.0, 75.0, n_speeds)
    rolls_deg = (15.0, 30.0, 45.0)
    loci = root_loci(model, speeds, np.deg2rad(rolls_deg), progress=True)
    out = Path(out_dir)
    res = {"loci_converged": int(loci["converged"].sum()),
           "loci_points": int(loci["converged"].size),
           "calibration": {k: v["value"] for k, v in read_calibration().items()},
           "identification": ({k: v["value"] for k, v in
                               read_calibration(identification_file()).items()}
                              if identification_file().exists() else {}),
           "parameter_set": parameter_set_description() if params is None else "given"}
    for i, (fig_no, r) in enumerate(zip((9, 10, 11), rolls_deg, strict=True)):
        one = {k: loci[k][i:i + 1] for k in ("rolls_rad", "nominal", "controlled",
                                             "converged", "theta_rad", "lines")}
        one["speeds_m_s"] = speeds
        fig = plot_root_loci(one, title=f"Fig. {fig_no} (motovg_jax): nominal (x), with "
                                        "K(s) (o)")
        tn, tc = loci["nominal"][i], loci["controlled"][i]
        cols = {"speed_m_s": speeds, "theta_rad": loci["theta_rad"][i],
                "converged": loci["converged"][i].astype(int)}
        for nm in ("weave", "wobble"):
            for tag, tab in (("nom", tn), ("ctl", tc)):
                cols[f"{nm}_{tag}_re"] = tab[nm].real
                cols[f"{nm}_{tag}_im"] = tab[nm].imag
        _write(out, f"fig{fig_no:02d}_root_locus_{r:.0f}deg", loci_data(one), cols, fig)
        zn = -tn["weave"].real / np.abs(tn["weave"])
        zc = -tc["weave"].real / np.abs(tc["weave"])
        ok = np.isfinite(zn) & np.isfinite(zc)
        res[f"weave_better_{r:.0f}"] = (int(np.sum(zc[ok] > zn[ok])), int(ok.sum()))
        hi = ok & (speeds >= 50.0)
        res[f"weave_better_high_{r:.0f}"] = (int(np.sum(zc[hi] > zn[hi])), int(hi.sum()))
        dw = np.abs(tc["wobble"] - tn["wobble"]) / np.abs(tn["wobble"])
        res[f"wobble_max_rel_change_{r:.0f}"] = float(np.nanmax(dw))
        if r == 15.0:
            res["weave_75"] = complex(tn["weave"][-1])
            res["wobble_75"] = complex(tn["wobble"][-1])
            res["weave_ctl_75"] = complex(tc["weave"][-1])
            res["weave_range"] = (float(np.nanmin(tn["weave"].imag)),
                                  float(np.nanmax(tn["weave"].imag)))
            res["wobble_range"] = (float(np.nanmin(tn["wobble"].imag)),
                                   float(np.nanmax(tn["wobble"].imag)))
            res["theta_trim_75_15"] = float(loci["theta_rad"][i][-1])
            ny = nyquist_data(loci["lines"][i], params, 0, n_speeds - 1)
            res["phase_needed"] = ny["phase_needed_deg"]
            res["K_phase_at_weave"] = ny["K_phase_at_weave_deg"]
            g = ny["G"]
            _write(out, "fig06_nyquist",
                   {"omega_rad_s": ny["omega_rad_s"], "G_re": g.real, "G_im": g.imag,
                    "KG_re": ny["KG"].real, "KG_im": ny["KG"].imag,
                    **{k: v for k, v in ny.items() if np.ndim(v) == 0
                       and not isinstance(v, complex)}},
                   {"omega_rad_s": ny["omega_rad_s"], "G_re": g.real, "G_im": g.imag,
                    "KG_re": ny["KG"].real, "KG_im": ny["KG"].imag},
                   plot_nyquist(ny, "Fig. 6 (motovg_jax): da -> yaw rate, 75 m/s, 15 deg"))
    return res


def run_forced(out_dir, params=None):
    """Figs 12, 13 (§IV-B): 5 mm road forcing at 27.7 rad/s for 2.75 cycles at 75 m/s,
    15 deg, torques held at trim; uncontrolled (da = da0) vs the Fig. 8 compensator."""
    from .models import SELModel
    from .params import calibrated_parameters
    from .plots import plot_forced

    params = calibrated_parameters() if params is None else params
    res, unc, ctl = forced_pair(SELModel(params))
    f12, f13 = plot_forced(unc, ctl, res["t_force_end_s"])
    out = Path(out_dir)
    keys = ("t_s", "roll", "steer", "yaw_rate", "da_m", "va_m_s", "actuator_force_N",
            "actuator_power_W", "road_front_m", "road_rear_m")
    cols = {f"{k}_unc": np.asarray(unc[k]) for k in keys}
    cols.update({f"{k}_ctl": np.asarray(ctl[k]) for k in keys})
    _write(out, "fig12_forced_response", {"metrics": res}, cols, f12)
    _write(out, "fig13_actuator", {"metrics": res["actuator"]},
           {"t_s": np.asarray(ctl["t_s"]), "da_m": np.asarray(ctl["da_m"]),
            "va_m_s": np.asarray(ctl["va_m_s"])}, f13)
    return {"forced": res}


#: ``motovg reproduce --quick``: the root loci on 12 speeds per line instead of 69, the
#: design studies on :data:`design.QUICK_GRID` with 3 + 2 optimiser steps, a 5 x 5
#: landscape and 3 da0 values. For a first look: the numbers are those of the small grids.
QUICK = {"n_speeds": 12, "steps_compensator": 3, "steps_geometry": 2, "n_landscape": 5,
         "n_da0": 3}


def run_design(out_dir, params=None, steps_compensator=60, steps_geometry=40, quick=False):
    """Issue 6: optimise the compensator (from the paper's design), then compensator +
    geometry (from the compensator optimum and its mode references, with a smaller step,
    0.01, so that Adam's first full-size steps do not throw the warm start away); verify
    both on the 207-point grid and in the forced simulation; the kc x omega landscape
    (docs/design.md). ``quick``: the small grids and step counts of :data:`QUICK`."""
    from .design import DEFAULT_GRID, QUICK_GRID, continuation_of, run_landscape, run_study

    out = Path(out_dir)
    grid, n_land, da0s = DEFAULT_GRID, 15, None
    if quick:
        grid, n_land = QUICK_GRID, QUICK["n_landscape"]
        steps_compensator, steps_geometry = QUICK["steps_compensator"], QUICK["steps_geometry"]
        da0s = np.linspace(-0.015, 0.015, QUICK["n_da0"])
    sc = run_study("compensator", out, steps=steps_compensator, params=params, grid=grid)
    lp, fp = sc.pop("_loci_paper"), sc.pop("_forced_paper")
    from .design import DESIGN_VARS

    x_c = [sc["optimised"]["x"][k] for k in DESIGN_VARS]
    sg = run_study("geometry", out, steps=steps_geometry, params=params, loci_paper=lp,
                   forced_paper=fp, x0=x_c, continuation=continuation_of(sc),
                   learning_rate=0.01, grid=grid)
    sg.pop("_loci_paper"), sg.pop("_forced_paper")
    land = run_landscape(out, params=params, loci_paper=lp, n_kc=n_land, n_omega=n_land,
                         da0_values_m=da0s, grid=grid)
    for s_ in (sc, sg):
        s_.pop("continuation", None)
        for tag in ("paper", "optimised"):
            s_[tag]["verification"].pop("zeta_weave", None)
            s_[tag]["verification"].pop("zeta_wobble", None)
    return {"design": {"compensator": sc, "geometry": sg,
                       "landscape_best_cell": float(np.max(land["kc_omega"]["worst"]))}}


STUDIES = {"fig3": run_fig3, "fig4": run_fig4, "fig5": run_fig5, "fig7": run_fig7,
           "benchmark_bicycle": run_benchmark_bicycle, "root_loci": run_root_loci,
           "forced": run_forced, "design": run_design}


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
        _row("abs K(j27.5)", res["K_db_27_5"], "K_db_27_5", "dB", 0.001),
        _row("phase K(j27.5)", res["K_phase_27_5"], "K_phase_27_5", "deg", 0.001),
        _row("peak abs K (omega_n)", res["K_peak_db"], "K_peak_db", "dB", 0.001),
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
        rows += _forced_rows(res["forced"])
    if "design" in res:
        rows += _design_rows(res["design"])
    rows.append({"quantity": "nominal swing-arm angle (p11->p7 below x)", "ours": th0,
                 "paper": None, "unit": "rad", "diff": None, "rel_diff_pct": None,
                 "verdict": "", "paper_source": "reference sheet: 0.1158", "note": ""})
    rows.append({"quantity": "l(da) = l(-da) at theta=0.0794 (max abs difference)",
                 "ours": res["symmetry_max_abs_m"], "paper": 0.0, "unit": "m",
                 "diff": res["symmetry_max_abs_m"], "rel_diff_pct": None,
                 "verdict": "holds" if res["symmetry_max_abs_m"] < 1e-12 else "does not hold",
                 "paper_source": "text below eq (7)", "note": ""})
    return rows


def _claim(name, ours, paper, holds, source, note=""):
    return {"quantity": name, "ours": ours, "paper": paper, "unit": "-", "diff": None,
            "rel_diff_pct": None, "tolerance_pct": None,
            "verdict": "holds" if holds else "does not hold", "paper_source": source,
            "note": note}


def _loci_rows(res):
    """Rows for §IV-A (Figs 6, 9-11). Held out: everything except theta at trim (fitted)."""
    identified = bool(res.get("identification"))
    if identified:
        held = ("held out (fitted: the free length to theta at trim; "
                + ", ".join(k for k in res["identification"] if k != "rear_unit.free_length")
                + " to the 75 m/s, 15 deg weave and wobble frequencies and a stable wobble)")
        fitted = "FITTED (an identification target, docs/parameters.md), not a check"
    else:
        held = "held out (only the rear free length is fitted, to theta at trim)"
        fitted = held
    wv, wb = res["weave_75"], res["wobble_75"]
    rows = [
        _row("weave frequency, 75 m/s 15 deg", abs(wv.imag), "weave_75", "rad/s", 0.05,
             f"real part {wv.real:+.2f} 1/s; {fitted}"),
        _row("wobble frequency, 75 m/s 15 deg", abs(wb.imag), "wobble_75", "rad/s", 0.05,
             f"real part {wb.real:+.2f} 1/s ({'UNSTABLE' if wb.real > 0 else 'stable'}); "
             f"{fitted}"),
        _row("theta at trim, 75 m/s 15 deg, da0 = 15 mm", res["theta_trim_75_15"],
             "theta_trim", "rad", 1e-6, "FITTED (the calibration target), not a check"),
        _row("phase the compensator must add at weave", res["phase_needed"], "phase_needed",
             "deg", 0.1, f"K(s) has {res['K_phase_at_weave']:.1f} deg there; first-order "
             "eigenvalue sensitivity to da = g e^{j phi} yaw rate"),
    ]
    lo, hi = res["weave_range"]
    rows.append(_claim("weave frequency range 7-75 m/s, 15 deg (rad/s)", f"{lo:.1f}-{hi:.1f}",
                       "9-27.5", abs(lo - 9) <= 0.45 and abs(hi - 27.5) <= 1.4,
                       "§IV-A, Fig. 9", f"5 % tolerance on each end; {held}"))
    lo, hi = res["wobble_range"]
    rows.append(_claim("wobble frequency range 7-75 m/s, 15 deg (rad/s)", f"{lo:.1f}-{hi:.1f}",
                       "48-56", abs(lo - 48) <= 2.4 and abs(hi - 56) <= 2.8, "§IV-A, Fig. 9",
                       f"5 % tolerance on each end; {held}"))
    for r, fig in ((15, 9), (30, 10)):
        nb, nt = res[f"weave_better_{r}"]
        rows.append(_claim(f"controlled weave better damped (zeta) at all speeds, {r} deg",
                           f"{nb} of {nt} speeds", "all", nb == nt, f"§IV-A, Fig. {fig}"))
    nb, nt = res["weave_better_high_45"]
    rows.append(_claim("controlled weave better damped at high speed (>= 50 m/s), 45 deg",
                       f"{nb} of {nt} speeds", "all high speeds", nb == nt, "§IV-A, Fig. 11"))
    for r, fig in ((15, 9), (30, 10), (45, 11)):
        ch = res[f"wobble_max_rel_change_{r}"]
        rows.append(_claim(f"wobble essentially unchanged by control, {r} deg",
                           f"max |d lambda|/|lambda| {100 * ch:.1f} %", "unchanged", ch < 0.05,
                           f"§IV-A, Fig. {fig}", "tolerance 5 %"))
    return rows


def _forced_rows(f):
    """Rows for §IV-B (Figs 12, 13)."""
    src = "§IV-B, Figs 12-13"
    note = ("75 m/s, 15 deg, 5 mm at 27.7 rad/s for 2.75 cycles; the run does not decay "
            "(a growing mode dominates it)" if not (
                f["unc_finite"] and f["ctl_finite"]) or not f["unc_sigma_1_s"] > 0 else
            "75 m/s, 15 deg, 5 mm at 27.7 rad/s for 2.75 cycles")
    tu, tc = f.get("unc_half_time_s", float("nan")), f.get("ctl_half_time_s", float("nan"))
    red = 100 * (1 - tc / tu) if np.isfinite(tu) and np.isfinite(tc) and tu > 0 else None
    a = f["actuator"]
    rows = [
        _claim("weave half-amplitude decay time, uncontrolled (s)", f"{tu:.3g}", "0.74",
               np.isfinite(tu) and abs(tu - 0.74) <= 0.074, src, note),
        _claim("weave half-amplitude decay time, controlled (s)", f"{tc:.3g}", "0.47",
               np.isfinite(tc) and abs(tc - 0.47) <= 0.047, src, note),
        _claim("decay-time reduction by control (%)", "-" if red is None else f"{red:.0f}",
               "36", red is not None and abs(red - 36) <= 5, src, note),
        _claim("actuator displacement within +-25 mm", f"peak {1e3 * a['da_peak_m']:.2f} mm",
               "clipped at 25 mm", a["da_peak_m"] <= 0.025 + 1e-9, src),
        _claim("actuator velocity within +-1.15 m/s", f"peak {a['va_peak_m_s']:.3f} m/s",
               "within 1.15", a["va_peak_m_s"] <= 1.15 + 1e-9, src),
        _claim("actuator at full capacity until about 2 s",
               f"last at the da limit {a['last_time_at_da_limit_s']:.2f} s", "~2 s",
               abs(a["last_time_at_da_limit_s"] - 2.0) <= 0.5, src,
               f"{a['time_at_da_limit_s']:.2f} s at the da limit in all"),
    ]
    return rows


def _design_rows(d):
    """Issue 6 rows: the paper's design vs the optimised designs, all in our model."""
    sc, sg = d["compensator"], d["geometry"]
    p = sc["paper"]
    src = "issue 6 (beyond the paper; our model for both designs)"
    rows = []
    wp = p["verification"]["worst_weave_zeta"]
    wc = sc["optimised"]["verification"]["worst_weave_zeta"]
    wg = sg["optimised"]["verification"]["worst_weave_zeta"]
    n = p["verification"]["of"]
    rows.append(_claim(f"worst-case weave damping ratio, 15-45 deg x 20-75 m/s ({n} points)",
                       f"compensator-opt {wc:.4f}, +geometry {wg:.4f}",
                       f"paper design {wp:.4f}", min(wc, wg) > wp, src,
                       "optimised on 21 of the points, verified on all with fresh trims"))
    m = sc["config"]["wobble_margin"]
    mp = p["verification"]["wobble_margin_min"]
    mc = sc["optimised"]["verification"]["wobble_margin_min"]
    mg = sg["optimised"]["verification"]["wobble_margin_min"]
    rows.append(_claim(f"wobble damping not below the uncontrolled machine's by more than "
                       f"{m:g} (min margin over the grid)",
                       f"compensator-opt {mc:+.4f}, +geometry {mg:+.4f}",
                       f"paper design {mp:+.4f}", min(mc, mg) >= -m - 1e-9, src))
    for key, lab, sc_ in (("da_amp_m", "da amplitude (mm)", 1e3),
                          ("va_amp_m_s", "da_dot amplitude (m/s)", 1.0),
                          ("force_peak_N", "actuator force peak (N)", 1.0),
                          ("power_peak_W", "actuator power bound (W)", 1.0)):
        vp = p["proxies_75_15"][key] * sc_
        vc = sc["optimised"]["proxies_75_15"][key] * sc_
        vg = sg["optimised"]["proxies_75_15"][key] * sc_
        rows.append(_claim(f"linear actuator proxy at 75 m/s 15 deg: {lab}, <= paper design",
                           f"compensator-opt {vc:.3g}, +geometry {vg:.3g}",
                           f"paper design {vp:.3g}", max(vc, vg) <= vp * (1 + 1e-6), src,
                           "steady state of the 5 mm / 27.7 rad/s road, linear loop"))
    if "forced" in sc["optimised"]:
        fa = [s_["optimised"]["forced"]["actuator"] for s_ in (sc, sg)]
        fpa = p["forced"]["actuator"]
        ok = all(a["da_peak_m"] <= 0.025 + 1e-9 and a["va_peak_m_s"] <= 1.15 + 1e-9
                 for a in fa)
        rows.append(_claim("nonlinear forced run 75 m/s 15 deg: actuator within +-25 mm and "
                           "+-1.15 m/s",
                           "; ".join(f"{t} {1e3 * a['da_peak_m']:.2f} mm, "
                                     f"{a['va_peak_m_s']:.3f} m/s, "
                                     f"{a['time_at_da_limit_s']:.2f} s at the da limit"
                                     for t, a in zip(("compensator-opt", "+geometry"), fa,
                                                     strict=True)),
                           f"paper design {1e3 * fpa['da_peak_m']:.2f} mm, "
                           f"{fpa['va_peak_m_s']:.3f} m/s, "
                           f"{fpa['time_at_da_limit_s']:.2f} s at the da limit", ok, src,
                           "saturating Fig. 8 compensator"))
        sig = [s_["optimised"]["forced"]["ctl_sigma_1_s"] for s_ in (sc, sg)]
        rows.append(_claim("nonlinear forced run: yaw-rate envelope decay rate after the "
                           "forcing (1/s, > 0 decays)",
                           f"compensator-opt {sig[0]:+.3f}, +geometry {sig[1]:+.3f}",
                           f"paper design {p['forced']['ctl_sigma_1_s']:+.3f}",
                           min(sig) > p["forced"]["ctl_sigma_1_s"], src))
    xs = lambda x: ", ".join(f"{k}={v:.4g}" for k, v in x.items())  # noqa: E731
    rows.append({"quantity": "optimised designs", "ours": f"compensator-opt: "
                 f"{xs(sc['optimised']['x'])}; +geometry: {xs(sg['optimised']['x'])}",
                 "paper": xs(p["x"]), "unit": "-", "diff": None, "rel_diff_pct": None,
                 "tolerance_pct": None, "verdict": "", "paper_source": src,
                 "note": "docs/design.md"})
    return rows


def _fmt(x, unit):
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.5g}"
    return str(x)


def write_summary(out_dir, rows, quick=False):
    out_dir = Path(out_dir)
    write_json(out_dir / "summary.json", rows, indent=1)
    lines = ["# motovg_jax reproduction summary (Evangelou, IEEE CCA 2010)", ""]
    if quick:
        lines += [f"**Quick run** (`--quick`: {QUICK}): small grids and few optimiser steps;",
                  "the root-locus ranges and the design rows are those of the small grids,",
                  "not the paper's. Run `motovg reproduce` without `--quick` for the record.",
                  ""]
    lines += [
        "Verdicts: 'holds' when |diff| is within the stated tolerance, chosen as the",
        "reading resolution of the printed figure (0.5 % on lengths, 1 % on slopes) or",
        "0.1 % for numbers computed from a stated formula.", "",
        "| quantity | ours | paper | unit | diff % | tol % | verdict | paper source / note |",
        "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        pct = "-" if r["rel_diff_pct"] is None else f"{r['rel_diff_pct']:+.2f}"
        tol = "-" if r.get("tolerance_pct") is None else f"{r['tolerance_pct']:.2g}"
        src = r["paper_source"] + (f"; {r['note']}" if r["note"] else "")
        cells = [r["quantity"], _fmt(r["ours"], r["unit"]), _fmt(r["paper"], r["unit"]),
                 r["unit"], pct, tol, r["verdict"], src]
        lines.append("| " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    write_text(out_dir / "summary.md", text)
    return text


def reproduce(out_dir, studies=None, progress=True, skip=(), quick=False):
    """Run every available figure study (less ``skip``) into ``out_dir`` and write
    ``summary.md/json``; with ``studies`` given, run only those and return their results.
    ``quick``: small grids and few optimiser steps (:data:`QUICK`) for a first look."""
    from tqdm.auto import tqdm

    names = [n for n in STUDIES if n not in skip] if studies is None else list(studies)
    bad = sorted((set(names) | set(skip)) - set(STUDIES))
    if bad:
        raise ValueError(f"`studies` and `skip` must be subsets of {sorted(STUDIES)}, got {bad}")
    res = {}
    for n in tqdm(names, desc="motovg reproduce" + (" --quick" if quick else ""),
                  disable=not progress):
        if quick and n == "root_loci":
            res.update(run_root_loci(out_dir, n_speeds=QUICK["n_speeds"]))
        elif quick and n == "design":
            res.update(run_design(out_dir, quick=True))
        else:
            res.update(STUDIES[n](out_dir))
    if studies is None:
        return write_summary(out_dir, summary_rows(res), quick=quick)
    return res
