import os
import re
from pathlib import Path

import pytest

from shakerdesign.core.data_path import ENV_VAR, data_file
from shakerdesign.present.pool import WORKERS_ENV

# The suite already runs on every core (pytest-xdist): commands it runs draw their figures
# in-process unless a test asks for the workers (tests/test_figure_pool.py does).
os.environ.setdefault(WORKERS_ENV, "1")

DESIGN_BAND_LIMITED = """targets = ["5:acceleration"]
bandstop = "none"
band_limit_hz = [0.15, 8.0]
envelope_s = [2.0, 5.0]
"""


# an OpenSeesPy model script the reduction tests run in a child process, not a test module:
# collecting it (doctests import every module) would import openseespy, an optional extra
collect_ignore = ["model/frame10.py"]

def shared(*parts):
    """Path of a shared data file, or skip the test with the reason it is absent."""
    path = data_file(*parts)
    if not path.exists():
        pytest.skip(f"shared data {path} not found (set {ENV_VAR} to the data folder)")
    return path


def shipped_job(name: str):
    """Path of a shipped job under cli/, or skip the test when a shared file it reads (spelled
    ``${SHAKERDESIGN_DATA}/...`` in the job) is absent."""
    job = Path(__file__).resolve().parents[1] / "cli" / name
    for rel in re.findall(r"\$\{SHAKERDESIGN_DATA\}/([^\"']+)", job.read_text()):
        shared(*rel.split("/"))
    return job


@pytest.fixture
def shared_file():
    return shared


def tower5_quake_job(*, duration_s: float = 20.0, seed: int = 7, pga_g: float = 0.05,
                     name: str | None = None, design: str = DESIGN_BAND_LIMITED) -> str:
    """A job (TOML text): the built-in tower, the 1.5 t HMD on floor 5, a seeded Kanai-Tajimi
    quake; ``design`` is the ``[design]`` table's body."""
    head = f'name = "{name}"\n' if name else ""
    return (f"""{head}[model]
builtin = "tower5"
[exciter]
type = "hmd"
floor = 5
mass_kg = 1500.0
[load]
type = "ground"
generator = "kanai-tajimi"
duration_s = {duration_s!r}
fs_hz = 100.0
seed = {seed}
pga_g = {pga_g!r}
[design]
""" + design)


@pytest.fixture(scope="module")
def small_lms_run():
    """A four-storey shear building with a 500 kg LMS on top under a 10 s quake (a quick run)."""
    from shakerdesign.loads.groundmotion import kanai_tajimi
    from shakerdesign.model.building import rayleigh_damping, shear_building
    from shakerdesign.model.exciters import LMS
    from shakerdesign.pipeline.run import run_design

    model = shear_building([1e4] * 4, [2e7] * 4)
    model = model.with_damping(rayleigh_damping(model, 0.02))
    load = kanai_tajimi(10.0, 100.0, pga=2.0, seed=3)
    return run_design(model, LMS(500.0, 4), load, ["4:acceleration"], bands="auto",
                      band_limit_hz=(0.3, None), envelope_s=(1.0, 1.0))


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
