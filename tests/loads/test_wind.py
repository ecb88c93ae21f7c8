"""Synthetic across-wind loads: reproducibility, target statistics, calibration, file I/O."""

import json

import numpy as np
import pytest
import scipy.io
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.loads.wind import (
    AcrossWindParameters,
    WindLoad,
    acceleration_response,
    across_wind_psd,
    calibrate_wind,
    check_wind_fits,
    cross_spectral_matrix,
    mean_wind_speed,
    synthetic_across_wind,
    vertical_coherence,
)
from shakerdesign.loads.wind_record import read_wind
from shakerdesign.model.building import modal_damping, shear_building
from tests.conftest import shared

PARAMS = AcrossWindParameters()


@pytest.fixture(scope="module")
def benchmark_load():
    return synthetic_across_wind(900.0, 10.0, seed=7)


@pytest.fixture(scope="module")
def long_pair():
    """Two floors, 4 h at 2 Hz: enough averages for ±15 % PSD bands."""
    return synthetic_across_wind(14400.0, 2.0, seed=11, floors=[60, 70], f_max=0.9)


def small_building(n=5):
    model = shear_building([2e6] * n, [3e8] * n)  # modes 0.55–3.7 Hz
    return model.with_damping(modal_damping(model, 0.02))


def test_record_has_the_requested_shape_floors_and_sampling(benchmark_load):
    assert benchmark_load.forces.shape == (76, 9000)
    assert benchmark_load.floors == list(range(1, 77))
    assert benchmark_load.fs == 10.0 and benchmark_load.duration == 900.0


def test_same_seed_gives_identical_forces_and_other_seeds_differ(benchmark_load):
    again = synthetic_across_wind(900.0, 10.0, seed=7)
    np.testing.assert_array_equal(again.forces, benchmark_load.forces)
    other = synthetic_across_wind(900.0, 10.0, seed=8)
    assert np.corrcoef(other.forces[74], benchmark_load.forces[74])[0, 1] < 0.2


def test_forces_have_zero_mean(benchmark_load):
    # No f = 0 term and whole periods of every harmonic: zero to rounding.
    rms = np.sqrt(np.mean(benchmark_load.forces**2, axis=1))
    assert np.all(np.abs(benchmark_load.forces.mean(axis=1)) < 1e-12 * rms.max())


def test_metadata_records_spectrum_parameters_and_seed(benchmark_load):
    meta = benchmark_load.metadata
    assert "Vickery" in meta["spectrum"] and "exp" in meta["formula"]
    assert meta["seed"] == 7 and meta["fs_hz"] == 10.0 and meta["duration_s"] == 900.0
    assert meta["parameters"]["roof_speed"] == 47.25 and meta["parameters"]["alpha"] == 0.365
    json.dumps(benchmark_load.to_dict())


def test_single_floor_variance_is_exactly_the_discrete_spectral_sum():
    # One variate: every harmonic's amplitude is deterministic, only the phases are random.
    load = synthetic_across_wind(600.0, 5.0, seed=1, floors=[76])
    df = 1 / 600.0
    freq = np.arange(1, int(2.0 / df) + 1) * df
    expected = np.sum(across_wind_psd(freq, [76])[0]) * df
    np.testing.assert_allclose(np.var(load.forces[0]), expected, rtol=1e-10)


def test_ensemble_variance_equals_the_target_spectral_integral():
    # E|sum_m H_jm exp(i phi_m)|^2 = sum_m H_jm^2 = G_jj, so every floor's variance has the
    # target mean. One 900 s record holds only ~50 independent lines in the shedding band
    # (~14 % scatter); 20 seeds bring it to ~3 %, hence the 10 % bound (3 sigma).
    floors = [1, 38, 76]
    df = 1 / 900.0
    freq = np.arange(1, 1801) * df
    target = across_wind_psd(freq, floors).sum(axis=1) * df
    var = np.mean([np.var(synthetic_across_wind(900.0, 10.0, seed=s, floors=floors).forces,
                         axis=1) for s in range(20)], axis=0)
    np.testing.assert_allclose(var / target, 1.0, atol=0.10)


def test_full_record_floor_variances_scatter_around_the_target(benchmark_load):
    df = 1 / 900.0
    freq = np.arange(1, 1801) * df
    target = across_wind_psd(freq, range(1, 77)).sum(axis=1) * df
    ratio = np.var(benchmark_load.forces, axis=1) / target
    # One realisation, floors strongly correlated: the ~14 % scatter of one record (see above).
    assert abs(ratio.mean() - 1) < 0.3 and np.all(np.abs(ratio - 1) < 0.5)


