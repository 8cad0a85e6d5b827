"""The CI script: it runs the README's test command and stops at the first step that fails.

The script's control flow is exercised in a scratch folder with a stand-in ``python3`` on
PATH, whose virtual environment's ``pip`` and ``python`` only record that they ran (and
``pip`` fails when asked to): no install happens and no test runs.
"""

import os
import re
import shutil
import stat
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _readme_test_command():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", text, flags=re.S)
    cmds = [b.strip() for b in blocks if 'pip install -q -e ".[test]"' in b]
    assert len(cmds) >= 1, "README has no quick-start test command"
    return cmds[0]


def test_ci_runs_the_readme_test_command_in_a_subshell():
    cmd = _readme_test_command()
    script = (ROOT / ".ci" / "run").read_text()
    assert f"({cmd})" in script


def test_constraints_pin_every_runtime_dependency():
    import tomllib

    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    names = {re.split(r"[<>=!~ ;\[]", d, maxsplit=1)[0].lower().replace("_", "-") for d in deps}
    pinned = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            n, v = line.split("==")
            pinned[n.lower().replace("_", "-")] = v
    assert names <= set(pinned), sorted(names - set(pinned))


def _fake_python(tmp, pip_rc):
    bin_ = tmp / "fakebin"
    bin_.mkdir()
    log = tmp / "log"
    (bin_ / "python3").write_text(
        "#!/usr/bin/env bash\n"
        f'echo "python3 $*" >> "{log}"\n'
        'mkdir -p .venv/bin\n'
        f'printf \'#!/usr/bin/env bash\\necho "pip $*" >> "{log}"\\nexit {pip_rc}\\n\' '
        "> .venv/bin/pip\n"
        f'printf \'#!/usr/bin/env bash\\necho "python $*" >> "{log}"\\n\' > .venv/bin/python\n'
        "chmod +x .venv/bin/pip .venv/bin/python\n")
    (bin_ / "python3").chmod((bin_ / "python3").stat().st_mode | stat.S_IEXEC)
    return bin_, log


@pytest.mark.parametrize("pip_rc", [0, 1])
def test_ci_stops_when_the_install_fails(tmp_path, pip_rc):
    repo = tmp_path / "repo"
    (repo / ".ci").mkdir(parents=True)
    shutil.copy(ROOT / ".ci" / "run", repo / ".ci" / "run")
    bin_, log = _fake_python(tmp_path, pip_rc)
    env = dict(os.environ, PATH=f"{bin_}:{os.environ['PATH']}")
    r = subprocess.run(["bash", str(repo / ".ci" / "run")], env=env,
                       capture_output=True, text=True, timeout=60)
    ran = log.read_text().splitlines()
    pytest_runs = [x for x in ran if x.startswith("python -m pytest")]
    if pip_rc:
        assert r.returncode != 0
        assert pytest_runs == []  # neither tier ran
    else:
        assert r.returncode == 0, r.stderr
        assert pytest_runs == ["python -m pytest", 'python -m pytest -m full and not slow']
    assert any(x.startswith("pip install") for x in ran)
