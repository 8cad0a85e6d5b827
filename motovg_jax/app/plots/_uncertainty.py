"""Uncertainty figures: Fig. 9-style root locus with 5-95 % bands over speed,
and histograms at the operating point."""

import numpy as np

from ...analysis import damping_ratio

_COLORS = {"weave": "C0", "wobble": "C3", "capsize": "C2"}


def _arr(x):
    return np.array([np.nan if v is None else v for v in x], dtype=float)


def plot_uncertainty_bands(res, title=""):
    """Left: root locus of the median real part and frequency over speed with the 5-95 %
    interval of the real part at each speed (nominal x, with K(s) o). Right: the real
    part against speed, median and shaded 5-95 % band. ``res``: the dict of
    :func:`motovg_jax.analysis.uncertainty`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = np.asarray(res["speeds_m_s"])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.6))
    for case, marker, ls in (("nominal", "x", "-"), ("controlled", "o", "--")):
        if case not in res["bands"]:
            continue
        for m, b in res["bands"][case].items():
            c = _COLORS.get(m)
            re, fr = b["real_1_s"], b["frequency_rad_s"]
            r50, r05, r95, f50 = (_arr(re["q50"]), _arr(re["q05"]), _arr(re["q95"]),
                                  _arr(fr["q50"]))
            lab = f"{m} {'nominal' if case == 'nominal' else 'with K(s)'}"
            ax.plot(r50, f50, marker, ms=4, mfc="none", color=c, label=lab + " (median)")
            ax.hlines(f50, r05, r95, color=c, alpha=0.35, lw=2)
            bx.plot(speeds, r50, ls, color=c, label=lab)
            bx.fill_between(speeds, r05, r95, color=c, alpha=0.12 if case == "nominal"
                            else 0.22)
    for a in (ax, bx):
        a.axvline(0, color="k", lw=0.6) if a is ax else a.axhline(0, color="k", lw=0.6)
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    ax.set_xlabel("Real axis (1/s)")
    ax.set_ylabel("Imaginary axis (rad/s)")
    ax.set_title(f"{res['point']['roll_deg']:.0f} deg roll, {speeds[0]:.0f} -> "
                 f"{speeds[-1]:.0f} m/s: median, 5-95 % of Re")
    bx.set_xlabel("speed (m/s)")
    bx.set_ylabel("real part (1/s)")
    bx.set_title(f"{res['n_samples']} samples, scale {res['scale']:g}: 5-95 % bands")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_uncertainty_histograms(res, title=""):
    """Histograms at the operating point of the weave and wobble real parts and damping
    ratios, nominal and (when computed) with K(s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(10, 7))
    for j, m in enumerate(("weave", "wobble")):
        for case, alpha in (("nominal", 0.5), ("controlled", 0.5)):
            if case not in res["samples"]:
                continue
            lam = np.asarray(res["samples"][case][m])
            lam = lam[np.isfinite(lam)]
            if lam.size == 0:
                continue
            lab = "nominal" if case == "nominal" else "with K(s)"
            axs[0, j].hist(lam.real, bins=30, alpha=alpha, label=lab)
            axs[1, j].hist(damping_ratio(lam), bins=30, alpha=alpha, label=lab)
        axs[0, j].axvline(0, color="k", lw=0.8)
        axs[1, j].axvline(0, color="k", lw=0.8)
        p = res["nominal"][m]["p_stable"]
        axs[0, j].set_title(f"{m}: P(stable) nominal = "
                            f"{'n/a' if p is None else f'{p:.3f}'}")
        axs[0, j].set_xlabel("real part (1/s)")
        axs[1, j].set_xlabel("damping ratio")
        for a in axs[:, j]:
            a.set_ylabel("samples")
            a.grid(alpha=0.3)
            a.legend(fontsize=7)
    pt = res["point"]
    fig.suptitle(title or f"{pt['speed_m_s']:g} m/s, {pt['roll_deg']:.0f} deg: "
                 f"{res['n_samples']} samples ({res['failed']['trim']} failed trims)")
    fig.tight_layout()
    return fig
