"""Inputs read as what they are: a record, a model, an exciter that cannot be what the file
says is refused in one line (exit 2, no traceback), never read as something else."""

import os
import subprocess
import sys

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from tests.cli.refusals import JOB, TOWER_DATA, one_line_exit_2, run_cli
from tests.conftest import tower5_quake_job

DESIGN = 'targets = ["5:acceleration"]\nbandstop = "none"\nband_limit_hz = [0.15, 8.0]\n'


def _record_job(tmp_path, record) -> str:
    job = tmp_path / "job.toml"
    job.write_text(f"""[model]
builtin = "tower5"
[exciter]
type = "hmd"
floor = 5
mass_kg = 1500.0
[load]
type = "ground"
file = "{record}"
unit = "m/s^2"
dt_s = 0.01
[design]
{DESIGN}""", encoding="utf-8")
    return str(job)


def _refused(main, capsys, args, *needles):
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    # one error line (a run may print its job's name first)
    assert sum("error" in line for line in err.splitlines()) == 1, err
    assert "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def test_a_record_with_decimal_commas_is_refused_not_read_as_twice_the_samples(
        main, tmp_path, capsys):
    record = tmp_path / "quake.txt"
    x = 0.3 * np.sin(np.arange(2000) * 0.05)
    record.write_text("\n".join(f"{v:.4f}".replace(".", ",") for v in x) + "\n")
    _refused(main, capsys, ["design", _record_job(tmp_path, record), "--out",
                            str(tmp_path / "out")], "decimal comma")
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_a_fifo_or_a_device_as_a_record_is_refused_at_once(tmp_path, kind):
    if kind == "fifo":
        record = tmp_path / "quake.txt"
        os.mkfifo(record)
    else:
        record = "/dev/zero"
    job = _record_job(tmp_path, record)
    env = dict(os.environ)
    run = subprocess.run([sys.executable, "-m", "shakerdesign", "design", job, "--out",
                          str(tmp_path / "out")], capture_output=True, text=True, timeout=120,
                         env=env)
    assert run.returncode == 2, run.stderr
    assert "not a regular file" in run.stderr and "Traceback" not in run.stderr


def test_an_exciter_floor_that_is_not_an_integer_is_refused(main, tmp_path, capsys):
    import shakerdesign as sd

    with pytest.raises(InputError, match="floor = 4.7"):
        sd.HMD(1500.0, 4.7)
    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job(design=DESIGN).replace("floor = 5", "floor = 4.7"))
    _refused(main, capsys, ["design", str(job), "--out", str(tmp_path / "o")], "4.7")


def test_an_exciter_of_1e_300_kg_is_refused(main, tmp_path, capsys):
    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job(design=DESIGN).replace("mass_kg = 1500.0",
                                                           "mass_kg = 1e-300"))
    _refused(main, capsys, ["design", str(job), "--out", str(tmp_path / "o")], "mass_kg")
    assert not (tmp_path / "o").exists()


def test_a_complex_stiffness_is_refused_not_cast_to_real(tmp_path):
    import shakerdesign as sd

    with pytest.raises(InputError, match="complex"):
        sd.BuildingModel(np.eye(2) * 1e3, np.array([[2e6, -1e6], [-1e6, 1e6]]) * (1 + 0.02j))


def test_scaled_by_zero_or_a_negative_factor_and_an_unknown_format_are_refused(
        small_lms_run, tmp_path):
    for factor in (0, -1, float("nan")):
        with pytest.raises(InputError, match="`factor`"):
            small_lms_run.scaled(factor)
    with pytest.raises(InputError, match="`formats`"):
        small_lms_run.save(tmp_path / "run", formats=("docx",), figures=False)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("where", ["job", "rig"])
def test_deeply_nested_toml_is_refused_in_one_line(main, tmp_path, capsys, where):
    nested = tmp_path / "nested.toml"
    nested.write_text("a = " + "[" * 50_000 + "]" * 50_000 + "\n")
    if where == "job":
        args = ["design", str(nested), "--out", str(tmp_path / "o")]
    else:
        from shakerdesign.export import CommandSignal, write_command

        f = write_command(CommandSignal(np.zeros(10), 100.0, ["command"], ["N"]),
                          tmp_path / "c.csv")
        args = ["inspect", str(f), "--rig", str(nested)]
    _refused(main, capsys, args, "nested too deep")


