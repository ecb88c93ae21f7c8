"""The tower5 FE-updating notebook runs headless (nbclient) and its own assertions pass."""

import pytest

from tests.conftest import run_notebook, shared


@pytest.mark.slow  # about 30 s: the identification, 20 simulated tests twice, the updates
def test_tower5_update_notebook_executes(tmp_path, monkeypatch):
    shared("tower5", "whitenoise_01.dat")
    out = run_notebook("tower5_update.ipynb", tmp_path, monkeypatch)
    assert "all checks passed" in out, out[-2000:]
