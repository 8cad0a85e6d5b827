"""The Pareto fronts of docs/design.md ("The full-state reference and the Pareto fronts")
on one actuator path: K(s) and the blended family at the demand ratios
``app.studies.FRONT_RATIOS``, each point verified on the 207-point grid, and the
full-state (LQR) reference at the same budgets; writes front.json and pareto.png
(``--studies scheduled --extend``: the scheduled family added to an existing front.json;
``--studies none --extend``: the reference alone recomputed, e.g. after a change of its
definition, ``--d-only-reference`` the d-budget-only one).

Usage: python studies/design_front.py --actuator-path spring --out benchmarks/results/design/spring
"""

import argparse
import time

import motovg_jax as mv
from motovg_jax.app import run_front

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--actuator-path", choices=("spring", "unit"), default="spring")
    ap.add_argument("--out", default="results/design")
    ap.add_argument("--studies", default="compensator,blended",
                    help="families, comma-separated: compensator, blended, scheduled "
                         "(none: the reference alone, with --extend)")
    ap.add_argument("--extend", action="store_true",
                    help="add the families to the front.json already in --out (its "
                         "reference and other families kept)")
    ap.add_argument("--compensator-mode", choices=mv.design.COMPENSATOR_MODES,
                    default="dominant",
                    help="the compensator-mode constraint's mode (docs/design.md \"The "
                         "compensator mode\"): the one its states dominate, or the followed "
                         "reference")
    ap.add_argument("--d-only-reference", action="store_true",
                    help="the reference held to the d budget alone (not the rate, force "
                         "and power budgets)")
    a = ap.parse_args()
    mv.enable_compilation_cache()
    t0 = time.perf_counter()
    studies = () if a.studies == "none" else tuple(a.studies.split(","))
    r = run_front(a.out, studies=studies, actuator_path=a.actuator_path, extend=a.extend,
                  compensator_mode=a.compensator_mode,
                  reference_demand="travel" if a.d_only_reference else "all")
    for study, rows in ((k, v) for k, v in r["families"].items() if k in studies or not studies):
        for row, ref in zip(rows, r["reference"]["front"], strict=True):
            print(f"{study:11s} ratio {row['ratio']:5.3f} ({1e3 * row['budget_da_amp_m']:5.1f} mm):"
                  f" worst {row['opt_grid_worst_weave_zeta']:.4f} (verified "
                  f"{row['verification']['worst_weave_zeta']:.4f}), reference "
                  f"{ref['worst_weave_zeta']:.4f}, fraction {row['fraction_of_reference']}")
    print(f"total {time.perf_counter() - t0:.0f} s")
