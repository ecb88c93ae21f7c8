"""`shakerdesign play / iterate / campaign` through the real main(): a measured record that
cannot be the response to the drive exits 2 with one line and writes nothing."""

import re

import numpy as np
import pytest

from shakerdesign import cli
from shakerdesign.export import read_command, write_command
from shakerdesign.loop.campaign import design_on_model
from shakerdesign.loop.measured import read_measured
from tests.cli.refusals import refused_before_any_work, refused_with_progress_on
from tests.loop.test_iterate import ROOT, initial_tower, tower5_job


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """A designed El Centro drive and its play on the initial tower (CSV and HDF5)."""
    tmp = tmp_path_factory.mktemp("loopcli")
    job = tower5_job(tmp)
    building = initial_tower(tmp)
    drive = write_command(design_on_model(job)[1].command_signal(), tmp / "command.csv")
    rc = cli.main(["play", str(drive), "--building", str(building), "--out",
                   str(tmp / "m0"), "--delay-s", "0.02", "--formats", "csv,h5,rpc3",
                   "--no-rig-check"])
    assert rc == 0
    return tmp, job, drive, building


def test_play_writes_a_record_with_units_readable_as_a_daq_table(played):
    tmp, _, drive, _ = played
    rec = read_command(tmp / "m0.csv")
    assert rec.channels[:2] == ["drive", "1:acceleration"] and rec.units[-1] == "m"
    # a DAQ table reader with a column map reads the same file (after its header lines)
    lines = (tmp / "m0.csv").read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("time_s"))
    daq = read_measured(tmp / "m0.csv", {"drive": (1, 1.0, "m/s^2"),
                                         "5:acceleration": (6, 1.0, "m/s^2")},
                        fs=100.0, skip_header=header + 1)
    np.testing.assert_array_equal(daq.channel("5:acceleration"), rec.channel("5:acceleration"))
    # ... and the HDF5 record as a group of 1-D datasets by name
    h5 = read_measured(f"{tmp / 'm0.h5'}:/command", {"stroke": ("stroke", 1.0, "m")}, fs=100.0)
    np.testing.assert_array_equal(h5.channel("stroke"), rec.channel("stroke"))
    np.testing.assert_allclose(read_command(tmp / "m0.rsp").channel("stroke"),
                               rec.channel("stroke"), atol=np.abs(rec.channel("stroke")).max()
                               / 32000)


@pytest.mark.slow
def test_iterate_writes_the_next_drive_on_the_designs_grid(played, main, capsys):
    tmp, job, drive, _ = played
    rc = main(["iterate", "--no-rig-check", "--job", str(job), "--drive", str(drive),
               "--measured",
               str(tmp / "m0.h5"), "--out", str(tmp / "it1")])
    assert rc == 0
    nxt, cmd = read_command(tmp / "it1" / "command.csv"), read_command(drive)
    assert nxt.n_samples == cmd.n_samples and nxt.t0 == cmd.t0
    assert "target rel_rms 1.9" in capsys.readouterr().out
    assert (tmp / "it1" / "convergence.png").is_file()


@pytest.mark.slow
def test_iterate_reads_a_daq_table_through_a_column_map(played, main, tmp_path):
    tmp, job, drive, _ = played
    rec = read_command(tmp / "m0.csv")
    # floors logged in half-units, the HMD in g (its channel gives the DAQ delay)
    table = np.vstack([rec.data[0], 0.5 * rec.data[1:6], rec.channel("exciter_acceleration")
                       / 9.8]).T
    np.savetxt(tmp_path / "daq.txt", table)
    cols = "\n".join(f'"acceleration:{f}" = [{f}, 2.0, "m/s^2"]' for f in range(1, 6))
    (tmp_path / "map.toml").write_text(
        f'fs_hz = 100.0\n[columns]\ndrive = [0, 1.0, "m/s^2"]\n{cols}\n'
        'exciter_acceleration = [6, 9.8, "m/s^2"]\n')
    rc = main(["iterate", "--no-rig-check", "--job", str(job), "--drive", str(drive),
               "--measured",
               str(tmp_path / "daq.txt"), "--columns", str(tmp_path / "map.toml"), "--out",
               str(tmp_path / "it")])
    assert rc == 0
    summary = (tmp_path / "it" / "summary.json").read_text()
    assert '"last_target_rel_rms": 1.90' in summary


