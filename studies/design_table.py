"""The comparison table of the design studies, per actuator path: no control, the paper's
design and each optimum, from the ``*_summary.json`` files that ``motovg optimise`` writes
(and, where the folder has one, the ``front.json`` of studies/design_front.py: each
design's fraction of the full-state reference's gain at the paper design's demand).

Usage: python studies/design_table.py results/design_spring results/design_unit [...]
Prints one markdown table per directory (every ``*_summary.json`` in it is a column).
"""

import argparse
import json
from pathlib import Path


def _short(commit):
    """A results file's commit as 7 hex digits, with its "+dirty" marker if it has one."""
    if not commit:
        return "–"
    sha, _, rest = commit.partition("+")
    return sha[:7] + ("+" + rest if rest else "")


def _fmt(v, f="{:.4f}"):
    return "–" if v is None else f.format(v)


def table(folder):
    """Markdown table of the summaries in ``folder``: rows are the quantities of
    docs/design.md's result tables, columns no control, the paper's design, each optimum."""
    sums = [json.loads(p.read_text()) for p in sorted(Path(folder).glob("*_summary.json"))]
    if not sums:
        raise SystemExit(f"no *_summary.json in {folder}")
    sums.sort(key=lambda s: ("compensator", "blended", "scheduled", "geometry",
                             "robust").index(s["study"]))
    s0 = next(s for s in sums if "paper" in s)
    ver_p, fp = s0["paper"]["verification"], s0["paper"].get("forced", {})
    fr = Path(folder) / "front.json"
    front = json.loads(fr.read_text()) if fr.exists() else None
    cm = Path(folder) / "compensator_modes.json"
    modes = json.loads(cm.read_text())["designs"] if cm.exists() else {}

    def dominant(name):
        d = modes.get(name)
        if d is None or "dominant_zeta_min" not in d:
            return None
        return f"{d['dominant_zeta_min']:.3f} ({d['dominant_share_min']:.2f})"
    z_ref = z0 = None
    if front is not None and "reference" in front:
        z0 = front["no_control_opt_grid_worst_weave_zeta"]
        k = front["ratios"].index(1.0) if 1.0 in front["ratios"] else None
        z_ref = None if k is None else front["reference"]["front"][k]["worst_weave_zeta"]

    def fraction(z21):
        return None if z_ref is None or z21 is None else (z21 - z0) / (z_ref - z0)

    cols = [("no control", {
        "worst": ver_p["worst_weave_zeta_uncontrolled"],
        "mean": ver_p.get("mean_weave_zeta_uncontrolled"), "wobble": 0.0, "comp": None,
        # da is held at the paper's offset
        "da": None, "va": 0.0, "force": None, "half": fp.get("unc_half_time_s"),
        "at_limit": 0.0, "at_va": 0.0, "demand": 0.0, "frac": 0.0 if z_ref else None,
        "conv": "–", "commit": "–", "dominant": None})]

    def col(v, conv, commit="–", name=None):
        f = v.get("forced", {})
        a = f.get("actuator", {})
        ver = v["verification"]
        dem = v.get("proxies_max", {}).get("da_amp_m")
        return {"worst": ver["worst_weave_zeta"], "mean": ver["mean_weave_zeta"],
                "comp": ver.get("compensator_modes_zeta_min"),
                "wobble": ver["wobble_margin_min"], "da": a.get("da_peak_m"),
                "va": a.get("va_peak_m_s"), "force": a.get("force_peak_N"),
                "half": f.get("ctl_half_time_s"), "at_limit": a.get("time_at_da_limit_s"),
                "at_va": a.get("time_at_va_limit_s"),
                "demand": None if dem is None else 1e3 * dem,
                "frac": fraction(v.get("opt_grid_worst_weave_zeta")), "conv": conv,
                "commit": commit, "dominant": dominant(name)}

    cols.append(("paper", col(s0["paper"], "–", name="paper")))
    for s in sums:
        c = s.get("convergence")
        conv = "–" if c is None else (f"{'met' if c['converged'] else 'not met'} "
                                      f"({c['stop_reason']}, {c['steps']} steps)")
        tag = "robust" if s["study"] == "robust" else s.get("best_start", "start")
        cols.append((f"{s['study']} optimum ({tag})",
                     col(s["optimised"], conv, _short(s.get("commit")), s["study"])))
    rows = [("worst weave ζ, 207 points", "worst", "{:.4f}"),
            ("mean weave ζ", "mean", "{:.4f}"),
            ("least wobble margin (ζ − uncontrolled)", "wobble", "{:+.4f}"),
            ("least ζ of the compensator's modes (share > 0.5), 207 points", "comp",
             "{:.3f}"),
            ("least ζ of the mode the compensator's states dominate (its least share), "
             "21 points (compensator_modes.json)", "dominant", "{}"),
            ("linear demand: largest d amplitude over the 21 points (mm)", "demand",
             "{:.1f}"),
            ("fraction of the full-state reference's gain (21 points, paper's demand)",
             "frac", "{:.0%}"),
            ("forced run: da peak (mm)", "da", None),
            ("forced run: va peak (m/s)", "va", "{:.3f}"),
            ("forced run: force peak (N)", "force", "{:.1f}"),
            ("forced run: time at the da limit (s)", "at_limit", "{:.2f}"),
            ("forced run: time at the va limit (s)", "at_va", "{:.2f}"),
            ("forced run: yaw-rate half time (s)", "half", "{:.3f}"),
            ("stop", "conv", "{}"),
            ("commit of the run", "commit", "{}")]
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
    if front is not None:
        out += ["", front_table(front)]
    return "\n".join(out)


