"""Figure studies and the reproduction summary (``motovg reproduce``).

Each ``run_*`` function computes one figure's data through the public API, writes
``<name>.json`` (+ ``<name>.csv``) and ``<name>.png`` into ``out_dir`` and returns the
numbers that go into the summary table. The scripts in ``studies/`` are thin wrappers.
"""

import csv
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from .analysis import calibrate_rear_free_length, compensator_bode, suspension_grid  # noqa: I001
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
    "fa_range_N": (500.0, "Fig. 5 axis range +-500 N over theta 0..0.2, |da| <= 30 mm"),
}


def _write(out_dir: Path, name: str, data: dict, columns: dict | None = None, fig=None):
    out_dir.mkdir(parents=True, exist_ok=True)

    def conv(x):
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [conv(v) for v in x]
        a = np.asarray(x)
        return a.tolist() if a.ndim else float(a) if a.dtype.kind == "f" else a.item()

    (out_dir / f"{name}.json").write_text(json.dumps(conv(data), indent=1))
    if columns:
        keys = list(columns)
        rows = zip(*(np.asarray(columns[k]).ravel() for k in keys), strict=True)
        with open(out_dir / f"{name}.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(keys)
            w.writerows(rows)
    if fig is not None:
        fig.savefig(out_dir / f"{name}.png", dpi=120)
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
    (out / "benchmark_bicycle.md").write_text(table)
    stiff = [r for r in rows if r["stiffness_per_rad"] == max(x["stiffness_per_rad"]
                                                               for x in rows)]
    worst = max(max(r[f"{n}_rel_err"] for n in ("capsize", "weave", "castor")) for r in stiff)
    return {"benchmark_table": table, "benchmark_worst_rel_err": worst}


def _band(e, lo, hi):
    s = [x for x in e if np.isfinite(x) and lo < x.imag < hi]
    return max(s, key=lambda x: x.real) if s else complex("nan")


def run_fig9(out_dir, params=None, n_speeds=35):
    """Fig. 9 (preliminary): root loci 7 -> 75 m/s at 15 deg, nominal (x) and with the linear
    compensator K(s) (o); the rear free length calibrated against the full trim (theta =
    0.0794 rad at 75 m/s, 15 deg, da = 15 mm); weave/wobble picked by frequency band and
    participation (named mode tracking is issue 4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .analysis import (
        calibrate_free_length_trim,
        da_to_yaw_rate,
        phase_needed_at_mode,
        select_mode,
        speed_sweep,
    )
    from .models import SELModel

    params = default_parameters() if params is None else params
    model, cal = calibrate_free_length_trim(SELModel(calibrate_rear_free_length(params)[0]))
    comp = CompensatorParams()
    speeds = np.linspace(7.0, 75.0, n_speeds)
    sw = speed_sweep(model, speeds, np.deg2rad(15.0), comp=comp)
    lin = sw["lins"][-1]
    weave, vw = select_mode(lin, lin.state_names, (15.0, 35.0), ("roll", "steer"))
    wobble, _ = select_mode(lin, lin.state_names, (35.0, 70.0), ("steer",))
    phase = phase_needed_at_mode(lin, weave, vw)
    w = np.logspace(0, 2.3, 400)
    g = da_to_yaw_rate(lin, w)
    gw = da_to_yaw_rate(lin, [abs(weave.imag)])[0]
    wea_n = np.array([_band(e, 15, 35) for e in sw["eig_nominal"]])
    wea_c = np.array([_band(e, 15, 35) for e in sw["eig_controlled"]])
    wob_n = np.array([_band(e, 35, 70) for e in sw["eig_nominal"]])
    wob_c = np.array([_band(e, 35, 70) for e in sw["eig_controlled"]])
    fig, ax = plt.subplots(figsize=(7, 5))
    for e, mk, lab in ((sw["eig_nominal"], "x", "nominal"),
                       (sw["eig_controlled"], "o", "controlled (K(s), no saturation)")):
        sel = e[(e.real > -16) & (e.real < 2) & (e.imag > 0) & (e.imag < 65)]
        ax.plot(sel.real, sel.imag, mk, ms=4, mfc="none", label=lab)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlim(-16, 2)
    ax.set_ylim(0, 65)
    ax.set_xlabel("Real axis (1/s)")
    ax.set_ylabel("Imaginary axis (rad/s)")
    ax.set_title("Fig. 9 (motovg_jax, preliminary): 15 deg, 7 -> 75 m/s")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    data = {"speeds_m_s": speeds, "converged": sw["converged"], "theta_rad": sw["theta"],
            "eig_nominal_re": sw["eig_nominal"].real, "eig_nominal_im": sw["eig_nominal"].imag,
            "eig_controlled_re": sw["eig_controlled"].real,
            "eig_controlled_im": sw["eig_controlled"].imag, "calibration": cal}
    _write(Path(out_dir), "fig09_root_locus_15deg", data,
           {"speed_m_s": speeds, "weave_nom_re": wea_n.real, "weave_nom_im": wea_n.imag,
            "weave_ctl_re": wea_c.real, "weave_ctl_im": wea_c.imag,
            "wobble_nom_re": wob_n.real, "wobble_nom_im": wob_n.imag,
            "wobble_ctl_re": wob_c.real, "wobble_ctl_im": wob_c.imag}, fig)
    fig2, ax2 = plt.subplots(figsize=(6, 5))
    ax2.plot(g.real, g.imag, label="G(jω), 1-200 rad/s")
    ax2.plot([gw.real], [gw.imag], "k+", ms=12, label=f"weave {abs(weave.imag):.1f} rad/s")
    ax2.plot([1], [0], "r*", label="+1 (positive feedback)")
    ax2.set_xlabel("Real axis")
    ax2.set_ylabel("Imaginary axis")
    ax2.set_title("Fig. 6 (motovg_jax, preliminary): da -> yaw rate, 75 m/s, 15 deg")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig2.tight_layout()
    _write(Path(out_dir), "fig06_nyquist", {"omega_rad_s": w, "re": g.real, "im": g.imag},
           {"omega_rad_s": w, "re": g.real, "im": g.imag}, fig2)
    ok = np.isfinite(wea_n) & np.isfinite(wea_c)
    better = int(np.sum(wea_c[ok].real < wea_n[ok].real))
    dwob = np.nanmax(np.abs(wob_c - wob_n) / np.abs(wob_n))
    return {"fig9_weave_75": weave, "fig9_wobble_75": wobble, "fig9_phase_needed": phase,
            "fig9_free_length": cal["free_length_m"], "fig9_weave_better": better,
            "fig9_n_speeds": int(ok.sum()),
            "fig9_wobble_range": (float(np.nanmin(wob_n.imag)), float(np.nanmax(wob_n.imag))),
            "fig9_wobble_max_rel_change": float(dwob),
            "fig9_weave_ctl_75": complex(wea_c[-1])}


STUDIES = {"fig3": run_fig3, "fig4": run_fig4, "fig5": run_fig5, "fig7": run_fig7,
           "benchmark_bicycle": run_benchmark_bicycle, "fig9": run_fig9}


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
    if "fig9_weave_75" in res:
        pre = "preliminary (band-selected modes, issue 4); free length fitted to theta at trim"
        wv, wb = res["fig9_weave_75"], res["fig9_wobble_75"]
        rows.append(_row("weave frequency, 75 m/s 15 deg (held out)", abs(wv.imag), "weave_75",
                         "rad/s", 0.05, f"real part {wv.real:+.2f} 1/s; {pre}"))
        rows.append(_row("wobble frequency, 75 m/s 15 deg (held out)", abs(wb.imag),
                         "wobble_75", "rad/s", 0.05,
                         f"real part {wb.real:+.2f} 1/s (UNSTABLE if > 0); {pre}"))
        rows.append(_row("phase the compensator must add at weave", res["fig9_phase_needed"],
                         "phase_needed", "deg", 0.1,
                         "first-order eigenvalue sensitivity to da = g e^{j phi} yaw rate"))
        lo, hi = res["fig9_wobble_range"]
        rows.append({"quantity": "wobble range 7-75 m/s at 15 deg", "ours": f"{lo:.1f}-{hi:.1f}",
                     "paper": "48-56", "unit": "rad/s", "diff": None, "rel_diff_pct": None,
                     "tolerance_pct": None,
                     "verdict": "holds" if (abs(lo - 48) < 2.4 and abs(hi - 56) < 2.8)
                     else "does not hold", "paper_source": "§IV-A, Fig. 9", "note": pre})
        nb, nt = res["fig9_weave_better"], res["fig9_n_speeds"]
        rows.append({"quantity": "controlled weave better damped at all speeds, 15 deg",
                     "ours": f"{nb} of {nt} speeds", "paper": "all", "unit": "-", "diff": None,
                     "rel_diff_pct": None, "tolerance_pct": None,
                     "verdict": "holds" if nb == nt else "does not hold",
                     "paper_source": "§IV-A, Fig. 9", "note": pre})
        rows.append({"quantity": "wobble essentially unchanged by control, 15 deg",
                     "ours": f"max change {100 * res['fig9_wobble_max_rel_change']:.1f} %",
                     "paper": "unchanged", "unit": "-", "diff": None, "rel_diff_pct": None,
                     "tolerance_pct": 5.0,
                     "verdict": "holds" if res["fig9_wobble_max_rel_change"] < 0.05
                     else "does not hold", "paper_source": "§IV-A", "note": pre})
    rows.append({"quantity": "nominal swing-arm angle (p11->p7 below x)", "ours": th0,
                 "paper": None, "unit": "rad", "diff": None, "rel_diff_pct": None,
                 "verdict": "", "paper_source": "reference sheet: 0.1158", "note": ""})
    rows.append({"quantity": "l(da) = l(-da) at theta=0.0794 (max abs difference)",
                 "ours": res["symmetry_max_abs_m"], "paper": 0.0, "unit": "m",
                 "diff": res["symmetry_max_abs_m"], "rel_diff_pct": None,
                 "verdict": "holds" if res["symmetry_max_abs_m"] < 1e-12 else "does not hold",
                 "paper_source": "text below eq (7)", "note": ""})
    return rows


def _fmt(x, unit):
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.5g}"
    return str(x)


def write_summary(out_dir, rows):
    out_dir = Path(out_dir)
    (out_dir / "summary.json").write_text(json.dumps(rows, indent=1))
    lines = ["# motovg_jax reproduction summary (Evangelou, IEEE CCA 2010)", "",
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
    (out_dir / "summary.md").write_text(text)
    return text


def reproduce(out_dir, studies=None, progress=True):
    """Run every available figure study into ``out_dir`` and write ``summary.md/json``."""
    from tqdm.auto import tqdm

    names = list(STUDIES) if studies is None else list(studies)
    bad = sorted(set(names) - set(STUDIES))
    if bad:
        raise ValueError(f"`studies` must be a subset of {sorted(STUDIES)}, got {bad}")
    res = {}
    for n in tqdm(names, desc="motovg reproduce", disable=not progress):
        res.update(STUDIES[n](out_dir))
    if studies is None:
        return write_summary(out_dir, summary_rows(res))
    return res
