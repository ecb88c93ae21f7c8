"""The 76-story benchmark model: loading, units, modes, Guyan reduction and force lumping."""

import numpy as np
import pytest
import scipy.io

from shakerdesign.benchmark76.model import (
    DEFAULT_KEPT_FLOORS,
    ENV_VAR,
    guyan_reduce,
    load_benchmark76,
    lump_wind,
    lumping_matrix,
)
from shakerdesign.core.errors import InputError
from shakerdesign.loads.wind import WindLoad
from shakerdesign.model.building import BuildingModel, modal_analysis, shear_building
from tests.conftest import shared

# SOURCE.md of the data set quotes five significant digits.
FREQ_HZ = np.array([0.15997, 0.76510, 1.99206, 3.78986, 6.39446])
MAT = ("benchmark76", "76dof_MKC_matrix.mat")


@pytest.fixture(scope="module")
def full():
    return load_benchmark76(shared(*MAT))


@pytest.fixture(scope="module")
def reduced(full):
    return guyan_reduce(full)


def test_full_model_first_five_frequencies_match_the_benchmark(full):
    freq = modal_analysis(full).natural_freq_hz[:5]
    np.testing.assert_allclose(freq, FREQ_HZ, rtol=5e-5)


def test_full_model_has_one_percent_damping_in_modes_one_to_five(full):
    zeta = modal_analysis(full).damping_ratio[:5]
    np.testing.assert_allclose(zeta, 0.01, rtol=1e-4)


def test_matrices_are_converted_from_tonnes_and_kilonewtons_to_si(full):
    raw = scipy.io.loadmat(shared(*MAT))
    # The model symmetrises each matrix: differences of rounding size of its largest entry.
    for ours, var in ((full.M, "M76"), (full.K, "K76"), (full.C, "C76")):
        si = raw[var] * 1e3
        np.testing.assert_allclose(ours, si, rtol=0, atol=1e-14 * abs(si).max())
    assert full.dofs == list(range(1, 77))


def test_path_comes_from_the_environment_when_not_given(monkeypatch):
    monkeypatch.setenv(ENV_VAR, str(shared(*MAT)))
    assert load_benchmark76().n_dofs == 76


def test_default_reduction_keeps_23_floors_including_the_thesis_ones():
    assert len(DEFAULT_KEPT_FLOORS) == 23
    assert {1, 30, 50, 55, 60, 65, 70, 75, 76} <= set(DEFAULT_KEPT_FLOORS)


def test_reduced_model_first_five_frequencies_within_one_percent(full, reduced):
    model, _ = reduced
    assert model.dofs == sorted(DEFAULT_KEPT_FLOORS)
    freq = modal_analysis(model).natural_freq_hz[:5]
    np.testing.assert_allclose(freq, modal_analysis(full).natural_freq_hz[:5], rtol=1e-2)
    # Guyan condensation only ever raises frequencies (Rayleigh quotient over a subspace).
    assert np.all(freq >= FREQ_HZ * (1 - 5e-5))


def test_reduction_keeping_every_floor_is_the_identity():
    model = shear_building([2e5, 1.8e5, 1.5e5], [4e8, 3e8, 2e8])
    model = model.with_damping(0.01 * model.K)
    red, T = guyan_reduce(model, [3, 1, 2])
    np.testing.assert_array_equal(T, np.eye(3))
    for a, b in ((red.M, model.M), (red.K, model.K), (red.C, model.C)):
        np.testing.assert_allclose(a, b, rtol=1e-14)
    assert red.dofs == [1, 2, 3]


def test_static_response_to_consistently_lumped_forces_is_exact_at_kept_floors(full, reduced):
    model, T = reduced
    rng = np.random.default_rng(3)
    f = rng.normal(size=76) * 1e5
    x_full = np.linalg.solve(full.K, f)
    L = lumping_matrix(full.dofs, DEFAULT_KEPT_FLOORS, method="consistent", T=T)
    x_red = np.linalg.solve(model.K, L @ f)
    kept = [full.index(d) for d in model.dofs]
    # Schur complement: exact up to rounding (K's condition number ~1e6).
    np.testing.assert_allclose(x_red, x_full[kept], rtol=1e-9)