def front_table(front):
    """Markdown table of a ``front.json``: per demand budget, each family's worst case on
    the optimisation grid (and verified), its fraction of the full-state reference's gain
    over no control, and the reference."""
    fams = list(front["families"])
    ref = front.get("reference", {}).get("front")
    head = ["budget: d amplitude (ratio)"]
    for f in fams:
        head += [f"{f}: worst ζ 21 / 207 points", f"{f}: fraction"]
    head += ["reference (LQR, 21 points)"] if ref else []
    fc = front.get("family_commits")
    commits = (", ".join(f"{f} {_short(c)}" for f, c in fc.items()) if fc else
               _short(front.get("commit")))
    rf = front.get("reference", {})
    if ref:
        commits += (f"; reference {_short(front.get('reference_commit', front.get('commit')))}"
                    f", held to {', '.join(rf.get('budgeted', ['da_amp_m']))}, da0 "
                    + (", ".join(f"{1e3 * d:g}" for d in rf["da0_m"]) + " mm (best per point)"
                       if isinstance(rf.get("da0_m"), list) else f"{1e3 * rf['da0_m']:g} mm"))
    out = [f"Pareto fronts (commit {commits}; no control "
           f"{front['no_control_opt_grid_worst_weave_zeta']:.4f} on the 21 points)", "",
           "| " + " | ".join(head) + " |", "|---|" + "---|" * (len(head) - 1)]
    for k, r in enumerate(front["ratios"]):
        row0 = front["families"][fams[0]][k]
        cells = [f"{1e3 * row0['budget_da_amp_m']:.1f} mm ({r:g})"]
        for f in fams:
            row = front["families"][f][k]
            fr = row.get("fraction_of_reference")
            cells += [f"{row['opt_grid_worst_weave_zeta']:.4f} / "
                      f"{row['verification']['worst_weave_zeta']:.4f}"
                      + ("" if row["feasible"] else " (infeasible)"),
                      "–" if fr is None else f"{fr:.0%}"]
        if ref:
            w = ref[k]["worst_at"]
            cells.append(f"{ref[k]['worst_weave_zeta']:.4f} ({w['roll_deg']:g}°, "
                         f"{w['speed_m_s']:g} m/s)")
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+")
    for d in ap.parse_args().folders:
        print(table(d) + "\n")
