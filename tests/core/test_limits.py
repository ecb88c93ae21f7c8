"""The rig's limits as one frozen object: read from a table, validated, read by every layer."""

import dataclasses

import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import (
    ACCELERATION,
    EXCITER_LIMITS,
    FORCE,
    STROKE,
    RigLimitError,
    RigProfile,
    limits_from_table,
    rig_from_dict,
)


def test_the_profile_is_frozen_and_a_copy_with_other_limits_is_validated_again():
    rig = RigProfile(max_stroke_m=0.4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rig.max_stroke_m = 0.5  # type: ignore[misc]
    with pytest.raises(InputError, match="limit max_stroke_m = -1"):
        dataclasses.replace(rig, max_stroke_m=-1.0)


def test_each_exciter_limit_names_its_field_unit_and_predicted_output():
    assert [lim.key for lim in EXCITER_LIMITS] == [f.name for f in dataclasses.fields(RigProfile)
                                                   if f.name in {lim.key for lim in
                                                                 EXCITER_LIMITS}]
    assert (STROKE.output, STROKE.unit) == ("stroke", "m")
    assert (ACCELERATION.output, ACCELERATION.unit) == ("device_acceleration", "m/s^2")
    rig = RigProfile(max_force_N=4500.0, max_accel_m_s2=3.0)
    assert rig.exciter_limits() == [FORCE, ACCELERATION]


def test_the_margin_keeps_a_fraction_of_every_exciter_limit_in_reserve():
    rig = RigProfile(max_stroke_m=0.4, max_accel_m_s2=3.0, margin=0.1)
    assert rig.allowed(STROKE) == pytest.approx(0.36, rel=1e-15)
    assert rig.command_limit("m/s^2", 1500.0) == pytest.approx(2.7, rel=1e-15)
    assert RigProfile(max_stroke_m=0.4).allowed(STROKE) == 0.4  # default: the limit itself
    with pytest.raises(InputError, match="margin"):
        RigProfile(margin=1.0)
    assert "margin" not in RigProfile(max_stroke_m=0.4).to_dict()  # records unchanged


def test_a_refine_table_gives_its_limits_and_keeps_the_rest_and_the_rig_overrides_it():
    limits, rest = limits_from_table({"method": "qp", "max_rate_N_s": 50.0, "max_stroke_m": 0.2,
                                      "decimate": 2})
    assert (limits.max_rate, limits.max_stroke_m) == (50.0, 0.2)
    assert rest == {"method": "qp", "decimate": 2}
    merged = limits.over(RigProfile(max_stroke_m=0.4, ramp_in_s=1.0))
    assert (merged.max_stroke_m, merged.max_rate, merged.ramp_in_s) == (0.4, 50.0, 1.0)


def test_one_error_type_for_writers_and_the_rig_policy():
    by_writer = RigLimitError([], path="c.csv")
    by_policy = RigLimitError([], "the designed command breaks the rig", fit_scale=0.5)
    assert str(by_writer) == "not writing c.csv: limit violated" and by_writer.fit_scale is None
    assert by_policy.fit_scale == 0.5 and by_policy.path is None
    assert isinstance(by_policy, InputError)


def test_an_unknown_rig_key_is_refused_with_the_keys_expected():
    with pytest.raises(InputError, match="unknown rig key 'max_strok_m'"):
        rig_from_dict({"max_strok_m": 0.4}, "rig.toml")


def test_a_jobs_rig_margin_reaches_its_profile():
    import copy

    from shakerdesign.jobs.job import DEMO_JOB, job_from_dict

    d = copy.deepcopy(DEMO_JOB)
    d["rig"] = {**d.get("rig", {}), "max_stroke_m": 0.4, "margin": 0.25}
    rig = job_from_dict(d).rig
    assert rig.margin == 0.25 and rig.allowed(STROKE) == pytest.approx(0.3, rel=1e-15)
    d["rig"]["margin"] = 1.5
    with pytest.raises(InputError, match="margin"):
        job_from_dict(d)
