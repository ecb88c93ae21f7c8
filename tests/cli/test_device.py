"""`shakerdesign device-test` through the real main(): outputs, indices, one-line errors."""

import json
from pathlib import Path

import numpy as np
import pytest

from shakerdesign.export import CommandSignal, write_command
from tests.cli.refusals import refused_with_progress_on
from tests.conftest import shipped_job, tower5_quake_job
from tests.device.frame_cases import (
    HMD_KG,
    frame_job,
    lsim,
    nrms,
    quake,
    response_columns,
    with_tmd,
)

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
    assert header.startswith("time [s],1:relative_displacement [m],"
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


@pytest.mark.slow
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
    job = str(shipped_job("tower5-elcentro-hmd.toml"))  # El Centro at 0.05 g diverges
    rc = main(["device-test", job, "--device", str(device), "--controller", "passive:0",
               "--excitation", "ground", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "1000000 damper(s)" in err and "not finite" in err
    assert err.strip().splitlines()[-1].startswith("shakerdesign device-test: error:")
    assert not out.exists()


@pytest.mark.parametrize("argv, expect", [
    (["device-test", "{job}", "--device", "{root}/cli/mr-damper-1t.toml",
      "--controller", "passive:-1", "--excitation", "ground", "--out", "{out}"],
     "passive current -1.0 A"),
])
def test_bad_input_is_one_line_even_with_progress_on(tmp_path, capsys, argv, expect):
    refused_with_progress_on(tmp_path, capsys, argv, expect)


# --- the device files' devices: TLD, TLCD, TLMD, the simple Bouc-Wen damper -------------------



def _run(main, job, tmp_path, device, *extra, name="out"):
    out = tmp_path / name
    rc = main(["device-test", job, "--device", str(device), "--excitation", "ground",
               "--tail", "0", "--out", str(out), *extra])
    return rc, out


@pytest.mark.slow
def test_tld_at_small_amplitude_is_its_equivalent_tmd(main, tmp_path, capsys):
    """The NSD model's linear limit (Λ below 3e-6: stiffness ratio 1, the viscous damping)
    is the TMD of the water's mass at the sloshing frequency: the frame with that TMD as one
    more storey, simulated by scipy, matches the device test's top floor to 1 %."""
    from shakerdesign.device.files import load_device_file

    g = quake(peak=1e-5)
    job, (M, C, K) = frame_job(tmp_path, g)
    device = ROOT / "cli" / "tld-3story.toml"
    rc, out = _run(main, job, tmp_path, device)
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["validity"]["within"] and summary["validity"]["value"] < 3e-6
    tld = load_device_file(device)
    e = tld.equivalent_tmd()
    w = 2 * np.pi * e.freq_hz
    Ma, Ca, Ka = with_tmd(M, C, K, e.mass_kg, e.mass_kg * w * w, 2 * e.zeta * e.mass_kg * w)
    _, acc = lsim(Ma, Ca, Ka, -Ma @ np.ones(4), g)
    got = response_columns(out)["3:acceleration [m/s^2]"]
    assert nrms(got, acc[2] + g) < 0.01
    assert np.max(np.abs(got)) == pytest.approx(np.max(np.abs(acc[2] + g)), rel=0.01)
    assert summary["indices"]["J_acc"] < 0.9  # tuned to the frame's 1.15 Hz: it helps
    assert "sloshing displacement" in capsys.readouterr().out


@pytest.mark.slow
def test_uncontrolled_is_the_building_alone_and_a_massless_column_changes_nothing(
        main, tmp_path):
    g = quake(peak=0.4)
    job, (M, C, K) = frame_job(tmp_path, g)
    device = tmp_path / "thin.toml"
    device.write_text("[tlcd]\nlength_m = 0.35\nhorizontal_m = 0.28\narea_m2 = 1e-9\n"
                      "head_loss = 5.0\n")
    rc, out = _run(main, job, tmp_path, device)
    assert rc == 0
    cols = response_columns(out)
    disp, acc = lsim(M, C, K, -M @ np.ones(3), g)
    for f in (1, 2, 3):
        bare = cols[f"{f}:acceleration uncontrolled [m/s^2]"]
        assert nrms(bare, acc[f - 1] + g) < 1e-6
        assert nrms(cols[f"{f}:displacement uncontrolled [m]"], disp[f - 1]) < 1e-6
        assert nrms(cols[f"{f}:acceleration [m/s^2]"], bare) < 1e-6  # 0.35 g of water
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"]["acceleration"] == "absolute"
    assert summary["columns"]["3:displacement"]["what"].startswith(
        "floor 3 displacement relative to the ground")


@pytest.mark.slow
def test_tlcd_beyond_its_column_is_flagged_in_summary_and_console(main, tmp_path, capsys):
    t = np.arange(1500) / 100.0
    g = 2.0 * np.sin(2 * np.pi * 1.23 * t)  # at resonance: the column empties
    job, _ = frame_job(tmp_path, g, storeys=1, frame=(169.7, 14.6, 9914.3))
    rc, out = _run(main, job, tmp_path, ROOT / "cli" / "tlcd-1story.toml")
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["validity"]["within"]
    assert summary["validity"]["value_m"] > summary["validity"]["limit_m"]
    assert len(summary["flags"]) == 1 and "extrapolated" in summary["flags"][0]
    assert "beyond validity: peak column displacement" in capsys.readouterr().out
    assert "device:column_displacement [m]" in response_columns(out)


@pytest.mark.slow
def test_tlmd_runs_both_directions_and_its_tmd_direction_is_the_linear_tmd(main, tmp_path):
    g = quake(peak=0.3)
    job, (M, C, K) = frame_job(tmp_path, g)
    rc, out = _run(main, job, tmp_path, ROOT / "cli" / "tlmd.toml")
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["directions"]) == {"x", "y"}
    m, k, zeta = 75.0, 1990.0, 0.08  # Table 2.4's TMD direction, cli/tlmd.toml's damping
    Ma, Ca, Ka = with_tmd(M, C, K, m, k, 2 * zeta * np.sqrt(k * m))
    _, acc = lsim(Ma, Ca, Ka, -Ma @ np.ones(4), g)
    cols = response_columns(out)
    assert nrms(cols["x:3:acceleration [m/s^2]"], acc[2] + g) < 1e-4
    assert "y:device:column_displacement [m]" in cols


@pytest.mark.slow
def test_command_is_played_through_the_hmd_on_a_fixed_ground(main, tmp_path):
    t = np.arange(1000) / 100.0
    cmd = 3.0 * np.sin(2 * np.pi * 1.15 * t) * np.clip(np.minimum(t, t[-1] - t), 0, 1)
    path = tmp_path / "cmd.csv"
    write_command(CommandSignal(cmd, 100.0, ["command"], ["m/s^2"]), path)
    job, (M, C, K) = frame_job(tmp_path, np.zeros(1000))
    out = tmp_path / "out"
    rc = main(["device-test", job, "--device", str(ROOT / "cli" / "tld-3story.toml"),
               "--excitation", str(path), "--out", str(out)])
    assert rc == 0
    cols = response_columns(out)
    pattern = np.array([0.0, 0.0, -HMD_KG])  # the HMD's reaction on floor 3
    _, acc = lsim(M, C, K, pattern, cmd)
    assert nrms(cols["3:acceleration uncontrolled [m/s^2]"], acc[2]) < 1e-6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["excitation"] == "command" and summary["indices"]["J_disp"] < 1


@pytest.mark.slow
def test_bouc_wen_damper_force_is_eq_4_10_along_its_own_deformation(main, tmp_path, capsys):
    """The damper between the ground and floor 1: its recorded force is Eq. 4.10 integrated
    independently (boucwen.simulate_force) along the recorded deformation; 3 A holds the
    floor back more than 0 A; CO and MHF run."""
    from shakerdesign.device.boucwen import BoucWen, simulate_force

    g = quake(seconds=8.0, peak=2.0)
    job, _ = frame_job(tmp_path, g, storeys=3, frame=(4000.0, 400.0, 4e5))
    device = ROOT / "cli" / "mr-bouc-wen.toml"
    j = {}
    for ctrl in ("passive:0", "passive:3", "co", "mhf:150e3"):
        rc, out = _run(main, job, tmp_path, device, "--controller", ctrl,
                       name=ctrl.replace(":", "_"))
        assert rc == 0, capsys.readouterr().err
        j[ctrl] = json.loads((out / "summary.json").read_text())["indices"]["J_disp"]
    cols = response_columns(tmp_path / "passive_0")
    x = cols["device:deformation [m]"]
    f = simulate_force(BoucWen.eq_4_13(), x, 100.0)
    assert nrms(cols["device:force [N]"], f) < 0.03
    assert j["passive:3"] < j["passive:0"] < 1


@pytest.mark.parametrize("device, controller, message", [
    ("tld-3story.toml", "co", "a tuned liquid damper (TLD) is passive and takes no "
     "controller; expected none"),
    ("tlmd.toml", "passive:1", "tuned liquid mass damper (TLMD) is passive"),
    ("mr-bouc-wen.toml", "lyap", "the simple Bouc-Wen MR damper takes passive:CURRENT_A "
     "(0-3 A), co, co:thesis or mhf:GAIN_N_PER_M"),
    ("mr-bouc-wen.toml", "passive:4", "calibrated range"),
    ("mr-bouc-wen.toml", "co:thesis", "the printed K_c has 10 states"),
])
def test_controllers_the_device_cannot_take_exit_2_with_one_line(main, tmp_path, capsys,
                                                                   device, controller, message):
    job, _ = frame_job(tmp_path, quake(seconds=2.0))
    rc, out = _run(main, job, tmp_path, ROOT / "cli" / device, "--controller", controller)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and message in err[0], err
    assert "--controller" in err[0] and not out.exists()


@pytest.mark.parametrize("text, message", [
    ("[tld]\nlength_m = 0.28\nwidth_m = 0.6\ndepth_m = -0.046\n",
     "[tld].depth_m = -0.046: expected a positive length"),
    ("[tlcd]\nlength_m = 0.2\nhorizontal_m = 0.3\narea_m2 = 0.01\nhead_loss = 2.0\n",
     "not longer than its horizontal part"),
    ("band_hz = [0.1, 1.0]\n[tld]\nlength_m = 0.28\nwidth_m = 0.6\ndepth_m = 0.046\n",
     "the sloshing frequency 1.15 Hz is outside band_hz [0.1, 1.0]"),
    ("[bouc-wen]\ncurrent_A = 4.0\n", "outside the calibrated range 0-3 A"),
    ("[tlcd]\nlength_m = 0.35\nhorizontal_m = 0.28\narea_m2 = 0.01\nhead_loss = 5.0\n"
     "count = 0\n", "[tlcd].count = 0: expected a whole number of columns"),
    ("[tld]\nlength_m = 0.28\nwidth_m = 0.6\ndepth_m = 0.046\ncount = 1.5\n",
     "[tld].count = 1.5"),
    ("[tld]\nlength_m = 0.28\nwidth_m = 0.6\ndepth_m = 0.046\ntank_mass_kg = -1.0\n",
     "tank_mass_kg = -1: expected >= 0 kg"),
    ("band_hz = [2.0, 1.0]\n[tlmd]\n", "expected [lo, hi] in Hz, 0 <= lo < hi"),
    ("band_hz = [0.1, 3.0]\n[bouc-wen]\n", "the Bouc-Wen damper is not tuned"),
    ("[tlmd]\ntmd_zeta = -0.1\n", "[tlmd].tmd_zeta = -0.1"),
    ("[tlmd]\nhead_loss = -2.0\n", "[tlmd].head_loss = -2"),
    ("[tld]\nlength_m = 0.28\n[tlcd]\nlength_m = 0.3\n", "expected exactly one of"),
])
def test_bad_device_files_exit_2_with_one_line_through_device_test(main, tmp_path, capsys,
                                                                    text, message):
    job, _ = frame_job(tmp_path, quake(seconds=2.0))
    device = tmp_path / "dev.toml"
    device.write_text(text)
    rc, out = _run(main, job, tmp_path, device)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_sensor_noise_and_missing_mr_controller_are_refused(main, tmp_path, capsys):
    job, _ = frame_job(tmp_path, quake(seconds=2.0))
    rc, _ = _run(main, job, tmp_path, ROOT / "cli" / "tld-3story.toml", "--accel-noise", "0.1")
    assert rc == 2 and "--accel-noise: the tuned liquid damper (TLD)'s test has no sensor" \
        in capsys.readouterr().err
    rc, _ = _run(main, job, tmp_path, DEVICE)
    assert rc == 2 and "--controller: the modified Bouc-Wen MR damper needs one" \
        in capsys.readouterr().err


@pytest.mark.slow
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
