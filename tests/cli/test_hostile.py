"""What a hostile tester tried: every bad input is one line on stderr, exit 2, no traceback, and
nothing written (issue 13's list, run through the real command line)."""

import json
from pathlib import Path

import numpy as np
import pytest

from shakerdesign.cli import main

ROOT = Path(__file__).resolve().parents[2]
TOWER = ROOT / "data" / "tower5"

JOB = ('[model]\nbuiltin = "tower5"\n[exciter]\ntype = "hmd"\nfloor = 5\nmass_kg = 1500.0\n'
       '[load]\ntype = "ground"\ngenerator = "kanai-tajimi"\nduration_s = 20.0\nseed = 1\n'
       'pga_g = 0.05\n[design]\ntargets = ["5:acceleration"]\nbandstop = "none"\n'
       'band_limit_hz = [0.15, 8.0]\nenvelope_s = [2.0, 5.0]\n')


def _run(capsys, argv) -> tuple[int, str]:
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    return rc, capsys.readouterr().err


def _one_line_exit_2(rc: int, err: str) -> None:
    assert rc == 2, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


@pytest.fixture
def demo_h5(tmp_path_factory):
    out = tmp_path_factory.mktemp("hostile") / "d"
    job = out.parent / "job.toml"
    job.write_text(JOB + "[rig]\nmax_stroke_m = 50.0\nmax_accel_m_s2 = 100.0\n")
    assert main(["design", str(job), "--out", str(out), "--quiet", "--no-figures"]) == 0
    return out / "command.h5"


@pytest.mark.parametrize("edit, expect", [
    (lambda t: t.replace("envelope_s = [2.0, 5.0]", "envelope_s = [2.0, 5.0]\npreroll_s = -5"),
     "preroll_s = -5: expected a number >= 0 s"),
    (lambda t: t.replace("duration_s = 20.0", "duration_s = 20.0\nfs_hz = 0"),
     "fs_hz = 0: expected a number > 0 Hz"),
    (lambda t: t.replace("mass_kg = 1500.0", 'mass_kg = "1500 kg"'),
     "mass_kg = '1500 kg': expected a number"),
    (lambda t: t.replace("band_limit_hz = [0.15, 8.0]", "band_limit_hz = [0.15, 80.0]"),
     "above the load's Nyquist frequency 50 Hz"),
    # round 3
    # floor = 0 is a wrong floor, not a missing one
    (lambda t: t.replace("floor = 5", "floor = 0"), "[exciter].floor = 0: floor 0 is not a DOF"),
    (lambda t: t.replace("floor = 5", "floor = 9"), "[exciter].floor = 9: floor 9 is not a DOF"),
    # a moving mass heavier than the building: designed with a 1e-26 m/s^2 command before
    (lambda t: t.replace("mass_kg = 1500.0", "mass_kg = 1e30"),
     "[exciter].mass_kg = 1e+30: expected a moving mass below the building's own mass"),
    (lambda t: t.replace('targets = ["5:acceleration"]', 'targets = ["7:acceleration"]'),
     "[design].targets: '7:acceleration': floor 7 is not a DOF"),
    # memory: 1e9 samples were attempted until the OOM killer ended the run
    (lambda t: t.replace("duration_s = 20.0", "duration_s = 1e7"), "1e+09 samples; at most"),
    (lambda t: t.replace("duration_s = 20.0", "duration_s = 20.0\nfs_hz = 1e9"),
     "2e+10 samples; at most"),
    (lambda t: t.replace("envelope_s = [2.0, 5.0]", "envelope_s = [2.0, 5.0]\npostroll_s = 1e9"),
     "pre- and post-roll"),
    (lambda t: t.replace("envelope_s = [2.0, 5.0]", "envelope_s = [1e9, 5.0]"),
     "pre- and post-roll"),
    # a band-stop band past Nyquist notches nothing: it was silently a no-op
    (lambda t: t.replace('bandstop = "none"', "bandstop = [[400.0, 500.0]]"),
     "bandstop band [400, 500] rad/s: its high edge is above the load's Nyquist"),
    (lambda t: t.replace('bandstop = "none"', "bandstop = [[0.0, 1e6]]"), "Nyquist"),
])
def test_bad_job_values(tmp_path, capsys, edit, expect):
    job = tmp_path / "job.toml"
    job.write_text(edit(JOB))
    rc, err = _run(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    _one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "out").exists()


