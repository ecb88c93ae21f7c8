"""The device-studies notebook runs headless and its checks pass (slow: about two minutes)."""

import pytest

from tests.conftest import run_notebook, shared


@pytest.mark.slow
def test_devices_notebook_checks_pass(tmp_path, monkeypatch):
    shared("ground_motions", "elcentro_1940_ns.txt")
    out = run_notebook("hybrid_devices.ipynb", tmp_path, monkeypatch, timeout=900)
    assert "all checks passed" in out, out[-2000:]
