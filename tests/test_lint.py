import subprocess
import sys
from pathlib import Path

import ruff  # noqa: F401  (the `test` extra: a missing linter fails here, it does not skip)


def test_ruff_clean():
    root = Path(__file__).parent.parent
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "--quiet", str(root)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


ROOT = Path(__file__).parent.parent
PACKAGE = ROOT / "motovg_jax"

import re  # noqa: E402

#: history in code: issue numbers, sessions, dated notes
HISTORY = re.compile(r"\bissues? #?\d|\bsession[- ]\d|\bin session\b|\b20\d\d-\d\d-\d\d\b",
                     re.IGNORECASE)
#: a cited document: a path ending in .md/.txt (outputs the CLI writes are not citations)
CITED = re.compile(r"(?:docs|benchmarks|studies|tests)/[A-Za-z0-9_./-]+\.(?:md|txt|py|toml)")


def _py_files(*dirs):
    for d in dirs:
        yield from sorted((ROOT / d).rglob("*.py"))


def test_no_history_in_the_package():
    """Comments and docstrings carry no issue numbers, session notes or dates (docs/ and
    the commit messages hold the history)."""
    hits = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}"
            for p in _py_files("motovg_jax")
            for i, line in enumerate(p.read_text().splitlines(), 1) if HISTORY.search(line)]
    assert not hits, "\n".join(hits)


def test_every_cited_document_exists():
    """Every docs/..., benchmarks/..., studies/... or tests/... path that the package, the
    studies and the benchmarks cite is a file of the repository."""
    missing = []
    for p in _py_files("motovg_jax", "studies", "benchmarks"):
        for i, line in enumerate(p.read_text().splitlines(), 1):
            for m in CITED.findall(line):
                if not (ROOT / m.rstrip(".")).exists():
                    missing.append(f"{p.relative_to(ROOT)}:{i}: {m}")
    assert not missing, "\n".join(missing)


#: a private name of the package: a module or attribute starting with "_"
PRIVATE = re.compile(r"motovg_jax(?:\.[A-Za-z0-9_]+)*\._[A-Za-z]|from motovg_jax(?:\.\w+)* "
                     r"import [^\n]*\b_[a-z]|\b(?:mv|an|D|A|plots)\._[a-z]")


def test_studies_benchmarks_notebooks_use_public_names_only():
    """Notebooks, studies and benchmarks use the public API (docs/api.md): no module or
    name starting with an underscore."""
    hits = []
    for p in _py_files("studies", "benchmarks", "notebooks/_build"):
        for i, line in enumerate(p.read_text().splitlines(), 1):
            if PRIVATE.search(line) and "noqa: private" not in line:
                hits.append(f"{p.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_the_library_neither_plots_nor_writes_files():
    """Only motovg_jax/app (and ``python -m motovg_jax``, its entry point) imports
    matplotlib, the figures or the file writers."""
    bad = re.compile(r"matplotlib|from \.+app\b|from \.+app\.|motovg_jax\.app|\.plots\b")
    hits = []
    for p in _py_files("motovg_jax"):
        rel = p.relative_to(PACKAGE)
        if rel.parts[0] in ("app", "__main__.py"):  # the application and its entry point
            continue
        for i, line in enumerate(p.read_text().splitlines(), 1):
            code = line.split("#")[0].strip()
            if code.startswith(("import ", "from ")) and bad.search(code):
                hits.append(f"{p.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_api_doc_names_exist():
    """Every ``mv.<name>`` docs/api.md uses is a public name of the package."""
    import motovg_jax as mv

    text = (ROOT / "docs" / "api.md").read_text()
    missing = []
    for path in sorted(set(re.findall(r"\bmv\.([A-Za-z_][\w.]*)", text))):
        obj = mv
        for part in path.rstrip(".").split("."):
            if not hasattr(obj, part):
                missing.append(path)
                break
            obj = getattr(obj, part)
    assert not missing, missing
