"""The scenario-limited refinement: a command that stays within the rig on the buildings it may
meet, not only on the design model."""

from pathlib import Path

import numpy as np
import pytest

from tests.conftest import shared

ROOT = Path(__file__).resolve().parents[2]
STROKE, ACCEL = 0.4, 3.0


def _job(scenarios: int, margin: float | None = None):
    from shakerdesign.core.readers import read_toml
    from shakerdesign.jobs.job import job_from_dict

    shared("ground_motions", "elcentro_1940_ns.txt")
    raw = read_toml(ROOT / "cli" / "tower5-elcentro-hmd.toml")
    if scenarios:
        raw["refine"] = {"scenarios": scenarios, "freq_cov": 0.01, "damping_cov": 0.2,
                         "seed": 11}
    if margin is not None:
        raw["rig"]["margin"] = margin
    return job_from_dict(raw, base=ROOT / "cli")


def _target(run) -> float:
    return run.errors.get(5, "acceleration")["rel_rms"]


@pytest.mark.slow
def test_scenario_refined_command_stays_within_the_rig_on_fresh_buildings_and_the_test_building():
    """El Centro 0.05 g on tower5, 30 scenario buildings (COV 1 % / 20 %, seed 11): on 300
    buildings sampled with another seed and on cli/building-tower5-initial.toml the command
    stays within 0.4 m and 3 m/s^2; the target's cost against the model-only refinement
    without margin is reported (a small fraction of its rel_rms)."""
    import shakerdesign as sd
    from shakerdesign.loop.building import load_building
    from shakerdesign.pipeline.refinement import scenario_check, scenario_models

    run = sd.design(**_job(30))
    plain = sd.design(**_job(0, margin=0.0))
    fresh = scenario_models(run.model, {"freq_cov": 0.01, "damping_cov": 0.2}, 300, 12345)
    check = scenario_check(run, fresh, run.rig)["limits"]
    assert check["stroke"]["share_within_limit"] >= 0.95
    assert check["acceleration"]["share_within_limit"] >= 0.95
    report = run.refinement["scenarios"]["designed_on"]["limits"]
    assert report["stroke"]["share_within_allowed"] == 1.0
    building = load_building(ROOT / "cli" / "building-tower5-initial.toml")
    played = sd.play(run.command_signal(), building, noise=0.0)
    assert played.summary["stroke_peak_m"] <= STROKE
    assert np.max(np.abs(run.command)) <= ACCEL
    cost = _target(run) - _target(plain)
    print(f"target rel_rms {_target(run):.5f} (model-only, no margin {_target(plain):.5f}; "
          f"cost {cost:+.5f}); fresh buildings within the stroke: "
          f"{check['stroke']['share_within_limit']:.3f}, worst {check['stroke']['worst_peak']:.4f} "
          f"m; on the test building {played.summary['stroke_peak_m']:.4f} m")
    assert cost < 0.1 * _target(plain)


def test_scenario_keys_are_validated():
    from shakerdesign.core.errors import InputError
    from shakerdesign.core.readers import read_toml
    from shakerdesign.jobs.schema import parse_job

    raw = read_toml(ROOT / "cli" / "tower5-elcentro-hmd.toml")
    for bad, match in (({"scenarios": -1}, "scenarios"), ({"freq_cov": 1.5}, "freq_cov"),
                       ({"damping_cov": "a"}, "damping_cov"), ({"seed": 1.5}, "seed")):
        with pytest.raises(InputError, match=match):
            parse_job({**raw, "refine": bad}, "job")


def test_a_job_keeps_five_percent_of_every_limit_in_reserve_unless_it_says_otherwise():
    from shakerdesign.core.limits import DEFAULT_MARGIN
    from shakerdesign.core.limits import STROKE as LIM

    assert DEFAULT_MARGIN == 0.05
    rig = _job(0).rig
    assert rig.margin == 0.05 and rig.allowed(LIM) == pytest.approx(0.38)
    assert _job(0, margin=0.0).rig.margin == 0.0
