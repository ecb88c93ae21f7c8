"""Verification metrics: e_t (Eq. 3.8), e_f (Eq. 3.9), Eq. 3.23 as printed, relative RMS."""

import json

import numpy as np
import pytest

from shakerdesign.verify.metrics import FloorErrors, error_metrics, error_metrics_each, peak_rms

N = 1000
K0 = 10  # an integer number of periods, so the sine's DFT is one bin (N/2 in magnitude)
N_IDX = np.arange(N)
SINE = np.sin(2 * np.pi * K0 * N_IDX / N)
COSINE = np.cos(2 * np.pi * K0 * N_IDX / N)


def random_response():
    return np.random.default_rng(0).standard_normal((3, N))


def test_identical_signals_have_zero_errors():
    z = random_response()
    m = error_metrics(z, z)
    for key in ("e_t", "e_f", "nrms_eq323", "rel_rms"):
        np.testing.assert_array_equal(m[key], 0.0, err_msg=key)


def test_doubled_response_has_known_errors():
    zf = random_response()
    m = error_metrics(2 * zf, zf)
    # rms(2zf − zf)/rms(zf) = 1; (Σ|zf| − 2Σ|zf|)/Σ|zf| = −1; e_t = mean|zf|/max|zf|.
    np.testing.assert_allclose(m["rel_rms"], 1.0, rtol=1e-15)
    np.testing.assert_allclose(m["nrms_eq323"], -1.0, rtol=1e-15)
    np.testing.assert_allclose(m["e_t"], np.mean(np.abs(zf), -1) / np.max(np.abs(zf), -1),
                               rtol=1e-15)
    Zf = np.abs(np.fft.rfft(zf, axis=-1)[:, 1:])
    np.testing.assert_allclose(m["e_f"], Zf.mean(-1) / Zf.max(-1), rtol=1e-12)


def test_sine_against_nothing_has_the_dft_values():
    m = error_metrics(np.zeros(N), SINE)
    # Bins 1 … N/2: one of magnitude N/2, the rest 0 → mean N/2 / (N/2 bins) over max N/2.
    np.testing.assert_allclose(m["e_f"], 2 / N, rtol=1e-12)
    assert m["rel_rms"] == pytest.approx(1.0, abs=1e-15)
    assert m["nrms_eq323"] == pytest.approx(1.0, abs=1e-15)
    # e_t = mean|sin|/1: the sampled mean, which tends to 2/π as the sampling gets finer
    # (100 samples a period here: within 1e-3 of it).
    assert m["e_t"] == pytest.approx(np.mean(np.abs(SINE)) / np.max(np.abs(SINE)), rel=1e-15)
    assert m["e_t"] == pytest.approx(2 / np.pi, rel=1e-3)


def test_quarter_period_shift_scores_zero_on_eq_3_23_but_not_on_rms():
    # The SPEC's warning about Eq. 3.23: equal sums of |y| although the waveforms differ.
    m = error_metrics(COSINE, SINE)
    assert abs(m["nrms_eq323"]) < 1e-12
    np.testing.assert_allclose(m["rel_rms"], np.sqrt(2), rtol=1e-12)
    # |N/2 − (−j N/2)| = √2 N/2 in one bin of N/2, over max N/2
    np.testing.assert_allclose(m["e_f"], 2 * np.sqrt(2) / N, rtol=1e-12)


def test_floor_errors_name_each_row_and_serialise():
    zf = np.vstack([SINE, 2 * SINE])
    errors = FloorErrors.compare(["acceleration:5", "displacement:5"], zf, zf)
    row = errors.get(5, "displacement")
    assert row == {"floor": 5, "quantity": "displacement", "e_t": 0.0, "e_f": 0.0,
                   "nrms_eq323": 0.0, "rel_rms": 0.0}
    json.dumps(errors.to_list())
    with pytest.raises(KeyError):
        errors.get(4, "acceleration")
    # A silent floor (zero reference) gives None, not NaN, so summary.json stays valid JSON.
    silent = FloorErrors.compare(["acceleration:1"], np.zeros((1, N)), np.zeros((1, N)))
    assert silent.get(1, "acceleration")["e_t"] is None


def test_peak_and_rms():
    assert peak_rms(-3 * SINE) == pytest.approx((3.0, 3 / np.sqrt(2)), rel=1e-12)


def test_errors_against_several_references_equal_the_errors_against_each():
    za, zf = random_response(), 2 * random_response()[::-1]
    both = error_metrics_each(za, [zf, 0.5 * za])
    for m, ref in zip(both, (error_metrics(za, zf), error_metrics(za, 0.5 * za)), strict=True):
        for key in ref:
            # one shared DFT of za: the same numbers up to the rounding of Za − Zf
            np.testing.assert_allclose(m[key], ref[key], rtol=1e-13, err_msg=key)
    # za against half of itself: rel_rms = 1 and Eq. 3.23 = (½ − 1)/½ = −1 exactly
    np.testing.assert_allclose(both[1]["rel_rms"], 1.0, rtol=1e-14)
    np.testing.assert_allclose(both[1]["nrms_eq323"], -1.0, rtol=1e-14)
    names = ["acceleration:1", "acceleration:2", "displacement:2"]
    rows = FloorErrors.compare_each(names, za, [zf, 0.5 * za])
    assert rows[0].to_list() == FloorErrors.compare(names, za, zf).to_list()
