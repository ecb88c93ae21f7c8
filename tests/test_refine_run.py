"""Refinement of a designed command (refine_run): the demo tower + HMD with limits far below the
unconstrained command's needs (21 m/s^2, 4.6 m of stroke)."""

import numpy as np
import pytest

from shakerdesign.jobs import demo_job, run_job
from shakerdesign.refine_run import choose_decimation, refine_run

A_MAX, S_MAX = 5.0, 0.15


@pytest.fixture(scope="module")
def runs():
    run = run_job(demo_job())
    return run, refine_run(run, {"method": "qp", "max_accel_m_s2": A_MAX, "max_stroke_m": S_MAX})


def test_refined_command_keeps_its_limits_on_the_full_model_and_ends_at_zero(runs):
    _, refined = runs
    act = refined.actuator_summary()
    # the full-rate model checks every sample; 0.05 % is the loop's acceptance, 0.1 % the spec
    assert act["device_acceleration_peak_m_s2"] <= A_MAX * 1.001
    assert act["stroke_peak_m"] <= S_MAX * 1.001
    u = refined.design.command
    assert abs(u[0]) < 1e-9 * A_MAX and u[-1] == 0.0
    assert abs(act["stroke_end_m"]) < 1e-3 * S_MAX


def test_refined_command_tracks_markedly_better_than_clipping_or_scaling(runs):
    _, refined = runs
    rf = refined.refinement
    after = rf["errors_target_after"][0]
    for name in ("clipped", "scaled"):
        alt = rf["alternatives"][name]["errors_target"][0]
        # measured: e_f 1.4e-3 vs 6.8e-3 / 6.0e-3, rel_rms 0.17 vs 0.78 / 0.97
        assert after["e_f"] < 0.5 * alt["e_f"]
        assert after["rel_rms"] < 0.5 * alt["rel_rms"]


def test_summary_records_the_refinement(runs):
    before, refined = runs
    s = refined.summary()
    assert s["refined"] is True
    rf = s["refinement"]
    assert rf["status"] == "solved" and rf["iterations"] > 0 and rf["solve_time_s"] > 0
    assert rf["limits"]["max_command"] == A_MAX and rf["limits"]["max_stroke_m"] == S_MAX
    assert rf["errors_target_before"][0]["e_f"] == pytest.approx(
        before.errors.get(5, "acceleration")["e_f"])


def test_decimation_follows_the_band_of_the_reference():
    fs = 100.0
    t = np.arange(4000) / fs
    slow = np.sin(2 * np.pi * 1.0 * t)[None, :]  # 1 Hz: fs/(2*1.25*1) = 40 -> capped at 4
    fast = np.sin(2 * np.pi * 30.0 * t)[None, :]  # 30 Hz: 100/75 -> 1
    assert choose_decimation(slow, fs) == 4
    assert choose_decimation(fast, fs) == 1
