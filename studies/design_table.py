"""The comparison table of the design studies, per actuator path: no control, the paper's
design and each optimum, from the ``*_summary.json`` files that ``motovg optimise`` writes.

Usage: python studies/design_table.py results/design_spring results/design_unit [...]
Prints one markdown table per directory (every ``*_summary.json`` in it is a column).
"""

import argparse
import json
from pathlib import Path


def _fmt(v, f="{:.4f}"):
    return "–" if v is None else f.format(v)


def table(folder):
    """Markdown table of the summaries in ``folder``: rows are the quantities of
    docs/design.md's result tables, columns no control, the paper's design, each optimum."""
    sums = [json.loads(p.read_text()) for p in sorted(Path(folder).glob("*_summary.json"))]
    if not sums:
        raise SystemExit(f"no *_summary.json in {folder}")
    sums.sort(key=lambda s: ("compensator", "blended", "geometry", "robust").index(s["study"]))
    s0 = next(s for s in sums if "paper" in s)
    ver_p, fp = s0["paper"]["verification"], s0["paper"].get("forced", {})
    cols = [("no control", {
        "worst": ver_p["worst_weave_zeta_uncontrolled"],
        "mean": ver_p.get("mean_weave_zeta_uncontrolled"), "wobble": 0.0,
        # da is held at the paper's offset
        "da": None, "va": 0.0, "force": None, "half": fp.get("unc_half_time_s"),
        "at_limit": 0.0, "conv": "–"})]

    def col(v, conv):
        f = v.get("forced", {})
        a = f.get("actuator", {})
        ver = v["verification"]
        return {"worst": ver["worst_weave_zeta"], "mean": ver["mean_weave_zeta"],
                "wobble": ver["wobble_margin_min"], "da": a.get("da_peak_m"),
                "va": a.get("va_peak_m_s"), "force": a.get("force_peak_N"),
                "half": f.get("ctl_half_time_s"), "at_limit": a.get("time_at_da_limit_s"),
                "conv": conv}

    cols.append(("paper", col(s0["paper"], "–")))
    for s in sums:
        c = s.get("convergence")
        conv = "–" if c is None else (f"{'met' if c['converged'] else 'not met'} "
                                      f"({c['stop_reason']}, {c['steps']} steps)")
        tag = "robust" if s["study"] == "robust" else s.get("best_start", "start")
        cols.append((f"{s['study']} optimum ({tag})", col(s["optimised"], conv)))
    rows = [("worst weave ζ, 207 points", "worst", "{:.4f}"),
            ("mean weave ζ", "mean", "{:.4f}"),
            ("least wobble margin (ζ − uncontrolled)", "wobble", "{:+.4f}"),
            ("forced run: da peak (mm)", "da", None),
            ("forced run: va peak (m/s)", "va", "{:.3f}"),
            ("forced run: force peak (N)", "force", "{:.1f}"),
            ("forced run: time at the da limit (s)", "at_limit", "{:.2f}"),
            ("forced run: yaw-rate half time (s)", "half", "{:.3f}"),
            ("stationarity test", "conv", "{}")]
    held = next((s["held_out"] for s in sums if s["study"] == "robust"), None)
    out = [f"actuator path `{s0['actuator_path']}` ({folder})", "",
           "| quantity | " + " | ".join(n for n, _ in cols) + " |",
           "|---|" + "---|" * len(cols)]
    for label, key, f in rows:
        vals = []
        for _, c in cols:
            v = c[key]
            vals.append(_fmt(None if v is None else v * 1e3, "{:.2f}") if key == "da"
                        else (v if isinstance(v, str) else _fmt(v, f)))
        out.append(f"| {label} | " + " | ".join(vals) + " |")
    if held is not None:
        out += ["", "held-out parameter sets (robust study):", "",
                "| design | P(better than no control) | P(stable) | worst ζ 10 / 50 / 90 % "
                "| mean | sets |", "|---|---|---|---|---|---|"]
        for name, h in held.items():
            q = " / ".join(f"{v:.4f}" for v in h["quantiles"].values())
            out.append(f"| {name} | {h['p_better_than_no_control']:.2f} | "
                       f"{h['p_stable']:.2f} | {q} | {h['mean']:.4f} | {h['n']} |")
    return "\n".join(out)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+")
    for d in ap.parse_args().folders:
        print(table(d) + "\n")
