"""Robustness: sampled test buildings, the exact frequency-domain fast path, the robust command."""

import json

import numpy as np
import pytest

from shakerdesign.cli import main
from shakerdesign.core.errors import InputError
from shakerdesign.jobs.job import job_from_dict
from shakerdesign.model.building import modal_analysis
from shakerdesign.pipeline.run import design
from shakerdesign.study._threads import blas_threads
from shakerdesign.study.robustness import (
    ModalUncertainty,
    RobustnessOptions,
    _lognormal,
    design_player,
    modal_uncertainty,
    robust_command,
    robustness_study,
    run_robustness,
    sample_buildings,
    virtual_test_difference,
)
from shakerdesign.verify.metrics import error_metrics
from tests.conftest import shared, tower5_quake_job

QUAKE = {"type": "ground", "generator": "kanai-tajimi", "duration_s": 20.0, "fs_hz": 100.0,
         "seed": 7, "pga_g": 0.05}


def short_job(exciter=None):
    """A 20 s seeded quake on the thesis tower: quick, and needs no shared data."""
    return {"name": "short quake", "model": {"builtin": "tower5"},
            "exciter": exciter or {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
            "load": dict(QUAKE),
            "design": {"targets": ["5:acceleration"], "bandstop": "none",
                       "band_limit_hz": [0.15, 8.0], "envelope_s": [2.0, 5.0]}}


def elcentro_job():
    """The contract job: El Centro 0.05 g, HMD on floor 5, no limits."""
    return {"name": "El Centro 0.05 g", "model": {"builtin": "tower5"},
            "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
            "load": {"type": "ground", "file": str(shared("ground_motions",
                                                          "elcentro_1940_ns.txt")),
                     "unit": "cm/s^2", "dt_s": 0.01, "pga_g": 0.05},
            "design": {"targets": ["5:acceleration"], "bandstop": "none",
                       "band_limit_hz": [0.15, 8.0], "envelope_s": [2.0, 5.0]}}


@pytest.fixture(autouse=True)
def one_blas_thread():
    """Small products run fastest on one BLAS thread (as the study itself runs them)."""
    with blas_threads(1):
        yield


@pytest.fixture(scope="module")
def short_run():
    return design(**job_from_dict(short_job()))


def test_zero_cov_gives_the_design_model_back_exactly(short_run):
    model = short_run.model
    none = ModalUncertainty(np.zeros(5), np.zeros(5), np.zeros(5))
    sample = sample_buildings(model, none, 1, np.random.default_rng(0)).models[0]
    scale_k, scale_c = np.abs(model.K).max(), np.abs(model.C).max()
    assert np.max(np.abs(sample.K - model.K)) < 1e-11 * scale_k
    assert np.max(np.abs(sample.C - model.C)) < 1e-11 * scale_c


def test_sampled_buildings_have_the_sampled_frequencies_and_stay_mass_orthonormal(short_run):
    model = short_run.model
    cov = ModalUncertainty(np.full(5, 0.01), np.full(5, 0.2), np.full(5, 0.05))
    s = sample_buildings(model, cov, 5, np.random.default_rng(3))
    for k, m in enumerate(s.models):
        modes = modal_analysis(m)
        # the sampled frequencies are the sample's own eigenfrequencies (eigh: ~1e-12)
        np.testing.assert_allclose(modes.natural_freq_hz, np.sort(s.natural_freq_hz[k]),
                                   rtol=1e-9)
        np.testing.assert_allclose(modes.mode_shapes.T @ m.M @ modes.mode_shapes, np.eye(5),
                                   atol=1e-9)


def test_lognormal_factors_have_mean_one_and_the_requested_cov():
    x = _lognormal(np.random.default_rng(1), np.array([0.01, 0.2, 0.59]), 40000)
    # standard error of the mean is cov/sqrt(n) <= 0.003, of the COV about cov/sqrt(2n)
    np.testing.assert_allclose(x.mean(axis=0), 1.0, atol=0.01)
    np.testing.assert_allclose(x.std(axis=0) / x.mean(axis=0), [0.01, 0.2, 0.59], rtol=0.03)
    assert np.all(x > 0)


def test_fast_path_on_the_design_model_reproduces_the_pipelines_errors(short_run):
    player = design_player(short_run)
    resp = player.play(short_run.model, [short_run.design.command])[0]
    m = error_metrics(resp.command, resp.load)
    for j, name in enumerate(player.outputs):
        quantity, floor = name.split(":")
        row = short_run.errors.get(int(floor), quantity)
        for key in ("rel_rms", "e_t", "e_f"):  # the pipeline's time-stepped verification
            assert m[key][j] == pytest.approx(row[key], rel=1e-8)
    np.testing.assert_allclose(resp.device["stroke"], short_run.device["stroke"],
                               atol=1e-9 * np.abs(short_run.device["stroke"]).max())


def test_twenty_elcentro_samples_agree_with_the_virtual_test_to_1e_6():
    run = design(**job_from_dict(elcentro_job()))
    player = design_player(run)
    cov = modal_uncertainty(5, 0.01, 0.2)
    s = sample_buildings(run.model, cov, 20, np.random.default_rng(1))
    worst = max(virtual_test_difference(player, m, run.design.command) for m in s.models)
    assert worst < 1e-6


@pytest.mark.parametrize("exciter", [
    {"type": "atmd", "floor": 5, "mass_kg": 1500.0, "freq_hz": 0.52, "damping_ratio": 0.1},
    {"type": "lms", "floor": 4, "mass_kg": 1500.0},
])
def test_fast_path_is_exact_for_a_tuned_and_a_free_exciter_mass(exciter):
    run = design(**job_from_dict(short_job(exciter)))
    player = design_player(run)
    s = sample_buildings(run.model, modal_uncertainty(5, 0.02, 0.3, 0.05), 2,
                         np.random.default_rng(5))
    for m in s.models:
        assert virtual_test_difference(player, m, run.design.command) < 1e-6


def test_robust_command_over_the_unperturbed_model_is_the_nominal_command(short_run):
    player = design_player(short_run)
    none = ModalUncertainty(np.zeros(5), np.zeros(5), np.zeros(5))
    samples = sample_buildings(short_run.model, none, 2, np.random.default_rng(0))
    u, info = robust_command(player, samples, short_run)
    nominal = short_run.design.command
    np.testing.assert_allclose(u, nominal, atol=1e-9 * np.abs(nominal).max())
    assert info["n_samples"] == 2


@pytest.mark.slow
def test_elcentro_300_samples_median_and_90th_percentile_of_the_target_rel_rms():
    result = run_robustness(elcentro_job(), freq_cov=0.01, damping_cov=0.2,
                            options=RobustnessOptions(n_samples=300, seed=1, robust_samples=60,
                                                      check_samples=0))
    rel = result.target_summary()["5:acceleration"]["rel_rms"]
    # The quick check: 0.046 and 0.068. With 300 samples the median's standard error
    # is about 0.0013 and the 90th percentile's about 0.002: three of them either way.
    assert rel["median"] == pytest.approx(0.046, abs=0.004)
    assert rel["p90"] == pytest.approx(0.068, abs=0.006)
    # each sample's error is against its own response: far above the design model's own 0.011
    assert result.design_model_errors["rel_rms"][4] == pytest.approx(0.0114, abs=0.0005)
    # the robust command minimises the expected squared error: lower mean square out of sample
    nominal = result.nominal_errors["rel_rms"][:, 4]
    robust = result.robust_errors["rel_rms"][:, 4]
    assert np.mean(robust**2) < np.mean(nominal**2)


def test_modes_file_covs_replace_the_given_ones_per_mode(tmp_path):
    path = tmp_path / "modes.json"
    path.write_text(json.dumps({"natural_freq_hz": [0.5, 1.7], "natural_freq_cov": [0.0025, None],
                                "damping_ratio_cov": [0.13, 0.59]}))
    cov = modal_uncertainty(3, 0.01, 0.2, 0.0, path)
    np.testing.assert_allclose(cov.freq_cov, [0.0025, 0.01, 0.01])
    np.testing.assert_allclose(cov.damping_cov, [0.13, 0.59, 0.2])
    path.write_text(json.dumps({"natural_freq_cov": [1.5]}))
    with pytest.raises(InputError, match="natural_freq_cov"):
        modal_uncertainty(3, 0.01, 0.2, 0.0, path)


def test_study_reports_the_stroke_distribution_and_the_virtual_test(short_run):
    cov = modal_uncertainty(5, 0.01, 0.2)
    result = robustness_study(short_run, cov, RobustnessOptions(n_samples=12, seed=2,
                                                                robust_samples=5,
                                                                check_samples=3))
    stroke = result.peaks["nominal"]["stroke_peak_m"]
    assert stroke.shape == (12,) and np.all(stroke > 0)
    # an HMD's acceleration is its command, whichever command is played
    for variant, u in (("nominal", short_run.design.command), ("robust", result.robust_command)):
        np.testing.assert_allclose(result.peaks[variant]["device_acceleration_peak_m_s2"],
                                   np.abs(u).max(), rtol=1e-12)
    assert not np.allclose(result.peaks["robust"]["stroke_peak_m"], stroke, rtol=1e-9)
    assert result.virtual_test["n_samples"] == 3
    assert result.virtual_test["max_rel_difference"] < 1e-6
    rows = result.floor_table()
    assert {r["floor"] for r in rows} == {1, 2, 3, 4, 5}
    assert all(r["rel_rms_median"] <= r["rel_rms_p90"] for r in rows)


@pytest.mark.slow
def test_cli_robustness_writes_its_table_figure_and_robust_command(tmp_path, capsys):
    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job())
    out = tmp_path / "rob"
    code = main(["robustness", str(job), "--samples", "20", "--robust-samples", "10",
                 "--check", "2", "--seed", "1", "--out", str(out), "--quiet"])
    assert code == 0
    for name in ("robustness.json", "robustness_floors.csv", "robustness_samples.csv",
                 "robustness.png", "command_robust.csv"):
        assert (out / name).is_file(), name
    doc = json.loads((out / "robustness.json").read_text())
    assert doc["settings"]["n_samples"] == 20
    assert "rel_rms median" in capsys.readouterr().out
    assert main(["robustness", str(job), "--freq-cov", "1.5", "--out", str(tmp_path / "x"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--freq-cov" in err[0]


def test_a_robust_command_the_rig_refuses_is_reported_and_not_written(tmp_path):
    job = short_job()
    job["rig"] = {"max_stroke_m": 0.4}  # the tower's HMD stroke: this quake needs more
    # the nominal design itself is refused (nothing past a limit is ever designed) ...
    with pytest.raises(InputError, match="stroke limit 0.4 m"):
        run_robustness(job, options=RobustnessOptions(n_samples=8, robust_samples=4,
                                                      check_samples=0))
    # ... scaled to fit it plays; the robust command, designed without limits, goes over the
    # stroke less the rig's 5 % margin on a sampled building: as it is, its file is refused
    job["rig"]["on_exceed"] = "scale"
    parsed = job_from_dict(job)
    run = design(**parsed)
    cov = modal_uncertainty(modal_analysis(run.model).omega.size, 0.01, 0.2)
    result = robustness_study(run, cov, RobustnessOptions(n_samples=8, robust_samples=4,
                                                          check_samples=0))
    result.rig, result.limits = parsed.rig, parsed.rig.exciter_values()
    written = result.save(tmp_path, figures=False)
    assert not (tmp_path / "command_robust.csv").exists()
    assert all(p.name != "command_robust.csv" for p in written)
    doc = json.loads((tmp_path / "robustness.json").read_text())
    assert "stroke" in doc["robust"]["refused_by_rig"]
    assert doc["robust"]["verdict"] == "outside the rig's limits"
    stroke = [r for r in doc["limits"] if r["command"] == "nominal"][0]
    # scaled to 0.999 of the limit on the design model: some sampled buildings go over it
    assert stroke["limit"] == "max_stroke_m" and 0.0 <= stroke["fraction_over"] <= 1.0
    assert stroke["peak_max"] == pytest.approx(result.peaks["nominal"]["stroke_peak_m"].max())


@pytest.mark.slow
def test_run_robustness_refines_a_rig_breaking_robust_command_within_the_rig(tmp_path):
    job = short_job()
    job["rig"] = {"max_stroke_m": 0.4, "on_exceed": "scale"}
    result = run_robustness(job, options=RobustnessOptions(n_samples=8, robust_samples=4,
                                                           check_samples=0))
    within = result.robust_info["within_rig"]
    assert within["refined"] and within["scenarios"] == 4
    # the limit less the margin held on the design model and the 4 scenario buildings
    assert within["designed_on"]["limits"]["stroke"]["share_within_allowed"] == 1.0
    assert within["design_model_peaks"]["stroke_peak_m"] <= 0.4 * 0.95
    result.save(tmp_path, figures=False)
    assert (tmp_path / "command_robust.csv").is_file()  # the rig takes its file
    doc = json.loads((tmp_path / "robustness.json").read_text())
    assert doc["robust"]["share_within_rig"] == 1.0
    assert doc["robust"]["verdict"] in ("helps", "does not help")
