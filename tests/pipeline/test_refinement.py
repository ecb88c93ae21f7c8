"""Specification of refining a designed run (refine_run, design/refine/limits.py).

Case: the demo tower + HMD (a seeded Kanai-Tajimi record, here 20 s at 0.05 g) whose unrefined
command needs about 20 m/s^2 and metres of stroke; refined within 5 m/s^2 and 0.15 m.
"""

import copy

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.drive.refine import band_above, choose_decimation
from shakerdesign.jobs.job import DEMO_JOB, job_from_dict
from shakerdesign.pipeline.refinement import parse_weights, refine_run
from shakerdesign.pipeline.run import design

A_MAX, S_MAX = 5.0, 0.15


def short_demo():
    raw = copy.deepcopy(DEMO_JOB)
    raw["load"]["duration_s"] = 20.0
    raw.pop("rig")  # no rig: the unconstrained design, refined by hand below
    return job_from_dict(raw, where="test")


@pytest.fixture(scope="module")
def runs():
    run = design(**short_demo())
    spec = {"method": "qp", "max_accel_m_s2": A_MAX, "max_stroke_m": S_MAX}
    return run, refine_run(run, spec)


def test_refined_command_holds_its_limits_never_over_and_ends_at_rest(runs):
    _, refined = runs
    act = refined.actuator_summary()
    # never over on the full-rate model, and the limits are used (within 0.1 %)
    assert 0.999 * A_MAX <= act["device_acceleration_peak_m_s2"] <= A_MAX
    assert 0.999 * S_MAX <= act["stroke_peak_m"] <= S_MAX
    u = refined.design.command
    assert u[0] == 0.0 and u[-1] == 0.0
    assert abs(act["stroke_end_m"]) <= 1e-3 * S_MAX
    assert abs(act["stroke_velocity_end_m_s"]) <= 1e-3 * S_MAX * refined.design.fs


@pytest.mark.slow
def test_stroke_velocity_and_rate_limits_hold_never_over(runs):
    # a stroke-velocity limit (held between knots too) and a command rate limit, both active
    run, _ = runs
    spec = {"method": "qp", "max_accel_m_s2": A_MAX, "max_stroke_m": S_MAX,
            "max_velocity_m_s": 0.3, "max_rate": 40.0}
    act = refine_run(run, spec).actuator_summary()
    assert 0.999 * 0.3 <= act["stroke_velocity_peak_m_s"] <= 0.3
    assert 0.999 * 40.0 <= act["command_rate_peak_per_s"] <= 40.0
    assert act["stroke_peak_m"] <= S_MAX and act["device_acceleration_peak_m_s2"] <= A_MAX


def test_refined_command_ramps_gently_into_and_out_of_the_record(runs):
    # under the rig's ramp envelope over the design's ramps (2 s in, 5 s out): no step
    _, refined = runs
    rf = refined.refinement
    assert rf["refined"] is True
    assert rf["peaks"]["ramp_excess"] <= 1e-6 * A_MAX


def test_refined_command_tracks_markedly_better_than_clipping_or_scaling(runs):
    _, refined = runs
    rf = refined.refinement
    after = rf["errors_target_after"][0]
    for name in ("clipped", "scaled"):
        alt = rf["alternatives"][name]["errors_target"][0]
        assert after["e_f"] < 0.5 * alt["e_f"]
        assert after["rel_rms"] < 0.5 * alt["rel_rms"]


def test_summary_records_solver_time_iterations_and_memory(runs):
    before, refined = runs
    s = refined.summary()
    rf = s["refinement"]
    assert s["refined"] is True and rf["status"] == "solved"
    assert rf["iterations"] > 0 and rf["solve_time_s"] > 0 and rf["peak_memory_mb"] > 0
    assert rf["decimate"] >= 1 and rf["knots"] > 0 and rf["band_above_knots"] <= 1e-3
    assert rf["limits"]["max_command"] == A_MAX and rf["limits"]["max_stroke_m"] == S_MAX
    assert rf["errors_target_before"][0]["e_f"] == pytest.approx(
        before.errors.get(5, "acceleration")["e_f"])


def test_a_command_that_already_fits_is_returned_at_once_and_at_rest(runs):
    # limits far above the needs: no QP, the inverse-TF command with its post-roll corrected
    run, _ = runs
    loose = refine_run(run, {"method": "qp", "max_accel_m_s2": 1e12, "max_stroke_m": 1e9})
    rf = loose.refinement
    assert rf["refined"] is False and rf["iterations"] == 0 and rf["attempts"] == []
    act = loose.actuator_summary()
    assert abs(act["stroke_end_m"]) < 1e-9 and abs(act["stroke_velocity_end_m_s"]) < 1e-9
    post = int(round(run.design.postroll_s * run.design.fs))
    assert np.array_equal(loose.design.command[:-post], run.design.command[:-post])


