"""The closed loop: test buildings, the virtual test, drive iteration, the building's own target.

The tower5 cases are the issue's: the command designed on the built-in (updated) tower5 model for
El Centro 1940 NS at 0.05 g, HMD on floor 5, target the 5th-floor acceleration, played on the
tower's initial FE model (shared data) with its built-in damping and 1 % sensor noise.
"""

from pathlib import Path

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.loop.building import TestBuilding, load_building, perturb_model, scale_storeys
from shakerdesign.loop.campaign import design_on_model, drive_signal, run_campaign
from shakerdesign.loop.iterate import make_context
from shakerdesign.loop.measured import align_record
from shakerdesign.loop.play import play
from shakerdesign.model.building import modal_analysis, shear_building
from tests.conftest import shared

ROOT = Path(__file__).parents[2]


def tower5_job(tmp_path, extra: str = "", target_from: str | None = None) -> Path:
    """The El Centro HMD job without its rig (plus ``extra`` TOML)."""
    quake = shared("ground_motions", "elcentro_1940_ns.txt")
    text = (ROOT / "cli" / "tower5-elcentro-hmd.toml").read_text()
    text = text.replace("${SHAKERDESIGN_DATA}/ground_motions/elcentro_1940_ns.txt", str(quake))
    head, _, _ = text.partition("[rig]")
    if target_from:
        head = head.replace('targets = ["5:acceleration"]',
                            f'targets = ["5:acceleration"]\ntarget_from = "{target_from}"')
    path = tmp_path / "job.toml"
    path.write_text(head + extra)
    return path


def initial_tower(tmp_path) -> Path:
    path = tmp_path / "building.toml"
    path.write_text(
        "[model]\n"
        f'mass = "{shared("tower5", "initial_M.txt")}"\n'
        f'stiffness = "{shared("tower5", "initial_K.txt")}"\n'
        f'damping = "{ROOT / "data" / "tower5" / "C5.txt"}"\n'
        'damping_unit = "kN*s/m"\n')
    return path


# -- test buildings -------------------------------------------------------------------------


def test_storey_scaling_of_a_shear_building_scales_exactly_its_storey_springs():
    k = np.array([4e6, 3e6, 2e6])
    scales = [1.05, 0.9, 1.2]
    model = shear_building([1e4] * 3, k)
    expected = shear_building([1e4] * 3, k * scales).K
    np.testing.assert_allclose(scale_storeys(model.K, scales), expected, rtol=1e-12, atol=1e-3)


def test_frequency_scale_multiplies_every_natural_frequency_and_keeps_damping_ratios():
    model = shear_building([1e4] * 3, [4e6, 3e6, 2e6])
    model = model.with_damping(1e-3 * model.K + 0.05 * model.M)
    out = perturb_model(model, {"frequency_scale": 1.02})
    np.testing.assert_allclose(modal_analysis(out).natural_freq_hz,
                               1.02 * modal_analysis(model).natural_freq_hz, rtol=1e-12)
    np.testing.assert_allclose(out.C, 1.02 * model.C, rtol=1e-14)


def test_seeded_storey_spread_is_reproducible_and_within_its_bounds():
    model = shear_building([1e4] * 8, [3e6] * 8).with_damping(np.eye(8))
    a = perturb_model(model, {"storey_stiffness_spread": 0.05, "seed": 3})
    b = perturb_model(model, {"storey_stiffness_spread": 0.05, "seed": 3})
    factors = np.array(a.source["storey_stiffness_factors"])
    np.testing.assert_array_equal(a.K, b.K)
    assert np.all(np.abs(factors - 1) <= 0.05) and np.ptp(factors) > 0


def test_a_misspelt_perturbation_key_is_refused_with_the_keys_expected(tmp_path):
    path = tmp_path / "b.toml"
    path.write_text('[model]\nbuiltin = "tower5"\n[perturb]\nfrequency_scal = 1.01\n')
    with pytest.raises(InputError, match="frequency_scal.*expected.*frequency_scale"):
        load_building(path)


# -- the virtual test -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def elcentro(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("loop")
    job_path = tower5_job(tmp)
    job, run = design_on_model(job_path)
    return job_path, job, run, load_building(initial_tower(tmp))


