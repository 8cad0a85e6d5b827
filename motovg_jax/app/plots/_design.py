"""Design-optimisation figures (docs/design.md)."""

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_design_convergence(hist, title=""):
    """Loss, worst-case weave damping and the largest normalised constraint violation per
    iteration (``hist``: the history list of :func:`motovg_jax.design.optimise`, or a dict
    ``{start name: history}`` of a multi-start study, one line per start; a start's
    stopping iteration is marked)."""
    plt = _plt()
    hists = hist if isinstance(hist, dict) else {"": hist}
    multi = len(hists) > 1
    fig, axs = plt.subplots(3, 1, figsize=(6.5, 7), sharex=True)
    for j, (name, h) in enumerate(hists.items()):
        it = [r["iteration"] for r in h]
        c = f"C{j % 10}" if multi else None
        lab = f"{name} " if name else ""
        axs[0].plot(it, [r["loss"] for r in h], color=c, label=name or None)
        axs[1].plot(it, [r["worst_weave_zeta"] for r in h], color=c,
                    label=f"{lab}worst (true min)")
        if not multi:
            axs[1].plot(it, [r["soft_worst_weave_zeta"] for r in h], "--", label="soft-min")
        if h[-1].get("stop_reason") in ("projected_gradient", "worst_case_stalled"):
            axs[1].plot(it[-1], h[-1]["worst_weave_zeta"], "*", ms=9, color=c or "C0")
        if multi:
            axs[2].plot(it, [r["max_violation"] for r in h], color=c, label=name)
        else:
            for g in h[0]["violations"]:
                axs[2].plot(it, [r["violations"][g] for r in h], label=g)
    axs[0].set_ylabel("penalised loss")
    if multi:
        axs[0].legend(fontsize=7)
    axs[1].set_ylabel("weave damping ratio")
    axs[1].legend(fontsize=7)
    axs[2].axhline(0, color="k", lw=0.6)
    axs[2].set_ylabel("largest violation (<= 0 ok)" if multi
                      else "violation (normalised, <= 0 ok)")
    axs[2].set_xlabel("iteration (*: stationarity test met)")
    axs[2].legend(fontsize=6, ncol=2)
    for ax in axs:
        ax.grid(alpha=0.3)
    fig.suptitle(title or "design optimisation")
    fig.tight_layout()
    return fig


def plot_design_loci(loci_before, loci_after, names=("weave", "wobble")):
    """Controlled root loci of two designs (``root_loci`` results): before (x), after (o)."""
    plt = _plt()
    rolls = loci_before["rolls_rad"]
    fig, axs = plt.subplots(1, len(rolls), figsize=(5.2 * len(rolls), 4.6), squeeze=False)
    col = {"weave": "C0", "wobble": "C3"}
    for ax, r, tb, ta in zip(axs[0], rolls, loci_before["controlled"],
                             loci_after["controlled"], strict=True):
        for nm in names:
            ax.plot(tb[nm].real, np.abs(tb[nm].imag), "x", ms=4, color=col.get(nm),
                    label=f"{nm}, paper design")
            ax.plot(ta[nm].real, np.abs(ta[nm].imag), "o", ms=4, mfc="none",
                    color=col.get(nm), label=f"{nm}, optimised")
        ax.axvline(0, color="k", lw=0.6)
        ax.set_xlabel("Real axis (1/s)")
        ax.set_ylabel("Imaginary axis (rad/s)")
        v = loci_before["speeds_m_s"]
        ax.set_title(f"{np.rad2deg(r):.0f} deg, {v[0]:.0f} -> {v[-1]:.0f} m/s, with K(s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_design_forced(ctl_paper, ctl_opt, unc=None, t_force_end_s=None, more=None,
                       opt_label="optimised"):
    """Fig. 12/13-style forced responses: roll, steer, yaw rate and da for the paper's and
    the optimised compensator (labelled ``opt_label``), the uncontrolled machine (dotted)
    and the runs of ``more`` (``{label: run}``, dash-dotted), each a forced run's dict."""
    plt = _plt()
    from ._loci import FORCED_ROWS, time_panels

    fig, axs = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
    u = None if unc is None else {k: v for k, v in unc.items() if k != "da_m"}
    runs = [(u, ":", "uncontrolled", {"color": "0.5"}),
            (ctl_paper, "--", "paper design", {}), (ctl_opt, "-", opt_label, {})]
    runs += [(r, "-.", lab, {}) for lab, r in (more or {}).items()]
    time_panels(axs, FORCED_ROWS, runs, t_force_end_s)
    fig.suptitle("road-forced response at 75 m/s, 15 deg: "
                 + ("paper vs optimised design" if not more else "the designs"))
    fig.tight_layout()
    return fig


