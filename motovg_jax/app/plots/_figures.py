import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _mark(ax, x, y, label):
    ax.plot([x], [y], "k+", markersize=12, markeredgewidth=2, label=label)


def _finish_spring_panels(fig, a1, a2, xlabel, title):
    a1.set_ylabel("Spring unit length l (m)")
    a2.set_ylabel("Leverage ratio dl/dθ (m/rad)")
    a2.set_xlabel(xlabel)
    a1.set_title(title)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_spring_vs_theta(data):
    """Fig. 3: spring unit length and leverage ratio against swing-arm angle, per da."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    th = np.asarray(data["theta_rad"])
    for i, d in enumerate(data["da_m"]):
        a1.plot(th, data["l_m"][i], label=f"da = {1000 * d:.0f} mm")
        a2.plot(th, data["dl_dtheta_m_per_rad"][i])
    m = data["mark"]
    _mark(a1, m["theta_rad"], m["l_m"], "theta = 0.0794 rad, da = 15 mm")
    _mark(a2, m["theta_rad"], m["dl_dtheta_m_per_rad"], None)
    a1.legend(fontsize=8)
    return _finish_spring_panels(fig, a1, a2, "Swinging arm angle θ (rad)",
                                 "Fig. 3 (motovg_jax): eqs (1)-(3)")


def plot_spring_vs_da(data):
    """Fig. 4: spring unit length and leverage ratio against actuator displacement."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    da = np.asarray(data["da_m"])
    a1.plot(da, data["l_m"])
    a2.plot(da, data["dl_dtheta_m_per_rad"])
    ref = data.get("paper_reading")
    if ref:
        a1.plot(ref["da_m"], ref["l_m"], "o", mfc="none", label="paper Fig. 4 (read)")
        a2.plot(ref["da_m"], ref["dl_dtheta_m_per_rad"], "o", mfc="none")
        a1.legend(fontsize=8)
    return _finish_spring_panels(fig, a1, a2, "Actuator displacement da (m)",
                                 f"Fig. 4 (motovg_jax): θ = {data['theta_rad']:.4f} rad")


def plot_actuator_force(data):
    """Fig. 5: static actuation force against swing-arm angle, per da."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    th = np.asarray(data["theta_rad"])
    for i, d in enumerate(data["da_m"]):
        ax.plot(th, data["actuator_force_N"][i], label=f"{1000 * d:+.0f} mm")
    m = data["mark"]
    _mark(ax, m["theta_rad"], m["actuator_force_N"], "θ = 0.0794 rad, da = 15 mm")
    ax.set_xlabel("Swinging arm angle θ (rad)")
    ax.set_ylabel("Actuation force Fa (N)")
    ax.set_title(
        f"Fig. 5 (motovg_jax): free length {data['free_length_m']:.4f} m (provisional)"
    )
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_bode(data):
    """Fig. 7: magnitude (dB) and phase (deg) of a frequency response."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 5.5), sharex=True)
    w = np.asarray(data["omega_rad_s"])
    a1.semilogx(w, data["magnitude_db"])
    a2.semilogx(w, data["phase_deg"])
    if "mark" in data:
        m = data["mark"]
        a1.semilogx([m["omega_rad_s"]], [m["magnitude_db"]], "k+", markersize=12)
        a2.semilogx([m["omega_rad_s"]], [m["phase_deg"]], "k+", markersize=12)
    a1.set_ylabel("Magnitude (dB)")
    a2.set_ylabel("Phase (deg)")
    a2.set_xlabel("Frequency (rad/s)")
    a1.set_title(data.get("title", "Frequency response"))
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig
