"""Root-locus and Nyquist figures (Figs 6, 9-11)."""

import numpy as np


def plot_root_loci(loci, names=("weave", "wobble"), title=""):
    """Root loci: nominal (x) and controlled (o) of the named modes, one panel per roll."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rolls = loci["rolls_rad"]
    fig, axs = plt.subplots(1, len(rolls), figsize=(5.2 * len(rolls), 4.6), squeeze=False)
    colors = {"weave": "C0", "wobble": "C3", "capsize": "C2", "rider lean": "C4"}
    for ax, r, tn, tc in zip(axs[0], rolls, loci["nominal"], loci["controlled"], strict=True):
        for nm in names:
            c = colors.get(nm, None)
            if nm in tn:
                ax.plot(tn[nm].real, np.abs(tn[nm].imag), "x", ms=4, color=c,
                        label=f"{nm} nominal")
            if nm in tc:
                ax.plot(tc[nm].real, np.abs(tc[nm].imag), "o", ms=4, mfc="none", color=c,
                        label=f"{nm} with K(s)")
        ax.axvline(0, color="k", lw=0.6)
        ax.set_xlim(-16, 8)
        ax.set_ylim(0, 65)
        ax.set_xlabel("Real axis (1/s)")
        ax.set_ylabel("Imaginary axis (rad/s)")
        ax.set_title(f"{np.rad2deg(r):.0f} deg roll, "
                     f"{loci['speeds_m_s'][0]:.0f} -> {loci['speeds_m_s'][-1]:.0f} m/s")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10 if len(rolls) > 1 else 9)
    fig.tight_layout()
    return fig


def plot_nyquist(ny, title=""):
    """Fig. 6: G(jw) da -> yaw rate with the weave frequency marked, and the loop K G with
    the critical point +1 (positive feedback). ``ny``: :func:`analysis.nyquist_data`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g, lg, gw = ny["G"], ny["KG"], ny["G_at_weave"]
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.8))
    axs[0].plot(g.real, g.imag, label="G(jω) da -> yaw rate, "
                f"{ny['omega_rad_s'][0]:.0f}-{ny['omega_rad_s'][-1]:.0f} rad/s")
    axs[0].plot([gw.real], [gw.imag], "k+", ms=14, mew=2,
                label=f"weave {abs(ny['weave'].imag):.2f} rad/s")
    axs[0].plot([-1, 2, 2, -1, -1], [-1, -1, 1, 1, -1], "k:", lw=1,
                label="Fig. 6's axes (paper)")
    axs[0].set_title(title or "Fig. 6: G(jω)", fontsize=9)
    axs[1].plot(lg.real, lg.imag, color="C1", label="K(jω)G(jω)")
    axs[1].plot([1], [0], "r*", ms=10, label="+1 (positive feedback)")
    axs[1].set_title("loop K(jω)G(jω) (paper compensator)")
    for ax in axs:
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("Real axis")
        ax.set_ylabel("Imaginary axis")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


FORCED_ROWS = (("roll", "roll (deg)", 180.0 / np.pi), ("steer", "steer (deg)", 180.0 / np.pi),
               ("yaw_rate", "yaw rate (deg/s)", 180.0 / np.pi), ("da_m", "da (mm)", 1e3))


def time_panels(axs, rows, runs, t_force_end_s=None):
    """One time-history panel per ``(key, label, scale)`` row; ``runs``: (run dict, line
    style, label, plot kwargs); a run without the key is skipped in that panel."""
    for ax, (k, lab, sc) in zip(axs, rows, strict=True):
        for run, style, name, kw in runs:
            if run is not None and k in run:
                ax.plot(run["t_s"], np.asarray(run[k]) * sc, style, label=name, **kw)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        if t_force_end_s is not None:
            ax.axvline(t_force_end_s, color="k", lw=0.5)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("t (s)")


def plot_forced(unc, ctl, t_force_end_s=None):
    """Figs 12 and 13: roll, steer, yaw rate (dashed uncontrolled, solid controlled), and
    da with va x 40 (controlled). ``unc``/``ctl``: :func:`analysis.forced_simulation` runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig12, axs = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    time_panels(axs, FORCED_ROWS[:3], [(unc, "--", "uncontrolled", {}),
                                       (ctl, "-", "controlled", {})], t_force_end_s)
    fig12.suptitle("Fig. 12 (motovg_jax): road-forced response")
    fig12.tight_layout()
    fig13, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(ctl["t_s"], np.asarray(ctl["da_m"]), label="da (m)")
    ax.plot(ctl["t_s"], np.asarray(ctl["va_m_s"]) / 40.0, label="va / 40 (m/s)")
    ax.set_xlabel("t (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Fig. 13 (motovg_jax): actuator displacement and velocity")
    fig13.tight_layout()
    return fig12, fig13
