"""HMD actuator: the invfreqs-style rational fit, the actuator model and its compensation."""

import argparse
import json

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.core.units import G0
from shakerdesign.model.actuator import ActuatorModel, fit_actuator, fit_rational, load_actuator
from tests.conftest import shared

FREQ = np.linspace(0.1, 20.0, 400)


def _tf(num, den, freq=FREQ):
    s = 2j * np.pi * freq
    return np.polyval(num, s) / np.polyval(den, s)


# --- fit_rational on synthetic FRFs ----------------------------------------------------------


@pytest.mark.parametrize(
    ("num", "den"),
    [
        ([500.0], [1.0, 2.5, 500.0]),  # 2nd order: a 3.6 Hz mode with 5.6 % damping
        ([3.0, 20.0, 150.0], [1.0, 4.0, 60.0, 200.0]),  # 3rd order, zeros and poles in band
    ],
)
def test_fit_recovers_known_transfer_function_from_its_exact_frf(num, den):
    fit = fit_rational(FREQ, _tf(num, den), len(num) - 1, len(den) - 1)
    np.testing.assert_allclose(fit.num, num, rtol=1e-6)
    np.testing.assert_allclose(fit.den, den, rtol=1e-6)
    assert fit.stable and fit.mag_err_db_max < 1e-6 and fit.phase_err_deg_max < 1e-6


def test_noisy_frf_fit_error_is_at_the_noise_level_and_close_to_the_truth():
    num, den = [3.0, 20.0, 150.0], [1.0, 4.0, 60.0, 200.0]
    h = _tf(num, den)
    rng = np.random.default_rng(0)
    # 2 % complex relative noise: 20·log10(e)·0.02 ≈ 0.17 dB and 0.02 rad ≈ 1.15 deg rms.
    noisy = h * (1 + 0.02 * (rng.standard_normal(h.size) + 1j * rng.standard_normal(h.size)))
    fit = fit_rational(FREQ, noisy, 2, 3)
    assert 0.12 < fit.mag_err_db_rms < 0.25
    assert 0.8 < fit.phase_err_deg_rms < 1.6
    # Against the noise-free truth the fit is much better: 400 points average the noise out.
    truth = fit.errors_against(FREQ, h)
    assert truth["mag_err_db_max"] < 0.15 and truth["phase_err_deg_max"] < 1.0


def test_stability_guard_makes_an_unstable_fit_stable():
    # An FRF with right-half-plane poles: unconstrained, the fit reproduces them.
    den_unstable = [1.0, -0.4, 40.0]
    h = _tf([40.0], den_unstable)
    free = fit_rational(FREQ, h, 0, 2, stable=False)
    assert not free.stable
    guarded = fit_rational(FREQ, h, 0, 2, stable=True)
    assert guarded.stable and np.all(guarded.poles.real < 0)
    assert guarded.n_reflected_poles == 2 and guarded.notes
    # The stable fit keeps the mode's frequency (sqrt(40) rad/s); it cannot match the phase of
    # an unstable mode, so Gauss-Newton pushes its damping towards zero, never across.
    np.testing.assert_allclose(np.abs(guarded.poles), np.sqrt(40.0), rtol=0.05)


def test_discrete_filter_is_stable_and_exact_at_the_prewarp_frequency():
    num, den = [500.0], [1.0, 2.5, 500.0]
    fit = fit_rational(FREQ, _tf(num, den), 0, 2, band=(0.3, 10.0))
    from scipy import signal

    sos = fit.to_discrete(100.0, prewarp_hz=3.0)
    poles = np.concatenate([np.roots(sec[3:]) for sec in sos])
    assert np.all(np.abs(poles) < 1)
    _, hd = signal.sosfreqz(sos, worN=[3.0], fs=100.0)
    assert hd[0] == pytest.approx(fit(3.0), rel=1e-9)


def test_inverse_of_strictly_proper_fit_is_refused_and_biproper_inverse_is_exact():
    strictly = fit_rational(FREQ, _tf([500.0], [1.0, 2.5, 500.0]), 0, 2)
    with pytest.raises(ValueError, match="improper"):
        strictly.inverse()
    bi = fit_rational(FREQ, _tf([2.0, 3.0, 40.0], [1.0, 2.5, 500.0]), 2, 2)
    np.testing.assert_allclose(bi(FREQ) * bi.inverse()(FREQ), 1.0, rtol=1e-9)
    nmp = fit_rational(FREQ, _tf([2.0, -3.0, 40.0], [1.0, 2.5, 500.0]), 2, 2)
    with pytest.raises(ValueError, match="not minimum phase"):
        nmp.inverse()
    assert nmp.inverse(reflect_zeros=True).stable


# --- the tower's white-noise test ------------------------------------------------------------


@pytest.fixture(scope="module")
def tower_model():
    from shakerdesign.fe_update.testdata import read_tower5_whitenoise

    rec = read_tower5_whitenoise(shared("tower5", "whitenoise_01.dat"))
    return fit_actuator(rec.channel("command"), rec.channel("hmd"), rec.fs)


