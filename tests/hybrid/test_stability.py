"""Stability: the delay and gain margins are where the spectral radius crosses 1."""

import numpy as np
import pytest

from shakerdesign.hybrid.stability import spectral_radius
from tests.hybrid.hybrid_cases import table_design, utm_design


@pytest.fixture(scope="module")
def table_ff():
    return table_design(1000.0, "feedforward")


@pytest.mark.slow
def test_delay_margin_is_the_crossing(table_ff):
    d = table_ff
    st = d.stability
    assert st.stable and st.delay_margin_s == pytest.approx(1.347e-3, rel=0.01)
    base = d.loop_delay_s
    assert spectral_radius(d.controller, d.rig_linearised, base + 0.99 * st.delay_margin_s) < 1
    assert spectral_radius(d.controller, d.rig_linearised, base + 1.01 * st.delay_margin_s) > 1


@pytest.mark.slow
def test_gain_margin_is_the_crossing():
    d = utm_design(1000.0)
    gm = d.stability.gain_margin
    assert gm is not None and gm > 2  # 39 dB: the feedback is a quarter of the critical gain
    assert spectral_radius(d.controller, d.rig_linearised, d.loop_delay_s, 0.99 * gm) < 1
    assert spectral_radius(d.controller, d.rig_linearised, d.loop_delay_s, 1.01 * gm) > 1


def test_growth_rate_is_fs_log_of_the_spectral_radius():
    st = table_design(1000.0).stability
    assert not st.stable
    assert st.growth_rate == pytest.approx(1000.0 * np.log(st.spectral_radius), rel=1e-12)
    assert st.dominant_pole_hz == pytest.approx(4.19, abs=0.01)
