import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

_LABEL = {"real_1_s": "Re λ (1/s)", "frequency_rad_s": "frequency |Im λ| (rad/s)",
          "damping_ratio": "damping ratio ζ"}


def plot_tornado(rows, mode, quantity, value, title=None):
    """Tornado chart of a ranked sensitivity table (:func:`analysis.rank_sensitivities`):
    one bar per parameter from ``value - |effect|`` to ``value + |effect|`` (the
    first-order change for a one-sigma change of the parameter), signed by the direction
    of the change for +1 sigma. Largest effect on top."""
    rows = list(rows)[::-1]
    n = len(rows)
    fig, ax = plt.subplots(figsize=(8, 0.32 * n + 1.4))
    eff = np.array([r["effect"] for r in rows])
    y = np.arange(n)
    ax.barh(y, eff, left=value, color=np.where(eff > 0, "tab:red", "tab:blue"), alpha=0.8,
            label="+1 σ")
    ax.barh(y, -eff, left=value, color="lightgrey", alpha=0.8, label="−1 σ")
    ax.axvline(value, color="k", lw=0.8)
    ax.set_yticks(y, [f"{r['key']} ({r['kind']}, ±{100 * r['sigma'] / abs(r['value']):.0f} %)"
                      if r["value"] else r["key"] for r in rows], fontsize=8)
    ax.set_xlabel(f"{mode}: {_LABEL[quantity]}, first order")
    ax.set_title(title or f"{mode} sensitivity, one sigma per parameter")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return fig
