"""Transfer systems: the presets' defining properties, the refusals, the white-noise fit."""

import numpy as np
import pytest
import scipy.signal as ss

from shakerdesign.core.errors import InputError
from shakerdesign.hybrid.transfer import (
    EQ_2_35,
    identify_transfer,
    preset_transfer,
    transfer_from_rational,
)


def test_utm_preset_lags_60_degrees_at_5_hz_with_unit_static_gain():
    g = preset_transfer("utm-servo")
    h = g.freqresp([0.0, 5.0])
    assert abs(h[0]) == pytest.approx(1.0, rel=1e-12)
    assert np.degrees(np.angle(h[1])) == pytest.approx(-60.0, abs=1e-9)


def test_table_preset_is_the_reciprocal_of_eq_2_35():
    g = preset_transfer("table-eq-2.35")
    f = np.array([0.3, 1.0, 4.0, 9.0])
    s = 2j * np.pi * f
    itrf = np.polyval(EQ_2_35[0], s) / np.polyval(EQ_2_35[1], s)
    np.testing.assert_allclose(g.freqresp(f) * itrf, 1.0, rtol=1e-9)


def test_improper_and_unstable_transfer_functions_are_refused():
    with pytest.raises(InputError, match="improper"):
        transfer_from_rational([1.0, 0.0, 1.0], [1.0, 1.0], "displacement")
    with pytest.raises(InputError, match="unstable"):
        transfer_from_rational([1.0], [1.0, -1.0, 4.0], "displacement")


def test_white_noise_fit_recovers_a_second_order_actuator():
    fs, wn, zeta = 500.0, 2 * np.pi * 8.0, 0.6
    num, den = [wn**2], [1.0, 2 * zeta * wn, wn**2]
    u = np.random.default_rng(3).standard_normal(120000)
    y = ss.lfilter(*ss.bilinear(num, den, fs), u)
    g = identify_transfer(u, y, fs, "displacement", order=(0, 2), band_hz=(0.2, 20.0))
    f = np.linspace(0.5, 15.0, 30)
    true = wn**2 / ((2j * np.pi * f) ** 2 + 2 * zeta * wn * 2j * np.pi * f + wn**2)
    # Tustin's frequency warping at 15 Hz of 500 Hz is 0.3 %: 2 % covers it and the estimate
    np.testing.assert_allclose(g.freqresp(f), true, rtol=0.02)
