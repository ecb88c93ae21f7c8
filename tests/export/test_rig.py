"""Rig-true commands: a command past its rig is never written, the shipped cases run within real
rig profiles, what `design` writes passes `export --rig` with the same profile."""

import json
from pathlib import Path

import numpy as np
import pytest

from shakerdesign.cli import main
from tests.conftest import shared

ROOT = Path(__file__).resolve().parents[2]


def _tower_job(tmp_path, extra: str = "", name: str = "job.toml") -> Path:
    record = shared("ground_motions", "elcentro_1940_ns.txt")
    text = (f'[model]\nbuiltin = "tower5"\n[exciter]\ntype = "hmd"\nfloor = 5\n'
            f'mass_kg = 1500.0\n[load]\ntype = "ground"\nfile = "{record}"\nunit = "cm/s^2"\n'
            f'dt_s = 0.01\npga_g = 0.05\n[design]\ntargets = ["5:acceleration"]\n'
            f'bandstop = "none"\nband_limit_hz = [0.15, 8.0]\nenvelope_s = [2.0, 5.0]\n{extra}')
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_command_past_the_rig_writes_nothing_and_says_the_limit_the_scale_and_the_ways(
        tmp_path, capsys):
    job = _tower_job(tmp_path, "[rig]\nmax_stroke_m = 0.4\nmax_accel_m_s2 = 1.0\n")
    rc = main(["design", str(job), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and not (tmp_path / "out").exists()
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    # which limit, by how much, when; the scale that fits; the two ways forward
    assert "stroke" in err
    assert "exceeds the rig's stroke limit 0.4 m less its 5 % margin (0.38 m) by" in err
    assert "acceleration limit 1 m/s^2" in err and "at t = " in err
    assert "the unrefined design fits at" in err
    assert "--refine qp" in err and "--scale-to-fit" in err
    leftovers = [p for p in tmp_path.iterdir() if p.name not in ("job.toml",)]
    assert leftovers == []  # no partial folder either


def test_the_fitting_scale_is_the_largest_at_which_the_unrefined_design_fits(tmp_path, capsys):
    job = _tower_job(tmp_path, "[rig]\nmax_stroke_m = 0.4\nmax_accel_m_s2 = 1.0\n"
                     "on_exceed = \"scale\"\n")
    assert main(["design", str(job), "--out", str(tmp_path / "s"), "--quiet",
                 "--no-figures"]) == 0
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    a = s["actuator"]
    assert s["rig_policy"] == "scaled" and 0 < s["scale"] < 1
    # the design is linear in the record: at 0.999 x the fitting scale, the binding peak sits at
    # 0.999 of its limit (to round-off of the re-design)
    ratio = max(a["stroke_peak_m"] / 0.4, a["device_acceleration_peak_m_s2"] / 1.0)
    assert ratio == pytest.approx(0.999 * 0.95, rel=1e-6)  # within the 5 % default margin
    assert s["load"]["pga_g"] == pytest.approx(0.05 * s["scale"], rel=1e-9)


@pytest.mark.slow
def test_the_shipped_tower_job_runs_within_its_profile_and_passes_export_rig(tmp_path, capsys):
    shared("ground_motions", "elcentro_1940_ns.txt")
    out = tmp_path / "t5"
    assert main(["design", str(ROOT / "cli" / "tower5-elcentro-hmd.toml"), "--out", str(out),
                 "--quiet", "--no-figures"]) == 0
    s = json.loads((out / "summary.json").read_text())
    a = s["actuator"]
    assert a["stroke_peak_m"] <= 0.4 and a["device_acceleration_peak_m_s2"] <= 3.0
    assert abs(a["stroke_end_m"]) <= 4e-4 and abs(a["stroke_velocity_end_m_s"]) <= 4e-4
    capsys.readouterr()
    rig = str(ROOT / "cli" / "rig-tower5-hmd.toml")
    assert main(["export", str(out / "command.h5"), "--to", "csv", "--rig", rig, "--out",
                 str(tmp_path / "x.csv")]) == 0
    # without --rig, export checks the profile the file records
    assert main(["export", str(out / "command.h5"), "--to", "rpc3", "--out",
                 str(tmp_path / "x.drv")]) == 0
    recorded = json.loads((out / "summary.json").read_text())["rig"]
    assert recorded["name"] == "tower5-hmd"


def test_a_command_whose_non_causal_part_is_cut_by_more_than_one_percent_is_refused():
    import shakerdesign as sd
    from shakerdesign.core.errors import InputError

    model = sd.shear_building([1e4] * 5, [2e7] * 5)
    model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    quake = sd.kanai_tajimi(20.0, 100.0, seed=1)
    # no pre-roll for a non-collocated LMS: 5.4 % of the command's energy falls before t = 0
    with pytest.raises(InputError, match=r"non-causal part was cut by 5.4 %"):
        sd.design(model, sd.LMS(1000.0, 1), quake, ["5:acceleration"], bands="none",
                  envelope_s=(1.0, 2.0), preroll_s=0.0)
    # with the automatic pre-roll and the zeros of T_yu notched the same design is accepted
    # (un-notched, 32 % of the command's energy sits where the target does not see it)
    r = sd.design(model, sd.LMS(1000.0, 1), quake, ["5:acceleration"], bands="auto",
                  envelope_s=(1.0, 2.0))
    assert r.design.truncated_energy_fraction < 1e-2


@pytest.mark.slow
def test_benchmark76_lms_past_its_profile_is_refused(tmp_path, capsys):
    mat = shared("benchmark76", "76dof_MKC_matrix.mat")
    rc = main(["benchmark76", "--matrices", str(mat), "--exciter", "lms", "--duration", "300",
               "--rig", str(ROOT / "cli" / "rig-benchmark76-lms.toml"), "--out",
               str(tmp_path / "b"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and not (tmp_path / "b").exists()
    assert "force limit 450 kN" in err or "force limit 450000 N" in err
    assert "the unrefined design fits at" in err


@pytest.mark.slow
def test_a_run_folder_holds_only_that_runs_outputs(tmp_path, capsys):
    job = _tower_job(tmp_path, "[rig]\nmax_stroke_m = 5.0\nmax_accel_m_s2 = 30.0\n")
    out = tmp_path / "o"
    assert main(["design", str(job), "--out", str(out), "--quiet"]) == 0
    assert (out / "command.png").exists()
    (out / "notes.txt").write_text("the operator's, not the run's")
    assert main(["design", str(job), "--out", str(out), "--quiet", "--force",
                 "--no-figures"]) == 0
    # the earlier run's figures and report go, the operator's notes stay
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["command.csv", "command.csv.json", "command.h5", "job.toml", "notes.txt",
                     "summary.json"]
    # what a killed run left beside the folder (our naming) is removed by the next run
    stale = tmp_path / ".o.abc123.partial"
    stale.mkdir()
    (stale / "summary.json").write_text("{}")
    assert main(["design", str(job), "--out", str(out), "--quiet", "--force",
                 "--no-figures"]) == 0
    assert not stale.exists()
    # a folder of someone else's files is never swapped away
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    rc = main(["design", str(job), "--out", str(other), "--quiet", "--force"])
    assert rc == 2 and (other / "notes.txt").read_text() == "keep"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]


def test_verify_fails_against_a_job_for_another_floor_or_another_pga(tmp_path, capsys):
    job = _tower_job(tmp_path, "[rig]\nmax_stroke_m = 5.0\nmax_accel_m_s2 = 30.0\n")
    out = tmp_path / "o"
    assert main(["design", str(job), "--out", str(out), "--quiet", "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["verify", str(out / "command.h5"), "--job", str(out / "job.toml")]) == 0
    assert "PASS" in capsys.readouterr().out
    other = _tower_job(tmp_path, "", name="other.toml")
    other.write_text(other.read_text().replace("pga_g = 0.05", "pga_g = 0.5"))
    assert main(["verify", str(out / "command.h5"), "--job", str(other), "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["passed"] is False and result["max_rel_diff_to_recorded"] > 1
    floor4 = _tower_job(tmp_path, "", name="floor4.toml")
    floor4.write_text(floor4.read_text().replace('"5:acceleration"', '"4:acceleration"'))
    assert main(["verify", str(out / "command.h5"), "--job", str(floor4)]) == 1
    assert "designed for" in capsys.readouterr().out


def test_a_scaled_design_verifies_at_the_scale_it_was_played(tmp_path, capsys):
    job = _tower_job(tmp_path, "[rig]\nmax_stroke_m = 0.4\nmax_accel_m_s2 = 1.0\n"
                     "on_exceed = \"scale\"\n")
    out = tmp_path / "s"
    assert main(["design", str(job), "--out", str(out), "--quiet", "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["verify", str(out / "command.h5"), "--job", str(job), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["passed"] and 0 < result["scale"] < 1
    assert result["max_rel_diff_to_recorded"] < 1e-9


@pytest.mark.slow
def test_frontier_reports_the_largest_pga_within_the_error(tmp_path, capsys):
    job = _tower_job(tmp_path, "[rig]\nmax_stroke_m = 0.4\nmax_accel_m_s2 = 3.0\n")
    out = tmp_path / "f"
    assert main(["frontier", str(job), "--scales", "0.002,0.004,0.05", "--max-error", "0.05",
                 "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "largest pga with target rel_rms <= 0.05: 0.004 g" in text
    d = json.loads((out / "frontier.json").read_text())
    pts = d["points"]
    # below the fitting scale the unrefined design is played, and its relative error does not
    # depend on the scale (linear design)
    assert not pts[0]["refined"] and not pts[1]["refined"] and pts[2]["refined"]
    assert pts[0]["target_rel_rms"] == pytest.approx(pts[1]["target_rel_rms"], rel=1e-9)
    assert pts[2]["stroke_peak_m"] <= 0.4 and pts[2]["device_acceleration_peak_m_s2"] <= 3.0
    assert d["unrefined_fit_scale"] == pytest.approx(0.95 * 0.007247, rel=1e-3)  # 5 % margin
    for name in ("frontier.csv", "frontier.png"):
        assert (out / name).stat().st_size > 0
    assert np.isfinite(d["points"][2]["target_rel_rms"])


def test_an_unstable_coupled_model_is_refused_before_any_design():
    import numpy as np

    import shakerdesign as sd
    from shakerdesign.core.errors import InputError

    model = sd.tower5_model()
    quake = sd.kanai_tajimi(10.0, 100.0, seed=1)
    # refused by the model checks (C not positive semi-definite) or, failing them, by the pole
    # check of the coupled plant
    with pytest.raises(InputError, match="is unstable: a pole at|semi-definite"):
        bad = model.with_damping(-np.abs(model.C))  # negative damping: modes grow
        sd.design(bad, sd.HMD(1500.0, 5), quake, ["5:acceleration"])


def test_an_actuator_model_on_an_exciter_it_does_not_drive_is_refused():
    import shakerdesign as sd
    from shakerdesign.core.errors import InputError

    quake = sd.kanai_tajimi(20.0, 100.0, seed=1)
    # the HMD's actuator model turns m/s^2 into volts: on an LMS (N) it would scale the test
    with pytest.raises(InputError, match=r"\[actuator\].*this LMS takes 'N'"):
        sd.design(sd.tower5_model(), sd.LMS(1500.0, 5), quake, ["5:acceleration"],
                  bands="auto", envelope_s=(2.0, 5.0), actuator=object())


@pytest.mark.slow
def test_a_model_too_large_to_reduce_over_the_band_is_refused_with_the_way_forward():
    # over 400 DOFs the design runs on a modal reduction; a 401-storey shear building has
    # more than the largest basis of modes below the cut-off (twice the band)
    import shakerdesign as sd
    from shakerdesign.core.errors import InputError

    big = sd.shear_building([1e4] * 401, [2e8] * 401)
    big = big.with_damping(sd.rayleigh_damping(big, 0.02))
    with pytest.raises(InputError, match=r"modes lie below the cut-off .* lower the band or "
                                         r"raise `max_modes`"):
        sd.design(big, sd.LMS(1000.0, 401), sd.kanai_tajimi(10.0, 100.0, seed=1),
                  ["401:acceleration"])


def test_modes_above_the_sample_rate_are_reported_with_their_numbers():
    import shakerdesign as sd

    model = sd.tower5_model()
    quake = sd.kanai_tajimi(40.0, 10.0, seed=1)  # 10 Hz: Nyquist 5 Hz, the 5th mode is 5.38 Hz
    r = sd.design(model, sd.HMD(1500.0, 5), quake, ["5:acceleration"], bands="none",
                  band_limit_hz=(0.15, 3.0), envelope_s=(2.0, 5.0))
    assert any("above 0.8 x Nyquist (4 Hz at fs = 10 Hz)" in n for n in r.notes), r.notes


def test_a_velocity_target_designs_refines_and_reports_every_floor():
    import shakerdesign as sd

    quake = sd.kanai_tajimi(20.0, 100.0, seed=3, pga=0.05 * sd.G0)
    r = sd.design(sd.tower5_model(), sd.HMD(1500.0, 5), quake, ["5:velocity"], bands="none",
                  band_limit_hz=(0.15, 8.0), envelope_s=(2.0, 5.0), rig=sd.hmd_rig(),
                  on_exceed="refine")
    rows = {(e["floor"], e["quantity"]) for e in r.errors.to_list()}
    assert {(f, "velocity") for f in range(1, 6)} <= rows
    assert {(f, "acceleration") for f in range(1, 6)} <= rows
    a = r.actuator_summary()
    assert a["stroke_peak_m"] <= 0.4 and a["device_acceleration_peak_m_s2"] <= 3.0
    assert r.target_errors()[0]["quantity"] == "velocity"


def test_a_record_a_thousand_times_beyond_the_rig_is_not_refined_into_nothing(tmp_path, capsys):
    from shakerdesign.cli import main

    job = _tower_job(tmp_path, "[rig]\nmax_stroke_m = 0.4\nmax_accel_m_s2 = 3.0\n"
                     "on_exceed = \"refine\"\n")
    job.write_text(job.read_text().replace("pga_g = 0.05", "pga_g = 1e6"))
    rc = main(["design", str(job), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "times what the rig can play" in err and not (tmp_path / "o").exists()
