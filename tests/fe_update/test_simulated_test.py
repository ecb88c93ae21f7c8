"""Identification on simulated white-noise tests of the built-in tower (known answers).

The HMD on the 5th floor of ``tower5_model()`` driven by white noise, recorded like
``whitenoise_01`` (409.6 s at 100 Hz, HMD and five floor accelerations) with 5 % sensor noise.
The suite runs a few seeds; the notebook ``tower5_update.ipynb`` runs all 20.
"""

import numpy as np
import pytest

from shakerdesign.fe_update.simulated_test import (
    identify_simulated_test,
    known_modes,
    simulate_whitenoise_test,
)
from shakerdesign.model.tower5 import tower5_model


@pytest.fixture(scope="module")
def model():
    return tower5_model()


def test_known_modes_are_the_thesis_updated_frequencies(model):
    truth = known_modes(model)
    # Eqs. 3.26-3.28 with the K[0,1] sign fixed: 0.525, 1.758, 2.950, 3.670, 5.380 Hz.
    np.testing.assert_allclose(truth.natural_freq_hz, [0.525, 1.758, 2.95, 3.67, 5.38],
                               atol=5e-4)
    assert np.all((truth.damping_ratio > 0) & (truth.damping_ratio < 0.05))


def test_simulated_record_has_the_layout_of_whitenoise_01(model):
    rec = simulate_whitenoise_test(model, seed=1, dead=["2:acceleration"])
    assert rec.fs == 100.0 and rec.n_samples == 40960
    assert rec.channels == ["hmd", *(f"{f}:acceleration" for f in range(1, 6))]
    assert np.std(rec.channel("2:acceleration")) < 1e-5 < np.std(rec.channel("1:acceleration"))
    # the floorN spelling of records and scripts written before reads the same channel
    np.testing.assert_array_equal(rec.channel("floor2"), rec.channel("2:acceleration"))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clean_simulated_test_gives_all_five_modes_within_1_and_30_percent(model, seed):
    res = identify_simulated_test(model, seed)
    assert res.found_all and res.n_spurious == 0
    assert np.max(np.abs(res.freq_rel_error)) < 0.01
    assert np.max(np.abs(res.damping_rel_error)) < 0.30
    assert res.reported_dead == []


def test_a_dead_channel_is_reported_by_name_and_the_modes_still_found(model):
    res = identify_simulated_test(model, 3, dead=["floor3"])  # the older spelling, read as
    assert res.reported_dead == ["3:acceleration"]
    assert res.found_all and res.n_spurious == 0
    assert np.max(np.abs(res.freq_rel_error)) < 0.01


def test_a_noisy_channel_is_reported_by_name(model):
    res = identify_simulated_test(model, 4, noisy={"1:acceleration": 2.0})
    assert "1:acceleration" in res.reported_noisy and res.reported_dead == []
    assert res.found_all and res.n_spurious == 0
    assert np.max(np.abs(res.freq_rel_error)) < 0.01
