"""The MR-damper notebook runs headless and its checks pass (slow: the whole study)."""

import os
from pathlib import Path

import pytest
from conftest import shared

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_mr_damper_notebook_checks_pass(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    record = shared("ground_motions", "elcentro_1940_ns.txt")
    nb = nbformat.read(ROOT / "notebooks" / "mr_damper.ipynb", as_version=4)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT / "src"),
                                                      os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("SHAKERDESIGN_DATA", str(record.parents[1].resolve()))
    client = nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    out = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                  for o in c.get("outputs", []))
    assert "all checks passed" in out, out[-2000:]
