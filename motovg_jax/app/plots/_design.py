"""Design-optimisation figures (docs/design.md)."""

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_design_convergence(hist, title=""):
    """Loss, worst-case weave damping and the largest normalised constraint violation per
    iteration (``hist``: the history list of :func:`motovg_jax.design.optimise`)."""
    plt = _plt()
    it = [h["iteration"] for h in hist]
    fig, axs = plt.subplots(3, 1, figsize=(6.5, 7), sharex=True)
    axs[0].plot(it, [h["loss"] for h in hist])
    axs[0].set_ylabel("penalised loss")
    axs[1].plot(it, [h["worst_weave_zeta"] for h in hist], label="worst (true min)")
    axs[1].plot(it, [h["soft_worst_weave_zeta"] for h in hist], "--", label="soft-min")
    axs[1].set_ylabel("weave damping ratio")
    axs[1].legend(fontsize=8)
    for g in hist[0]["violations"]:
        axs[2].plot(it, [h["violations"][g] for h in hist], label=g)
    axs[2].axhline(0, color="k", lw=0.6)
    axs[2].set_ylabel("violation (normalised, <= 0 ok)")
    axs[2].set_xlabel("iteration")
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


def plot_design_forced(ctl_paper, ctl_opt, unc=None, t_force_end_s=None):
    """Fig. 12/13-style forced responses: roll, steer, yaw rate and da for the paper's and
    the optimised compensator (and the uncontrolled machine, dotted)."""
    plt = _plt()
    from ._loci import FORCED_ROWS, time_panels

    fig, axs = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
    u = None if unc is None else {k: v for k, v in unc.items() if k != "da_m"}
    time_panels(axs, FORCED_ROWS, [(u, ":", "uncontrolled", {"color": "0.5"}),
                                   (ctl_paper, "--", "paper design", {}),
                                   (ctl_opt, "-", "optimised", {})], t_force_end_s)
    fig.suptitle("road-forced response at 75 m/s, 15 deg: paper vs optimised design")
    fig.tight_layout()
    return fig


def plot_landscape(land, da0_line=None):
    """Heat map of the worst-case weave damping over kc x omega (``kc_omega_landscape``),
    ambiguous selections hatched, the paper's design marked; and the da0 line."""
    plt = _plt()
    n = 2 if da0_line is not None else 1
    fig, axs = plt.subplots(1, n, figsize=(6 * n, 4.8), squeeze=False)
    ax = axs[0, 0]
    kc, om, w = land["kc_m_rad"], land["omega_rad_s"], land["worst"]
    pc = ax.pcolormesh(om, kc, w, shading="nearest", cmap="viridis")
    fig.colorbar(pc, ax=ax, label="worst-case weave damping ratio")
    amb = np.asarray(land["ambiguity"]) > 0.5
    if amb.any():
        ax.contourf(om, kc, amb.astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["///"])
    ax.plot([10.0], [-5.0], "r*", ms=12, label="paper (kc -5, omega 10)")
    ax.set_xscale("log")
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    ax.set_xticks([2, 5, 10, 20, 40])
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("kc (m/rad)")
    ax.set_title("zeta = 0.5, da0 = 15 mm (hatched: weave selection ambiguous)")
    ax.legend(fontsize=8)
    if da0_line is not None:
        ax2 = axs[0, 1]
        ax2.plot(np.asarray(da0_line["da0_m"]) * 1e3, da0_line["worst"], "o-")
        ax2.set_xlabel("da0 (mm)")
        ax2.set_ylabel("worst-case weave damping ratio")
        ax2.set_title("paper compensator, da0 varied")
        ax2.grid(alpha=0.3)
    fig.tight_layout()
    return fig
