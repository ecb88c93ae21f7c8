"""Parametric update: storey stiffness factors (and floor masses) from measured modes."""

import numpy as np
import pytest
import scipy.linalg as sla

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.parametric import (
    ParametricOptions,
    drift_transform,
    parametric_update,
    storey_stiffness,
)
from shakerdesign.model.building import BuildingModel


def shear(k):
    n = len(k)
    K = np.zeros((n, n))
    for j, kj in enumerate(k):
        K[j, j] += kj
        if j + 1 < n:
            K[j, j] += k[j + 1]
            K[j, j + 1] = K[j + 1, j] = -k[j + 1]
    return K


def measured(K, M, use=None):
    lam, phi = sla.eigh(K, M)
    f = np.sqrt(lam) / (2 * np.pi)
    use = list(range(1, f.size + 1)) if use is None else use
    idx = np.array(use) - 1
    return {"freq_hz": f[idx], "shapes": phi[:, idx], "dofs": list(range(1, f.size + 1)),
            "modes_used": use, "freq_hz_all": f, "shapes_all": phi}


def test_storey_stiffness_of_a_shear_building_is_its_springs():
    k = [3e6, 2e6, 1e6]
    assert np.allclose(storey_stiffness(shear(k)), k)
    assert np.allclose(drift_transform(3) @ np.ones(3), [1, 0, 0])


def test_the_storey_factors_of_a_stiffer_storey_are_recovered_from_all_modes():
    M = np.diag([2e4, 2e4, 1.5e4, 1.5e4])
    k = np.array([4e6, 3.5e6, 3e6, 2.5e6])
    factor = np.array([1.4, 0.9, 1.0, 1.2])
    upd = parametric_update(BuildingModel(M, shear(k), None, [1, 2, 3, 4]),
                            measured(shear(k * factor), M))
    np.testing.assert_allclose(upd.storey_factor, factor, rtol=2e-3)
    assert all(abs(r["freq_error_updated"]) < 1e-4 for r in upd.modes)
    assert upd.stiffness_changes.sign_changes == []


def test_the_unused_mode_is_predicted_and_reported():
    M = np.diag([2e4, 2e4, 1.5e4])
    k = np.array([4e6, 3e6, 2e6])
    upd = parametric_update(BuildingModel(M, shear(k), None, [1, 2, 3]),
                            measured(shear(k * 1.1), M, use=[1, 2]))
    row = upd.modes[2]
    assert not row["used"] and row["freq_updated_hz"] > 0 and "mode" in row
    assert "   3    no" in upd.modes_table()


def test_floor_masses_within_bounds_are_fitted_with_the_option():
    M = np.diag([2e4, 2e4, 1.5e4])
    K = shear([4e6, 3e6, 2e6])
    m_true = M @ np.diag([1.1, 1.0, 0.95])
    upd = parametric_update(BuildingModel(M, K, None, [1, 2, 3]), measured(K, m_true),
                            ParametricOptions(masses=True, damping=False))
    assert np.all(np.abs(upd.mass_factor - 1) <= 0.2)
    assert all(abs(r["freq_error_updated"]) < 1e-3 for r in upd.modes)


def test_a_change_beyond_the_stiffness_bound_is_refused_with_the_way_forward():
    M = np.diag([2e4, 2e4])
    k = np.array([4e6, 3e6])
    with pytest.raises(InputError, match=r"storey 1's stiffness x3, beyond the accepted "
                                         r"1/2\.\.2 \(`stiffness_bound`\)"):
        parametric_update(BuildingModel(M, shear(k), None, [1, 2]), measured(shear(k * 3), M))


def test_modal_damping_from_the_measured_modes_gives_the_updated_model_a_damping_matrix():
    M = np.diag([2e4, 2e4])
    K = shear([4e6, 3e6])
    modes = measured(K, M)
    modes["damping_ratio"] = np.array([0.02, 0.03])
    upd = parametric_update(BuildingModel(M, K, None, [1, 2]), modes,
                            ParametricOptions(damping=True))
    np.testing.assert_allclose(upd.damping_ratio, [0.02, 0.03])
    assert upd.model.C is not None and np.allclose(upd.model.C, upd.model.C.T)
