"""A hostile re-run of the classes of defects the last pass found, on new files and values.

Each case goes through the command line: bad input is refused in one line with exit 2, no
traceback and nothing written; a command past its rig is refused by `inspect` (exit 1) and
`export` (exit 2) whatever tool wrote it. Classes: rig checks on the samples of another tool's
file, folders, inputs read as what they are (records, matrices, contradictory keys), limits a job
cannot meet, flags that would be ignored, messages that must not echo a file.
"""

import shutil

import numpy as np
import pytest

from tests.cli.refusals import JOB, JOB_WITHIN_RIG, TOWER_DATA, one_line_exit_2, run_cli
from tests.conftest import shared

TOWER = TOWER_DATA
BLOCK = 512
#: the generator lines of JOB, replaced by a record file in the record cases
GENERATOR = 'generator = "kanai-tajimi"\nduration_s = 20.0\nseed = 1\n'


def foreign_rpc3(path, data, dt, dtype="FLOATING_POINT", ppf=256, unit="m/s^2"):
    """An RPC-III drive file as another tool writes it: no SD.* keys, zero-padded frames."""
    data = np.atleast_2d(np.asarray(data, dtype=float))
    n_ch, n = data.shape
    frames = -(-n // ppf)
    scale = max(float(np.abs(data).max(initial=0.0)) / 32000.0, 1e-12)
    keys = [("FORMAT", "BINARY_IEEE_LITTLE_END"), ("NUM_HEADER_BLOCKS", 0), ("NUM_PARAMS", 0),
            ("FILE_TYPE", "TIME_HISTORY"), ("TIME_TYPE", "DRIVE"), ("DELTA_T", dt),
            ("CHANNELS", n_ch), ("PTS_PER_FRAME", ppf), ("PTS_PER_GROUP", ppf),
            ("FRAMES", frames), ("DATA_TYPE", dtype)]
    for i in range(1, n_ch + 1):
        keys += [(f"DESC.CHAN_{i}", f"drive{i}"), (f"UNITS.CHAN_{i}", unit)]
        if dtype == "SHORT_INTEGER":
            keys.append((f"SCALE.CHAN_{i}", f"{scale:.8E}"))
    n_blocks = -(-len(keys) * 128 // BLOCK)
    keys[1], keys[2] = ("NUM_HEADER_BLOCKS", n_blocks), ("NUM_PARAMS", len(keys))
    head = b"".join(k.encode().ljust(32, b"\0") + str(v).encode().ljust(96, b"\0")
                    for k, v in keys).ljust(n_blocks * BLOCK, b"\0")
    padded = np.zeros((n_ch, frames * ppf))
    padded[:, :n] = data
    frames_data = [padded[:, f * ppf:(f + 1) * ppf] for f in range(frames)]
    if dtype == "SHORT_INTEGER":
        body = b"".join(np.round(fr / scale).astype("<i2").tobytes() for fr in frames_data)
    else:
        body = b"".join(fr.astype("<f4").tobytes() for fr in frames_data)
    path.write_bytes(head + body)
    return path


def _hmd_drive(fs=200.0, n=4000):
    t = np.arange(n) / fs
    envelope = np.clip(np.minimum(t / 2.0, (t[-1] - t) / 2.0), 0.0, 1.0)
    return 2.0 * np.sin(2 * np.pi * 1.7 * t) * envelope


RIG = 'fs_hz = 200.0\nunit = "m/s^2"\nmax_accel_m_s2 = 3.0\n'


# ------------------------------------------------- rig checks on another tool's samples


@pytest.mark.parametrize("dtype", ["FLOATING_POINT", "SHORT_INTEGER"])
def test_a_breach_at_a_random_sample_of_a_foreign_rpc3_drive_is_refused(dtype, main, tmp_path,
                                                                       capsys):
    x = _hmd_drive()
    k = int(np.random.default_rng(23).integers(x.size - 300, x.size - 50))  # in the ramp-out
    x[k] = 1.0101 * 3.0 * (1.0 if x[k] >= 0 else -1.0)
    drive = foreign_rpc3(tmp_path / "drive.drv", x, 1 / 200.0, dtype=dtype)
    (tmp_path / "rig.toml").write_text(RIG)
    rc, err = run_cli(capsys, ["inspect", drive, "--rig", tmp_path / "rig.toml"])
    assert rc == 1 and f"(sample {k})" in err and "acceleration" in err, err
    rc, err = run_cli(capsys, ["export", drive, "--rig", tmp_path / "rig.toml", "--to", "csv",
                               "--out", tmp_path / "x.csv"])
    one_line_exit_2(rc, err)
    assert not (tmp_path / "x.csv").exists()


def test_the_same_foreign_drive_within_the_rig_passes(main, tmp_path, capsys):
    drive = foreign_rpc3(tmp_path / "drive.drv", _hmd_drive(), 1 / 200.0)
    (tmp_path / "rig.toml").write_text(RIG)
    rc, err = run_cli(capsys, ["inspect", drive, "--rig", tmp_path / "rig.toml"])
    assert rc == 0, err


@pytest.mark.parametrize("dt, data, expect", [
    (1e-300, None, "at most 1e+06 Hz"),     # was read as a 1e300 Hz command, exit 0
    (1 / 200.0, np.zeros((1, 0)), "no samples"),  # was nan statistics with exit 0
    (0.0, None, "corrupt RPC-III header"),
    (-0.005, None, "corrupt RPC-III header"),
    ("nan", None, "corrupt RPC-III header"),
])
def test_a_foreign_rpc3_header_that_cannot_be_played_is_refused(dt, data, expect, main,
                                                                tmp_path, capsys):
    drive = foreign_rpc3(tmp_path / "drive.drv", _hmd_drive() if data is None else data, dt)
    (tmp_path / "rig.toml").write_text(RIG)
    for argv in (["inspect", drive, "--rig", tmp_path / "rig.toml"],
                 ["export", drive, "--to", "csv", "--out", tmp_path / "x.csv"]):
        rc, err = run_cli(capsys, argv)
        one_line_exit_2(rc, err)
        assert expect in err and not (tmp_path / "x.csv").exists()


def test_a_rig_file_with_limits_at_the_top_and_in_a_rig_table_is_refused(main, tmp_path,
                                                                        capsys):
    drive = foreign_rpc3(tmp_path / "drive.drv", _hmd_drive(), 1 / 200.0)
    rig = tmp_path / "rig.toml"
    rig.write_text("max_accel_m_s2 = 3.0\n[rig]\nmax_accel_m_s2 = 2.0\n")  # [rig] won silently
    rc, err = run_cli(capsys, ["inspect", drive, "--rig", rig])
    one_line_exit_2(rc, err)
    assert "max_accel_m_s2" in err and "one place" in err


# ------------------------------------------------------------------------------ folders


def test_design_force_into_a_folder_of_a_users_files_keeps_them(main, tmp_path, capsys):
    folder = tmp_path / "mine"
    (folder / "measured").mkdir(parents=True)
    (folder / "notes.md").write_text("test plan")
    (folder / "measured" / "run1.csv").write_text("1\n")
    job = tmp_path / "job.toml"
    job.write_text(JOB_WITHIN_RIG)
    rc, err = run_cli(capsys, ["design", job, "--out", folder, "--force", "--quiet",
                               "--no-figures"])
    one_line_exit_2(rc, err)
    assert sorted(p.name for p in folder.iterdir()) == ["measured", "notes.md"]
    assert (folder / "notes.md").read_text() == "test plan"


# -------------------------------------------------------------------- records and keys


def _record_job(tmp_path, record, load="unit = \"m/s^2\"\ndt_s = 0.01\n", base=JOB):
    job = tmp_path / "job.toml"
    job.write_text(base.replace(GENERATOR, f'file = "{record}"\n{load}'))
    return job


def _quake(n=2000):
    return 0.3 * np.sin(np.arange(n) * 0.05) * np.hanning(n)


def _write(path, text):
    path.write_text(text)
    return path


RECORDS = {
    "decimal comma, time;value": (lambda d: _write(d / "q.txt", "\n".join(
        f"{i * 0.01:.2f};{v:.4f}".replace(".", ",") for i, v in enumerate(_quake())) + "\n"),
        "decimal comma"),
    "decimal comma, four per row": (lambda d: _write(d / "q.txt", "\n".join(
        "\t".join(f"{v:.3f}".replace(".", ",") for v in _quake()[i:i + 4])
        for i in range(0, 2000, 4)) + "\n"), "decimal comma"),
    "a symlink to itself": (lambda d: (d / "q.txt").symlink_to(d / "q.txt") or d / "q.txt",
                            "cannot read"),
    "a folder": (lambda d: (d / "q").mkdir() or d / "q", "is a folder"),
    "an empty file": (lambda d: _write(d / "q.txt", ""), "empty record"),
    "comments only": (lambda d: _write(d / "q.txt", "# PEER\n# no data\n"), "empty record"),
    "an infinity": (lambda d: _write(d / "q.txt", "0.1\n0.2\ninf\n" + "0.0\n" * 500),
                    "line 3, entry 1: NaN or infinity"),
    "binary content": (lambda d: (d / "q.txt").write_bytes(
        b"\x89PNG\r\n\x1a\nSECRETCONTENT" + bytes(range(256)) * 4) and d / "q.txt",
        "not a text file"),
}


@pytest.mark.parametrize("case", RECORDS)
def test_a_record_that_is_not_one_column_of_numbers_is_refused(case, tmp_path, capsys):
    make, expect = RECORDS[case]
    job = _record_job(tmp_path, make(tmp_path))
    rc, err = run_cli(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    one_line_exit_2(rc, err)
    assert expect in err and "SECRET" not in err and not (tmp_path / "out").exists()


def test_an_at2_whose_npts_disagrees_with_its_values_is_refused(tmp_path, capsys):
    x = _quake(1000)
    at2 = _write(tmp_path / "q.AT2", "PEER NGA\nquake\nACCELERATION IN UNITS OF G\n"
                 "NPTS=  3000, DT=   .0100 SEC\n" + "\n".join(
                     " ".join(f"{v:.6E}" for v in x[i:i + 5]) for i in range(0, 1000, 5)))
    job = _record_job(tmp_path, at2, 'unit = "g"\n')
    rc, err = run_cli(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    one_line_exit_2(rc, err)
    assert "NPTS=3000" in err and not (tmp_path / "out").exists()


RECORD_KEYS = 'unit = "m/s^2"\ndt_s = 0.01\n'
JOBS = {
    # keys the load does not use: each was silently ignored
    "seed on a record file": (lambda r: JOB.replace(GENERATOR, f'file = "{r}"\n{RECORD_KEYS}'
                                                    "seed = 4\n"), "[load].seed"),
    "duration_s on a record file": (lambda r: JOB.replace(
        GENERATOR, f'file = "{r}"\n{RECORD_KEYS}duration_s = 60.0\n'), "[load].duration_s"),
    "dt_s on a generator": (lambda r: JOB.replace("seed = 1\n", "seed = 1\ndt_s = 0.02\n"),
                            "[load].dt_s"),
    "a column on a generator": (lambda r: JOB.replace("seed = 1\n", "seed = 1\ncolumn = 1\n"),
                                "[load].column"),
    "a wind calibration on a quake": (lambda r: JOB.replace(
        "seed = 1\n", "seed = 1\ncalibrate_rms_acc_m_s2 = 0.1\n"), "calibrate_rms_acc_m_s2"),
    # values that cannot be
    "a negative dt_s": (lambda r: JOB.replace(GENERATOR, f'file = "{r}"\nunit = "m/s^2"\n'
                                              "dt_s = -0.01\n"), "dt_s = -0.01"),
    "dt_s nan": (lambda r: JOB.replace(GENERATOR, f'file = "{r}"\nunit = "m/s^2"\n'
                                       "dt_s = nan\n"), "dt_s = nan"),
    "pga_g inf": (lambda r: JOB.replace("pga_g = 0.05", "pga_g = inf"), "pga_g = inf"),
    "an exciter of 1e300 kg": (lambda r: JOB.replace("mass_kg = 1500.0", "mass_kg = 1e300"),
                               "mass_kg = 1e+300"),
    "an exciter of nan kg": (lambda r: JOB.replace("mass_kg = 1500.0", "mass_kg = nan"),
                             "mass_kg = nan"),
    "floor = true": (lambda r: JOB.replace("floor = 5", "floor = true"), "floor = True"),
    "an LMS with an ATMD's tuning": (lambda r: JOB.replace('type = "hmd"', 'type = "lms"')
                                     .replace("mass_kg = 1500.0", "mass_kg = 1500.0\n"
                                              "freq_hz = 1.0"), "ATMD keys"),
    # `job --check` called it valid; `design` refused it
    "two weights for one target": (lambda r: JOB.replace(
        'targets = ["5:acceleration"]', 'targets = ["5:acceleration"]\nweights = [1.0, 2.0]'),
        "2 given for 1 target"),
    "one target twice": (lambda r: JOB.replace(
        'targets = ["5:acceleration"]', 'targets = ["5:acceleration", "acceleration:5"]'),
        "targeted once"),
    "a reversed band limit": (lambda r: JOB.replace("band_limit_hz = [0.15, 8.0]",
                                                    "band_limit_hz = [8.0, 0.15]"),
                              "expected low < high"),
}


@pytest.mark.parametrize("case", JOBS)
def test_a_job_key_that_contradicts_or_cannot_be_is_refused(case, main, tmp_path, capsys):
    record = _write(tmp_path / "q.txt", "\n".join(f"{v:.6f}" for v in _quake()) + "\n")
    make, expect = JOBS[case]
    job = _write(tmp_path / "job.toml", make(record))
    for argv in (["job", "--check", job],
                 ["design", job, "--out", tmp_path / "out", "--quiet"]):
        rc, err = run_cli(capsys, argv)
        one_line_exit_2(rc, err)
        assert expect in err and not (tmp_path / "out").exists(), err


def test_a_wind_load_with_a_baseline_correction_is_refused(tmp_path, capsys):
    job = _write(tmp_path / "job.toml", JOB.replace(
        'type = "ground"\n' + GENERATOR + "pga_g = 0.05\n",
        'type = "wind"\ngenerator = "across-wind"\nduration_s = 60.0\n'
        "baseline_correct = true\n"))
    rc, err = run_cli(capsys, ["job", "--check", job])
    one_line_exit_2(rc, err)
    assert "[load].baseline_correct" in err


def _matrix_with(tmp_path, name, edit):
    K = np.loadtxt(f"{TOWER}/K5.txt")
    rows = [[f"{v:.8e}" for v in row] for row in K]
    edit(rows)
    return _write(tmp_path / name, "\n".join(" ".join(r) for r in rows) + "\n")


@pytest.mark.parametrize("edit, expect", [
    (lambda rows: rows[2].__setitem__(2, "nan"), "line 3, entry 3: NaN or infinity"),
    (lambda rows: rows[1].__setitem__(1, "1e6+2j"), "line 2, entry 2: not a number"),
    (lambda rows: rows[0].__setitem__(1, str(1.5 * float(rows[0][1]))), "not symmetric"),
    (lambda rows: rows[3].pop(), "line 4 has 4 values"),
])
def test_a_stiffness_file_that_is_not_a_stiffness_matrix_is_refused(edit, expect, tmp_path,
                                                                    capsys):
    K = _matrix_with(tmp_path, "K.txt", edit)
    rc, err = run_cli(capsys, ["modal", "--mass", f"{TOWER}/M5.txt", "--stiffness", K,
                               "--json"])
    one_line_exit_2(rc, err)
    assert expect in err
    job = _write(tmp_path / "job.toml", JOB.replace(
        'builtin = "tower5"', f'mass = "{TOWER}/M5.txt"\nstiffness = "{K}"'))
    rc, err = run_cli(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "out").exists()


# -------------------------------------------------- limits the job cannot meet, named first


@pytest.mark.parametrize("rig, expect", [
    ("fs_hz = 50.0\n", "the rig plays 50 Hz"),
    ('unit = "N"\n', "the HMD's command is in 'm/s^2'"),
    ("max_duration_s = 5.0\n", "the rig plays at most 5 s"),
])
def test_a_job_no_record_scale_can_fit_is_invalid_before_any_design(rig, expect, tmp_path,
                                                                    capsys):
    job = _write(tmp_path / "job.toml", JOB_WITHIN_RIG + rig)
    rc, err = run_cli(capsys, ["job", "--check", job])
    one_line_exit_2(rc, err)
    assert expect in err and "whatever the record's scale" in err


# ------------------------------------------------------------------ flags that do nothing


@pytest.mark.parametrize("argv, expect", [
    (["frontier", "{job}", "--scales", "1:0.1:3", "--out", "{out}"], "0 < LO <= HI"),
    (["frontier", "{job}", "--scales", "0.1:nan:3", "--out", "{out}"], "0 < LO <= HI"),
    (["frontier", "{job}", "--scales", "0:1:3", "--out", "{out}"], "0 < LO <= HI"),
    (["frontier", "{job}", "--scales", "0.1:1:3", "--max-error", "-1", "--out", "{out}"],
     "--max-error -1"),
    # "csv,,h5": the empty entry was dropped and the play written (exit 0)
    (["play", "{h5}", "--building", "{building}", "--formats", "csv,,h5", "--out", "{out}"],
     "an empty entry"),
    (["play", "{h5}", "--building", "{building}", "--delay-s", "nan", "--out", "{out}"],
     "delay = nan"),
    (["play", "{h5}", "--building", "{building}", "--max-stroke", "0", "--out", "{out}"],
     "--max-stroke 0"),
    (["campaign", "{job}", "--building", "{building}", "--iterations", "0", "--out", "{out}"],
     "--iterations 0"),
    (["campaign", "{job}", "--building", "{building}", "--gain", "0", "--out", "{out}"],
     "--gain 0"),
])
def test_a_flag_that_would_do_nothing_or_cannot_be_is_refused(argv, expect, demo_h5, tmp_path,
                                                             capsys):
    job = _write(tmp_path / "job.toml", JOB_WITHIN_RIG)
    building = _write(tmp_path / "building.toml", '[model]\nbuiltin = "tower5"\n')
    out = tmp_path / "out"
    rc, err = run_cli(capsys, [a.format(job=job, h5=demo_h5, building=building, out=out)
                               for a in argv])
    one_line_exit_2(rc, err)
    assert expect in err and not out.exists() and not out.with_suffix(".csv").exists()


@pytest.mark.parametrize("order, expect", [("0,0", "denominator degree must be >= 1"),
                                           ("-1,2", "degrees must be >= 0"),
                                           ("3", "expected two numbers")])
def test_fit_actuator_orders_that_cannot_fit_are_refused(order, expect, tmp_path, capsys):
    noise = shared("tower5", "whitenoise_01.dat")
    rc, err = run_cli(capsys, ["fit-actuator", noise, "--preset", "tower5-whitenoise",
                               f"--order={order}", "--out", tmp_path / "act"])
    one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "act").exists()


@pytest.mark.parametrize("edit, expect", [
    (lambda s: s.update(errors="oops"), "errors is a str"),
    (lambda s: s.update(exciter=[1]), "exciter is a list"),
    (None, "not a readable summary"),
])
def test_report_on_a_summary_of_wrong_types_is_refused(edit, expect, demo_h5, tmp_path,
                                                       capsys):
    import json

    run = tmp_path / "run"
    shutil.copytree(demo_h5.parent, run)
    if edit is None:
        (run / "summary.json").write_text('{"errors": [')
    else:
        summary = json.loads((run / "summary.json").read_text())
        edit(summary)
        (run / "summary.json").write_text(json.dumps(summary))
    rc, err = run_cli(capsys, ["report", run])
    one_line_exit_2(rc, err)
    assert expect in err and not (run / "report.html").exists()


@pytest.mark.slow  # reads the 76-storey model first (2-5 s)
def test_benchmark76_with_an_empty_target_entry_is_refused(tmp_path, capsys):
    matrices = shared("benchmark76", "76dof_MKC_matrix.mat")
    rc, err = run_cli(capsys, ["benchmark76", "--matrices", matrices, "--target",
                               "75:acceleration,", "--out", tmp_path / "b", "--quiet"])
    one_line_exit_2(rc, err)
    assert "an empty entry" in err and "--target" in err and not (tmp_path / "b").exists()


# ---------------------------------------------- our own files read without their sidecar


def _without_sidecar(path, folder):
    """A CSV copied alone, as a user mails it or another tool exports it."""
    folder.mkdir(exist_ok=True)
    copy = folder / path.name
    shutil.copyfile(path, copy)
    return copy


def test_a_command_csv_without_its_sidecar_keeps_its_channel_name_for_the_rig(
        demo_h5, tmp_path, capsys):
    """The header cell 'command (moving-mass absolute acceleration) [m/s^2]' is the channel
    'command': a rig that names its channel found none before, a violation of nothing."""
    csv = _without_sidecar(demo_h5.with_suffix(".csv"), tmp_path / "alone")
    rig = _write(tmp_path / "rig.toml", 'channel = "command"\nunit = "m/s^2"\n'
                 "max_accel_m_s2 = 100.0\n")
    rc, err = run_cli(capsys, ["inspect", csv, "--rig", rig])
    assert rc == 0, err
    tight = _write(tmp_path / "tight.toml", 'channel = "command"\nmax_accel_m_s2 = 1.0\n')
    rc, err = run_cli(capsys, ["inspect", csv, "--rig", tight])
    assert rc == 1 and "acceleration" in err and "no channel" not in err, err


@pytest.mark.parametrize("edit, expect", [
    (lambda rows: rows.__setitem__(500, rows[500].rsplit(",", 1)[0] + ",nan"),
     "is nan (1 non-finite samples)"),
    (lambda rows: rows.__delitem__(slice(len(rows) // 2, None)), "expected the whole play"),
])
def test_a_measured_record_without_its_sidecar_is_checked_as_a_record(edit, expect, demo_h5,
                                                                     tmp_path, capsys):
    job = _write(tmp_path / "job.toml", JOB_WITHIN_RIG)
    building = _write(tmp_path / "building.toml", '[model]\nbuiltin = "tower5"\n')
    rc, err = run_cli(capsys, ["play", demo_h5, "--building", building, "--formats", "csv",
                               "--out", tmp_path / "measured"])
    assert rc == 0, err
    record = _without_sidecar(tmp_path / "measured.csv", tmp_path / "alone")
    rows = record.read_text().splitlines()
    edit(rows)
    record.write_text("\n".join(rows) + "\n")
    rc, err = run_cli(capsys, ["iterate", "--job", job, "--drive", demo_h5, "--measured",
                               record, "--out", tmp_path / "next"])
    one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "next").exists()


def test_fit_actuator_does_not_add_to_a_design_folder_unasked(demo_h5, tmp_path, capsys):
    noise = shared("tower5", "whitenoise_01.dat")
    run = tmp_path / "run"
    shutil.copytree(demo_h5.parent, run)
    before = sorted(p.name for p in run.iterdir())
    rc, err = run_cli(capsys, ["fit-actuator", noise, "--preset", "tower5-whitenoise",
                               "--out", run])
    one_line_exit_2(rc, err)
    assert "another command's run" in err and sorted(p.name for p in run.iterdir()) == before


def test_report_into_a_missing_folder_names_the_folder_not_an_edited_summary(demo_h5,
                                                                           tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(demo_h5.parent, run)
    rc, err = run_cli(capsys, ["report", run, "--out", tmp_path / "nowhere" / "r.html"])
    one_line_exit_2(rc, err)
    assert "does not exist" in err and "edited" not in err
