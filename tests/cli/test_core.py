"""The CLI end to end: demo, verify, design job errors, modal, export refusal, bad input."""

import json
from pathlib import Path

import numpy as np
import pytest

from shakerdesign.cli import main
from tests.cli.refusals import JOB, one_line_exit_2, refused_with_progress_on, run_cli


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out), "--force", "--quiet", "--no-figures"]) == 0
    return out


def test_demo_runs_within_the_tower_hmd_profile_and_ends_at_rest(demo_dir):
    for name in ("summary.json", "command.csv", "command.h5", "job.toml"):
        assert (demo_dir / name).stat().st_size > 0
    s = json.loads((demo_dir / "summary.json").read_text())
    assert s["exciter"]["type"] == "hmd" and s["exciter"]["floor"] == 5
    assert s["exciter"]["mass_kg"] == 1500.0
    a = s["actuator"]
    # the real HMD's limits (data/rigs/tower5-hmd.toml), never over them
    assert s["rig"]["max_stroke_m"] == 0.4 and s["rig"]["max_accel_m_s2"] == 3.0
    assert a["stroke_peak_m"] <= 0.4 and a["device_acceleration_peak_m_s2"] <= 3.0
    assert all(c["passed"] for c in s["limit_checks"])
    # at rest at the end: within 1e-3 of the limits
    assert abs(a["stroke_end_m"]) <= 4e-4 and abs(a["stroke_velocity_end_m_s"]) <= 4e-4
    assert s["refined"] and s["rig_policy"] == "refined"
    t = s["target"][0]
    row = next(r for r in s["errors"]
               if r["floor"] == t["floor"] and r["quantity"] == t["quantity"])
    # refined within the limits it still beats clipping and scaling the unrefined command
    alt = s["refinement"]["alternatives"]
    assert row["rel_rms"] < alt["clipped"]["errors_target"][0]["rel_rms"]
    assert row["rel_rms"] < alt["scaled"]["errors_target"][0]["rel_rms"]
    # every floor, both quantities, all four metrics
    assert {(r["floor"], r["quantity"]) for r in s["errors"]} == {
        (f, q) for f in range(1, 6) for q in ("acceleration", "displacement")}
    for key in ("force_peak_N", "force_rms_N", "stroke_peak_m", "stroke_rms_m"):
        assert np.isfinite(a[key])
    assert s["preroll_s"] > 0 and len(s["envelope_s"]) == 2 and "bandstop_rad_s" in s


