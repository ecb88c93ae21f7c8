"""Specification of the rest correction (design/refine/rest.py): the inverse-TF command's
post-roll corrected so the exciter ends at rest, exactly on the discrete model.

Case: the five-story tower (thesis Eqs. 3.26-3.28) with the 1.5 t HMD on the 5th floor at
100 Hz, and a smooth 30 s command (a 0.5 Hz and a 1.7 Hz tone under a Hann envelope) that
leaves the HMD off centre and moving at its end.
"""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.drive.refine import rest_correction
from shakerdesign.model.exciters import HMD
from shakerdesign.model.tower5 import tower5_model

FS = 100.0


@pytest.fixture(scope="module")
def case():
    plant = HMD(1500.0, 5).couple(tower5_model()).discretize(1.0 / FS)
    t = np.arange(int(30 * FS)) / FS
    u = (np.sin(2 * np.pi * 0.5 * t) + 0.5 * np.sin(2 * np.pi * 1.7 * t + 1.0)) * np.sin(
        np.pi * t / t[-1]) ** 2
    return plant, u


def test_corrected_command_ends_at_rest_exactly_on_the_discrete_model(case):
    plant, u = case
    before = rest_correction(plant, u, int(5 * FS))
    y = plant.simulate(before.command[None, :])
    s, v = y[plant.outputs.index("stroke")], y[plant.outputs.index("stroke_velocity")]
    # the uncorrected command leaves cm of stroke: the correction removes it to rounding
    assert abs(before.end_before["stroke"]) > 1e-2
    assert abs(s[-1]) < 1e-9 * np.max(np.abs(s)) and abs(v[-1]) < 1e-9 * np.max(np.abs(v))
    assert before.end_after["stroke"] == pytest.approx(s[-1], abs=1e-15)


def test_correction_is_confined_to_the_post_roll_and_starts_and_ends_at_zero(case):
    plant, u = case
    n_post = int(5 * FS)
    rc = rest_correction(plant, u, n_post)
    assert np.all(rc.correction[:-n_post] == 0.0)
    assert rc.correction[-n_post] == 0.0 and rc.correction[-1] == 0.0
    assert rc.command[-1] == pytest.approx(u[-1], abs=1e-15)
    # gentle: no step anywhere (largest change per sample well below the command's own)
    assert np.max(np.abs(np.diff(rc.correction))) < np.max(np.abs(np.diff(u)))
    assert rc.to_dict()["correction_peak"] == pytest.approx(np.max(np.abs(rc.correction)))


def test_a_post_roll_too_short_is_refused_with_the_way_forward(case):
    plant, u = case
    with pytest.raises(InputError, match="lengthen the post-roll"):
        rest_correction(plant, u, 3)
