"""Compensation: the thesis's ITRF (Eq. 4.8) against the tool's feedforward on the UTM."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.hybrid.compensation import (
    compensated_response,
    feedforward_compensator,
    foh_discretise,
    itrf_compensator,
)
from shakerdesign.hybrid.transfer import EQ_4_8, preset_transfer, transfer_from_rational

F = np.linspace(0.01, 10.0, 500)


def test_eq_4_8_leads_about_20_degrees_at_5_hz():
    s = 2j * np.pi * 5.0
    lead = np.degrees(np.angle(np.polyval(EQ_4_8[0], s) / np.polyval(EQ_4_8[1], s)))
    assert lead == pytest.approx(18.8, abs=0.1)  # §4.2.2: "only by 20°"


def test_itrf_leaves_about_40_degrees_at_5_hz_on_the_utm():
    g = preset_transfer("utm-servo")
    c = itrf_compensator(g, preset="eq-4.8")
    s = 2j * np.pi * 5.0
    analog = g.freqresp([5.0])[0] * np.polyval(c.num, s) / np.polyval(c.den, s)
    assert np.degrees(np.angle(analog)) == pytest.approx(-41.2, abs=0.2)
    # and the sampled loop adds 1.5 samples of delay: 2.7 deg more at 1000 Hz
    h = compensated_response(c, g, 1000.0, [5.0])[0]
    assert np.degrees(np.angle(h)) == pytest.approx(-43.9, abs=0.3)


def test_feedforward_phase_error_within_5_degrees_over_0_10_hz_at_1000_hz():
    g = preset_transfer("utm-servo")
    c = feedforward_compensator(g, 1000.0, n_derivatives=3, band_hz=(0.0, 10.0))
    h = compensated_response(c, g, 1000.0, F)
    assert np.max(np.abs(np.degrees(np.angle(h)))) <= 5.0
    assert np.max(np.abs(np.abs(h) - 1)) < 0.06


def test_feedforward_at_100_hz_cannot_reach_5_degrees_at_10_hz():
    """One computation sample and the hold are 54 deg at 10 Hz at 100 Hz: a quadratic in jw
    (displacement, velocity, acceleration) leaves more than 5 deg there."""
    g = preset_transfer("utm-servo")
    c = feedforward_compensator(g, 100.0, n_derivatives=3, band_hz=(0.0, 10.0))
    h = compensated_response(c, g, 100.0, F)
    assert np.max(np.abs(np.degrees(np.angle(h)))) > 5.0


def test_a_non_minimum_phase_transfer_system_gets_no_itrf():
    g = transfer_from_rational([-1.0 / 30.0, 1.0], [1 / 900.0, 2 * 0.7 / 30.0, 1.0],
                               "displacement")
    with pytest.raises(InputError, match="unstable|non-minimum-phase"):
        itrf_compensator(g, band_hz=(0.1, 10.0), order=(2, 2))


def test_triangle_hold_is_exact_for_a_ramp():
    A, B = np.array([[-2.0]]), np.array([[1.0]])
    T = 0.1
    Ad, Bd, Cd, Dd, _ = foh_discretise(A, B, np.eye(1), np.zeros((1, 1)), T)
    xi, ys = 0.0, []
    for k in range(20):
        u = k * T
        ys.append(float(Cd[0, 0] * xi + Dd[0, 0] * u))
        xi = float(Ad[0, 0] * xi + Bd[0, 0] * u)
    t = np.arange(20) * T
    exact = t / 2 - 0.25 + 0.25 * np.exp(-2 * t)  # x' = -2x + t, x(0) = 0
    np.testing.assert_allclose(ys, exact, atol=1e-12)
