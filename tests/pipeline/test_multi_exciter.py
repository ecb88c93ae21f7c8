"""Each exciter of a multi-exciter drive against its own rig (pipeline.multi_exciter)."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import RigLimitError, RigProfile
from shakerdesign.drive.filters import BandLimit
from shakerdesign.drive.mimo import MimoOptions, design_mimo
from shakerdesign.export.formats import read_command, write_command
from shakerdesign.loads.groundmotion import kanai_tajimi, scale_to_pga
from shakerdesign.model.building import rayleigh_damping, shear_building
from shakerdesign.model.exciters import HMD, LMS
from shakerdesign.pipeline.multi_exciter import (
    command_signal,
    exciter_rig_checks,
    refuse_past_rigs,
)
from shakerdesign.verify.multi_player import played_responses

OPTIONS = MimoOptions(band_limit=BandLimit.from_hz(0.5, 30.0), envelope_s=(0.5, 1.0))
TARGETS = ["1:acceleration", "3:acceleration"]


@pytest.fixture(scope="module")
def model():
    m = shear_building([2.0e4, 1.5e4, 1.0e4], [4.0e7, 3.0e7, 1.5e7])
    return m.with_damping(rayleigh_damping(m, 0.02))


@pytest.fixture(scope="module")
def run(model):
    exciters = [LMS(200.0, 1), HMD(100.0, 3)]
    quake = kanai_tajimi(4.0, 100.0, pga=1.0, seed=5)
    design = design_mimo(model, exciters, quake, TARGETS, OPTIONS)
    play = played_responses(model, exciters, design.commands, design.fs, list(design.outputs))
    return exciters, quake, design, play


def test_each_exciter_is_checked_against_its_own_rig(run):
    """The HMD's rig bounds its stroke and moving-mass acceleration, the LMS's its force; the
    peaks checked are the played ones."""
    _, _, design, play = run
    peaks = play.peaks()
    wide = [RigProfile(max_force_N=10 * peaks["lms1"]["force_peak_N"]),
            RigProfile(max_stroke_m=10 * peaks["hmd3"]["stroke_peak_m"], max_accel_m_s2=1e9)]
    checks = refuse_past_rigs(design, play, wide)
    assert [(c.channel, c.limit) for c in checks] == [("lms1", "force"), ("hmd3", "stroke"),
                                                      ("hmd3", "acceleration")]
    assert checks[1].value == pytest.approx(peaks["hmd3"]["stroke_peak_m"], rel=1e-12)


def test_a_drive_past_any_exciter_rig_is_refused_with_the_numbers_and_the_scale_that_fits(
        model, run):
    """Past the HMD's stroke: RigLimitError names hmd3, its stroke and the excess; the record
    scaled by ``fit_scale`` (the drive is linear in it) fits every rig to round-off."""
    exciters, quake, design, play = run
    stroke = play.peaks()["hmd3"]["stroke_peak_m"]
    rigs = [None, RigProfile(max_stroke_m=0.25 * stroke, margin=0.05)]
    with pytest.raises(RigLimitError, match=r"hmd3 stroke .* exceeds the rig's stroke limit") \
            as err:
        refuse_past_rigs(design, play, rigs)
    assert "[refine] method = \"qp\"" in str(err.value)
    assert err.value.fit_scale == pytest.approx(0.25 * 0.95, rel=1e-12)
    scaled = scale_to_pga(quake, quake.pga * err.value.fit_scale)
    again = design_mimo(model, exciters, scaled, TARGETS, OPTIONS)
    replay = played_responses(model, exciters, again.commands, again.fs, list(again.outputs))
    worst = max(c.excess for c in exciter_rig_checks(again, replay, rigs))
    assert worst <= 1e-9 * stroke


def test_one_rig_per_exciter(run):
    _, _, design, play = run
    with pytest.raises(InputError, match="`rigs`"):
        exciter_rig_checks(design, play, [None])


def test_the_time_of_the_peak_is_on_the_record_axis(run):
    _, _, design, play = run
    check = exciter_rig_checks(design, play, [RigProfile(max_force_N=1.0), None])[0]
    assert check.time_s == pytest.approx(design.time[check.sample])
    assert np.isclose(abs(design.commands[0, check.sample]), check.value)


@pytest.mark.parametrize("suffix", ["csv", "h5", "mat", "rsp"])
def test_the_drive_is_one_command_file_with_a_channel_per_exciter(run, tmp_path, suffix):
    """Written and read back: the channels name their exciter, in its unit, on one time axis."""
    _, _, design, play = run
    path = write_command(command_signal(design, play), tmp_path / f"drive.{suffix}")
    back = read_command(path)
    assert back.channels == ["lms1", "hmd3"]
    assert back.units == ["N", "m/s^2"]
    assert back.t0 == pytest.approx(-design.result.preroll_s)
    peak = np.max(np.abs(design.commands), axis=1, keepdims=True)
    tol = 1e-4 if suffix == "rsp" else 1e-12  # RPC-III stores 16-bit integers
    assert np.all(np.abs(back.data - design.commands) <= tol * peak)
