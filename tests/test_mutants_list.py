"""The mutation script's snippets still match the code they break.

Each mutant of benchmarks/mutants.py names an exact snippet that must occur exactly once in
its file; a refactor that moves or copies the code must move or split its mutants. The
script checks that before it lists them (exit 2 otherwise); this runs that check, which
imports nothing of the package and compiles nothing.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_mutant_snippet_matches_exactly_once():
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "mutants.py"), "--list"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    # rows: id, area (may hold spaces), file; each followed by an indented line
    rows = [line for line in r.stdout.splitlines() if line and not line[0].isspace()]
    assert len(rows) >= 40, len(rows)
    areas = {row.split(None, 1)[1].rsplit(None, 1)[0].strip() for row in rows}
    assert {"tyre", "inertia", "kinematics", "linkage", "rear unit", "compensator",
            "dissipation", "criteria"} <= areas, areas
