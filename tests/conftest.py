import os
from pathlib import Path

import pytest

from shakerdesign.data_path import ENV_VAR, data_file
from shakerdesign.figure_pool import WORKERS_ENV

# The suite already runs on every core (pytest-xdist): commands it runs draw their figures
# in-process unless a test asks for the workers (tests/test_figure_pool.py does).
os.environ.setdefault(WORKERS_ENV, "1")


def shared(*parts):
    """Path of a shared data file, or skip the test with the reason it is absent."""
    path = data_file(*parts)
    if not path.exists():
        pytest.skip(f"shared data {path} not found (set {ENV_VAR} to the data folder)")
    return path


@pytest.fixture
def shared_file():
    return shared


@pytest.fixture
def main():
    """``shakerdesign.cli.main``: every command group is registered in the CLI package."""
    from shakerdesign.cli import main as cli_main

    return cli_main


def run_notebook(name: str, tmp_path, monkeypatch, timeout: int = 600) -> str:
    """Execute ``notebooks/NAME`` headless in ``tmp_path`` (the kernel imports this checkout
    and reads the same shared data) and return the text of its outputs."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    root = Path(__file__).resolve().parents[1]
    nb = nbformat.read(root / "notebooks" / name, as_version=4)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(root / "src"),
                                                      os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv(ENV_VAR, str(data_file().resolve()))
    nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    return "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.get("outputs", []))
