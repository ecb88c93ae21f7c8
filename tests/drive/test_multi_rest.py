"""Every exciter back at rest over the post-roll (drive.multi_rest)."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.drive.multi_rest import rest_commands
from shakerdesign.drive.refine.rest import rest_correction
from shakerdesign.model.building import rayleigh_damping, shear_building
from shakerdesign.model.exciter_array import couple_exciters
from shakerdesign.model.exciters import HMD, LMS

FS = 100.0


@pytest.fixture(scope="module")
def model():
    m = shear_building([2.0e4, 1.5e4, 1.0e4], [4.0e7, 3.0e7, 1.5e7])
    return m.with_damping(rayleigh_damping(m, 0.02))


def _commands(n_e: int, n: int = 600, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_e, n)) * np.hanning(n)[None, :]
    u[:, -150:] = 0.0  # a command that has ended, its exciters still moving
    return u


def test_two_exciters_end_at_rest_and_only_the_post_roll_changes(model):
    exciters = [LMS(200.0, 1), HMD(100.0, 3)]
    plant = couple_exciters(model, exciters).discretize(1 / FS)
    u = _commands(2) * [[500.0], [1.0]]
    rest = rest_commands(plant, u, 150, ["lms1", "hmd3"])
    assert max(abs(v) for v in rest.end_before.values()) > 1e-4
    # the end values after, simulated on the discrete model: zero to round-off
    y = plant.simulate(rest.commands, outputs=list(rest.outputs))
    scale = np.max(np.abs(plant.simulate(u, outputs=list(rest.outputs))), axis=1)
    np.testing.assert_allclose(y[:, -1] / scale, 0.0, atol=1e-10)
    np.testing.assert_allclose(list(rest.end_after.values()), y[:, -1], atol=1e-12)
    np.testing.assert_array_equal(rest.commands[:, :-150], u[:, :-150])
    # no step where the correction joins or ends
    assert np.all(rest.correction[:, -150] == 0) and np.all(rest.correction[:, -1] == 0)


def test_with_one_exciter_it_is_the_single_exciter_correction(model):
    ex = LMS(200.0, 3)
    plant = couple_exciters(model, [ex]).discretize(1 / FS)
    single = ex.couple(model).discretize(1 / FS)
    u = _commands(1)[0] * 300.0
    multi = rest_commands(plant, u[None, :], 150, ["lms3"])
    one = rest_correction(single, u, 150)
    np.testing.assert_allclose(multi.commands[0], one.command,
                               atol=1e-9 * np.max(np.abs(one.command)))


def test_a_post_roll_too_short_is_refused(model):
    plant = couple_exciters(model, [LMS(200.0, 1)]).discretize(1 / FS)
    with pytest.raises(InputError, match="post-roll of 3 samples"):
        rest_commands(plant, np.zeros((1, 50)), 3, ["lms1"])
