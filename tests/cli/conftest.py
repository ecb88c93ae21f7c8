import pytest

from shakerdesign.cli import main
from tests.cli.refusals import JOB_WITHIN_RIG


@pytest.fixture(scope="session")
def demo_h5(tmp_path_factory):
    """The HDF5 command of a design of ``refusals.JOB_WITHIN_RIG`` (with its job.toml beside)."""
    out = tmp_path_factory.mktemp("hostile") / "d"
    job = out.parent / "job.toml"
    job.write_text(JOB_WITHIN_RIG)
    assert main(["design", str(job), "--out", str(out), "--quiet", "--no-figures"]) == 0
    return out / "command.h5"
