"""Figure studies and the reproduction summary (``motovg reproduce``).

Each ``run_*`` function computes one figure's data through the public API, writes
``<name>.json`` (+ ``<name>.csv``) and ``<name>.png`` into ``out_dir`` and returns the
numbers that go into the summary table. The scripts in ``studies/`` are thin wrappers.
"""



from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ..analysis import (  # noqa: I001
    calibrate_rear_free_length,
    compensator_bode,
    forced_pair,  # noqa: F401  (reproduce.forced_pair: kept for callers)
    suspension_grid,
)
from ..control import CompensatorParams, compensator_frequency_response
from ..geometry import leverage_ratio, spring_length, swingarm_angle_nominal
from ..params import default_parameters
from .io import write_json, write_text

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
    from .io import save_figure, write_csv, write_json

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
    from ..analysis import benchmark_bicycle_errors, benchmark_table

    rows = benchmark_bicycle_errors()
    table = benchmark_table(rows)
    out = Path(out_dir)
    _write(out, "benchmark_bicycle", {"rows": rows})
    write_text(out / "benchmark_bicycle.md", table)
    stiff = [r for r in rows if r["stiffness_per_rad"] == max(x["stiffness_per_rad"]
                                                               for x in rows)]
    worst = max(max(r[f"{n}_rel_err"] for n in ("capsize", "weave", "castor")) for r in stiff)
    return {"benchmark_table": table, "benchmark_worst_rel_err": worst}


def _paths(actuator_path):
    """(the path the figures are drawn on, the other path)."""
    from ..forces import ACTUATOR_PATHS, damper_coupling_of
    from ..models import DEFAULT_ACTUATOR_PATH

    main = DEFAULT_ACTUATOR_PATH if actuator_path is None else actuator_path
    damper_coupling_of(main)  # a one-line error for an unknown path
    return main, next(p for p in ACTUATOR_PATHS if p != main)


def _loci_figures(out, loci, speeds, rolls_deg, params, n_speeds, path, tag=""):
    """Figs 9-11 and Fig. 6 of one actuator path into ``out``; the numbers of its
    controlled-machine statements (docs/compensator.md, "The actuator path")."""
    from ..analysis import control_effect, loci_data, nyquist_data
    from .plots import plot_nyquist, plot_root_loci

    res = {}
    effect = control_effect(loci, high_speed_m_s=HIGH_SPEED_M_S, low_speed_m_s=LOW_SPEED_M_S)
    for i, (fig_no, r) in enumerate(zip((9, 10, 11), rolls_deg, strict=True)):
        one = {k: loci[k][i:i + 1] for k in ("rolls_rad", "nominal", "controlled",
                                             "converged", "theta_rad", "lines")}
        one["speeds_m_s"] = speeds
        fig = plot_root_loci(one, title=f"Fig. {fig_no} (motovg_jax{tag}): nominal (x), "
                                        f"with K(s) (o)\nactuator path {path}")
        tn, tc = loci["nominal"][i], loci["controlled"][i]
        cols = {"speed_m_s": speeds, "theta_rad": loci["theta_rad"][i],
                "converged": loci["converged"][i].astype(int)}
        for nm in ("weave", "wobble"):
            for t, tab in (("nom", tn), ("ctl", tc)):
                cols[f"{nm}_{t}_re"] = tab[nm].real
                cols[f"{nm}_{t}_im"] = tab[nm].imag
        _write(out, f"fig{fig_no:02d}_root_locus_{r:.0f}deg",
               {**loci_data(one), "actuator_path": path}, cols, fig)
        e = effect[i]
        res[f"weave_better_{r:.0f}"] = (e["weave_improved"], e["compared"])
        res[f"weave_better_high_{r:.0f}"] = (e["weave_improved_high"], e["compared_high"])
        res[f"wobble_max_rel_change_{r:.0f}"] = e["wobble_max_rel_change"]
        res[f"wobble_low_min_rel_{r:.0f}"] = e["wobble_low_min_rel_change"]
        res[f"wobble_low_ctl_stable_{r:.0f}"] = e["wobble_low_stable"]
        res[f"wobble_rest_max_rel_{r:.0f}"] = e["wobble_rest_max_rel_change"]
        if r == 15.0:
            res["weave_ctl_75"] = complex(tc["weave"][-1])
            ny = nyquist_data(loci["lines"][i], params, 0, n_speeds - 1)
            res["phase_needed"] = ny["phase_needed_deg"]
            res["K_phase_at_weave"] = ny["K_phase_at_weave_deg"]
            res["G_at_weave"] = ny["G_at_weave"]
            g = ny["G"]
            _write(out, "fig06_nyquist",
                   {"omega_rad_s": ny["omega_rad_s"], "G_re": g.real, "G_im": g.imag,
                    "KG_re": ny["KG"].real, "KG_im": ny["KG"].imag, "actuator_path": path,
                    **{k: v for k, v in ny.items() if np.ndim(v) == 0
                       and not isinstance(v, complex)}},
                   {"omega_rad_s": ny["omega_rad_s"], "G_re": g.real, "G_im": g.imag,
                    "KG_re": ny["KG"].real, "KG_im": ny["KG"].imag},
                   plot_nyquist(ny, f"Fig. 6 (motovg_jax{tag}): da -> yaw rate, 75 m/s, "
                                    f"15 deg, actuator path {path}"))
    return res


