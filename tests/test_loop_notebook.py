"""The closed-loop notebook runs headless and its own checks hold (slow: four campaigns).

The notebook asserts the issue's figures (uniterated rel_rms ≈ 1.9; model-FRF divergence stopped
with the best drive kept; measured-FRF ≤ 0.03 in ≤ 6 plays; the constrained drives within the rig
and within 10 % of the constrained optimum; the own target ≤ 0.05; benchmark76 ≤ 0.02 in ≤ 5
plays) and prints "all checks passed" only when they hold.
"""

import os
from pathlib import Path

import pytest
from conftest import shared

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_closed_loop_notebook_checks_pass(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    shared("benchmark76", "76dof_MKC_matrix.mat")
    record = shared("ground_motions", "elcentro_1940_ns.txt")
    nb = nbformat.read(ROOT / "notebooks" / "closed_loop.ipynb", as_version=4)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT / "src"),
                                                      os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("SHAKERDESIGN_DATA", str(record.parents[1].resolve()))
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    out = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                  for o in c.get("outputs", []))
    assert "all checks passed" in out, out[-2000:]