@pytest.mark.parametrize("edit, expect", [
    (lambda t: t.replace("envelope_s = [2.0, 5.0]", "envelope_s = [2.0, 5.0]\npreroll_s = -5"),
     "preroll_s = -5: expected a number >= 0 s"),
    (lambda t: t.replace("duration_s = 20.0", "duration_s = 20.0\nfs_hz = 0"),
     "fs_hz = 0: expected a number > 0 Hz"),
    (lambda t: t.replace("mass_kg = 1500.0", 'mass_kg = "1500 kg"'),
     "mass_kg = '1500 kg': expected a number"),
    (lambda t: t.replace("band_limit_hz = [0.15, 8.0]", "band_limit_hz = [0.15, 80.0]"),
     "above the load's Nyquist frequency 50 Hz"),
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
    rc, err = run_cli(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "out").exists()


def test_a_one_sample_record(tmp_path, capsys):
    (tmp_path / "one.txt").write_text("12.5\n")
    job = tmp_path / "job.toml"
    job.write_text(JOB.replace('generator = "kanai-tajimi"\nduration_s = 20.0\nseed = 1\n',
                               f'file = "{tmp_path / "one.txt"}"\nunit = "cm/s^2"\ndt_s = 0.01\n'))
    rc, err = run_cli(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    one_line_exit_2(rc, err)
    assert not (tmp_path / "out").exists()


def test_an_all_zero_record_is_refused_not_a_traceback(tmp_path, capsys):
    (tmp_path / "zeros.txt").write_text("0.0\n" * 2000)
    job = tmp_path / "job.toml"
    job.write_text(JOB.replace('generator = "kanai-tajimi"\nduration_s = 20.0\nseed = 1\n'
                               'pga_g = 0.05\n',
                               f'file = "{tmp_path / "zeros.txt"}"\nunit = "cm/s^2"\n'
                               'dt_s = 0.01\n'))
    rc, err = run_cli(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    one_line_exit_2(rc, err)
    assert "every sample is zero" in err and not (tmp_path / "out").exists()


def test_a_job_saved_with_a_byte_order_mark_is_read(tmp_path, capsys):
    job = tmp_path / "job.toml"
    job.write_bytes(b"\xef\xbb\xbf" + JOB.encode())
    rc, err = run_cli(capsys, ["job", "--check", job])
    assert rc == 0, err


def test_modal_with_k_zero_is_refused(tmp_path, capsys):
    np.savetxt(tmp_path / "K.txt", np.zeros((5, 5)))
    rc, err = run_cli(capsys, ["modal", "--mass", TOWER_DATA / "M5.txt", "--stiffness",
                              tmp_path / "K.txt", "--json"])
    one_line_exit_2(rc, err)
    assert "stiffness" in err.lower()


def test_a_negative_mass_names_the_mass(tmp_path, capsys):
    m = np.loadtxt(TOWER_DATA / "M5.txt")
    m = np.diag(m) if m.ndim == 1 else m
    m[2, 2] = -abs(m[2, 2])
    np.savetxt(tmp_path / "M.txt", m)
    rc, err = run_cli(capsys, ["modal", "--mass", tmp_path / "M.txt", "--stiffness",
                              TOWER_DATA / "K5.txt", "--stiffness-unit", "kN/m"])
    one_line_exit_2(rc, err)
    assert "linearly dependent" not in err and "mass" in err.lower()


def _write_matrices(tmp_path):
    np.savetxt(tmp_path / "M.txt", np.eye(5) * 19_400.0)
    np.savetxt(tmp_path / "K.txt", np.diag([2e7] * 5))
    return tmp_path / "M.txt", tmp_path / "K.txt"


@pytest.mark.parametrize("command", ["design", "check"])
def test_a_builtin_model_with_matrix_files_is_refused_not_one_silently_read(
        main, tmp_path, capsys, command):
    mass, stiffness = _write_matrices(tmp_path)
    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job(design=DESIGN).replace(
        'builtin = "tower5"',
        f'builtin = "tower5"\nmass = "{mass}"\nstiffness = "{stiffness}"'))
    args = (["design", str(job), "--out", str(tmp_path / "o")] if command == "design"
            else ["job", "--check", str(job)])
    _refused(main, capsys, args, "builtin", "mass, stiffness", "contradict")
    assert not (tmp_path / "o").exists()


def test_a_test_building_file_with_builtin_and_matrix_files_is_refused(tmp_path):
    from shakerdesign.jobs.job import model_from_table

    mass, stiffness = _write_matrices(tmp_path)
    with pytest.raises(InputError, match="contradict"):
        model_from_table({"builtin": "tower5", "stiffness": str(stiffness)}, tmp_path,
                         "building.toml [model]")
    with pytest.raises(InputError, match="file"):
        model_from_table({"builtin": "tower5", "file": "b76.mat"}, tmp_path,
                         "building.toml [model]")


def test_dt_s_and_fs_hz_that_disagree_are_refused(main, tmp_path, capsys):
    record = tmp_path / "quake.txt"
    np.savetxt(record, 0.3 * np.sin(np.arange(2000) * 0.05))
    job = tmp_path / "job.toml"
    _record_job(tmp_path, record)
    job.write_text(job.read_text().replace("dt_s = 0.01", "dt_s = 0.01\nfs_hz = 50.0"))
    _refused(main, capsys, ["design", str(job), "--out", str(tmp_path / "out")],
             "dt_s = 0.01", "fs_hz = 50", "contradict")
    assert not (tmp_path / "out").exists()


def _at2(tmp_path, dt_text: str = ".0100"):
    record = tmp_path / "quake.AT2"
    values = 0.03 * np.sin(np.arange(2000) * 0.05)
    body = "\n".join("  ".join(f"{v:.6f}" for v in values[i:i + 5])
                     for i in range(0, values.size, 5))
    record.write_text("PEER NGA STRONG MOTION DATABASE RECORD\na test\n"
                      "ACCELERATION TIME SERIES IN UNITS OF G\n"
                      f"NPTS= {values.size}, DT= {dt_text} SEC\n{body}\n")
    return record


def test_an_at2_header_dt_against_a_given_dt_s_is_refused(main, tmp_path, capsys):
    job = _record_job(tmp_path, _at2(tmp_path, ".0050"))
    _refused(main, capsys, ["design", job, "--out", str(tmp_path / "out")],
             "DT = 0.005", "`dt` = 0.01", "contradict")
    assert not (tmp_path / "out").exists()


def test_an_at2_header_dt_that_agrees_with_dt_s_is_read():
    import tempfile
    from pathlib import Path

    import shakerdesign as sd

    with tempfile.TemporaryDirectory() as d:
        path = _at2(Path(d))
        assert sd.read_at2(path, dt=0.01).fs == 100.0
        with pytest.raises(InputError, match="contradict"):
            sd.read_at2(path, dt=0.02)


@pytest.mark.parametrize("band", ["", "band_limit_hz = [0.15, 8.0]\n"])
def test_a_stiffness_in_kn_per_m_read_as_n_per_m_is_named_as_a_unit_slip(
        main, tmp_path, capsys, band):
    from shakerdesign.model.tower5 import tower5_model

    tower = tower5_model()
    np.savetxt(tmp_path / "M.txt", tower.M)
    np.savetxt(tmp_path / "K.txt", tower.K / 1000.0)  # kN/m, the file's unit left at N/m
    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job(design='targets = ["5:acceleration"]\nbandstop = "none"\n'
                                    'envelope_s = [2.0, 5.0]\n' + band).replace(
        'builtin = "tower5"', 'mass = "M.txt"\nstiffness = "K.txt"\nrayleigh_zeta = 0.02'))
    err = _refused(main, capsys, ["design", str(job), "--out", str(tmp_path / "o")],
                   "first mode is 0.0166", "kN/m read as N/m", "0.5249 Hz")
    assert "non-causal" not in err
    assert not (tmp_path / "o").exists()
    # the same files with the unit said are designed
    job.write_text(job.read_text().replace('stiffness = "K.txt"',
                                           'stiffness = "K.txt"\nstiffness_unit = "kN/m"'))
    assert main(["job", "--check", str(job)]) == 0


SECRET = "hunter2-SECRET-TOKEN"


@pytest.mark.parametrize("name, content", [
    ("first.txt", f"{SECRET}\n0.1\n0.2\n"),
    ("middle.txt", f"0.1\n0.2 {SECRET}\n0.3\n"),
    ("comma.txt", f"0,1 {SECRET.replace('-', ',')}\n"),
    ("decimal.txt", "0,12 0,13\n0,14 0,15\n"),
    ("quake.AT2", f"PEER\n{SECRET}\nG\n{SECRET} NPTS DT\n0.1 0.2\n"),
    ("values.AT2", f"PEER\nx\nG\nNPTS= 3, DT= .0100 SEC\n0.1 0.2 {SECRET}\n"),
])
def test_an_unreadable_load_file_is_refused_without_echoing_its_content(
        main, tmp_path, capsys, name, content):
    record = tmp_path / name
    record.write_text(content)
    job = _record_job(tmp_path, record)
    err = _refused(main, capsys, ["design", job, "--out", str(tmp_path / "out")], name)
    assert "hunter2" not in err and "SECRET" not in err and "0,1" not in err, err


def test_an_unreadable_wind_file_is_refused_without_echoing_its_content(main, tmp_path,
                                                                       capsys):
    wind = tmp_path / "wind.csv"
    for body in (f"t,{SECRET}\n0,1\n", f"t,floor_5\n0,{SECRET}\n"):
        wind.write_text(body)
        job = tmp_path / "job.toml"
        job.write_text(_record_job(tmp_path, wind) and (tmp_path / "job.toml").read_text()
                       .replace('type = "ground"', 'type = "wind"')
                       .replace('unit = "m/s^2"\ndt_s = 0.01', 'unit = "N"\nfs_hz = 100.0'))
        err = _refused(main, capsys, ["design", str(job), "--out", str(tmp_path / "o")],
                       "wind.csv")
        assert "hunter2" not in err and "SECRET" not in err, err
