"""Run folders: staged, swapped in whole, with the permissions of any new folder."""

import os

import pytest

from shakerdesign.export.folders import folder_mode, staging_folder, swap_in


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_a_swapped_in_run_folder_has_the_umask_mode_not_mkdtemps_0700(tmp_path, umask):
    old = os.umask(umask)
    try:
        out = tmp_path / "run"
        stage = staging_folder(out, force=False)
        (stage / "summary.json").write_text("{}")
        swap_in(stage, out)
        (tmp_path / "plain").mkdir()
        assert folder_mode() == 0o777 & ~umask
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == (tmp_path / "plain").stat().st_mode & 0o777