def test_verify_on_the_demo_command_reproduces_the_summary_errors(demo_dir, capsys):
    capsys.readouterr()
    assert main(["verify", str(demo_dir / "command.h5"), "--job", str(demo_dir / "job.toml"),
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    summary = json.loads((demo_dir / "summary.json").read_text())
    by_key = {(r["floor"], r["quantity"]): r for r in summary["errors"]}
    for row in result["errors"]:
        ref = by_key[(row["floor"], row["quantity"])]
        for key in ("e_t", "e_f", "rel_rms"):
            # the same model and simulator: equal to round-off (HDF5 stores float64)
            assert row[key] == pytest.approx(ref[key], rel=1e-9)


def test_export_with_a_range_below_the_peak_is_refused_and_writes_nothing(demo_dir, tmp_path,
                                                                          capsys):
    out = tmp_path / "x.csv"
    rc = main(["export", str(demo_dir / "command.h5"), "--to", "csv", "--range=-1,1",
               "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists() and list(tmp_path.iterdir()) == []
    assert "range" in err and "t =" in err and "Traceback" not in err


ROOT = Path(__file__).resolve().parents[2]
DATA_DIR = ROOT / "data" / "tower5"


def test_modal_json_gives_the_thesis_tower_frequencies(capsys):
    assert main(["modal", "--mass", str(DATA_DIR / "M5.txt"), "--stiffness",
                 str(DATA_DIR / "K5.txt"), "--stiffness-unit", "kN/m", "--json"]) == 0
    f = json.loads(capsys.readouterr().out)["natural_freq_hz"]
    np.testing.assert_allclose(f, [0.525, 1.758, 2.950, 3.670, 5.380], atol=5e-4)


@pytest.mark.parametrize("job, message", [
    ("[model]\nbuiltin='tower5'\n", "missing [exciter]"),
    ("[model]\nbuiltin='tower5'\n[exciter]\ntype='shaker'\nfloor=5\nmass_kg=1\n[load]\n"
     "type='ground'\n[design]\ntargets=['5:acceleration']\n",
     "expected one of 'lms', 'atmd', 'hmd'"),
    ("[model]\nbuiltin='tower5'\n[exciter]\ntype='hmd'\nfloor=9\nmass_kg=1500\n[load]\n"
     "type='ground'\ngenerator='kanai-tajimi'\n[design]\ntargets=['5:acceleration']\n",
     "floor 9 is not a DOF"),
    ("[model]\nbuiltin='tower5'\n[exciter]\ntype='hmd'\nfloor=5\nmass_kg=1500\n[load]\n"
     "type='ground'\ngenerator='kanai-tajimi'\n[design]\ntargets=['5:jerk']\n",
     "expected FLOOR:QUANTITY"),
    ("[model]\nmass='nothere.txt'\nstiffness='K.txt'\n[exciter]\ntype='hmd'\nfloor=5\n"
     "mass_kg=1500\n[load]\ntype='ground'\n[design]\ntargets=['5:acceleration']\n",
     "nothere.txt: mass matrix file not found"),
])
def test_bad_jobs_get_one_line_and_exit_2(tmp_path, capsys, job, message):
    path = tmp_path / "job.toml"
    path.write_text(job)
    rc = main(["design", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_version_and_help_exit_0(capsys):
    assert main(["--version"]) == 0
    assert "shakerdesign" in capsys.readouterr().out
    for cmd in ("modal", "design", "demo", "verify", "benchmark76", "identify", "update",
                "fit-actuator", "export", "inspect", "frontier", "job"):
        assert main([cmd, "--help"]) == 0


@pytest.mark.slow
def test_voltage_command_outside_the_rig_is_refused_or_scaled_on_request(tmp_path, capsys):
    from tests.conftest import shared

    wn = shared("tower5", "whitenoise_01.dat")
    record = shared("ground_motions", "elcentro_1940_ns.txt")
    assert main(["fit-actuator", str(wn), "--preset", "tower5-whitenoise", "--out",
                 str(tmp_path / "act")]) == 0
    job = (ROOT / "cli" / "tower5-elcentro-hmd-voltage.toml").read_text()
    job = job.replace("${SHAKERDESIGN_DATA}/ground_motions/elcentro_1940_ns.txt", str(record))
    job = job.replace("../out/act/actuator.json", str(tmp_path / "act" / "actuator.json"))
    job = job.replace('file = "rig-tower5-hmd-voltage.toml"',
                      f'file = "{ROOT / "cli" / "rig-tower5-hmd-voltage.toml"}"')
    (tmp_path / "job.toml").write_text(job.replace('on_exceed = "scale"', 'on_exceed = "refuse"'))
    capsys.readouterr()
    rc = main(["design", str(tmp_path / "job.toml"), "--out", str(tmp_path / "a"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "exceeds range [-10, 10] V" in err and "fits at" in err
    assert "--refine qp" in err and "--scale-to-fit" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "a").exists()
    (tmp_path / "job2.toml").write_text(job)
    assert main(["design", str(tmp_path / "job2.toml"), "--out", str(tmp_path / "b"),
                 "--quiet", "--no-figures"]) == 0
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["voltage"]["peak_V"] <= 10.0
    assert s["voltage"]["inband_rel_rms"] <= 0.01  # the compensation's own round trip in band
    assert 0 < s["scale"] < 1 and s["rig_policy"] == "scaled"
    # the load actually played is what the summary says
    assert s["load"]["pga_g"] == pytest.approx(0.05 * s["scale"], rel=1e-9)


def test_every_option_of_every_command_is_described_without_a_none_default():
    import argparse

    from shakerdesign.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    undocumented = []
    for name, p in sub.choices.items():
        text = p.format_help()
        assert "(default: None)" not in text, name
        for action in p._actions:
            if action.dest == "help":
                continue
            if not action.help:
                undocumented.append(f"{name} {'/'.join(action.option_strings) or action.dest}")
    assert undocumented == []


def test_rate_unit_and_duration_mismatches_are_named_before_any_design_and_invalid(tmp_path,
                                                                                  capsys, main):
    """No record scale fixes a rig that plays another rate, takes another unit or is shorter
    than the record: ``design`` names it before any QP, ``job --check`` calls the job invalid."""
    from tests.conftest import shared

    record = shared("ground_motions", "elcentro_1940_ns.txt")
    base = (ROOT / "cli" / "tower5-elcentro-hmd.toml").read_text()
    base = base.replace("${SHAKERDESIGN_DATA}/ground_motions/elcentro_1940_ns.txt", str(record))
    rig = (ROOT / "cli" / "rig-tower5-hmd.toml").read_text()
    for what, change in (("rate", ("fs_hz = 100.0", "fs_hz = 200.0")),
                         ("unit", ('unit = "m/s^2"', 'unit = "V"')),
                         ("duration", ("max_duration_s = 600.0", "max_duration_s = 30.0"))):
        (tmp_path / "rig.toml").write_text(rig.replace(*change))
        job = tmp_path / f"{what}.toml"
        job.write_text(base.replace('file = "rig-tower5-hmd.toml"', 'file = "rig.toml"'))
        capsys.readouterr()
        assert main(["job", "--check", str(job)]) == 2
        err = capsys.readouterr().err
        assert "invalid job" in err and f"{what}:" in err and "whatever the record's scale" in err
        assert main(["design", str(job), "--out", str(tmp_path / what), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert f"{what}:" in err and "QP" not in err and len(err.splitlines()) == 1
        assert "--fs" not in err and not (tmp_path / what).exists()


def test_an_output_folder_that_cannot_be_created(tmp_path, capsys):
    job = tmp_path / "job.toml"
    job.write_text(JOB)
    blocker = tmp_path / "file"
    blocker.write_text("a file where a folder is expected")
    rc, err = run_cli(capsys, ["design", job, "--out", blocker / "out", "--quiet"])
    one_line_exit_2(rc, err)


def test_a_record_scaled_to_nothing_is_refused(tmp_path, capsys):
    # on_exceed = "scale" scaled the record by 7e-11 to fit a 1 nm stroke and wrote it
    job = tmp_path / "job.toml"
    job.write_text(JOB + '[rig]\nmax_stroke_m = 1e-9\non_exceed = "scale"\n')
    rc, err = run_cli(capsys, ["design", job, "--out", tmp_path / "out", "--quiet"])
    one_line_exit_2(rc, err)
    assert "times what the rig can play" in err and not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, expect", [
    (["design", "{bad}", "--out", "{out}"], "floor 7 is not a DOF"),
    (["design", "{job}", "--max-stroke", "0", "--out", "{out}"], "--max-stroke 0"),
])
def test_bad_input_is_one_line_even_with_progress_on(tmp_path, capsys, argv, expect):
    refused_with_progress_on(tmp_path, capsys, argv, expect)


@pytest.mark.slow
def test_design_resamples_the_record_to_the_rig_rate_when_the_rig_says_resample(
        tmp_path, capsys):
    from shakerdesign.export import read_command
    from tests.conftest import tower5_quake_job

    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job(pga_g=0.004, design=(
        'targets = ["5:acceleration"]\nbandstop = "none"\nband_limit_hz = [0.15, 8.0]\n'
        'envelope_s = [2.0, 5.0]\npostroll_s = 10.0\n')).replace("fs_hz = 100.0", "fs_hz = 50.0")
        + "[rig]\nfs_hz = 100.0\nmax_stroke_m = 0.4\nmax_accel_m_s2 = 3.0\nresample = true\n")
    rig = tmp_path / "rig.toml"
    rig.write_text("fs_hz = 100.0\nmax_stroke_m = 0.4\nmax_accel_m_s2 = 3.0\n")
    out = tmp_path / "out"
    assert main(["design", str(job), "--out", str(out), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "resampled from 50 Hz to the rig's 100 Hz" in err
    assert read_command(out / "command.csv").fs == 100.0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fs_hz"] == 100.0
    assert summary["load"]["fs_hz"] == 100.0 and summary["load"]["n_samples"] == 2000
    assert summary["load"]["resampled_from_fs_hz"] == 50.0
    assert main(["inspect", str(out / "command.csv"), "--rig", str(rig)]) == 0


@pytest.mark.slow
def test_a_ground_relative_acceleration_target_is_designed_and_labelled_so(tmp_path, capsys):
    """``5:relative_acceleration``: the floor's acceleration less the ground's, said on the
    console, in the summary and on the floors figure's axes."""
    from tests.conftest import tower5_quake_job

    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job(duration_s=10.0, seed=3, pga_g=0.005, design=(
        'targets = ["5:relative_acceleration"]\nbandstop_hz = "none"\n'
        "band_limit_hz = [0.15, 8.0]\nenvelope_s = [2.0, 5.0]\npostroll_s = 20.0\n")))
    out = tmp_path / "out"
    assert main(["design", str(job), "--out", str(out), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "target 5:relative_acceleration (relative to the ground): rel_rms" in text
    assert "every floor's acceleration relative to the ground rel_rms" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["target"][0]["frame"] == "relative to the ground"
    assert summary["frames"]["relative_acceleration"] == "relative to the ground"
    assert {e["quantity"] for e in summary["errors"]} >= {"acceleration",
                                                          "relative_acceleration"}
