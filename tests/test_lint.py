import subprocess
import sys
from pathlib import Path

import ruff  # noqa: F401  (the `test` extra: a missing linter fails here, it does not skip)


def test_ruff_clean():
    root = Path(__file__).parent.parent
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "--quiet", str(root)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
