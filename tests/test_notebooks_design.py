"""The design notebooks (76-story wind benchmark, tower5 pseudo-earthquake) run headless.

Each notebook asserts its own key numbers (Table 3.2 analogue errors; the 5th-floor target's
rel_rms ≤ 0.02 and e_f ≤ 1e-3 under El Centro) and prints "all checks passed" only when they hold.
"""

import os
from pathlib import Path

import pytest
from conftest import shared

ROOT = Path(__file__).resolve().parents[1]


def _execute(notebook: Path, data_root: Path, tmp_path, monkeypatch) -> str:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(notebook, as_version=4)
    # The kernel (python3 of this venv) must import this checkout and find the same data.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT / "src"),
                                                      os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("SHAKERDESIGN_DATA", str(data_root.resolve()))
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    return "".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )


@pytest.mark.slow
def test_benchmark76_notebook_reproduces_table_3_2_checks(tmp_path, monkeypatch):
    matrices = shared("benchmark76", "76dof_MKC_matrix.mat")
    out = _execute(ROOT / "notebooks" / "benchmark76.ipynb", matrices.parents[1], tmp_path,
                   monkeypatch)
    assert "all checks passed" in out, out[-2000:]


@pytest.mark.slow
def test_tower5_pseudo_earthquake_notebook_checks_pass(tmp_path, monkeypatch):
    shared("ground_motions", "hachinohe_1968_ns.txt")
    record = shared("ground_motions", "elcentro_1940_ns.txt")
    out = _execute(ROOT / "notebooks" / "tower5_pseudo_earthquake.ipynb", record.parents[1],
                   tmp_path, monkeypatch)
    assert "all checks passed" in out, out[-2000:]
