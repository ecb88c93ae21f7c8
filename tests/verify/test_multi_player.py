"""Several exciters played at once (verify.multi_player): the outputs between the samples."""

import numpy as np

from shakerdesign.model.building import rayleigh_damping, shear_building
from shakerdesign.model.exciters import HMD, LMS
from shakerdesign.verify.multi_player import played_responses
from shakerdesign.verify.player import OVERSAMPLE, coupled_plant, held_response


def _case():
    model = shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    model = model.with_damping(rayleigh_damping(model, 0.02))
    rng = np.random.default_rng(3)
    commands = rng.standard_normal((2, 200))
    commands[:, 0] = 0.0
    return model, [LMS(200.0, 1), HMD(300.0, 2)], commands * [[1e3], [1.0]]


def test_the_held_outputs_pass_through_the_samples_and_peak_between_them():
    """Point k * OVERSAMPLE of the held stroke is sample k (round-off of two discretisations
    of one exact FOH model), and a peak between samples is at least the samples' peak."""
    model, exciters, commands = _case()
    play = played_responses(model, exciters, commands, 50.0, ["acceleration:2"])
    for label in ("lms1", "hmd2"):
        for q in ("stroke", "stroke_velocity", "force"):
            held, at = play.between(label, q), play.device[label][q]
            scale = np.max(np.abs(at))
            np.testing.assert_allclose(held[::OVERSAMPLE], at, rtol=0, atol=1e-9 * scale)
            peak, where = play.peak(label, q)
            assert peak >= np.max(np.abs(at)) * (1 - 1e-12)  # round-off of the two grids
            assert 0 <= where <= commands.shape[1] - 1
    assert play.peaks()["hmd2"]["stroke_peak_m"] == play.peak("hmd2", "stroke")[0]


def test_one_exciters_held_stroke_is_the_single_exciters_check():
    """With the HMD's command (its mass's absolute acceleration) at zero it puts no force on
    its floor, so the LMS's held stroke equals the single-exciter check's
    (verify.player.held_response on the LMS's own coupled plant) to round-off."""
    model, exciters, commands = _case()
    commands[1] = 0.0
    play = played_responses(model, exciters, commands, 50.0, [])
    fine = coupled_plant(exciters[0], model, OVERSAMPLE * 50.0)
    single = held_response(fine, commands[0], ["stroke"])[0]
    np.testing.assert_allclose(play.between("lms1", "stroke"), single, rtol=0,
                               atol=1e-9 * np.max(np.abs(single)))