def test_welch_psd_matches_target_within_15_percent_in_bands(long_pair):
    f, p = signal.welch(long_pair.forces, fs=long_pair.fs, nperseg=2048)
    target = across_wind_psd(f, [60, 70])
    for lo, hi in ((0.03, 0.06), (0.06, 0.09), (0.09, 0.12), (0.12, 0.16), (0.16, 0.25)):
        band = (f >= lo) & (f < hi)
        ratio = p[:, band].mean(axis=1) / target[:, band].mean(axis=1)
        np.testing.assert_allclose(ratio, 1.0, atol=0.15, err_msg=f"band {lo}-{hi} Hz")


def test_coherence_between_two_floors_matches_the_davenport_model(long_pair):
    f, msc = signal.coherence(*long_pair.forces, fs=long_pair.fs, nperseg=1024)
    model = vertical_coherence(f, [60, 70])[:, 0, 1] ** 2
    for lo, hi in ((0.02, 0.05), (0.05, 0.09), (0.09, 0.14)):
        band = (f >= lo) & (f < hi)
        # ~55 segments: the magnitude-squared coherence is biased up by ~(1-γ²)²/55 < 0.02.
        assert abs(msc[band].mean() - model[band].mean()) < 0.06, (lo, hi)


def test_cross_spectral_matrix_is_symmetric_with_psd_on_its_diagonal():
    f = np.array([0.05, 0.16])
    G = cross_spectral_matrix(f, [1, 40, 76])
    np.testing.assert_allclose(G, np.transpose(G, (0, 2, 1)))
    np.testing.assert_allclose(np.diagonal(G, axis1=1, axis2=2), across_wind_psd(f, [1, 40, 76]).T)


def test_mean_wind_profile_is_the_power_law():
    np.testing.assert_allclose(mean_wind_speed(306.1, PARAMS), 47.25)
    np.testing.assert_allclose(mean_wind_speed(153.05, PARAMS), 47.25 * 0.5**0.365)


def test_lift_spectrum_integrates_to_the_rms_lift_force():
    f = np.linspace(1e-4, 2.0, 200001)
    psd = across_wind_psd(f, [50])[0]
    z, h = 50 * 306.1 / 76, 306.1 / 76
    sigma = 0.5 * 1.22 * mean_wind_speed(z, PARAMS) ** 2 * 42.0 * h * 0.10
    np.testing.assert_allclose(np.trapezoid(psd, f), sigma**2, rtol=1e-3)


# ------------------------------------------------------------------------------- calibration

def test_calibration_hits_the_target_rms_acceleration():
    model = small_building()
    load = synthetic_across_wind(300.0, 10.0, seed=2, params=AcrossWindParameters(
        height=20.0, width=10.0, n_floors=5, roof_speed=30.0))
    cal = calibrate_wind(load, model, floor=4, target_rms_acc=0.1)
    acc = acceleration_response(cal, model, [4])[0]
    np.testing.assert_allclose(np.sqrt(np.mean(acc**2)), 0.1, rtol=1e-6)
    info = cal.metadata["calibration"]
    assert info["floor"] == 4 and info["target_m_s2"] == 0.1
    np.testing.assert_allclose(cal.forces, load.forces * info["scale"])
    assert load.metadata["calibration"] is None  # the input is left alone


@pytest.mark.slow
def test_benchmark_calibration_gives_ten_cm_per_s2_at_floor_75(benchmark_load):
    from shakerdesign.benchmark76 import load_benchmark76

    model = load_benchmark76(shared("benchmark76", "76dof_MKC_matrix.mat"))
    cal = calibrate_wind(benchmark_load, model)
    acc = acceleration_response(cal, model, [75])[0]
    np.testing.assert_allclose(np.sqrt(np.mean(acc**2)), 0.10, rtol=1e-6)


def test_acceleration_response_agrees_with_the_periodic_frequency_domain_solution():
    # The record is periodic: after a few decay times the lsim response equals the steady state
    # X = H F. lsim holds forces linear between samples, the FFT band-limits them; their
    # difference falls as 1/fs^2 (2e-3 at 20 Hz, 1e-4 at 100 Hz for this 0.55–3.7 Hz building).
    model = small_building()
    params = AcrossWindParameters(height=20.0, width=10.0, n_floors=5, roof_speed=30.0)
    one = synthetic_across_wind(100.0, 20.0, seed=4, params=params)
    n = one.n_samples
    periods = WindLoad(np.tile(one.forces, 4), one.fs, one.floors)
    acc = acceleration_response(periods, model, [5])[0][-n:]
    omega = 2 * np.pi * np.fft.rfftfreq(n, 1 / one.fs)
    F = np.fft.rfft(one.forces, axis=1)
    row = model.index(5)
    acc_f = np.empty(omega.size, dtype=complex)
    for k, w in enumerate(omega):
        H = np.linalg.inv(model.K + 1j * w * model.C - w**2 * model.M)
        acc_f[k] = -(w**2) * (H[row] @ F[:, k])
    ref = np.fft.irfft(acc_f, n=n)
    np.testing.assert_allclose(np.sqrt(np.mean(acc**2)), np.sqrt(np.mean(ref**2)), rtol=5e-3)
    assert np.max(np.abs(acc - ref)) < 0.02 * np.max(np.abs(ref))