def test_expanded_static_response_is_exact_everywhere_for_forces_on_kept_floors(full, reduced):
    model, T = reduced
    kept = [full.index(d) for d in model.dofs]
    f = np.zeros(76)
    f[kept] = np.linspace(1e4, 5e5, len(kept))
    x_full = np.linalg.solve(full.K, f)
    x_red = np.linalg.solve(model.K, T.T @ f)
    np.testing.assert_allclose(T @ x_red, x_full, rtol=1e-9)


def test_linear_lumping_keeps_total_force_and_overturning_moment():
    floors = list(range(1, 11))
    keep = [1, 4, 10]
    L = lumping_matrix(floors, keep, method="linear")
    f = np.arange(1.0, 11.0)
    np.testing.assert_allclose((L @ f).sum(), f.sum())
    np.testing.assert_allclose(np.array(keep) @ (L @ f), np.array(floors) @ f)


def test_nearest_lumping_moves_each_force_whole_to_the_nearest_kept_floor():
    L = lumping_matrix([1, 2, 3, 4, 5], [1, 4], method="nearest")
    expected = np.array([[1, 1, 0, 0, 0], [0, 0, 1, 1, 1]], dtype=float)
    np.testing.assert_array_equal(L, expected)
    L_tie = lumping_matrix([1, 2, 3], [1, 3], method="nearest")
    np.testing.assert_array_equal(L_tie[:, 1], [0.5, 0.5])


def test_lump_wind_records_the_method_and_floors():
    load = WindLoad(np.ones((5, 8)), 10.0, [1, 2, 3, 4, 5], {"seed": 1})
    out = lump_wind(load, [5, 1], method="linear")
    assert out.floors == [1, 5]
    np.testing.assert_allclose(out.forces.sum(axis=0), 5.0)
    assert out.metadata["lumping"]["method"] == "linear"
    assert out.metadata["seed"] == 1


def test_consistent_lumping_without_T_is_an_input_error():
    with pytest.raises(InputError, match="needs the Guyan T"):
        lumping_matrix([1, 2, 3], [1, 3], method="consistent")


def test_reducing_onto_a_floor_the_model_lacks_names_it():
    model = shear_building([1.0, 1.0], [1.0, 1.0])
    with pytest.raises(InputError, match="floor 7"):
        guyan_reduce(model, [1, 7])


# ------------------------------------------------------------------------------------ errors

def _eye_mats(n=76):
    return {"M76": np.eye(n), "K76": 2 * np.eye(n), "C76": 0.1 * np.eye(n)}


def test_missing_file_is_an_input_error_naming_it(tmp_path):
    path = tmp_path / "nothere.mat"
    with pytest.raises(InputError, match=r"nothere\.mat.*not found"):
        load_benchmark76(path)


def test_a_file_that_is_not_mat_is_an_input_error(tmp_path):
    path = tmp_path / "junk.mat"
    path.write_bytes(b"this is not a MATLAB file at all" * 10)
    with pytest.raises(InputError, match=r"junk\.mat"):
        load_benchmark76(path)


def test_missing_variable_is_an_input_error_naming_it(tmp_path):
    mats = _eye_mats()
    del mats["C76"]
    path = tmp_path / "noc.mat"
    scipy.io.savemat(path, mats)
    with pytest.raises(InputError, match=r"noc\.mat.*'C76'") as info:
        load_benchmark76(path)
    assert "\n" not in str(info.value)


def test_wrong_shape_is_an_input_error_naming_variable_and_shape(tmp_path):
    mats = _eye_mats()
    mats["K76"] = 2 * np.eye(75)
    path = tmp_path / "short.mat"
    scipy.io.savemat(path, mats)
    with pytest.raises(InputError, match=r"short\.mat: variable K76 is 75x75; expected 76x76"):
        load_benchmark76(path)


def test_invalid_matrix_is_reported_with_the_file(tmp_path):
    mats = _eye_mats()
    mats["M76"] = -np.eye(76)
    path = tmp_path / "neg.mat"
    scipy.io.savemat(path, mats)
    with pytest.raises(InputError, match=r"neg\.mat: mass matrix M: not positive definite"):
        load_benchmark76(path)


def test_model_is_a_building_model():
    model = BuildingModel(np.eye(2), np.eye(2))
    red, T = guyan_reduce(model, [2])
    assert T.shape == (2, 1) and red.dofs == [2]
