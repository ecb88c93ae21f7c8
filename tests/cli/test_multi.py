"""``shakerdesign design`` of a job with [[exciter]]: several exciters in one drive."""

import json

import numpy as np
import pytest

from shakerdesign.export.formats import read_command
from tests.conftest import shipped_job

JOB = """name = "two HMDs"
[model]
builtin = "tower5"
[[exciter]]
type = "hmd"
floor = 3
mass_kg = 1500.0
rig = "rig.toml"
[[exciter]]
type = "hmd"
floor = 5
mass_kg = 1500.0
label = "roof"
rig = "rig.toml"
[load]
type = "ground"
generator = "kanai-tajimi"
duration_s = 8.0
fs_hz = 100.0
seed = 3
pga_g = PGA
[design]
targets = ["3:acceleration", "5:acceleration"]
band_limit_hz = [0.3, 8.0]
envelope_s = [1.0, 3.0]
"""
RIG = """name = "hmd"
fs_hz = 100.0
unit = "m/s^2"
max_stroke_m = 0.4
max_accel_m_s2 = 3.0
ramp_in_s = 0.5
ramp_out_s = 0.5
"""


def _job(tmp_path, pga=0.001, text=JOB):
    (tmp_path / "rig.toml").write_text(RIG)
    path = tmp_path / "job.toml"
    path.write_text(text.replace("PGA", repr(pga)))
    return path


def test_two_exciters_write_one_run_folder_with_a_channel_per_exciter(tmp_path, main, capsys):
    out = tmp_path / "run"
    assert main(["design", str(_job(tmp_path)), "--out", str(out), "--quiet",
                 "--no-figures"]) == 0
    printed = capsys.readouterr().out
    assert "hmd3: within its rig hmd" in printed and "roof: within its rig hmd" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert [t["channel"] for t in summary["targets"]] == ["3:acceleration", "5:acceleration"]
    assert all(t["rel_rms_band"] < 0.05 and t["frame"] == "absolute"
               for t in summary["targets"])
    assert {r["floor"] for r in summary["floors"] if r["quantity"] == "acceleration"} \
        == {1, 2, 3, 4, 5}
    assert summary["frames"]["displacement"] == "relative to the ground"
    assert summary["frames"]["commands"] == {"hmd3": "moving-mass absolute acceleration",
                                             "roof": "moving-mass absolute acceleration"}
    for label in ("hmd3", "roof"):
        peaks = summary["exciter_peaks"][label]
        assert abs(peaks["stroke_end_m"]) < 1e-9 and abs(peaks["stroke_velocity_end_m_s"]) < 1e-9
        stroke = summary["rig_margin"][label]["limits"]["stroke"]
        assert stroke["unit"] == "m" and stroke["peak"] <= stroke["allowed"]
    assert all(c["passed"] for c in summary["limit_checks"])
    assert {c["channel"] for c in summary["limit_checks"]} == {"hmd3", "roof"}
    assert "refinement" not in summary  # no [refine]: checked only
    signal = read_command(out / "command.csv")
    assert signal.channels == ["hmd3", "roof"] and signal.units == ["m/s^2", "m/s^2"]
    h5 = read_command(out / "command.h5")
    np.testing.assert_allclose(h5.data, signal.data, rtol=1e-9, atol=1e-12)
    assert (out / "job.toml").is_file()


