"""The tower5 FE-updating notebook runs headless (nbclient) and its own assertions pass."""

import os
from pathlib import Path

import pytest
from conftest import shared

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "tower5_update.ipynb"


@pytest.mark.slow  # about 30 s: the identification, 20 simulated tests twice, the updates
def test_tower5_update_notebook_executes(tmp_path, monkeypatch):
    data = shared("tower5", "whitenoise_01.dat")
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    # The kernel (python3 of this venv) must import this checkout and find the same data.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT / "src"),
                                                      os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("SHAKERDESIGN_DATA", str(data.parents[1].resolve()))
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = "".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    assert "all checks passed" in outputs, outputs[-2000:]