def run_root_loci(out_dir, params=None, n_speeds=69, actuator_path=None):
    """Figs 9, 10, 11: root loci 7 -> 75 m/s at 15, 30 and 45 deg, nominal (x) and with the
    linear compensator K(s) (o), modes named and tracked (analysis.root_loci); Fig. 6: the
    da -> yaw-rate Nyquist diagram at 75 m/s, 15 deg. The default set
    (``calibrated_parameters()``: the reconstructed file + the free-length calibration +
    the identification, when present; ``parameter_set`` in the results says which).

    On ``actuator_path`` (default the models' default) into ``out_dir``, and on the other
    path into ``out_dir/actuator_path_<other>/``; the other path's numbers are under
    ``"other"`` in the result. The nominal machine (K = 0, da held) is the same on both."""
    from ..analysis import root_loci
    from ..models import SELModel
    from ..params import (
        calibrated_parameters,
        identification_file,
        parameter_set_description,
        read_calibration,
    )

    main, other = _paths(actuator_path)
    given = params is not None
    params = calibrated_parameters() if params is None else params
    speeds = np.linspace(7.0, 75.0, n_speeds)
    rolls_deg = (15.0, 30.0, 45.0)
    out = Path(out_dir)
    res = {"actuator_path": main,
           "calibration": {k: v["value"] for k, v in read_calibration().items()},
           "identification": ({k: v["value"] for k, v in
                               read_calibration(identification_file()).items()}
                              if identification_file().exists() else {}),
           "parameter_set": "given" if given else parameter_set_description()}
    for path in (main, other):
        model = SELModel(params, actuator_path=path)
        loci = root_loci(model, speeds, np.deg2rad(rolls_deg), progress=True)
        if path == main:
            res.update(_loci_figures(out, loci, speeds, rolls_deg, params, n_speeds, path))
            res["loci_converged"] = int(loci["converged"].sum())
            res["loci_points"] = int(loci["converged"].size)
            tn = loci["nominal"][0]
            res["weave_75"] = complex(tn["weave"][-1])
            res["wobble_75"] = complex(tn["wobble"][-1])
            res["weave_range"] = (float(np.nanmin(tn["weave"].imag)),
                                  float(np.nanmax(tn["weave"].imag)))
            res["wobble_range"] = (float(np.nanmin(tn["wobble"].imag)),
                                   float(np.nanmax(tn["wobble"].imag)))
            res["theta_trim_75_15"] = float(loci["theta_rad"][0][-1])
        else:
            sub = out / f"actuator_path_{path}"
            sub.mkdir(parents=True, exist_ok=True)
            res["other"] = {"actuator_path": path,
                            **_loci_figures(sub, loci, speeds, rolls_deg, params, n_speeds,
                                            path, tag=", other path")}
    return res


def run_forced(out_dir, params=None, actuator_path=None):
    """Figs 12, 13 (§IV-B): 5 mm road forcing at 27.7 rad/s for 2.75 cycles at 75 m/s,
    15 deg, torques held at trim; uncontrolled (da = da0) vs the Fig. 8 compensator, on
    ``actuator_path`` (figures in ``out_dir``) and on the other path (figures in
    ``out_dir/actuator_path_<other>/``, metrics under ``"forced_other"``)."""
    from ..models import SELModel
    from ..params import calibrated_parameters
    from .plots import plot_forced

    main, other = _paths(actuator_path)
    params = calibrated_parameters() if params is None else params
    result = {}
    for path in (main, other):
        res, unc, ctl = forced_pair(SELModel(params, actuator_path=path))
        res["actuator_path"] = path
        f12, f13 = plot_forced(unc, ctl, res["t_force_end_s"])
        out = Path(out_dir) if path == main else Path(out_dir) / f"actuator_path_{path}"
        out.mkdir(parents=True, exist_ok=True)
        keys = ("t_s", "roll", "steer", "yaw_rate", "da_m", "va_m_s", "actuator_force_N",
                "actuator_power_W", "road_front_m", "road_rear_m")
        cols = {f"{k}_unc": np.asarray(unc[k]) for k in keys}
        cols.update({f"{k}_ctl": np.asarray(ctl[k]) for k in keys})
        _write(out, "fig12_forced_response", {"metrics": res}, cols, f12)
        _write(out, "fig13_actuator", {"metrics": res["actuator"], "actuator_path": path},
               {"t_s": np.asarray(ctl["t_s"]), "da_m": np.asarray(ctl["da_m"]),
                "va_m_s": np.asarray(ctl["va_m_s"])}, f13)
        result["forced" if path == main else "forced_other"] = res
    return result


