"""The transient protocol's table (docs/design.md "The transient protocol"), per actuator
path and family: the paper's design, the default-protocol (linear) optimum and the
transient optimum, in the 5 s forced run at 75 m/s, 15 deg (the half time of the
extrema fit, the times at the Fig. 8 block's limits, the peaks of travel, rate, force and
power) and on the 207 verification points (the linear worst-case weave damping), with the
issue's goals beside; from the ``*_summary.json`` files ``motovg optimise`` writes.

Usage: python studies/transient_table.py benchmarks/results/design/spring [...]
(each folder holds the default-protocol summaries and a ``transient/`` folder with the
transient protocol's). Prints one markdown table per folder and writes
``benchmarks/results/transient_table.json`` (``--out``).
"""

import argparse
import json
from pathlib import Path

from motovg_jax.app.io import write_json

#: the issue's goals on `spring` (docs/design.md "The transient protocol", criteria)
HALF_TIME_GOAL_S = 0.55


def _row(rec):
    f = rec["forced"]
    a = f["actuator"]
    return {"half_time_s": f["ctl_half_time_s"], "sigma_1_s": f["ctl_sigma_1_s"],
            "time_at_da_limit_s": a["time_at_da_limit_s"],
            "time_at_va_limit_s": a["time_at_va_limit_s"], "da_peak_m": a["da_peak_m"],
            "va_peak_m_s": a["va_peak_m_s"], "force_peak_N": a["force_peak_N"],
            "power_peak_W": a["power_peak_W"],
            "worst_weave_zeta_207": rec["verification"]["worst_weave_zeta"],
            "worst_weave_zeta_21": rec["opt_grid_worst_weave_zeta"],
            "max_violation_21": rec["opt_grid_max_violation"]}


def table(folder):
    """``{family: {"paper": row, "linear_optimum": row, "transient_optimum": row, ...}}``
    for the families with a transient summary in ``folder``/transient."""
    out = {}
    for p in sorted((Path(folder) / "transient").glob("*_summary.json")):
        tr = json.loads(p.read_text())
        lin = json.loads((Path(folder) / p.name).read_text())
        fam = tr["study"]
        out[fam] = {"paper": _row(lin["paper"]), "linear_optimum": _row(lin["optimised"]),
                    "transient_optimum": _row(tr["optimised"]),
                    "commits": {"linear": lin["commit"], "transient": tr["commit"]},
                    "actuator_path": tr["actuator_path"],
                    "objective": tr["transient"]["objective"],
                    "convergence": tr["convergence"],
                    "transient_runs": {"paper": tr["transient"]["paper"],
                                       "start": tr["transient"]["starts"].get("start"),
                                       "optimised": tr["transient"]["optimised"]}}
    return out


def markdown(folder, t):
    cols = ("paper", "linear_optimum", "transient_optimum")
    rows = [("half time (s)", "half_time_s", "{:.3f}"),
            ("time at the d limit (s)", "time_at_da_limit_s", "{:.3f}"),
            ("time at the da_dot limit (s)", "time_at_va_limit_s", "{:.3f}"),
            ("d peak (mm)", "da_peak_m", "{:.2f}", 1e3),
            ("da_dot peak (m/s)", "va_peak_m_s", "{:.3f}"),
            ("force peak (N)", "force_peak_N", "{:.1f}"),
            ("power peak (W)", "power_peak_W", "{:.1f}"),
            ("worst weave zeta, 207 points", "worst_weave_zeta_207", "{:.4f}"),
            ("worst weave zeta, 21 points", "worst_weave_zeta_21", "{:.4f}")]
    lines = []
    for fam, d in t.items():
        lines += [f"\n{folder} ({d['actuator_path']}), {fam}: transient run "
                  f"{d['convergence']['stop_reason']} after {d['convergence']['steps']} "
                  f"regions (commit {d['commits']['transient'][:7]})",
                  "| | paper | linear optimum | transient optimum |", "|---|---|---|---|"]
        for lab, k, f, *sc in rows:
            s = sc[0] if sc else 1.0
            lines.append(f"| {lab} | " + " | ".join(f.format(d[c][k] * s) for c in cols)
                         + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/transient_table.json"))
    args = ap.parse_args(argv)
    res = {}
    for f in args.folders:
        t = table(f)
        print(markdown(f, t))
        res[str(f)] = t
    write_json(args.out, {"goals": {"half_time_s_max": HALF_TIME_GOAL_S}, "tables": res},
               indent=1)


if __name__ == "__main__":
    main()
