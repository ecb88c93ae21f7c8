"""The hybrid-tests notebook runs headless and its checks pass (slow: about a minute)."""

import pytest

from tests.conftest import run_notebook, shared


@pytest.mark.slow
def test_hybrid_notebook_checks_pass(tmp_path, monkeypatch):
    shared("ground_motions", "elcentro_1940_ns.txt")
    out = run_notebook("hybrid_tests.ipynb", tmp_path, monkeypatch, timeout=900)
    assert "all checks passed" in out, out[-2000:]
