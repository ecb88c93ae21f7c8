"""`shakerdesign device-test` through the real main(): outputs, indices, one-line errors."""

import json
from pathlib import Path

import numpy as np
import pytest

from shakerdesign.export import CommandSignal, write_command
from tests.conftest import tower5_quake_job

ROOT = Path(__file__).resolve().parents[2]
DEVICE = str(ROOT / "cli" / "mr-damper-1t.toml")
JOB = tower5_quake_job(duration_s=10.0, seed=3, pga_g=0.005, name="short quake",
                       design='targets = ["5:acceleration"]\n')


@pytest.fixture
def job(tmp_path):
    path = tmp_path / "job.toml"
    path.write_text(JOB)
    return str(path)


def test_ground_run_writes_summary_response_and_figure(main, job, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["device-test", job, "--device", DEVICE, "--controller", "passive:1.0",
               "--excitation", "ground", "--out", str(out)])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    j = summary["indices"]
    assert 0 < j["J_disp"] < 1  # 2 dampers at 1 A hold the 1st floor back
    peak = summary["controlled"]["peak_displacement_m"]["1"]
    assert peak == pytest.approx(j["J_disp"] * summary["uncontrolled"]
                                 ["peak_displacement_m"]["1"], rel=1e-12)
    header = (out / "response.csv").read_text().splitlines()[0]
    assert header.startswith("time_s,1:relative_displacement [m],"
                             "1:relative_displacement (uncontrolled) [m],"
                             "1:absolute_acceleration [m/s^2]")
    assert header.endswith("damper_force [N],current [A],current_command [A]")
    from shakerdesign.model.plant import parse_output

    columns = [c.split(" [")[0].split(" (")[0] for c in header.split(",")[1:-3]]
    assert {parse_output(c) for c in columns} == {(1, "displacement")} | {
        (f, "acceleration") for f in (1, 2, 3, 4, 5)}  # every column a FLOOR:QUANTITY
    assert (out / "device_test.png").stat().st_size > 20_000
    assert "J_disp" in capsys.readouterr().out


def test_command_file_is_played_through_the_hmd(main, job, tmp_path):
    t = np.arange(800) / 100.0
    cmd = 0.5 * np.sin(2 * np.pi * 0.52 * t) * np.clip(np.minimum(t, t[-1] - t), 0, 1)
    path = tmp_path / "cmd.csv"
    write_command(CommandSignal(cmd, 100.0, ["command"], ["m/s^2"], t0=-1.0), path)
    out = tmp_path / "out"
    rc = main(["device-test", job, "--device", DEVICE, "--controller", "meda",
               "--excitation", str(path), "--out", str(out), "--accel-noise", "0.001"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["excitation"] == "command" and summary["controlled"]["t0_s"] == -1.0
    assert summary["sensors"]["accel_noise_m_s2"] == 0.001
    assert summary["indices"]["J_disp"] < 1


def _bad_device(tmp_path):
    path = tmp_path / "bad-device.toml"
    path.write_text(Path(DEVICE).read_text().replace("eta_1_s = 190.0", "eta_1_s = -1.0"))
    return path


def _bad_controller(tmp_path):
    path = tmp_path / "ctl.toml"
    path.write_text('type = "co"\n[co]\nweight_disp_1_m2 = "lots"\n')
    return path


def _volt_command(tmp_path):
    path = tmp_path / "volts.csv"
    write_command(CommandSignal(np.zeros(100), 100.0, ["command"], ["V"]), path)
    return path


@pytest.mark.parametrize("make, flag, message", [
    (_bad_device, "--device", "eta_1_s = -1.0: expected > 0"),
    (_bad_controller, "--controller", "ctl.toml.co.weight_disp_1_m2 = 'lots'"),
    (_volt_command, "--excitation", "command unit 'V'"),
    (lambda p: "passive:7", "--controller", "0 ... 3 A"),
    (lambda p: p / "missing.toml", "--device", "device file not found"),
])
def test_bad_inputs_get_one_line_exit_2_and_write_nothing(main, job, tmp_path, capsys,
                                                           make, flag, message):
    args = {"--device": DEVICE, "--controller": "co", "--excitation": "ground"}
    args[flag] = str(make(tmp_path))
    out = tmp_path / "out"
    argv = ["device-test", job, "--out", str(out)]
    for k, v in args.items():
        argv += [k, v]
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len([line for line in err if "error" in line]) == 1 and message in err[-1]
    assert not out.exists()


def test_existing_summary_is_not_overwritten_without_force(main, job, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["device-test", job, "--device", DEVICE, "--controller", "passive:0",
            "--excitation", "ground", "--out", str(out)]
    assert main(argv) == 0
    before = (out / "summary.json").read_text()
    assert main(argv) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == before


def test_a_million_dampers_is_refused_not_a_nan_summary(main, tmp_path, capsys):
    device = tmp_path / "many.toml"
    device.write_text(Path(DEVICE).read_text().replace("count = 2 ", "count = 1000000 "))
    out = tmp_path / "out"
    job = str(ROOT / "cli" / "tower5-elcentro-hmd.toml")  # El Centro at 0.05 g diverges
    rc = main(["device-test", job, "--device", str(device), "--controller", "passive:0",
               "--excitation", "ground", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "1000000 damper(s)" in err and "not finite" in err
    assert err.strip().splitlines()[-1].startswith("shakerdesign device-test: error:")
    assert not out.exists()


def test_run_folder_gets_the_mode_of_any_new_folder(main, job, tmp_path):
    """The staging folder (``tempfile.mkdtemp``, 0o700) is published with mkdir's mode."""
    import os

    out = tmp_path / "out"
    old = os.umask(0o022)
    try:
        rc = main(["device-test", job, "--device", DEVICE, "--controller", "passive:1.0",
                   "--excitation", "ground", "--out", str(out)])
    finally:
        os.umask(old)
    assert rc == 0
    assert out.stat().st_mode & 0o777 == 0o755
