"""The design notebooks (76-story wind benchmark, tower5 pseudo-earthquake) run headless.

Each notebook asserts its own key numbers (Table 3.2 analogue errors; the 5th-floor target's
rel_rms ≤ 0.02 and e_f ≤ 1e-3 under El Centro) and prints "all checks passed" only when they hold.
"""

import pytest

from tests.conftest import run_notebook, shared


@pytest.mark.slow
def test_benchmark76_notebook_reproduces_table_3_2_checks(tmp_path, monkeypatch):
    shared("benchmark76", "76dof_MKC_matrix.mat")
    out = run_notebook("benchmark76.ipynb", tmp_path, monkeypatch)
    assert "all checks passed" in out, out[-2000:]


@pytest.mark.slow
def test_tower5_pseudo_earthquake_notebook_checks_pass(tmp_path, monkeypatch):
    shared("ground_motions", "hachinohe_1968_ns.txt")
    shared("ground_motions", "elcentro_1940_ns.txt")
    out = run_notebook("tower5_pseudo_earthquake.ipynb", tmp_path, monkeypatch)
    assert "all checks passed" in out, out[-2000:]
