"""The MR-damper notebook runs headless and its checks pass (slow: the whole study)."""

import pytest

from tests.conftest import run_notebook, shared


@pytest.mark.slow
def test_mr_damper_notebook_checks_pass(tmp_path, monkeypatch):
    shared("ground_motions", "elcentro_1940_ns.txt")
    out = run_notebook("mr_damper.ipynb", tmp_path, monkeypatch, timeout=900)
    assert "all checks passed" in out, out[-2000:]
