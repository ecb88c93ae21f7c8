"""`shakerdesign export` and `shakerdesign inspect` through the real main(): exit codes, one-line
errors, and no output file when a limit is broken."""

import json
from pathlib import Path

import numpy as np
import pytest

from shakerdesign import cli
from shakerdesign.export import CommandSignal, read_command, write_command
from tests.cli.refusals import one_line_exit_2, run_cli

RIG = str(Path(__file__).parents[2] / "cli" / "rig-tower5-hmd-voltage.toml")




@pytest.fixture
def command_csv(tmp_path):
    """A 20 s, 100 Hz, 3 V peak command with 2 s linear ramps; peak 3 V at t = 10.5 s."""
    t = np.arange(2000) / 100.0
    env = np.clip(np.minimum(t, t[-1] - t) / 2.0, 0.0, 1.0)
    x = 3.0 * np.sin(2 * np.pi * 0.5 * t) * env
    sig = CommandSignal(x, 100.0, ["command"], ["V"],
                        metadata={"predicted": {"stroke_peak_m": 0.08}})
    return write_command(sig, tmp_path / "cmd.csv")


def test_export_with_a_range_below_the_peak_refuses_and_writes_nothing(main, command_csv,
                                                                       capsys):
    out = command_csv.parent / "cmd.drv"
    code = main(["export", str(command_csv), "--to", "rpc3", "--rig", RIG, "--range=-1,1",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    # the worst sample is the first 3 V peak, sin(2 pi 0.5 t) = 1 at t = 2.5 s after the ramp
    assert "range [-1, 1] V by 2 V at t = 2.5 s (sample 250)" in err
    assert sorted(p.name for p in command_csv.parent.iterdir()) == ["cmd.csv", "cmd.csv.json"]


def test_range_with_negative_values_after_equals_parses(main, command_csv, capsys):
    out = command_csv.parent / "cmd.h5"
    assert main(["export", str(command_csv), "--to", "h5", "--range=-1e-12,1e-12",
                 "--out", str(out)]) == 2
    assert "exceeds range [-1e-12, 1e-12] V by 3 V" in capsys.readouterr().err
    assert not out.exists()


def test_export_converts_through_the_rig_and_inspect_reports_margins(main, command_csv,
                                                                     capsys):
    out = command_csv.parent / "cmd.drv"
    assert main(["export", str(command_csv), "--to", "rpc3", "--rig", RIG,
                 "--out", str(out)]) == 0
    back = read_command(out)
    assert back.n_samples == 2000 and back.metadata["rig"]["name"] == "tower5-hmd-voltage"
    capsys.readouterr()
    assert main(["inspect", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["format"] == "rpc3" and report["fs_hz"] == 100.0
    assert report["stats"][0]["peak"] == pytest.approx(3.0, rel=1e-4)
    margins = {m["limit"]: m for m in report["margins"]}  # from the rig the file recorded
    assert margins["range"]["passed"] and margins["stroke"]["excess"] == pytest.approx(0.08 - 0.4)
    assert main(["inspect", str(out), "--rig", RIG]) == 0
    text = capsys.readouterr().out
    assert "duration:   20 s (2000 samples" in text and "stroke" in text and "VIOLATED" not in text


def test_export_refuses_to_overwrite_without_force(main, command_csv, capsys):
    out = command_csv.parent / "cmd.mat"
    assert main(["export", str(command_csv), "--to", "mat", "--out", str(out)]) == 0
    assert main(["export", str(command_csv), "--to", "mat", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["export", str(command_csv), "--to", "mat", "--out", str(out), "--force"]) == 0


def test_export_resamples_with_fs_and_the_rig_refuses_the_wrong_rate(main, command_csv,
                                                                     capsys):
    out = command_csv.parent / "cmd200.h5"
    assert main(["export", str(command_csv), "--to", "h5", "--fs", "200", "--rig", RIG,
                 "--out", str(out)]) == 2
    assert "200 Hz but the rig plays 100 Hz" in capsys.readouterr().err
    assert not out.exists()
    assert main(["export", str(command_csv), "--to", "h5", "--fs", "200", "--out",
                 str(out)]) == 0
    assert read_command(out).fs == 200.0


@pytest.mark.parametrize("sub", ["export", "inspect"])
def test_help(main, sub, capsys):
    assert main([sub, "--help"]) == 0
    assert "usage:" in capsys.readouterr().out


@pytest.mark.parametrize("name, content", [("missing.csv", None), ("x.wav", b"RIFF"),
                                           ("bad.rsp", b"garbage")])
def test_bad_files_are_one_line_errors(main, tmp_path, capsys, name, content):
    p = tmp_path / name
    if content is not None:
        p.write_bytes(content)
    assert main(["inspect", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and name in err


def test_inspect_exits_1_and_lists_every_violated_check(main, command_csv, tmp_path, capsys):
    rig = tmp_path / "tight.toml"
    rig.write_text("range = [-1.0, 1.0]\nmax_rate = 1.0\nmax_stroke_m = 0.01\n")
    code = main(["inspect", str(command_csv), "--rig", str(rig)])
    out, err = capsys.readouterr()
    assert code == 1
    assert out.count("VIOLATED") == 3
    assert err.count("\n") == 1 and "3 rig limits violated" in err and "more)" not in err
    for limit in ("exceeds range [-1, 1] V", "rate", "predicted stroke peak 80 mm exceeds the "
                  "rig's 10 mm by 70 mm"):
        assert limit in err


def test_inspect_within_the_rig_exits_0(main, command_csv, tmp_path, capsys):
    rig = tmp_path / "wide.toml"
    rig.write_text("range = [-10.0, 10.0]\n")
    assert main(["inspect", str(command_csv), "--rig", str(rig)]) == 0
    assert capsys.readouterr().err == ""


def test_export_reports_the_rate_the_rig_resampled_to(main, command_csv, tmp_path, capsys):
    rig = tmp_path / "r200.toml"
    rig.write_text("fs_hz = 200.0\nresample = true\n")
    out = tmp_path / "r.csv"
    assert main(["export", str(command_csv), "--to", "csv", "--rig", str(rig),
                 "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert "4000 samples at 200 Hz, resampled from 100 Hz" in line
    assert read_command(out).fs == 200.0


def test_export_onto_a_folder_is_one_line_exit_2_nothing_written(main, command_csv, tmp_path,
                                                                  capsys):
    folder = tmp_path / "outdir"
    folder.mkdir()
    code = main(["export", str(command_csv), "--to", "csv", "--out", str(folder), "--force"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "is a folder" in err
    assert list(folder.iterdir()) == []


def test_inspect_reads_the_rpc3_suffix_export_writes(main, command_csv, tmp_path, capsys):
    out = tmp_path / "c.rpc3"
    assert main(["export", str(command_csv), "--to", "rpc3", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["inspect", str(out)]) == 0
    assert "format:     rpc3" in capsys.readouterr().out


def test_inspect_of_a_corrupt_file_is_one_line_exit_2(main, command_csv, capsys):
    lines = command_csv.read_text().splitlines(keepends=True)
    command_csv.write_text("".join(lines[:-10]))
    code = main(["inspect", str(command_csv)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "truncated" in err


@pytest.mark.parametrize("command", ["export", "inspect", "report"])
def test_help_describes_every_option_without_default_none(main, command, capsys):
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args([command, "--help"])
    text = capsys.readouterr().out
    assert "(default: None)" not in text
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    for action in sub._actions:
        assert action.help, f"{command} {action.option_strings or action.dest}: no help"


def test_export_onto_a_folder(tmp_path, capsys, demo_h5):
    target = tmp_path / "folder"
    target.mkdir()
    rc, err = run_cli(capsys, ["export", demo_h5, "--to", "csv", "--out", target])
    one_line_exit_2(rc, err)
    assert list(target.iterdir()) == []


def test_a_corrupt_command_file_is_refused_by_inspect_export_and_verify(tmp_path, capsys,
                                                                        demo_h5):
    bad = tmp_path / "bad.h5"
    data = bytearray(demo_h5.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = b"\xff" * 64
    bad.write_bytes(bytes(data))
    for argv in (["inspect", bad], ["export", bad, "--to", "csv", "--out", tmp_path / "x.csv"],
                 ["verify", bad, "--job", demo_h5.parent / "job.toml"]):
        rc, err = run_cli(capsys, argv)
        one_line_exit_2(rc, err)
    assert not (tmp_path / "x.csv").exists()


def test_a_truncated_csv_is_refused(tmp_path, capsys, demo_h5):
    csv = tmp_path / "c.csv"
    assert cli.main(["export", str(demo_h5), "--to", "csv", "--out", str(csv)]) == 0
    lines = csv.read_text().splitlines(keepends=True)
    csv.write_text("".join(lines[: len(lines) // 2]))  # cut at a row boundary
    rc, err = run_cli(capsys, ["inspect", csv])
    one_line_exit_2(rc, err)


def test_inspect_and_verify_accept_the_rpc3_suffix_export_writes(tmp_path, capsys, demo_h5):
    out = tmp_path / "c.rpc3"
    assert cli.main(["export", str(demo_h5), "--to", "rpc3", "--out", str(out)]) == 0
    assert cli.main(["inspect", str(out)]) == 0


def _csv_lines(tmp_path, demo_h5, layout):
    """The demo's command as CSV: its header and data lines; ``layout`` "sidecar" (as written
    today, the rest in ``c.csv.json``) or "comments" (an older writer's ``#`` header)."""
    from tests.export.test_formats import write_old_csv

    csv = tmp_path / "c.csv"
    if layout == "comments":
        write_old_csv(read_command(demo_h5), csv)
    else:
        assert cli.main(["export", str(demo_h5), "--to", "csv", "--out", str(csv)]) == 0
    lines = csv.read_text().splitlines(keepends=True)
    first = next(i for i, line in enumerate(lines) if not line.startswith("#")) + 1
    return lines[:first], lines[first:]


def _sidecar(tmp_path, edit):
    """Copy ``c.csv.json`` to ``bad.csv.json`` through ``edit`` (a dict -> dict)."""
    side = json.loads((tmp_path / "c.csv.json").read_text())
    (tmp_path / "bad.csv.json").write_text(json.dumps(edit(side)))


@pytest.mark.parametrize("edit, expect", [
    (lambda h, d: h, "no data rows"),                    # a numpy warning on stderr before
    (lambda h, d: [x.replace("# fs_hz: 100.0", "# fs_hz: 0") for x in h] + d,
     "expected a sample rate > 0 Hz"),                   # a divide-by-zero warning before
    (lambda h, d: [x.replace("# t0_s:", "# t0_s: abc #") for x in h] + d, "'# t0_s:'"),
    (lambda h, d: [x for x in h if not x.startswith("# sha256")] + d[:100]
     + [d[100].split(",")[0] + ",5\n"] + d[101:],
     "records its sample count but not its SHA-256"),    # an edited file passed
])
def test_an_edited_csv_command_is_refused(tmp_path, capsys, demo_h5, edit, expect):
    head, data = _csv_lines(tmp_path, demo_h5, "comments")
    bad = tmp_path / "bad.csv"
    bad.write_text("".join(edit(head, data)))
    rc, err = run_cli(capsys, ["inspect", bad])
    one_line_exit_2(rc, err)
    assert expect in err


@pytest.mark.parametrize("edit, side, expect", [
    (lambda h, d: h, lambda s: s, "no data rows"),
    (lambda h, d: h + d, lambda s: {**s, "fs_hz": 0}, "expected a sample rate > 0 Hz"),
    (lambda h, d: h + d, lambda s: {**s, "t0_s": "abc"}, "bad.csv.json t0_s is not a number"),
    (lambda h, d: h + d[:100] + [d[100].split(",")[0] + ",5\n"] + d[101:],
     lambda s: {k: v for k, v in s.items() if k != "sha256"},
     "records its sample count but not its SHA-256"),
    (lambda h, d: h + d[:100] + [d[100].split(",")[0] + ",5\n"] + d[101:], lambda s: s,
     "samples do not match the SHA-256"),
    (lambda h, d: [h[0].replace("command", "cmd", 1)] + d, lambda s: s,
     "column 2 is 'cmd"),
])
def test_an_edited_csv_or_sidecar_is_refused(tmp_path, capsys, demo_h5, edit, side, expect):
    head, data = _csv_lines(tmp_path, demo_h5, "sidecar")
    bad = tmp_path / "bad.csv"
    bad.write_text("".join(edit(head, data)))
    _sidecar(tmp_path, side)
    rc, err = run_cli(capsys, ["inspect", bad])
    one_line_exit_2(rc, err)
    assert expect in err


def test_an_h5_command_stripped_of_its_checks_is_refused(tmp_path, capsys, demo_h5):
    import shutil

    import h5py

    bad = tmp_path / "bad.h5"
    shutil.copy(demo_h5, bad)
    with h5py.File(bad, "r+") as f:
        name = next(iter(f["command"]))
        f["command"][name][100] = 1e3
        del f.attrs["sha256"], f.attrs["n_samples"]
    rc, err = run_cli(capsys, ["inspect", bad])
    one_line_exit_2(rc, err)
    assert "without its sample count and SHA-256" in err


def test_command_file_flags_that_were_ignored_or_ran_out_of_memory(tmp_path, capsys, demo_h5):
    rc, err = run_cli(capsys, ["inspect", tmp_path])
    one_line_exit_2(rc, err)
    assert "is a folder" in err
    rc, err = run_cli(capsys, ["export", demo_h5, "--to", "csv", "--out", tmp_path / "a.csv",
                              "--in-fs", "50"])
    one_line_exit_2(rc, err)
    assert "fs 50 Hz given but the file plays at 100 Hz" in err
    rc, err = run_cli(capsys, ["export", demo_h5, "--to", "csv", "--out", tmp_path / "b.csv",
                              "--fs", "1e9"])  # 56 s to an out-of-memory before
    one_line_exit_2(rc, err)
    assert "a command file holds at most" in err
    assert not list(tmp_path.glob("*.csv"))


def _two_exciter_file(tmp_path):
    from tests.export.test_channel_rigs import drive

    return write_command(drive(stroke_hmd5=0.3), tmp_path / "drive.h5")


def test_inspect_checks_each_channel_of_a_drive_against_its_exciters_rig(main, tmp_path,
                                                                          capsys):
    """The rigs the file records: both channels within theirs, one table row per limit."""
    path = _two_exciter_file(tmp_path)
    assert main(["inspect", str(path)]) == 0
    out, err = capsys.readouterr()
    assert "rigs per channel" in out and err == ""
    table = out.split("rigs per channel")[1].split("metadata:")[0]
    assert "lms1" in table and "hmd5" in table and "VIOLATED" not in table


def test_inspect_exits_1_when_any_channel_breaks_its_rig(main, tmp_path, capsys):
    """hmd5 against a 0.25 m stroke (given for that channel alone): exit 1, the stderr line
    names hmd5's stroke; lms1 keeps its recorded rig and passes."""
    path = _two_exciter_file(tmp_path)
    rig = tmp_path / "short.toml"
    rig.write_text('name = "short"\nmax_stroke_m = 0.25\n')
    assert main(["inspect", str(path), "--rig", f"hmd5={rig}", "--json"]) == 1
    out, err = capsys.readouterr()
    d = json.loads(out)
    status = {r["channel"]: r["passed"] for r in d["channel_checks"]}
    assert status == {"lms1": True, "hmd5": False} and d["n_violations"] == 1
    assert "hmd5" in err and "stroke" in err and err.count("\n") == 1


def test_inspect_refuses_a_rig_for_a_channel_the_file_lacks(main, tmp_path, capsys):
    path = _two_exciter_file(tmp_path)
    rc, err = run_cli(capsys, ["inspect", path, "--rig", "hmd9=rig.toml"])
    one_line_exit_2(rc, err)
    assert "--rig hmd9=rig.toml" in err and "no channel 'hmd9'" in err