def test_weighted_targets_over_floors_and_quantities(runs):
    # a velocity target and another floor beside the design's 5th-floor acceleration
    run, _ = runs
    spec = {"method": "qp", "max_accel_m_s2": A_MAX, "max_stroke_m": S_MAX,
            "weights": "5:acceleration:1,velocity:5:0.5,3:acceleration:0.25"}
    refined = refine_run(run, spec)
    rf = refined.refinement
    assert rf["weights"] == {"acceleration:5": 1.0, "velocity:5": 0.5, "acceleration:3": 0.25}
    rows = {(e["quantity"], e["floor"]) for e in rf["errors_target_after"]}
    assert rows == {("acceleration", 5), ("velocity", 5), ("acceleration", 3)}
    # every floor is reported in the summary
    floors = {r["floor"] for r in refined.summary()["errors"]}
    assert floors == set(run.model.dofs)
    assert refined.actuator_summary()["stroke_peak_m"] <= S_MAX


def test_lp_method_and_weights_on_a_missing_floor_are_refused_in_one_line(runs):
    run, _ = runs
    with pytest.raises(InputError, match=r"method = 'lp'.*only 'qp'"):
        refine_run(run, {"method": "lp", "max_stroke_m": 0.1})
    with pytest.raises(InputError, match="floor 9 does not exist.*1 ... 5"):
        refine_run(run, {"method": "qp", "max_stroke_m": 0.1, "weights": "9:2"})
    with pytest.raises(InputError, match="no limit"):
        refine_run(run, {"method": "qp"})
    with pytest.raises(InputError, match="decimate = 40.*power"):
        refine_run(run, {"method": "qp", "max_stroke_m": 0.1, "decimate": 40})


def test_plain_floor_weights_weigh_the_designs_quantity():
    w = parse_weights("5:2,3:0.5", ["acceleration:5"], [1, 2, 3, 4, 5])
    assert w == {"acceleration:5": 2.0, "acceleration:3": 0.5}
    with pytest.raises(InputError, match="expected a number"):
        parse_weights("5:-1", ["acceleration:5"], [1, 2, 3, 4, 5])


def test_decimation_keeps_the_knots_above_the_band_of_the_reference():
    fs = 100.0
    t = np.arange(4000) / fs
    slow = np.sin(2 * np.pi * 1.0 * t)[None, :]  # 1 Hz: every q <= 4 sees it (12.5 Hz)
    fast = np.sin(2 * np.pi * 30.0 * t)[None, :]  # 30 Hz: only q = 1 (50 Hz) sees it
    assert choose_decimation(slow, fs) == 4
    assert choose_decimation(fast, fs) == 1
    assert band_above(fast, fs, 25.0) == pytest.approx(1.0)
    assert band_above(slow, fs, 25.0) < 1e-20


def test_a_frontier_step_reuses_the_previous_solve(runs):
    # the same plant and limits at 0.8 x the record: the truncated modal model is reused (no
    # second modal transform) and the limits hold
    from shakerdesign.core.limits import RigProfile
    from shakerdesign.drive.refine import LimitProblem, refine_to_limits

    run, refined = runs
    d = run.design
    plant = run.exciter.couple(run.model)
    lim = RigProfile(max_accel_m_s2=A_MAX, max_stroke_m=S_MAX)
    problem = LimitProblem(plant, d.fs, 0.8 * d.reference, d.targets, command_unit="m/s^2",
                           device_mass_kg=1500.0, u_init=0.8 * d.command,
                           envelope_s=d.envelope_s, full=run.exciter_plant)
    first = refined.refinement_state
    second = refine_to_limits(problem, lim, previous=first)
    assert second.refined and second.result.prepared is first.result.prepared
    assert second.peaks["stroke"] <= S_MAX and second.peaks["command"] <= A_MAX


def test_refinement_figure_is_written(runs, tmp_path):
    from shakerdesign.present.figures import plot_refinement

    _, refined = runs
    out = plot_refinement(refined, tmp_path / "refinement.png")
    assert out.exists() and out.stat().st_size > 10_000


def test_an_lms_refined_within_a_moving_mass_acceleration_limit_holds_it(small_lms_run):
    """The LMS's command is its force: the QP bounds the moving mass's absolute acceleration
    as an output (it was ignored, then the rig check refused the refined command)."""
    from shakerdesign.core.limits import RigProfile
    from shakerdesign.pipeline.policy import within_rig

    run = small_lms_run
    peak = float(np.max(np.abs(run.device["device_acceleration"])))
    force = float(np.max(np.abs(run.design.command)))
    rig = RigProfile(name="lms", max_accel_m_s2=0.5 * peak, max_force_N=2 * force)
    refined = within_rig(run, rig, on_exceed="refine")
    assert refined.policy == "refined"
    assert np.max(np.abs(refined.device["device_acceleration"])) <= 0.5 * peak
    assert all(c.passed for c in refined.limit_checks)