def _bad(tmp, name, change):
    rec = read_command(tmp / "m0.csv")
    fields = change(rec)
    path = tmp / f"{name}.csv"
    if fields.get("nan"):
        data = rec.data.copy()
        data[3, 500] = np.nan
        body = np.vstack([rec.time, data]).T
        head = ",".join(["time_s", *[f"{c} [{u}]" for c, u in zip(rec.channels, rec.units,
                                                                  strict=True)]])
        np.savetxt(path, body, delimiter=",", header=head, comments="")
        return path
    write_command(rec.copy(**fields), path, force=True)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("name, change, message", [
    ("other_channels", lambda r: {"channels": ["drive", *[f"floor{i}" for i in range(1, 6)],
                                               "exciter_acceleration", "stroke"]},
     "no channel\\(s\\) 1:acceleration"),
    ("other_rate", lambda r: {"fs": 200.0}, "sampled at 200 Hz"),
    ("fewer_samples", lambda r: {"data": r.data[:, :5000]}, "5000 samples, fewer than"),
    ("nans", lambda r: {"nan": True}, "sample 500 is nan"),
    ("other_drive", lambda r: {"data": np.vstack([0.5 * r.data[:1], r.data[1:]])},
     "records another drive"),
])
def test_a_record_that_is_not_the_drives_response_exits_2_with_one_line_and_writes_nothing(
        played, main, capsys, name, change, message):
    tmp, job, drive, _ = played
    bad = _bad(tmp, name, change)
    out = tmp / f"out_{name}"
    rc = main(["iterate", "--no-rig-check", "--job", str(job), "--drive", str(drive),
               "--measured", str(bad),
               "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert re.search(message, err), err
    assert not out.exists()


def test_play_of_a_drive_beyond_the_stroke_limit_exits_2_and_writes_nothing(played, main,
                                                                            capsys):
    tmp, _, drive, building = played
    rc = main(["play", str(drive), "--building", str(building), "--out", str(tmp / "trip"),
               "--max-stroke", "0.4"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("shakerdesign play: error:") and "would trip" in err
    assert not list(tmp.glob("trip*"))


@pytest.mark.slow
def test_campaign_contract_command_runs_and_reports_convergence(played, main, capsys):
    tmp, job, _, building = played
    out = tmp / "camp"
    rc = main(["campaign", "--no-rig-check", str(job), "--building", str(building),
               "--iterations", "6",
               "--noise", "0.01", "--seed", "1", "--out", str(out), "--no-reference"])
    assert rc == 0 and '"status": "converged"' in capsys.readouterr().out
    assert (out / "summary.json").is_file() and (out / "command.h5").is_file()


@pytest.mark.slow
def test_a_record_with_pre_trigger_samples_is_aligned_on_its_drive(played, main, tmp_path):
    tmp, job, drive, _ = played
    rec = read_command(tmp / "m0.csv")
    lead = np.zeros((rec.n_channels, 37))  # the DAQ started 0.37 s before the drive
    write_command(rec.copy(data=np.hstack([lead, rec.data]), t0=rec.t0 - 0.37),
                  tmp_path / "early.csv")
    rc = main(["iterate", "--no-rig-check", "--job", str(job), "--drive", str(drive),
               "--measured",
               str(tmp_path / "early.csv"), "--out", str(tmp_path / "it")])
    assert rc == 0
    assert '"last_target_rel_rms": 1.90' in (tmp_path / "it" / "summary.json").read_text()


def test_campaign_into_a_folder_of_other_files_exits_2_before_any_work(played, main, capsys,
                                                                       tmp_path):
    tmp, job, _, building = played
    (tmp_path / "notes.txt").write_text("mine")
    rc = main(["campaign", "--no-rig-check", str(job), "--building", str(building), "--out",
               str(tmp_path)])
    assert rc == 2 and "holds other files" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


# -- safe playback: the rig the command file records ----------------------------------------


@pytest.fixture(scope="module")
def rig_design(tmp_path_factory):
    """The shipped El Centro job designed within its rig (the command records tower5-hmd)."""
    tmp = tmp_path_factory.mktemp("rigplay")
    rig = ROOT / "cli" / "rig-tower5-hmd.toml"
    job = tower5_job(tmp, f'\n[rig]\nfile = "{rig}"\non_exceed = "refine"\n')
    assert cli.main(["design", str(job), "--out", str(tmp / "d"), "--no-figures",
                     "--quiet"]) == 0
    tower = tmp / "tower.toml"
    tower.write_text('[model]\nbuiltin = "tower5"\n')
    return tmp, job, tmp / "d" / "command.h5", initial_tower(tmp), tower


def test_play_trips_on_the_rig_the_command_records_and_writes_nothing(rig_design, main,
                                                                      capsys):
    tmp, _, command, initial, _ = rig_design
    rc = main(["play", str(command), "--building", str(initial), "--noise", "0.01",
               "--out", str(tmp / "pm")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1
    # the limit, the peak and the time
    # (designed on the model with the rig's 5 % margin, the initial building still goes past)
    assert re.search(r"stroke reaches 0\.4\d* m at t = [\d.]+ s, beyond the rig's stroke "
                     r"limit 0\.4 m", err), err
    assert not list(tmp.glob("pm*"))


def test_play_within_the_recorded_rig_prints_every_margin(rig_design, main, capsys):
    tmp, _, command, _, tower = rig_design
    rc = main(["play", str(command), "--building", str(tower), "--out", str(tmp / "ok")])
    out = capsys.readouterr().out
    assert rc == 0 and "rig tower5-hmd: every limit holds" in out
    assert re.search(r"stroke limit 0\.4 m: peak 0\.\d+ m at t = [\d.]+ s \(\d+\.\d % of it\)",
                     out)
    assert re.search(r"acceleration limit 3 m/s\^2: peak [\d.]+ m/s\^2", out)


def test_play_of_a_command_without_a_rig_needs_rig_or_no_rig_check(played, main, capsys):
    tmp, _, drive, building = played
    rc = main(["play", str(drive), "--building", str(building), "--out", str(tmp / "norig")])
    err = capsys.readouterr().err
    assert rc == 2 and "--rig" in err and "--no-rig-check" in err
    assert not list(tmp.glob("norig*"))
    rc = main(["play", str(drive), "--building", str(building), "--out", str(tmp / "norig"),
               "--rig", str(ROOT / "cli" / "rig-tower5-hmd.toml")])
    assert rc == 2 and "stroke reaches" in capsys.readouterr().err  # --rig overrides


def test_play_refuses_empty_formats_and_an_actuator_on_an_acceleration_command(
        rig_design, main, capsys, tmp_path):
    _, _, command, _, tower = rig_design
    rc = main(["play", str(command), "--building", str(tower), "--out", str(tmp_path / "f"),
               "--formats", ""])
    assert rc == 2 and "expected at least one of csv, h5, rpc3" in capsys.readouterr().err
    from scipy.signal import lfilter

    from shakerdesign.model.actuator import ActuatorFitOptions, fit_actuator

    volts = np.random.default_rng(0).standard_normal(8192)
    accel = lfilter([0.2, 0.1], [1.0, -0.7], volts)  # a first-order actuator, 100 Hz
    model, _ = fit_actuator(volts, accel, 100.0, ActuatorFitOptions(order=(1, 1),
                                                                    band_hz=(0.3, 10.0)))
    act = model.save_json(tmp_path / "actuator.json")
    rc = main(["play", str(command), "--building", str(tower), "--out", str(tmp_path / "a"),
               "--actuator", str(act)])
    err = capsys.readouterr().err
    assert rc == 2 and not list(tmp_path.glob("a.*"))
    assert "models a voltage command (V) and would not be used" in err, err


def test_play_max_force_on_an_hmd_saturates_at_the_force_over_its_mass(rig_design, main,
                                                                       capsys):
    tmp, _, command, _, tower = rig_design
    rc = main(["play", str(command), "--building", str(tower), "--out", str(tmp / "mf"),
               "--max-force", "3000"])  # 2 m/s^2 on the 1.5 t mass; the command peaks at 3
    out = capsys.readouterr().out
    assert rc == 0 and re.search(r"max_force_N 3000; [1-9]\d* saturated samples", out), out
    rec = read_command(tmp / "mf.csv")
    assert np.max(np.abs(rec.channel("exciter_acceleration"))) < 2.2


@pytest.mark.slow
def test_an_iterated_drive_is_a_command_file_of_its_own_within_the_rigs_ramps(
        rig_design, main, tmp_path):
    from shakerdesign.export.rig import check_command, load_rig

    tmp, job, command, initial, _ = rig_design
    assert main(["play", str(command), "--building", str(initial), "--noise", "0.5",
                 "--no-rig-check", "--out", str(tmp_path / "m0")]) == 0
    rig = tmp_path / "rig.toml"  # ramps longer than the design's envelope
    rig.write_text("name = 'slow'\nmax_stroke_m = 0.4\nmax_accel_m_s2 = 3.0\n"
                   "ramp_in_s = 45.0\nramp_out_s = 20.0\n")
    assert main(["iterate", "--job", str(job), "--drive", str(command), "--measured",
                 str(tmp_path / "m0.h5"), "--rig", str(rig), "--out", str(tmp_path / "it")]) == 0
    nxt = read_command(tmp_path / "it" / "command.h5")
    u = nxt.data[0]
    predicted = nxt.metadata["predicted"]
    assert predicted["accel_peak_m_s2"] == pytest.approx(np.max(np.abs(u)), rel=1e-9)
    assert predicted["stroke_peak_m"] <= 0.4
    assert nxt.metadata["rig"]["name"] == "slow"
    assert check_command(nxt, load_rig(rig)) == []
    # its own errors: verify re-simulates them from the file and the job
    assert main(["verify", str(tmp_path / "it" / "command.h5"), "--job", str(job)]) == 0


@pytest.mark.slow
def test_campaign_drives_carry_their_own_peaks_and_the_rig(rig_design, main, tmp_path):
    tmp, job, _, _, tower = rig_design
    rc = main(["campaign", str(job), "--building", str(tower), "--iterations", "2",
               "--tolerance", "1e-9", "--no-reference", "--out", str(tmp_path / "c")])
    assert rc == 0
    for k in (0, 1):
        d = read_command(tmp_path / "c" / f"drive_{k}.csv")
        assert d.metadata["predicted"]["accel_peak_m_s2"] == pytest.approx(
            np.max(np.abs(d.data[0])), rel=1e-9)
        assert d.metadata["rig"]["name"] == "tower5-hmd"
    assert main(["inspect", str(tmp_path / "c" / "drive_1.csv")]) == 0


@pytest.mark.slow
def test_campaign_of_a_job_without_a_rig_says_its_drives_are_checked_against_none(
        played, main, capsys, tmp_path):
    tmp, job, _, building = played
    rc = main(["campaign", str(job), "--building", str(building), "--iterations", "1",
               "--no-reference", "--out", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert rc == 0 and "records no rig profile" in err and "--no-rig-check" in err


@pytest.mark.slow
def test_a_second_run_on_one_out_leaves_the_first_runs_staging_folder_alone(played, main,
                                                                             tmp_path):
    import os

    tmp, job, drive, _ = played
    live = tmp_path / f".it.{os.getpid()}-running.partial"  # a run still writing
    dead = tmp_path / ".it.999999999-killed.partial"  # a killed run's leftovers
    for folder in (live, dead):
        folder.mkdir()
        (folder / "command.csv").write_text("half")
    rc = main(["iterate", "--no-rig-check", "--job", str(job), "--drive", str(drive),
               "--measured", str(tmp / "m0.h5"), "--out", str(tmp_path / "it")])
    assert rc == 0 and (tmp_path / "it" / "command.csv").is_file()
    assert (live / "command.csv").read_text() == "half" and not dead.exists()


@pytest.mark.parametrize("argv, expect", [
    (["campaign", "{bad}", "--building", "{building}",
      "--iterations", "2", "--out", "{out}"], "floor 7 is not a DOF"),
])
def test_bad_input_is_one_line_even_with_progress_on(tmp_path, capsys, argv, expect):
    refused_with_progress_on(tmp_path, capsys, argv, expect)


@pytest.mark.parametrize("argv, expect", [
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
def test_a_bad_flag_is_refused_before_any_work(tmp_path, capsys, demo_h5, argv, expect):
    refused_before_any_work(tmp_path, capsys, demo_h5, argv, expect)


def test_play_force_with_fewer_formats_leaves_no_stale_format_beside_the_new(played, main,
                                                                            capsys):
    tmp, _, drive, building = played
    base = tmp / "again"
    args = ["play", str(drive), "--building", str(building), "--out", str(base),
            "--no-rig-check"]
    assert main([*args, "--formats", "csv,h5,rpc3"]) == 0
    assert main([*args, "--formats", "csv"]) == 2  # the h5 and rsp are there: not unasked
    assert main([*args, "--formats", "csv", "--force"]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in tmp.glob("again*")) == ["again.csv", "again.csv.json"]
    assert main([*args, "--formats", "h5", "--force"]) == 0  # the CSV's sidecar goes with it
    capsys.readouterr()
    assert sorted(p.name for p in tmp.glob("again*")) == ["again.h5"]


def test_the_played_record_csv_says_the_frame_of_every_acceleration(played):
    tmp, *_ = played
    header = (tmp / "m0.csv").read_text().splitlines()[0].split(",")
    assert header[2] == "1:acceleration (absolute acceleration) [m/s^2]"
    assert "exciter_acceleration (moving-mass absolute acceleration) [m/s^2]" in header
    assert read_command(tmp / "m0.csv").channels[1] == "1:acceleration"


@pytest.mark.slow
def test_iterate_on_the_measured_target_of_an_identification_reads_its_counted_modes(
        played, main, tmp_path):
    """``target_from = "measured"`` with ``target_modes``: the building's own target is the
    modal model of identify's modes.json (counted modes, their COVs and MACs), not a fit."""
    import json

    from tests.conftest import shared

    tmp, _, drive, _ = played
    ident = tmp_path / "id"
    assert main(["identify", str(shared("tower5", "whitenoise_01.dat")), "--preset",
                 "tower5-whitenoise", "--model", "tower5", "--bootstrap", "10", "--quiet",
                 "--no-figures", "--out", str(ident)]) == 0
    doc = json.loads((ident / "modes.json").read_text())
    job = tower5_job(tmp_path, target_from="measured")
    job.write_text(job.read_text().replace('target_from = "measured"',
                                           'target_from = "measured"\n'
                                           'target_modes = "id/modes.json"'))
    out = tmp_path / "it"
    assert main(["iterate", "--no-rig-check", "--job", str(job), "--drive", str(drive),
                 "--measured", str(tmp / "m0.h5"), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["target_source"] == "measured"
    fit = summary["target_info"]["modal_fit"]
    counted = [f for f, s in zip(doc["natural_freq_hz"], doc["mode_status"], strict=True)
               if s == "mode"]
    np.testing.assert_allclose(fit["natural_freq_hz"], counted, rtol=1e-12)
    assert not any(abs(f - 2.94) < 0.05 for f in fit["natural_freq_hz"])  # the candidate
    info = fit["identified"]
    assert info["modes_file"].endswith("modes.json") and len(info["freq_cov"]) == len(counted)
    assert all(c is not None and 0 < c < 0.05 for c in info["freq_cov"])
    assert all(m is not None for m in info["model_mac"])
    # mode 3.68 Hz's shape is doubtful (the copy of mode 2's): the model's mode 4 stands in
    assert [s["model_mode"] for s in info["shape_from_model"]] == [4]


def test_target_modes_without_the_measured_target_is_refused_in_one_line(played, main,
                                                                         tmp_path, capsys):
    tmp, _, drive, _ = played
    job = tower5_job(tmp_path)
    job.write_text(job.read_text().replace('targets = ["5:acceleration"]',
                                           'targets = ["5:acceleration"]\n'
                                           'target_modes = "modes.json"'))
    out = tmp_path / "it"
    rc = main(["iterate", "--no-rig-check", "--job", str(job), "--drive", str(drive),
               "--measured", str(tmp / "m0.h5"), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "target_from" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