#: ``motovg reproduce --quick``: the root loci on 12 speeds per line instead of 69, the
#: design studies on :data:`design.QUICK_GRID` with 3 + 2 optimiser steps, a 5 x 5
#: landscape and 3 da0 values. For a first look: the numbers are those of the small grids.
QUICK = {"n_speeds": 12, "steps_compensator": 3, "steps_geometry": 2, "n_landscape": 5,
         "n_da0": 3}


def run_design(out_dir, params=None, steps_compensator=60, steps_geometry=40, quick=False,
               actuator_path=None):
    """The design studies: optimise the compensator (from the paper's design), then
    compensator + geometry (from the compensator optimum and its mode references, with a
    smaller step, 0.01, so that Adam's first full-size steps do not throw the warm start
    away); verify both on the 207-point grid and in the forced simulation; the kc x omega
    landscape (docs/design.md). ``quick``: the small grids and step counts of :data:`QUICK`.
    ``actuator_path``: the model's (default the models' default)."""
    from ..design import DEFAULT_GRID, QUICK_GRID, continuation_of
    from .studies import run_landscape, run_study

    out = Path(out_dir)
    grid, n_land, da0s = DEFAULT_GRID, 15, None
    if quick:
        grid, n_land = QUICK_GRID, QUICK["n_landscape"]
        steps_compensator, steps_geometry = QUICK["steps_compensator"], QUICK["steps_geometry"]
        da0s = np.linspace(-0.015, 0.015, QUICK["n_da0"])
    sc = run_study("compensator", out, steps=steps_compensator, params=params, grid=grid,
                   actuator_path=actuator_path)
    lp, fp = sc.pop("_loci_paper"), sc.pop("_forced_paper")
    from ..design import DESIGN_VARS

    x_c = [sc["optimised"]["x"][k] for k in DESIGN_VARS]
    sg = run_study("geometry", out, steps=steps_geometry, params=params, loci_paper=lp,
                   forced_paper=fp, x0=x_c, continuation=continuation_of(sc),
                   learning_rate=0.01, grid=grid, actuator_path=actuator_path)
    sg.pop("_loci_paper"), sg.pop("_forced_paper")
    land = run_landscape(out, params=params, loci_paper=lp, n_kc=n_land, n_omega=n_land,
                         da0_values_m=da0s, grid=grid, actuator_path=actuator_path)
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
        rows += _forced_rows(res["forced"], res.get("forced_other"))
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
    ]
    lo, hi = res["weave_range"]
    rows.append(_claim("weave frequency range 7-75 m/s, 15 deg (rad/s)", f"{lo:.1f}-{hi:.1f}",
                       "9-27.5", abs(lo - 9) <= 0.45 and abs(hi - 27.5) <= 1.4,
                       "§IV-A, Fig. 9", f"5 % tolerance on each end; {held}"))
    lo, hi = res["wobble_range"]
    rows.append(_claim("wobble frequency range 7-75 m/s, 15 deg (rad/s)", f"{lo:.1f}-{hi:.1f}",
                       "48-56", abs(lo - 48) <= 2.4 and abs(hi - 56) <= 2.8, "§IV-A, Fig. 9",
                       f"5 % tolerance on each end; {held}"))
    return rows + _controlled_loci_rows(res)