def _kc_omega_map(fig, ax, om, kc, w, label):
    """A kc x omega heat map (log omega axis) with the paper's design marked."""
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    pc = ax.pcolormesh(om, kc, w, shading="nearest", cmap="viridis")
    fig.colorbar(pc, ax=ax, label=label)
    ax.plot([10.0], [-5.0], "r*", ms=12, label="paper (kc -5, omega 10)")
    ax.set_xscale("log")
    ax.set_xticks([2, 5, 10, 20, 40])
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("kc (m/rad)")


def plot_landscape(land, da0_line=None, group_labels=None):
    """Heat map of the worst-case weave damping over kc x omega (``kc_omega_landscape``),
    ambiguous selections hatched, the paper's design marked; and the da0 line. With the
    landscape's ``worst_by_group`` (e.g. per roll line), a second row with one map per
    group, its best cell marked (``group_labels`` name the groups)."""
    plt = _plt()
    by = land.get("worst_by_group")
    n = 2 if da0_line is not None else 1
    ncol = max(n, 0 if by is None else len(by))
    nrow = 1 if by is None else 2
    fig, axs = plt.subplots(nrow, ncol, figsize=(6 * ncol, 4.8 * nrow), squeeze=False)
    for a in axs[0, n:]:
        a.set_visible(False)
    ax = axs[0, 0]
    kc, om, w = land["kc_m_rad"], land["omega_rad_s"], land["worst"]
    _kc_omega_map(fig, ax, om, kc, w, "worst-case weave damping ratio")
    amb = np.asarray(land["ambiguity"]) > 0.5
    if amb.any():
        ax.contourf(om, kc, amb.astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["///"])
    ax.set_title("zeta = 0.5, da0 = 15 mm (hatched: weave selection ambiguous)")
    ax.legend(fontsize=8)
    if da0_line is not None:
        ax2 = axs[0, 1]
        ax2.plot(np.asarray(da0_line["da0_m"]) * 1e3, da0_line["worst"], "o-")
        ax2.set_xlabel("da0 (mm)")
        ax2.set_ylabel("worst-case weave damping ratio")
        ax2.set_title("paper compensator, da0 varied")
        ax2.grid(alpha=0.3)
    for g, axg in enumerate(axs[1] if by is not None else []):
        if g >= len(by):
            axg.set_visible(False)
            continue
        wg = np.asarray(by[g])
        _kc_omega_map(fig, axg, om, kc, wg, "worst weave damping ratio on this line")
        b = np.unravel_index(np.argmax(wg), wg.shape)
        axg.plot([om[b[1]]], [kc[b[0]]], "w^", ms=9, label=f"best cell {wg[b]:.4f}")
        axg.set_title(f"{group_labels[g] if group_labels else g}: worst over its points")
        axg.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_robust_report(worst, title=""):
    """Empirical distribution (ECDF) of the worst-case weave damping ratio over held-out
    parameter sets, one line per design (``worst``: ``{name: (N,) array}``)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for name, w in worst.items():
        w = np.sort(np.asarray(w)[np.isfinite(w)])
        if w.size:
            ax.step(w, np.arange(1, w.size + 1) / w.size, where="post", label=name)
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_xlabel("worst-case weave damping ratio on a held-out parameter set")
    ax.set_ylabel("share of the held-out sets at or below")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "robust design: held-out parameter sets")
    fig.tight_layout()
    return fig


def plot_pareto(front):
    """Worst-case weave damping ratio against the actuator demand budget (d amplitude
    under the road, mm): each family's front (optimisation grid, and verified on the
    verification grid), the full-state reference and no control (``run_front``'s dict)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    marks = {"compensator": ("o", "K(s)"), "blended": ("s", "blended"),
             "scheduled": ("^", "scheduled")}
    z0 = None
    for study, rows in front["families"].items():
        m, lab = marks.get(study, ("d", study))
        b = [1e3 * r["budget_da_amp_m"] for r in rows]
        ax.plot(b, [r["opt_grid_worst_weave_zeta"] for r in rows], m + "-", label=lab)
        ax.plot(b, [r["verification"]["worst_weave_zeta"] for r in rows], m + ":",
                mfc="none", color=ax.lines[-1].get_color(), label=f"{lab}, verified")
        z0 = front.get("no_control_opt_grid_worst_weave_zeta",
                       rows[0]["verification"]["worst_weave_zeta_uncontrolled"])
    ref = front.get("reference")
    if ref:
        ax.plot([1e3 * r["budget_da_amp_m"] for r in ref["front"]],
                [r["worst_weave_zeta"] for r in ref["front"]], "k*-",
                label="full-state reference (LQR)")
    if z0 is not None:
        ax.axhline(z0, color="0.5", ls="--", lw=1, label="no control")
    pd = front.get("paper_demand")
    if pd:
        ax.axvline(1e3 * pd["da_amp_m"], color="0.7", lw=1, label="paper design's demand")
    ax.set_xlabel("demand budget: d amplitude under the road, largest over the grid (mm)")
    ax.set_ylabel("worst-case weave damping ratio")
    ax.set_title(f"Pareto fronts ({front.get('actuator_path', '')} path)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_schedule(family, x, spec=None):
    """A scheduled design's kc, zeta, omega and da0 (mm) against speed, one line per roll
    (15, 30, 45 deg and between), and against roll at 20, 47.5 and 75 m/s; the
    optimisation points' values marked where ``spec`` (a :class:`GridSpec`) is given."""
    plt = _plt()
    labels = ("kc (m/rad)", "zeta", "omega (rad/s)", "da0 (mm)")
    scale = (1.0, 1.0, 1.0, 1e3)
    fig, axs = plt.subplots(2, 4, figsize=(15, 6.5))
    v = np.linspace(20.0, 75.0, 56)
    for roll in (15.0, 22.5, 30.0, 37.5, 45.0):
        vals = family.values(x, v, np.full_like(v, np.deg2rad(roll)))
        for k in range(4):
            axs[0, k].plot(v, scale[k] * vals[:, k], label=f"{roll:g}°")
    r = np.linspace(15.0, 45.0, 31)
    for speed in (20.0, 47.5, 75.0):
        vals = family.values(x, np.full_like(r, speed), np.deg2rad(r))
        for k in range(4):
            axs[1, k].plot(r, scale[k] * vals[:, k], label=f"{speed:g} m/s")
    if spec is not None:
        sp, ro = np.asarray(spec.speeds_m_s), np.asarray(spec.rolls_rad)
        vals = family.values(x, sp, ro)
        for k in range(4):
            axs[0, k].plot(sp, scale[k] * vals[:, k], "k.", ms=4)
            axs[1, k].plot(np.rad2deg(ro), scale[k] * vals[:, k], "k.", ms=4)
    for k in range(4):
        axs[0, k].set_title(labels[k])
        axs[0, k].set_xlabel("speed (m/s)")
        axs[1, k].set_xlabel("roll (deg)")
        for a in axs[:, k]:
            a.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=7, title="roll")
    axs[1, 0].legend(fontsize=7, title="speed")
    fig.suptitle("scheduled compensator: the parameters over the envelope "
                 "(dots: the optimisation points)")
    fig.tight_layout()
    return fig
