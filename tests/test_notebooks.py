from pathlib import Path

import pytest
from helpers import heavy_compile_slot

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


@pytest.fixture(scope="module")
def kernel_name(tmp_path_factory):
    """A kernelspec that runs *this* interpreter, so the notebook sees the package under
    test (not whatever 'python3' kernel some other environment registered)."""
    import json
    import os
    import sys

    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / "motovg-test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "motovg-test", "language": "python"}))
    old = os.environ.get("JUPYTER_PATH")
    os.environ["JUPYTER_PATH"] = str(root) + (os.pathsep + old if old else "")
    yield "motovg-test"
    if old is None:
        os.environ.pop("JUPYTER_PATH", None)
    else:
        os.environ["JUPYTER_PATH"] = old


# notebook 03 compiles the design program (2.4 min, 7.4 GB): its kernel runs under the
# machine-wide compile lock (see tests/test_design.py)
HEAVY = ("03_",)


# notebooks 02 (grids, loci) and 03 (design programs) compile for minutes: the full tier
FULL = ("02_", "03_")


@pytest.mark.timeout(4200)  # notebook 03 may wait ~30 min for the compile lock
@pytest.mark.parametrize("path", [
    pytest.param(p, marks=pytest.mark.full) if p.name.startswith(FULL) else p
    for p in NOTEBOOKS], ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes(path, kernel_name):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name=kernel_name,
                                     resources={"metadata": {"path": str(path.parent)}})
    if path.name.startswith(HEAVY):
        with heavy_compile_slot():
            client.execute()
    else:
        client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors


def test_there_is_a_notebook():
    assert any(p.name.startswith("01_") for p in NOTEBOOKS)