def test_tower_actuator_fit_error_over_the_band_is_at_the_frf_noise_level(tower_model):
    model, frf = tower_model
    fwd, inv = model.forward, model.inverse_measured
    # Measured (5/5, 0.3-10 Hz, 79 averages of 1024): G 0.30 dB rms / 0.84 dB max, 2.3 / 7.6 deg;
    # the direct inverse fit the same. H1's random error with coherence ~0.85 and 79 averages
    # is sqrt((1-γ²)/(2γ²n)) ≈ 3.3 % ≈ 0.29 dB, 1.9 deg: the fits are at the noise level.
    # Bounds: about 1.6x the measured values.
    for fit in (fwd, inv):
        assert fit.mag_err_db_rms < 0.5 and fit.mag_err_db_max < 1.5
        assert fit.phase_err_deg_rms < 4.0 and fit.phase_err_deg_max < 12.0
    assert fwd.stable
    assert model.frf["coherence_in_band_mean"] > 0.8


def test_tower_forward_fit_times_inverse_is_one_in_band(tower_model):
    model, _ = tower_model
    prod = model.product_in_band()
    # The compensator is the forward fit's exact inverse.
    assert prod["inverse_mag_db_max"] < 1e-9 and prod["inverse_phase_deg_max"] < 1e-9
    # The thesis-style direct fit of 1/H agrees with it (measured 0.13 dB, 0.32 deg).
    assert prod["inverse_measured_mag_db_max"] < 0.5
    assert prod["inverse_measured_phase_deg_max"] < 2.0


def _el_centro_like(model):
    from shakerdesign.loads.groundmotion import band_limit, read_record, scale_to_pga

    gm = read_record(shared("ground_motions", "elcentro_1940_ns.txt"), dt=0.01, unit="cm/s^2")
    gm = band_limit(scale_to_pga(gm, 0.05 * G0), *model.band_hz)
    n = gm.accel.size
    ramp = int(2 * gm.fs)
    env = np.ones(n)
    env[:ramp] = 0.5 - 0.5 * np.cos(np.pi * np.arange(ramp) / ramp)
    env[-ramp:] = env[:ramp][::-1]
    pad = np.zeros(int(np.ceil(model.settle_s * gm.fs)))
    return np.concatenate([pad, gm.accel * env, pad])


def test_compensated_command_through_forward_model_gives_back_the_acceleration(tower_model):
    model, _ = tower_model
    accel = _el_centro_like(model)
    volts = model.command_voltage(accel)
    back = model.predict_acceleration(volts)
    target = model.band_limited(accel)
    rel_rms = np.linalg.norm(back - target) / np.linalg.norm(target)
    assert rel_rms <= 0.01  # measured 2e-5: the record is padded by settle_s on both sides
    # The input is already band-limited (Butterworth 0.3-10 Hz); the model's raised-cosine band
    # window differs from it only in the transition bands (measured 1.1 %).
    assert np.linalg.norm(target - accel) / np.linalg.norm(accel) < 0.02
    assert np.max(np.abs(volts)) < 10.0  # the rig's ±10 V at 0.05 g


def test_actuator_json_round_trip(tower_model, tmp_path):
    model, _ = tower_model
    path = model.save_json(tmp_path / "actuator.json")
    again = load_actuator(path)
    assert isinstance(again, ActuatorModel)
    np.testing.assert_allclose(again.forward.num, model.forward.num, rtol=1e-14)
    np.testing.assert_allclose(again.inverse.den, model.inverse.den, rtol=1e-14)
    assert again.band_hz == model.band_hz and again.fs == model.fs
    x = np.sin(2 * np.pi * 2.0 * np.arange(1000) / 100.0)
    np.testing.assert_allclose(again.command_voltage(x), model.command_voltage(x), atol=1e-12)


def test_bad_actuator_json_names_file_and_key(tower_model, tmp_path):
    model, _ = tower_model
    good = model.to_dict()
    missing = dict(good)
    del missing["forward"]
    p1 = tmp_path / "missing.json"
    p1.write_text(json.dumps(missing))
    with pytest.raises(InputError, match=r"missing\.json: missing key 'forward'"):
        load_actuator(p1)
    nonfinite = json.loads(json.dumps(good))
    nonfinite["inverse"]["num"][0] = float("nan")
    p2 = tmp_path / "nan.json"
    p2.write_text(json.dumps(nonfinite))  # json writes NaN, which json also reads back
    with pytest.raises(InputError, match=r"nan\.json: inverse\.num: .*finite"):
        load_actuator(p2)
    nokey = json.loads(json.dumps(good))
    del nokey["forward"]["den"]
    p3 = tmp_path / "noden.json"
    p3.write_text(json.dumps(nokey))
    with pytest.raises(InputError, match=r"noden\.json: forward: missing key 'den'"):
        load_actuator(p3)


@pytest.mark.slow
def test_fit_actuator_cli_writes_model_and_figure(tmp_path, capsys):
    from shakerdesign.cli.actuator import register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    data = str(shared("tower5", "whitenoise_01.dat"))
    args = parser.parse_args(["fit-actuator", data, "--preset", "tower5-whitenoise",
                              "--out", str(tmp_path)])
    assert args.func(args) == 0
    assert load_actuator(tmp_path / "actuator.json").forward.order == (5, 5)
    assert (tmp_path / "actuator_fit.png").stat().st_size > 10_000
    assert "orders 5/5" in capsys.readouterr().out
    with pytest.raises(InputError, match="exists"):
        args.func(args)
    bad = parser.parse_args(["fit-actuator", data, "--preset", "tower5-whitenoise",
                             "--band", "10", "--out", str(tmp_path / "b")])
    with pytest.raises(InputError, match="--band"):
        bad.func(bad)