def test_play_adds_the_asked_noise_and_the_alignment_finds_the_daq_delay(elcentro):
    _, job, run, building = elcentro
    ctx = make_context(run)
    sig = drive_signal(ctx, run.design.command, run.command_signal())
    clean = play(sig, building, noise=0.0).record
    noisy = play(sig, building, noise=0.01, delay_s=0.0137, seed=4).record
    aligned = align_record(noisy, sig, ctx.target.floors,
                           predict=ctx.predict)
    y0 = clean.channel("5:acceleration")
    noise = aligned.responses["acceleration:5"] - y0
    # 10 125 samples: the noise RMS estimate scatters by ~1/sqrt(2N) = 0.7 %; delay to 0.1 ms
    assert np.sqrt(np.mean(noise[100:-100] ** 2)) / np.sqrt(np.mean(y0**2)) == \
        pytest.approx(0.01, rel=0.03)
    assert aligned.delay_s == pytest.approx(0.0137, abs=1e-4)


def test_play_saturates_the_hmd_acceleration_and_trips_beyond_the_stroke(elcentro):
    _, job, run, building = elcentro
    sig = drive_signal(make_context(run), run.design.command, run.command_signal())
    rec = play(sig, building, noise=0.0, limits={"max_accel_m_s2": 1.0})
    assert rec.summary["saturated_samples"] > 0
    assert np.max(np.abs(rec.record.channel("exciter_acceleration"))) <= 1.0 + 1e-9
    with pytest.raises(InputError, match=r"stroke reaches .* beyond the rig's ±0.5 m"):
        play(sig, building, limits={"max_stroke_m": 0.5})


# -- iteration (the Must-show figures) ----------------------------------------------


def test_uniterated_drive_misses_the_target_by_1_9_and_measured_frf_iteration_meets_0_03(
        elcentro):
    job_path, _, _, building = elcentro
    result = run_campaign(job_path, building, iterations=6, noise=0.01, seed=1,
                          frf="measured", tolerance=0.03, reference=False)
    errs = result.target_rel_rms
    assert errs[0] == pytest.approx(1.905, abs=0.01)  # noise moves it by < 1e-3
    assert result.status == "converged" and len(errs) <= 6 and errs[-1] <= 0.03
    assert all(b < 0.4 * a for a, b in zip(errs, errs[1:], strict=False))  # |1 - 0.7| = 0.3


def test_blended_frf_converges_like_the_measured_one_where_the_coherence_is_high(elcentro):
    job_path, _, _, building = elcentro
    result = run_campaign(job_path, building, iterations=6, noise=0.01, seed=1, frf="blend",
                          tolerance=0.03, reference=False)
    # in band the coherence is ~0.99: the model's share is ~1 %, so the same five plays
    assert result.status == "converged" and len(result.target_rel_rms) <= 5


def test_model_frf_iteration_diverges_and_is_stopped_with_the_best_drive_kept(elcentro):
    job_path, _, run, building = elcentro
    result = run_campaign(job_path, building, iterations=6, noise=0.01, seed=1, frf="model",
                          reference=False)
    errs = result.target_rel_rms
    assert result.status == "diverged"
    assert errs[1] > 5 * errs[0]  # the model's resonances are off the building's: 1.9 -> 12
    assert result.best_play == 0
    np.testing.assert_array_equal(result.best_drive, run.design.command)


@pytest.mark.slow
def test_measured_target_iteration_reproduces_the_test_buildings_own_el_centro_response(
        tmp_path, elcentro):
    building = elcentro[3]
    result = run_campaign(tower5_job(tmp_path, target_from="measured"), building,
                          iterations=6, noise=0.01, seed=1, tolerance=0.03)
    own = result.plays[-1]["vs_test_building_own_response"]["acceleration:5"]
    assert result.status == "converged" and own <= 0.05
    model_target = result.plays[0]["vs_test_building_own_response"]["acceleration:5"]
    assert model_target > 1.0  # the design model's target is far from this building's


def test_modal_fit_of_one_play_finds_the_test_buildings_frequencies(elcentro):
    from shakerdesign.loop.target import fit_modes

    _, job, run, building = elcentro
    ctx = make_context(run)
    sig = drive_signal(ctx, run.design.command, run.command_signal())
    aligned = align_record(play(sig, building, noise=0.01, seed=1).record, sig,
                           ctx.target.floors, predict=ctx.predict)
    fit = fit_modes(ctx, [aligned], job.exciter)
    true = modal_analysis(building.model).natural_freq_hz
    # 0.15 % is a quarter of the 0.006 Hz bin at the first mode; unit modal mass within 15 %
    np.testing.assert_allclose(fit.natural_freq_hz, true, rtol=1.5e-3)
    np.testing.assert_allclose(fit.check_modal_mass, 1.0, atol=0.15)


