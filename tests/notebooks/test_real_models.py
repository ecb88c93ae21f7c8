"""The real-models notebook runs headless and its checks pass: the OpenSees frame's reduced and
full-model rel_rms agree to 1e-3 (when OpenSeesPy is installed), a too-low cut-off is refused, the
20k-DOF model designs within 2 GiB (slow: the frame's full-model check and the 20k design)."""

import pytest

from tests.conftest import run_notebook, shared


@pytest.mark.slow
def test_real_models_notebook_checks_pass(tmp_path, monkeypatch):
    shared("ground_motions", "elcentro_1940_ns.txt")
    out = run_notebook("real_models.ipynb", tmp_path, monkeypatch)
    assert "all checks passed" in out, out[-2000:]
