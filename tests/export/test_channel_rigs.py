"""A drive of several exciters checked channel by channel (export.channel_rigs)."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import ACCELERATION, FORCE, STROKE, RigProfile
from shakerdesign.export.channel_rigs import (
    channel_limit_checks,
    is_multi_exciter_signal,
    recorded_rigs,
)
from shakerdesign.export.signal import CommandSignal


def drive(stroke_hmd5=0.2) -> CommandSignal:
    """An LMS force channel and an HMD acceleration channel with their predicted peaks."""
    t = np.arange(300) / 100.0
    env = np.sin(np.pi * t / 3.0) ** 2
    data = np.vstack([800.0 * env * np.sin(2 * np.pi * t), 2.0 * env * np.sin(4 * np.pi * t)])
    meta = {"exciters": [{"label": "lms1", "type": "lms", "mass_kg": 200.0,
                          "command_unit": "N"},
                         {"label": "hmd5", "type": "hmd", "mass_kg": 1500.0,
                          "command_unit": "m/s^2"}],
            "predicted": {"lms1": {"stroke_peak_m": 0.05, "force_peak_N": 800.0},
                          "hmd5": {"stroke_peak_m": stroke_hmd5,
                                   "device_acceleration_peak_m_s2": 2.0}},
            "rigs": {"lms1": {"name": "lms", "max_force_N": 1000.0},
                     "hmd5": {"name": "hmd", "max_stroke_m": 0.4, "max_accel_m_s2": 3.0}}}
    return CommandSignal(data, 100.0, ["lms1", "hmd5"], ["N", "m/s^2"], metadata=meta)


def test_each_channel_is_checked_against_its_own_rig_and_predicted_peaks():
    s = drive(stroke_hmd5=0.5)
    assert is_multi_exciter_signal(s)
    results = channel_limit_checks(s, recorded_rigs(s))
    by = {r.channel: {c.limit: c for c in r.checks} for r in results}
    assert by["lms1"]["force"].passed and "stroke" not in by["lms1"]  # its rig sets no stroke
    assert by["lms1"]["force"].value == pytest.approx(np.max(np.abs(s.data[0])), rel=1e-12)
    assert not by["hmd5"]["stroke"].passed and by["hmd5"]["stroke"].value == 0.5
    assert by["hmd5"]["acceleration"].value == pytest.approx(np.max(np.abs(s.data[1])))
    assert [r.passed for r in results] == [True, False]
    assert all(c.channel == r.channel for r in results for c in r.checks)


def test_a_channel_without_a_rig_is_not_checked_and_an_unknown_one_refused():
    s = drive()
    rig = RigProfile(**{STROKE.key: 0.4, ACCELERATION.key: 3.0})
    results = channel_limit_checks(s, {"hmd5": rig})
    assert results[0].rig is None and results[0].checks == () and results[0].passed
    assert results[1].passed
    with pytest.raises(InputError, match="rig for channel 'lms9': the file has no such"):
        channel_limit_checks(s, {"lms9": RigProfile(**{FORCE.key: 1.0})})