# ----------------------------------------------------------------------------- files

def _small_load():
    rng = np.random.default_rng(0)
    return WindLoad(rng.normal(size=(3, 50)) * 1e3, 10.0, [1, 2, 3], {"seed": 0})


def test_npz_and_h5_round_trip_keep_forces_sampling_floors_and_metadata(tmp_path):
    load = _small_load()
    for name in ("w.npz", "w.h5"):
        back = read_wind(load.save(tmp_path / name))
        np.testing.assert_array_equal(back.forces, load.forces)
        assert back.fs == 10.0 and back.floors == [1, 2, 3]
        assert back.metadata["seed"] == 0 and back.metadata["file"] == str(tmp_path / name)


def test_csv_round_trip_with_time_column_and_floor_headers(tmp_path):
    load = _small_load()
    path = tmp_path / "w.csv"
    header = "time," + ",".join(f"floor_{f}" for f in load.floors)
    data = np.column_stack([load.time, load.forces.T / 1e3])
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.10g")
    back = read_wind(path, unit="kN")
    np.testing.assert_allclose(back.forces, load.forces, rtol=1e-9)
    assert back.fs == pytest.approx(10.0) and back.floors == [1, 2, 3]


def test_mat_file_with_samples_by_floors_and_dt_is_transposed(tmp_path):
    load = _small_load()
    path = tmp_path / "w.mat"
    scipy.io.savemat(path, {"F": load.forces.T, "dt": 0.1})
    back = read_wind(path)
    np.testing.assert_allclose(back.forces, load.forces)
    assert back.fs == pytest.approx(10.0) and back.floors == [1, 2, 3]


def test_floors_and_fs_arguments_fill_in_what_the_file_lacks(tmp_path):
    path = tmp_path / "w.mat"
    scipy.io.savemat(path, {"forces": np.ones((2, 20))})
    back = read_wind(path, floors=[75, 76], fs=4.0)
    assert back.floors == [75, 76] and back.fs == 4.0


def test_non_uniform_time_column_is_an_input_error(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,1,2\n0,1,2\n0.1,1,2\n0.25,1,2\n0.3,1,2\n")
    with pytest.raises(InputError, match=r"bad\.csv: non-uniform sampling: time step 2"):
        read_wind(path)


def test_record_without_sampling_is_an_input_error(tmp_path):
    path = tmp_path / "nofs.mat"
    scipy.io.savemat(path, {"forces": np.ones((2, 20))})
    with pytest.raises(InputError, match=r"nofs\.mat: no sampling information"):
        read_wind(path)


def test_mat_without_forces_variable_is_an_input_error(tmp_path):
    path = tmp_path / "nof.mat"
    scipy.io.savemat(path, {"wind": np.ones((2, 20)), "fs": 10.0})
    with pytest.raises(InputError, match=r"nof\.mat: no variable 'forces' or 'F'; found wind"):
        read_wind(path)


def test_csv_with_an_unknown_column_header_names_its_column_not_its_text(tmp_path):
    path = tmp_path / "hdr.csv"
    path.write_text("time,floor_1,pressure\n0,1,2\n0.1,1,2\n")
    with pytest.raises(InputError, match=r"hdr\.csv: the header of column 3 is neither") as info:
        read_wind(path)
    assert "pressure" not in str(info.value)


def test_missing_file_and_unknown_type_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_wind(tmp_path / "none.csv")
    (tmp_path / "w.xyz").write_text("1")
    with pytest.raises(InputError, match="unknown wind file type"):
        read_wind(tmp_path / "w.xyz")


def test_wind_with_wrong_number_of_floors_does_not_fit_the_model(tmp_path):
    path = tmp_path / "three.npz"
    _small_load().save(path)
    with pytest.raises(InputError, match=r"three\.npz: 3 force channels but the model has 5 DOFs"):
        check_wind_fits(read_wind(path), small_building())


def test_wind_with_other_floor_labels_does_not_fit(tmp_path):
    load = WindLoad(np.ones((5, 10)), 10.0, [1, 2, 3, 4, 9])
    with pytest.raises(InputError, match=r"missing \[5\], not in the model \[9\]"):
        check_wind_fits(load, small_building())


def test_wind_with_nan_does_not_fit():
    forces = np.ones((5, 10))
    forces[2, 6] = np.nan
    with pytest.raises(InputError, match="floor 3 sample 6 is nan"):
        check_wind_fits(WindLoad(forces, 10.0, [1, 2, 3, 4, 5]), small_building())


def test_generator_runs_76_floors_900_s_at_10_hz_in_well_under_a_few_seconds():
    import time

    start = time.perf_counter()
    synthetic_across_wind(900.0, 10.0, seed=3)
    assert time.perf_counter() - start < 3.0
