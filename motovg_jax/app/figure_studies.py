"""The figure studies of ``motovg reproduce``: each ``run_*`` function computes one
figure's data through the public API, writes ``<name>.json`` (+ ``<name>.csv``) and
``<name>.png`` into ``out_dir`` and returns the numbers that go into the summary table
(:mod:`motovg_jax.app.summary`). The scripts in ``studies/`` are thin wrappers."""

from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ..analysis import calibrate_rear_free_length, compensator_bode, forced_pair, suspension_grid
from ..control import CompensatorParams, compensator_frequency_response
from ..geometry import leverage_ratio, spring_length
from ..params import default_parameters
from ._criteria import HIGH_SPEED_M_S, LOW_SPEED_M_S, PAPER
from .io import write_json, write_text

THETA_TRIM_RAD = 0.0794  # the paper's '+' point (Figs 3, 5): swing-arm angle at trim


DA_TRIM_M = 0.015  # da0




def _write(out_dir: Path, name: str, data: dict, columns: dict | None = None, fig=None):
    """``<name>.json`` (strict JSON: non-finite numbers null), ``<name>.csv`` and
    ``<name>.png``, each written atomically (``motovg_jax.app.io``)."""
    from .io import save_figure, write_csv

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
            for m in ("weave", "wobble"):
                f = np.abs(tn[m].imag)
                ok = np.isfinite(f)
                lo, hi = (int(np.argmin(np.where(ok, f, np.inf))),
                          int(np.argmax(np.where(ok, f, -np.inf))))
                res[f"{m}_range"] = ((float(f[lo]), float(f[hi])) if ok.any()
                                     else (float("nan"), float("nan")))
                # the speed of each end: the summary says which end is a fitted point
                res[f"{m}_range_speeds_m_s"] = ((float(speeds[lo]), float(speeds[hi]))
                                                if ok.any() else (float("nan"), float("nan")))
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
#: design studies on :data:`design.QUICK_GRID` with 3 trust-region iterations per start, a
#: 5 x 5 landscape and 3 da0 values. For a first look: the numbers are those of the small
#: grids.
QUICK = {"n_speeds": 12, "steps": 3, "n_landscape": 5, "n_da0": 3, "front_ratios": (0.5, 1.0)}


def run_design(out_dir, params=None, steps=30, quick=False, actuator_path=None):
    """The design studies of the default protocol (docs/design.md "The default
    protocol"): the paper's K(s) (study ``compensator``) and the blended family (study
    ``blended``), each a multi-start minimax by SLSQP (the paper's design, no control and
    two random starts, each to its KKT stop or ``steps`` trust-region iterations) at equal
    demand over the envelope, then the scheduled family (study ``scheduled``, from the
    paper's design and the K(s) optimum as constant schedules); each winner verified on
    the 207-point grid and in the forced simulation; then the Pareto fronts of the three
    families with the full-state reference (:func:`~motovg_jax.app.run_front`) and the
    kc x omega landscape. ``quick``:
    the small grids and
    budgets of :data:`QUICK`. ``actuator_path``: the model's (default the models'
    default)."""
    from ..design import (
        BOUNDS,
        DEFAULT_GRID,
        QUICK_GRID,
        SLSQP,
        StopRule,
        continuation_of,
        design_vector,
    )
    from .studies import FRONT_RATIOS, _study_model, run_front, run_landscape, run_study

    out = Path(out_dir)
    grid, n_land, da0s, ratios = DEFAULT_GRID, 15, None, FRONT_RATIOS
    if quick:
        grid, n_land, steps = QUICK_GRID, QUICK["n_landscape"], QUICK["steps"]
        ratios = QUICK["front_ratios"]
        da0s = np.linspace(*BOUNDS["da0_m"], QUICK["n_da0"])
    _, model = _study_model(out, params, actuator_path)
    solver = SLSQP(steps=steps, stop=StopRule())
    res, shared, conts = {}, {}, {}
    for study in ("compensator", "blended", "scheduled"):
        # the scheduled family from the paper's design and from the K(s) optimum, each a
        # constant schedule (docs/design.md "The scheduled family")
        starts = 2 if study != "scheduled" else {
            "paper": (design_vector(), None),
            "compensator_optimum": (design_vector(res["compensator"]["optimised"]["x"]),
                                    conts["compensator"])}
        s_ = run_study(study, out, model=model, grid=grid, solver=solver, starts=starts,
                       shared=shared)
        conts[study] = continuation_of(s_)
        s_.pop("continuation", None)
        for tag in ("paper", "optimised"):
            s_[tag]["verification"].pop("zeta_weave", None)
            s_[tag]["verification"].pop("zeta_wobble", None)
        res[study] = s_
    lp = shared["loci_paper"]
    front = run_front(out, studies=("compensator", "blended", "scheduled"), ratios=ratios,
                      params=params, loci_paper=lp, grid=grid, actuator_path=actuator_path,
                      steps=steps)
    land = run_landscape(out, params=params, loci_paper=lp, n_kc=n_land, n_omega=n_land,
                         da0_values_m=da0s, grid=grid, actuator_path=actuator_path)
    return {"design": dict(res, front=front,
                           landscape_best_cell=float(np.max(land["kc_omega"]["worst"])))}


STUDIES = {"fig3": run_fig3, "fig4": run_fig4, "fig5": run_fig5, "fig7": run_fig7,
           "benchmark_bicycle": run_benchmark_bicycle, "root_loci": run_root_loci,
           "forced": run_forced, "design": run_design}