def test_a_drive_past_an_exciter_rig_is_refused_and_nothing_written(tmp_path, main, capsys):
    out = tmp_path / "run"
    assert main(["design", str(_job(tmp_path, pga=0.05)), "--out", str(out), "--quiet",
                 "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "hmd3 stroke" in err and "exceeds the rig's stroke limit" in err
    assert "the largest record scale at which every exciter fits is" in err
    assert not out.exists()


def test_a_bad_entry_is_one_line_naming_it(tmp_path, main, capsys):
    text = JOB.replace("floor = 3", "floor = 9")
    assert main(["design", str(_job(tmp_path, text=text)), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "[[exciter]] #1: floor 9 is not a floor of the 5-storey model" in err
    assert err.count("\n") == 1 and not (tmp_path / "o").exists()


def test_single_exciter_limit_flags_are_refused(tmp_path, main, capsys):
    assert main(["design", str(_job(tmp_path)), "--out", str(tmp_path / "o"), "--quiet",
                 "--max-stroke", "0.3"]) == 2
    assert "--max-stroke: single-exciter options" in capsys.readouterr().err


def _one_exciter_floors(job_path, exciter, target):
    """Per-floor rel_rms of the single-exciter design on the same model and record."""
    from shakerdesign.drive.mimo import design_mimo
    from shakerdesign.jobs.multi import load_multi_job

    job = load_multi_job(job_path)
    one = design_mimo(job.model, [exciter], job.load, [target],
                      job.options.__class__(**{**job.options.__dict__, "labels": (),
                                               "exciter_bands": ()}))
    return one.floor_rel_rms()


def _table(title, one, two, quantity="acceleration"):
    print(title + "\n  floor   one exciter   two exciters")
    for name, rel in two.items():
        if name.startswith(quantity):
            print(f"  {name.split(':')[1]:>5}{one[name]:14.4f}{rel:15.4f}")


@pytest.mark.slow
def test_shipped_tower5_two_hmds_reproduce_floors_3_and_5_refined_within_their_rigs(
        tmp_path, main):
    """El Centro at 0.05 g: unconstrained the two HMDs reproduce both targets (<= 0.02) where
    one leaves floor 3 above 0.5; refined within both rigs (every check passes) floors 3 and 5
    reach 0.145 and 0.073 (asserted with about 30 % room)."""
    from shakerdesign.model.exciters import HMD

    job = shipped_job("tower5-elcentro-two-hmd.toml")
    out = tmp_path / "t5"
    assert main(["design", str(job), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    rel = {t["channel"]: t["rel_rms"] for t in summary["targets"]}
    assert rel["3:acceleration"] <= 0.2 and rel["5:acceleration"] <= 0.1
    assert all(c["passed"] for c in summary["limit_checks"])
    assert {p.name for p in out.glob("*.png")} == {"targets.png", "exciters.png"}
    assert read_command(out / "command.drv").channels == ["hmd3", "hmd5"]
    ref = summary["refinement"]
    assert ref["refined"] and max(ref["rel_rms_before"].values()) <= 0.02
    two = {k: v for k, v in ref["floors_rel_rms_before"].items()
           if k.startswith("acceleration")}
    one = _one_exciter_floors(job, HMD(1500.0, 5), "5:acceleration")
    _table("tower5, El Centro at 0.05 g, unconstrained: HMD 5 alone vs HMDs 3 + 5", one, two)
    assert one["acceleration:5"] <= 0.02 and one["acceleration:3"] > 0.5


@pytest.mark.slow
def test_shipped_benchmark76_two_lms_reproduce_floors_50_and_75_refined_within_their_rigs(
        tmp_path, main):
    """The benchmark's own wind amplitude: unconstrained the two LMS reproduce both targets
    (<= 0.02); refined within both rigs (every check passes) floors 50 and 75 reach 0.28 and
    0.27 (asserted below 0.35)."""
    from shakerdesign.model.exciters import LMS

    job = shipped_job("benchmark76-wind-two-lms.toml")
    out = tmp_path / "b76"
    assert main(["design", str(job), "--out", str(out), "--quiet", "--no-figures"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    rel = {t["channel"]: t["rel_rms"] for t in summary["targets"]}
    assert max(rel.values()) <= 0.35
    assert all(c["passed"] for c in summary["limit_checks"])
    assert read_command(out / "command.csv").units == ["N", "N"]
    ref = summary["refinement"]
    assert ref["refined"] and max(ref["rel_rms_before"].values()) <= 0.02
    two = {k: v for k, v in ref["floors_rel_rms_before"].items()
           if k in {f"acceleration:{f}" for f in (25, 50, 60, 70, 75, 76)}}
    one = _one_exciter_floors(job, LMS(500e3, 76), "75:acceleration")
    _table("benchmark76, across-wind, unconstrained: LMS 76 alone vs LMS 50 + 76", one, two)
    # the across-wind response is mostly the first mode, which one LMS on the roof already
    # reproduces on floor 50 to a few per cent; the second LMS takes it to the targets' accuracy
    assert one["acceleration:75"] <= 0.02
    assert one["acceleration:50"] > 10 * two["acceleration:50"]
