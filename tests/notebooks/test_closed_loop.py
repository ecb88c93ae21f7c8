"""The closed-loop notebook runs headless and its own checks hold (slow: four campaigns).

The notebook asserts the issue's figures (uniterated rel_rms ≈ 1.9; model-FRF divergence stopped
with the best drive kept; measured-FRF ≤ 0.03 in ≤ 6 plays; the constrained drives within the rig
and within 10 % of the constrained optimum; the own target ≤ 0.05; benchmark76 ≤ 0.02 in ≤ 5
plays) and prints "all checks passed" only when they hold.
"""

import pytest

from tests.conftest import run_notebook, shared


@pytest.mark.slow
def test_closed_loop_notebook_checks_pass(tmp_path, monkeypatch):
    shared("benchmark76", "76dof_MKC_matrix.mat")
    shared("ground_motions", "elcentro_1940_ns.txt")
    out = run_notebook("closed_loop.ipynb", tmp_path, monkeypatch)
    assert "all checks passed" in out, out[-2000:]
