import pytest

from shakerdesign.data_path import ENV_VAR, data_file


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