@pytest.mark.slow
def test_constrained_iteration_keeps_every_drive_within_the_rig_and_nears_its_optimum(
        tmp_path, elcentro):
    building = elcentro[3]
    job = tower5_job(tmp_path, f'\n[rig]\nfile = "{ROOT / "cli" / "rig-tower5-hmd.toml"}"\n')
    result = run_campaign(job, building, iterations=6, noise=0.01, seed=1)
    for row in result.plays:
        assert row["stroke_peak_m"] <= 0.4 and row["exciter_acceleration_peak_m_s2"] <= 3.0
        assert row["saturated_samples"] == 0
    optimum = result.references["constrained_optimum"]["target_rel_rms"]
    assert min(result.target_rel_rms) <= 1.1 * optimum


@pytest.mark.slow
def test_benchmark76_lms_on_a_five_percent_storey_perturbation_meets_0_02_in_five_plays(
        tmp_path):
    mat = shared("benchmark76", "76dof_MKC_matrix.mat")
    text = (ROOT / "cli" / "benchmark76-atmd.toml").read_text()
    text = text.replace("${SHAKERDESIGN_DATA}/benchmark76/76dof_MKC_matrix.mat", str(mat))
    text = text.replace('type = "atmd"', 'type = "lms"').replace("freq_hz = 0.16\n", "")
    text = text.replace("damping_ratio = 0.2\n", "")
    (tmp_path / "job.toml").write_text(text.partition("[rig]")[0])
    (tmp_path / "b.toml").write_text(f'[model]\nbuiltin = "benchmark76"\nfile = "{mat}"\n'
                                     "[perturb]\nstorey_stiffness_spread = 0.05\nseed = 1\n")
    result = run_campaign(tmp_path / "job.toml", load_building(tmp_path / "b.toml"),
                          iterations=5, noise=0.01, seed=1, tolerance=0.02, reference=False)
    assert result.status == "converged" and result.target_rel_rms[-1] <= 0.02


def test_test_building_to_dict_names_its_frequencies():
    model = shear_building([1e4] * 2, [4e6, 3e6]).with_damping(np.eye(2))
    d = TestBuilding(model, {"frequency_scale": 1.0}, "x.toml").to_dict()
    assert d["natural_freq_hz"] == pytest.approx(modal_analysis(model).natural_freq_hz.tolist())


def test_iteration_of_a_voltage_drive_learns_the_actuator_dynamics_it_was_not_told(elcentro):
    """A voltage drive played through an actuator (first-order lag at 3 Hz, 1.5 m/s² per V),
    started as the acceleration command / 1.5 (no compensation): H1 from volts to the floor
    includes the lag, so the measured-FRF correction removes it too."""
    from shakerdesign.export.signal import CommandSignal
    from shakerdesign.loop.iterate import iterate_step
    from shakerdesign.model.actuator import ActuatorModel, TransferFunctionFit

    _, job, run, building = elcentro
    w = 2 * np.pi * 3.0
    lag = TransferFunctionFit(num=[1.5 * w], den=[1.0, w], band_hz=(0.1, 8.0))
    act = ActuatorModel(forward=lag, inverse=lag, fs=100.0, band_hz=(0.1, 8.0))
    ctx = make_context(run, drive_unit="V", actuator=act)
    volts = run.design.command / 1.5
    plays, errs = [], []
    for k in range(3):
        sig = CommandSignal(volts[None, :], ctx.fs, ["command"], ["V"], t0=ctx.drive_t0,
                            metadata=run.command_signal().metadata)
        rec = play(sig, building, job.exciter, noise=0.01, seed=k, actuator=act).record
        a_h = act.predict_acceleration(volts, 100.0)
        diff = rec.channel("exciter_acceleration") - a_h
        assert np.sqrt(np.mean(diff**2) / np.mean(a_h**2)) == pytest.approx(0.01, rel=0.05)
        plays.append(align_record(rec, sig, ctx.target.floors,
                                  predict=ctx.predict))
        step = iterate_step(ctx, plays)
        errs.append(step.history[-1]["target_rel_rms"])
        volts = step.drive
    assert errs[2] < 0.15 * errs[0], errs  # two corrections at |1 - 0.7| = 0.3 each: 0.09


def test_a_test_building_can_perturb_the_jobs_own_model(tmp_path):
    (tmp_path / "job.toml").write_text('[model]\nbuiltin = "tower5"\n')
    (tmp_path / "b.toml").write_text('model_from_job = "job.toml"\n[perturb]\n'
                                     "frequency_scale = 0.98\n")
    from shakerdesign.model.tower5 import tower5_model

    f = modal_analysis(load_building(tmp_path / "b.toml").model).natural_freq_hz
    np.testing.assert_allclose(f, 0.98 * modal_analysis(tower5_model()).natural_freq_hz,
                               rtol=1e-12)