def test_a_one_sample_record(tmp_path, capsys):
    (tmp_path / "one.txt").write_text("12.5\n")
    job = tmp_path / "job.toml"
    job.write_text(JOB.replace('generator = "kanai-tajimi"\nduration_s = 20.0\nseed = 1\n',
                               f'file = "{tmp_path / "one.txt"}"\nunit = "cm/s^2"\ndt_s = 0.01\n'))
    rc, err = _run(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    _one_line_exit_2(rc, err)
    assert not (tmp_path / "out").exists()


def test_an_output_folder_that_cannot_be_created(tmp_path, capsys):
    job = tmp_path / "job.toml"
    job.write_text(JOB)
    blocker = tmp_path / "file"
    blocker.write_text("a file where a folder is expected")
    rc, err = _run(capsys, ["design", job, "--out", blocker / "out", "--quiet"])
    _one_line_exit_2(rc, err)


def test_export_onto_a_folder(tmp_path, capsys, demo_h5):
    target = tmp_path / "folder"
    target.mkdir()
    rc, err = _run(capsys, ["export", demo_h5, "--to", "csv", "--out", target])
    _one_line_exit_2(rc, err)
    assert list(target.iterdir()) == []


def test_a_corrupt_command_file_is_refused_by_inspect_export_and_verify(tmp_path, capsys,
                                                                        demo_h5):
    bad = tmp_path / "bad.h5"
    data = bytearray(demo_h5.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = b"\xff" * 64
    bad.write_bytes(bytes(data))
    for argv in (["inspect", bad], ["export", bad, "--to", "csv", "--out", tmp_path / "x.csv"],
                 ["verify", bad, "--job", demo_h5.parent / "job.toml"]):
        rc, err = _run(capsys, argv)
        _one_line_exit_2(rc, err)
    assert not (tmp_path / "x.csv").exists()


def test_a_truncated_csv_is_refused(tmp_path, capsys, demo_h5):
    csv = tmp_path / "c.csv"
    assert main(["export", str(demo_h5), "--to", "csv", "--out", str(csv)]) == 0
    lines = csv.read_text().splitlines(keepends=True)
    csv.write_text("".join(lines[: len(lines) // 2]))  # cut at a row boundary
    rc, err = _run(capsys, ["inspect", csv])
    _one_line_exit_2(rc, err)


def test_update_with_nan_in_k(tmp_path, capsys):
    k = np.loadtxt(TOWER / "K5.txt")
    k[1, 1] = np.nan
    np.savetxt(tmp_path / "K.txt", k)
    modes = tmp_path / "modes.json"
    modes.write_text(json.dumps({"natural_freq_hz": [0.525, 1.758, 2.95],
                                 "damping_ratio": [0.02, 0.02, 0.02],
                                 "mode_shapes": np.eye(5)[:, :3].tolist(),
                                 "dofs": [1, 2, 3, 4, 5]}))
    rc, err = _run(capsys, ["update", "--mass", TOWER / "M5.txt", "--stiffness",
                            tmp_path / "K.txt", "--modes", modes, "--out", tmp_path / "up"])
    _one_line_exit_2(rc, err)
    assert not (tmp_path / "up").exists()


def test_fit_actuator_with_order_zero(tmp_path, capsys):
    from tests.conftest import shared

    wn = shared("tower5", "whitenoise_01.dat")
    rc, err = _run(capsys, ["fit-actuator", wn, "--preset", "tower5-whitenoise", "--order",
                            "0,0", "--out", tmp_path / "act"])
    _one_line_exit_2(rc, err)
    assert not (tmp_path / "act").exists()


def test_modal_with_k_zero_is_refused(tmp_path, capsys):
    np.savetxt(tmp_path / "K.txt", np.zeros((5, 5)))
    rc, err = _run(capsys, ["modal", "--mass", TOWER / "M5.txt", "--stiffness",
                            tmp_path / "K.txt", "--json"])
    _one_line_exit_2(rc, err)
    assert "stiffness" in err.lower()


def test_a_negative_mass_names_the_mass(tmp_path, capsys):
    m = np.loadtxt(TOWER / "M5.txt")
    m = np.diag(m) if m.ndim == 1 else m
    m[2, 2] = -abs(m[2, 2])
    np.savetxt(tmp_path / "M.txt", m)
    rc, err = _run(capsys, ["modal", "--mass", tmp_path / "M.txt", "--stiffness",
                            TOWER / "K5.txt", "--stiffness-unit", "kN/m"])
    _one_line_exit_2(rc, err)
    assert "linearly dependent" not in err and "mass" in err.lower()


def test_inspect_and_verify_accept_the_rpc3_suffix_export_writes(tmp_path, capsys, demo_h5):
    out = tmp_path / "c.rpc3"
    assert main(["export", str(demo_h5), "--to", "rpc3", "--out", str(out)]) == 0
    assert main(["inspect", str(out)]) == 0


def _building(tmp_path) -> Path:
    """A test building of the built-in tower (no shared data needed)."""
    path = tmp_path / "building.toml"
    path.write_text('[model]\nbuiltin = "tower5"\n')
    return path


@pytest.mark.parametrize("argv, expect", [
    (["design", "{bad}", "--out", "{out}"], "floor 7 is not a DOF"),
    (["frontier", "{job}", "--scales", "0.01:0.02:2", "--max-error", "-1", "--out", "{out}"],
     "--max-error -1"),
    (["robustness", "{job}", "--samples", "0", "--out", "{out}"], "--samples 0"),
    (["device-test", "{job}", "--device", str(ROOT / "cli" / "mr-damper-1t.toml"),
      "--controller", "passive:-1", "--excitation", "ground", "--out", "{out}"],
     "passive current -1.0 A"),
    (["benchmark76", "--bandstop", "5-3", "--out", "{out}"], "band [5, 3] rad/s"),
    (["campaign", "{bad}", "--building", "{building}",
      "--iterations", "2", "--out", "{out}"], "floor 7 is not a DOF"),
    (["design", "{job}", "--max-stroke", "0", "--out", "{out}"], "--max-stroke 0"),
])
def test_bad_input_is_one_line_even_with_progress_on(tmp_path, capsys, argv, expect):
    # no --quiet: nothing is printed before a bad input is found
    job = tmp_path / "job.toml"
    job.write_text(JOB)
    bad = tmp_path / "bad.toml"
    bad.write_text(JOB.replace('targets = ["5:acceleration"]', 'targets = ["7:acceleration"]'))
    out = tmp_path / "out"
    filled = [a.format(job=job, bad=bad, out=out, building=_building(tmp_path)) for a in argv]
    rc, err = _run(capsys, filled)
    _one_line_exit_2(rc, err)
    assert expect in err and not out.exists()


# --- round 3 -------------------------------------------------------------------------------



def test_an_all_zero_record_is_refused_not_a_traceback(tmp_path, capsys):
    (tmp_path / "zeros.txt").write_text("0.0\n" * 2000)
    job = tmp_path / "job.toml"
    job.write_text(JOB.replace('generator = "kanai-tajimi"\nduration_s = 20.0\nseed = 1\n'
                               'pga_g = 0.05\n',
                               f'file = "{tmp_path / "zeros.txt"}"\nunit = "cm/s^2"\n'
                               'dt_s = 0.01\n'))
    rc, err = _run(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    _one_line_exit_2(rc, err)
    assert "every sample is zero" in err and not (tmp_path / "out").exists()


def test_a_job_saved_with_a_byte_order_mark_is_read(tmp_path, capsys):
    job = tmp_path / "job.toml"
    job.write_bytes(b"\xef\xbb\xbf" + JOB.encode())
    rc, err = _run(capsys, ["job", "--check", job])
    assert rc == 0, err


def test_a_record_scaled_to_nothing_is_refused(tmp_path, capsys):
    # on_exceed = "scale" scaled the record by 7e-11 to fit a 1 nm stroke and wrote it
    job = tmp_path / "job.toml"
    job.write_text(JOB + '[rig]\nmax_stroke_m = 1e-9\non_exceed = "scale"\n')
    rc, err = _run(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    _one_line_exit_2(rc, err)
    assert "times what the rig can play" in err and not (tmp_path / "out").exists()


def _csv_lines(tmp_path, demo_h5, layout):
    """The demo's command as CSV: its header and data lines; ``layout`` "sidecar" (as written
    today, the rest in ``c.csv.json``) or "comments" (an older writer's ``#`` header)."""
    from shakerdesign.export import read_command
    from tests.export.test_formats import write_old_csv

    csv = tmp_path / "c.csv"
    if layout == "comments":
        write_old_csv(read_command(demo_h5), csv)
    else:
        assert main(["export", str(demo_h5), "--to", "csv", "--out", str(csv)]) == 0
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
    rc, err = _run(capsys, ["inspect", bad])
    _one_line_exit_2(rc, err)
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
    rc, err = _run(capsys, ["inspect", bad])
    _one_line_exit_2(rc, err)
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
    rc, err = _run(capsys, ["inspect", bad])
    _one_line_exit_2(rc, err)
    assert "without its sample count and SHA-256" in err


def test_command_file_flags_that_were_ignored_or_ran_out_of_memory(tmp_path, capsys, demo_h5):
    rc, err = _run(capsys, ["inspect", tmp_path])
    _one_line_exit_2(rc, err)
    assert "is a folder" in err
    rc, err = _run(capsys, ["export", demo_h5, "--to", "csv", "--out", tmp_path / "a.csv",
                            "--in-fs", "50"])
    _one_line_exit_2(rc, err)
    assert "fs 50 Hz given but the file plays at 100 Hz" in err
    rc, err = _run(capsys, ["export", demo_h5, "--to", "csv", "--out", tmp_path / "b.csv",
                            "--fs", "1e9"])  # 56 s to an out-of-memory before
    _one_line_exit_2(rc, err)
    assert "a command file holds at most" in err
    assert not list(tmp_path.glob("*.csv"))


@pytest.mark.parametrize("rows, extra, expect", [
    (1, [], "the zero-phase filter needs more than"),   # a scipy traceback before
    (0, [], "no data rows"),                            # a numpy warning before
    (None, ["--bootstrap", "1000000"], "at most 2000 resamples"),   # hours of work
    (None, ["--band", "0.4-0.6", "--band", "0.5-0.7"], "overlap"),  # one mode found twice
    (None, ["--lowpass", "-3"], "--lowpass -3.0"),
])
def test_identify_refuses(tmp_path, capsys, rows, extra, expect):
    from tests.conftest import shared

    wn = shared("tower5", "whitenoise_01.dat")
    if rows is not None:
        data = tmp_path / "wn.dat"
        data.write_text("".join(Path(wn).read_text().splitlines(keepends=True)[:rows]))
        wn = data
    rc, err = _run(capsys, ["identify", wn, "--preset", "tower5-whitenoise", "--no-figures",
                            "--quiet", "--out", tmp_path / "id", *extra])
    _one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "id").exists()


def _modes_doc():
    return {"natural_freq_hz": [0.525, 1.758, 2.95], "damping_ratio": [0.02, 0.02, 0.02],
            "mode_shapes": np.eye(5)[:3].tolist(), "dofs": [1, 2, 3, 4, 5]}


@pytest.mark.parametrize("write, expect", [
    (lambda p: p.write_text(json.dumps(_modes_doc()), encoding="utf-16"), "not a text file"),
    (lambda p: p.write_text(json.dumps({**_modes_doc(), "damping_ratio": [-0.02, 0.02, 0.02]})),
     "'damping_ratio'[0] is -0.02; expected 0 <= ratio < 1"),
    (lambda p: p.write_text(json.dumps({**_modes_doc(), "damping_ratio": [0.02, 5.0, 0.02]})),
     "'damping_ratio'[1] is 5"),
    (lambda p: p.write_text(json.dumps({**_modes_doc(), "damping_ratio": ["x", 1, 2]})),
     "'damping_ratio' must be a list of numbers"),
])
def test_update_refuses_a_bad_modes_file(tmp_path, capsys, write, expect):
    modes = tmp_path / "modes.json"
    write(modes)
    rc, err = _run(capsys, ["update", "--mass", TOWER / "M5.txt", "--stiffness",
                            TOWER / "K5.txt", "--stiffness-unit", "kN/m", "--modes", modes,
                            "--out", tmp_path / "up"])
    _one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "up").exists()


@pytest.mark.parametrize("extra, expect", [
    (["--preset", "tower5-whitenoise", "--order", "4,2"], "improper"),
    (["--fs", "100", "--input-column", "1", "--output-column", "1"], "both 1"),
    (["--preset", "tower5-whitenoise", "--input-scale", "nan"], "--input-scale nan"),
    (["--preset", "tower5-whitenoise", "--input-scale", "0"], "--input-scale 0"),
    (["--preset", "tower5-whitenoise", "--input-scale", "2"], "the preset tower5-whitenoise"),
])
def test_fit_actuator_refuses_what_it_used_to_fit(tmp_path, capsys, extra, expect):
    from tests.conftest import shared

    wn = shared("tower5", "whitenoise_01.dat")
    rc, err = _run(capsys, ["fit-actuator", wn, *extra, "--out", tmp_path / "act"])
    _one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "act").exists()


def test_fit_actuator_onto_a_file(tmp_path, capsys):
    from tests.conftest import shared

    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc, err = _run(capsys, ["fit-actuator", shared("tower5", "whitenoise_01.dat"), "--preset",
                            "tower5-whitenoise", "--out", blocker])
    _one_line_exit_2(rc, err)
    assert "exists and is not a folder" in err


@pytest.mark.parametrize("argv, expect", [
    # each was attempted until a timeout or the OOM killer
    (["frontier", "{job}", "--scales", "0.01:0.05:10000000", "--out", "{out}"],
     "more than 200 scales"),
    (["robustness", "{job}", "--samples", "100000000", "--out", "{out}"],
     "at most 10000 sampled buildings"),
    (["robustness", "{job}", "--seed", "-1", "--samples", "5", "--out", "{out}"],
     "--seed -1"),  # a numpy traceback before
    (["sweep", "{grid}", "--workers", "100000", "--out", "{out}"], "worker processes"),
    (["sweep", "{grid}", "--retry-failed", "--out", "{out}"], "only with --resume"),
    (["play", "{h5}", "--building", "{building}",
      "--seed", "-5", "--out", "{out}"], "seed = -5"),  # a numpy traceback before
    (["play", "{h5}", "--building", "{building}",
      "--delay-s", "1e9", "--out", "{out}"], "expected less than the command's"),
    # progress lines were printed before these (2-3 lines)
    (["campaign", "{job}", "--building", "{building}",
      "--gain", "0", "--out", "{out}"], "--gain 0"),
    (["campaign", "{job}", "--building", "{building}",
      "--seed", "-1", "--out", "{out}"], "--seed -1"),
    (["iterate", "--job", "{job}", "--drive", "{h5}", "--measured", "{h5}", "--gain", "nan",
      "--out", "{out}"], "--gain nan"),
])
def test_round3_flags(tmp_path, capsys, demo_h5, argv, expect):
    job = tmp_path / "job.toml"
    job.write_text(JOB + "[rig]\nmax_stroke_m = 50.0\nmax_accel_m_s2 = 100.0\n")
    grid = tmp_path / "grid.toml"
    grid.write_text(f'base = "{job}"\n[grid]\n"load.pga_g" = [0.01]\n')
    out = tmp_path / "out"
    filled = [a.format(job=job, grid=grid, h5=demo_h5, out=out, building=_building(tmp_path))
              for a in argv]
    rc, err = _run(capsys, filled)
    _one_line_exit_2(rc, err)
    assert expect in err and not out.exists() and not out.with_suffix(".csv").exists()


@pytest.mark.parametrize("grid, expect", [
    # a typo failed every case, one row each, and exited 0
    ('"load.pga" = [0.01]', "[load] has no key 'pga'; did you mean `pga_g`?"),
    ('"load.pga_g" = [' + ", ".join(["0.01"] * 101) + ']\n"load.seed" = ['
     + ", ".join(str(i) for i in range(100)) + "]", "10100 cases; at most 10000"),
])
def test_a_sweep_grid_refused_before_any_case(tmp_path, capsys, grid, expect):
    job = tmp_path / "job.toml"
    job.write_text(JOB)
    g = tmp_path / "grid.toml"
    g.write_text(f'base = "{job}"\n[grid]\n{grid}\n')
    rc, err = _run(capsys, ["sweep", g, "--out", tmp_path / "out", "--quiet"])
    _one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "out").exists()


@pytest.mark.parametrize("text, expect", [
    ("[]", "a JSON list"),                      # a traceback before
    ("{}", "no exciter, errors"),               # an empty report, exit 0
    ('{"exciter": {}, "errors": [{"rel_rms": NaN}]}', "holds NaN"),  # 'nan' in the page
])
def test_report_refuses_what_is_not_a_run_summary(tmp_path, capsys, text, expect):
    (tmp_path / "summary.json").write_text(text)
    rc, err = _run(capsys, ["report", tmp_path])
    _one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "report.html").exists()
