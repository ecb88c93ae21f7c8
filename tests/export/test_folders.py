"""Run folders: `force` replaces what the tool wrote there, and nothing else; published with the
permissions of any new folder."""

import json
import os

import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.export.folders import (
    MANIFEST,
    folder_mode,
    foreign_entries,
    staging_folder,
    swap_in,
    written_entries,
)
from tests.conftest import tower5_quake_job


def _stage(tmp_path, *names):
    stage = tmp_path / ".out.1-x.partial"
    stage.mkdir()
    for n in names:
        (stage / n).write_text(n)
    return stage


def test_swap_in_keeps_what_the_tool_did_not_write_and_drops_what_it_did(tmp_path):
    out = tmp_path / "out"
    swap_in(_stage(tmp_path, "summary.json", "command.csv", "command.drv"), out)
    assert written_entries(out) == ["command.csv", "command.drv", "summary.json"]
    (out / "notes.txt").write_text("the operator's notes")
    assert foreign_entries(out) == ["notes.txt"]
    swap_in(_stage(tmp_path, "summary.json", "command.csv"), out)
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "command.csv", "notes.txt",
                                                     "summary.json"]
    assert (out / "notes.txt").read_text() == "the operator's notes"
    assert json.loads((out / MANIFEST).read_text()) == ["command.csv", "summary.json"]


def test_swap_in_refuses_a_user_file_the_new_run_would_overwrite(tmp_path):
    out = tmp_path / "out"
    swap_in(_stage(tmp_path, "summary.json"), out)
    (out / "report.html").write_text("mine")
    with pytest.raises(InputError, match="report.html not written by this tool"):
        swap_in(_stage(tmp_path, "summary.json", "report.html"), out)
    assert (out / "report.html").read_text() == "mine"


@pytest.mark.slow
def test_design_force_replaces_only_its_own_files(main, tmp_path, capsys):
    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job() + '[export]\nformats = ["csv", "rpc3"]\n')
    out = tmp_path / "run"
    assert main(["design", str(job), "--out", str(out), "--no-figures"]) == 0
    assert (out / "command.drv").exists()
    mine = {"notes.txt": "the operator's notes", "drive.rsp": "an exported drive",
            "modes.json": "{}", "measured.csv": "0,1\n"}
    for name, text in mine.items():
        (out / name).write_text(text)
    job.write_text(tower5_quake_job())  # fewer formats this time
    assert main(["design", str(job), "--out", str(out), "--no-figures", "--force"]) == 0
    capsys.readouterr()
    for name, text in mine.items():
        assert (out / name).read_text() == text
    assert not (out / "command.drv").exists()  # the earlier run's format, not this one's
    assert (out / "command.csv").exists() and (out / "summary.json").exists()


def test_command_files_of_a_staging_folder_are_refused_by_inspect_and_verify(main, tmp_path,
                                                                            capsys):
    import numpy as np

    from shakerdesign.export import CommandSignal, write_command

    stage = tmp_path / ".run.4242-abc.partial"
    stage.mkdir()
    f = write_command(CommandSignal(np.zeros(100), 100.0, ["command"], ["N"]),
                      stage / "command.csv")
    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job())
    for args in (["inspect", str(f)], ["verify", str(f), "--job", str(job)]):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert "staging folder of a run that has not completed" in err, err
        assert len(err.strip().splitlines()) == 1, err
    # the same file published (the folder swapped in) reads
    out = tmp_path / "run"
    swap_in(stage, out)
    assert main(["inspect", str(out / "command.csv")]) == 0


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