#: The criteria of docs/compensator.md ("The actuator path"), fixed before the numbers.
PHASE_WINDOW_DEG = (100.0, 160.0)  # C1
FIG6_WINDOW = ((-1.0, 2.0), (-1.0, 1.0))  # C2: (real, imaginary) ranges of Fig. 6
WOBBLE_UNAFFECTED_REL = 0.10  # C4, C6, C8: |d zeta_wobble| / zeta_wobble
WOBBLE_SLIGHT_REL = 0.50  # C8: "slightly destabilised"
LOW_SPEED_M_S = 30.0  # C8: "low speeds"
HIGH_SPEED_M_S = 50.0  # C7: "high speeds"
REDUCTION_WINDOW_PCT = (24.0, 48.0)  # C9
DA_BUILD_UP_S = 0.5  # C10: at the limit by then
DA_LAST_WINDOW_S = (1.5, 2.5)  # C10: last at the limit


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
        _claim("actuator displacement within +-25 mm", f"peak {1e3 * a['da_peak_m']:.2f} mm",
               "clipped at 25 mm", a["da_peak_m"] <= 0.025 + 1e-9, src,
               "the saturation's bound (both paths)"),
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
         "holds if the peak is within 1 % below the limit"),
    ]
    out = []
    for c, name, paper, source, nt in spec:
        out.append(_ctl_row(None if c == "half" else c, name, paper, source, (pa, *a[c]),
                            (pb, *b[c]), nt))
    return rows + out


def _design_rows(d):
    """Design-study rows: the paper's design vs the optimised designs, all in our model, on
    the actuator path of the studies."""
    sc, sg = d["compensator"], d["geometry"]
    p = sc["paper"]
    src = (f"design study (beyond the paper; our model for both designs, actuator path "
           f"{sc.get('actuator_path', '-')})")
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
    for r in rows:  # the design studies run on one actuator path only
        r["other_ours"], r["other_verdict"] = "not computed", ""
    xs = lambda x: ", ".join(f"{k}={v:.4g}" for k, v in x.items())  # noqa: E731
    rows.append({"quantity": "optimised designs", "ours": f"compensator-opt: "
                 f"{xs(sc['optimised']['x'])}; +geometry: {xs(sg['optimised']['x'])}",
                 "paper": xs(p["x"]), "unit": "-", "diff": None, "rel_diff_pct": None,
                 "tolerance_pct": None, "verdict": "", "paper_source": src,
                 "note": "docs/design.md", "other_ours": "not computed", "other_verdict": ""})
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
    paths = sorted({(r["actuator_path"], r["other_path"]) for r in rows
                    if "other_path" in r})
    main, other = paths[0] if paths else ("-", "-")
    lines += [
        "Verdicts: 'holds' when |diff| is within the stated tolerance, chosen as the",
        "reading resolution of the printed figure (0.5 % on lengths, 1 % on slopes) or",
        "0.1 % for numbers computed from a stated formula. Rows C1-C11 are the",
        "controlled-machine statements of the paper with the criteria fixed before the",
        "numbers (docs/compensator.md, \"The actuator path\"); they are computed on both",
        f"actuator paths: 'ours' on `{main}` (the figures), the last two columns on",
        f"`{other}` (figures in actuator_path_{other}/). Other rows do not depend on the path.",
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


def reproduce(out_dir, studies=None, progress=True, skip=(), quick=False, actuator_path=None):
    """Run every available figure study (less ``skip``) into ``out_dir`` and write
    ``summary.md/json``; with ``studies`` given, run only those and return their results.
    ``quick``: small grids and few optimiser steps (:data:`QUICK`) for a first look.
    ``actuator_path``: the path of the figures and the design studies (default the models'
    default); the root loci and the forced runs are also computed on the other path, and
    every controlled-machine row reports both."""
    from tqdm.auto import tqdm

    names = [n for n in STUDIES if n not in skip] if studies is None else list(studies)
    bad = sorted((set(names) | set(skip)) - set(STUDIES))
    if bad:
        raise ValueError(f"`studies` and `skip` must be subsets of {sorted(STUDIES)}, got {bad}")
    main, _ = _paths(actuator_path)
    res = {}
    for n in tqdm(names, desc="motovg reproduce" + (" --quick" if quick else ""),
                  disable=not progress):
        if n == "root_loci":
            res.update(run_root_loci(out_dir, n_speeds=QUICK["n_speeds"] if quick else 69,
                                     actuator_path=main))
        elif n in ("forced", "design"):
            res.update(STUDIES[n](out_dir, actuator_path=main,
                                  **({"quick": True} if quick and n == "design" else {})))
        else:
            res.update(STUDIES[n](out_dir))
    if studies is None:
        rows = summary_rows(res)
        for r in rows:  # the path every row's 'ours' was computed on
            r.setdefault("actuator_path", main)
        return write_summary(out_dir, rows, quick=quick)
    return res
