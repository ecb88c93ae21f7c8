"""Several exciters coupled to one building (model.exciter_array)."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.model.building import rayleigh_damping, shear_building
from shakerdesign.model.exciter_array import couple_exciters, exciter_labels
from shakerdesign.model.exciters import ATMD, HMD, LMS


@pytest.fixture(scope="module")
def model():
    m = shear_building([2.0e4, 1.5e4, 1.0e4], [4.0e7, 3.0e7, 1.5e7])
    return m.with_damping(rayleigh_damping(m, 0.02))


@pytest.mark.parametrize("exciter", [LMS(200.0, 3), ATMD(300.0, 2, 2.0, 0.1), HMD(100.0, 1)])
def test_one_exciter_gives_the_matrices_of_its_own_coupling(model, exciter):
    one, many = exciter.couple(model), couple_exciters(model, [exciter])
    label = exciter_labels([exciter])[0]
    rows = [many.outputs.index(n if ":" in n else f"{n}:{label}") for n in one.outputs]
    np.testing.assert_array_equal(many.A, one.A)
    np.testing.assert_array_equal(many.B, one.B)
    np.testing.assert_array_equal(many.C[rows], one.C)
    np.testing.assert_array_equal(many.D[rows], one.D)


def test_two_exciters_superpose_on_the_floors(model):
    """Each free exciter (LMS, HMD) moves the floors as it would alone: their mass is not on
    the floor, so the floors' response to both is the sum of the responses to each."""
    a, b = LMS(200.0, 3), HMD(100.0, 1)
    both = couple_exciters(model, [a, b])
    omega = np.linspace(1.0, 60.0, 7)
    floors = [f"acceleration:{f}" for f in model.dofs]
    T = both.frequency_response(omega, outputs=floors)
    np.testing.assert_allclose(T[:, 0], a.couple(model).frequency_response(omega, floors)[:, 0],
                               rtol=1e-10)
    np.testing.assert_allclose(T[:, 1], b.couple(model).frequency_response(omega, floors)[:, 0],
                               rtol=1e-10)
    assert both.input_units == {"command:lms3": "N", "command:hmd1": "m/s^2"}
    assert "stroke:hmd1" in both.outputs and "effective_force:lms3" not in both.outputs


def test_no_exciter_is_refused(model):
    with pytest.raises(InputError, match="`exciters`"):
        couple_exciters(model, [])
