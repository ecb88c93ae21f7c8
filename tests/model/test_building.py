"""Building model: analytic frequencies, the thesis tower, validation messages, readers, damping."""

import re

import h5py
import numpy as np
import pytest
import scipy.io

from shakerdesign.core.errors import InputError
from shakerdesign.model.building import (
    BuildingModel,
    modal_analysis,
    modal_damping,
    rayleigh_damping,
    read_matrix,
    read_model,
    shear_building,
)
from shakerdesign.model.tower5 import tower5_model

# eigh on a well-conditioned 2..10-DOF problem is accurate to a few ulps of the largest
# eigenvalue; 1e-10 relative leaves room for that and nothing else.
EIG_RTOL = 1e-10


def test_two_dof_shear_building_has_the_closed_form_frequencies():
    m1, m2, k1, k2 = 2.0e4, 1.5e4, 3.0e7, 2.0e7
    model = shear_building([m1, m2], [k1, k2])
    # det(K - λM) = m1 m2 λ² − (m1 k2 + m2 (k1 + k2)) λ + k1 k2 = 0
    b = m1 * k2 + m2 * (k1 + k2)
    disc = np.sqrt(b**2 - 4 * m1 * m2 * k1 * k2)
    lam = np.array([(b - disc), (b + disc)]) / (2 * m1 * m2)
    np.testing.assert_allclose(modal_analysis(model).omega, np.sqrt(lam), rtol=EIG_RTOL)


@pytest.mark.parametrize("n", [3, 10])
def test_uniform_chain_has_the_analytic_frequencies(n):
    m, k = 1.0e4, 2.0e7
    model = shear_building([m] * n, [k] * n)
    r = np.arange(1, n + 1)
    expected = 2 * np.sqrt(k / m) * np.sin((2 * r - 1) * np.pi / (2 * (2 * n + 1)))
    np.testing.assert_allclose(modal_analysis(model).omega, expected, rtol=EIG_RTOL)


def test_mode_shapes_are_mass_normalised():
    model = shear_building([1e4, 2e4, 1.5e4], [3e7, 2e7, 1e7])
    phi = modal_analysis(model).mode_shapes
    np.testing.assert_allclose(phi.T @ model.M @ phi, np.eye(3), atol=1e-12)


def test_thesis_tower_gives_table_3_5_frequencies():
    freq = modal_analysis(tower5_model()).natural_freq_hz
    # The thesis prints three decimals (Table 3.5 with the K[0,1] sign typo fixed).
    np.testing.assert_array_equal(np.round(freq, 3), [0.525, 1.758, 2.950, 3.670, 5.380])


# ----------------------------------------------------------------------------- bad matrices

GOOD_M = np.diag([1e4, 1e4])
GOOD_K = np.array([[4e7, -2e7], [-2e7, 2e7]])


def test_non_square_matrix_is_refused():
    with pytest.raises(InputError, match=r"mass matrix M: shape \(2, 3\) is not square"):
        BuildingModel(np.ones((2, 3)), GOOD_K)


def test_mismatched_shapes_are_refused():
    with pytest.raises(InputError, match=r"stiffness matrix K: shape \(3, 3\) does not match "
                                         r"the mass matrix \(2x2\)"):
        BuildingModel(GOOD_M, np.eye(3))


def test_nan_entry_is_named():
    K = GOOD_K.copy()
    K[1, 0] = np.nan
    with pytest.raises(InputError, match=r"stiffness matrix K: entry \[1,0\] is nan"):
        BuildingModel(GOOD_M, K)


def test_asymmetric_matrix_names_the_entry_and_the_relative_difference():
    K = GOOD_K.copy()
    K[0, 1] = +2e7  # the tower's own typo: a flipped sign
    with pytest.raises(InputError) as err:
        BuildingModel(GOOD_M, K)
    msg = str(err.value)
    assert "not symmetric" in msg
    assert re.search(r"entry \[(0,1|1,0)\]", msg)
    # |2e7 − (−2e7)| / max|K| = 4e7 / 4e7 = 1
    assert "difference 1.00e+00 of the largest entry" in msg


def test_zero_or_negative_mass_names_the_dof_and_its_mass():
    for mass in (0.0, -1e4):
        with pytest.raises(InputError, match=re.escape(
                f"mass matrix M: not positive definite: diagonal entry [1,1] is {mass:.6g} kg; "
                "expected a positive mass")):
            BuildingModel(np.diag([1e4, mass]), GOOD_K)


def test_mass_with_positive_diagonal_but_not_definite_gives_its_eigenvalue():
    # eigenvalues of [[1, 2], [2, 1]] are 3 and -1
    with pytest.raises(InputError, match=re.escape(
            "mass matrix M: not positive definite (smallest eigenvalue -1 kg")):
        BuildingModel(np.array([[1.0, 2.0], [2.0, 1.0]]) * 1e0, GOOD_K)


def test_zero_stiffness_is_refused_as_rigid_body_modes_not_nan_damping():
    with pytest.raises(InputError, match="stiffness matrix K: singular .* 2 rigid-body mode"):
        BuildingModel(GOOD_M, np.zeros((2, 2)))
    # a free-free chain (no storey to the ground): one rigid-body mode
    free = np.array([[1.0, -1.0], [-1.0, 1.0]]) * 2e7
    with pytest.raises(InputError, match="1 rigid-body mode"):
        BuildingModel(GOOD_M, free)


def test_damping_not_semidefinite_gives_the_offending_eigenvalue():
    C = np.diag([1e3, -5.0])
    with pytest.raises(InputError, match=re.escape(
            "damping matrix C: not positive semi-definite (smallest eigenvalue -5 N*s/m")):
        BuildingModel(GOOD_M, GOOD_K, C)


def test_read_matrix_checks_what_it_read_and_names_the_file(tmp_path):
    # the update command reads M and K without building a model: the check must happen here
    path = tmp_path / "M.txt"
    np.savetxt(path, np.diag([1e4, -1e4]))
    expected = f"{path}: mass matrix M: not positive definite: diagonal entry [1,1]"
    with pytest.raises(InputError, match=re.escape(expected)):
        read_matrix(str(path), quantity="mass")
    np.savetxt(path, np.array([[1.0, np.nan], [np.nan, 1.0]]))
    with pytest.raises(InputError, match=re.escape(f"{path}: line 1, entry 2: NaN or infinity")):
        read_matrix(str(path), quantity="stiffness")
    binary = tmp_path / "K.npy"
    np.save(binary, np.array([[1.0, np.nan], [np.nan, 1.0]]))
    expected = f"{binary}: stiffness matrix K: entry [0,1] is nan"
    with pytest.raises(InputError, match=re.escape(expected)):
        read_matrix(str(binary), quantity="stiffness")


def test_stiffness_not_semidefinite_is_refused():
    with pytest.raises(InputError, match="stiffness matrix K: not positive semi-definite"):
        BuildingModel(GOOD_M, -GOOD_K)


# ------------------------------------------------------------------------------------ readers


def test_text_file_with_a_non_number_names_file_and_line(tmp_path):
    path = tmp_path / "K.txt"
    path.write_text("# stiffness\n1 2\n3 x4\n")
    with pytest.raises(InputError, match=re.escape(f"{path}: line 3, entry 2: not a number")):
        read_matrix(str(path))


def test_missing_file_is_named(tmp_path):
    path = tmp_path / "nope.txt"
    with pytest.raises(InputError, match=re.escape(f"{path}: mass matrix file not found")):
        read_matrix(str(path), quantity="mass")


def test_mat_file_without_the_variable_lists_what_it_has(tmp_path):
    path = tmp_path / "m.mat"
    scipy.io.savemat(path, {"K76": GOOD_K})
    with pytest.raises(InputError, match=r"no variable 'M76'; found K76"):
        read_matrix(f"{path}:M76", quantity="mass")
    np.testing.assert_array_equal(read_matrix(f"{path}:K76"), GOOD_K)


def test_h5_file_without_the_dataset_is_refused(tmp_path):
    path = tmp_path / "m.h5"
    with h5py.File(path, "w") as fh:
        fh["/model/K"] = GOOD_K
    with pytest.raises(InputError, match=r"no dataset '/model/M'"):
        read_matrix(f"{path}:/model/M", quantity="mass")
    np.testing.assert_array_equal(read_matrix(f"{path}:/model/K"), GOOD_K)


def test_npz_reads_the_named_or_only_array_and_refuses_ambiguity(tmp_path):
    one = tmp_path / "one.npz"
    np.savez(one, K=GOOD_K)
    np.testing.assert_array_equal(read_matrix(str(one)), GOOD_K)
    two = tmp_path / "two.npz"
    np.savez(two, K=GOOD_K, M=GOOD_M)
    np.testing.assert_array_equal(read_matrix(f"{two}:M", quantity="mass"), GOOD_M)
    with pytest.raises(InputError, match=r"name the mass matrix array as FILE.npz:NAME"):
        read_matrix(str(two), quantity="mass")
    with pytest.raises(InputError, match=r"no array 'C'; found K, M"):
        read_matrix(f"{two}:C", quantity="damping")


def test_comma_text_and_units_convert_to_si(tmp_path):
    m_file, k_file, c_file = tmp_path / "M.csv", tmp_path / "K.txt", tmp_path / "C.txt"
    m_file.write_text("10, 0\n0, 10\n")  # t
    k_file.write_text("40000 -20000\n-20000 20000\n")  # kN/m
    c_file.write_text("40 -20\n-20 20\n")  # kN*s/m (default: the stiffness unit's force unit)
    model = read_model(str(m_file), str(k_file), str(c_file), mass_unit="t",
                       stiffness_unit="kN/m")
    # Decimal scale factors (1e3) are exact in binary for these integers.
    np.testing.assert_array_equal(model.M, GOOD_M)
    np.testing.assert_array_equal(model.K, GOOD_K)
    np.testing.assert_array_equal(model.C, GOOD_K * 1e-3)


def test_read_model_names_the_file_of_the_bad_matrix(tmp_path):
    m_file, k_file = tmp_path / "M.txt", tmp_path / "K.txt"
    np.savetxt(m_file, GOOD_M)
    np.savetxt(k_file, np.array([[4e7, 2e7], [-2e7, 2e7]]))
    with pytest.raises(InputError, match=re.escape(f"{k_file}: stiffness matrix K: not symmetric")):
        read_model(str(m_file), str(k_file))


# ------------------------------------------------------------------------------------ damping


def test_rayleigh_damping_gives_the_requested_ratios_at_its_two_modes():
    model = shear_building([1e4] * 4, [2e7] * 4)
    C = rayleigh_damping(model, (0.02, 0.05), modes=(1, 3))
    zeta = modal_analysis(model.with_damping(C)).damping_ratio
    np.testing.assert_allclose(zeta[[0, 2]], [0.02, 0.05], rtol=1e-10)


def test_negative_rayleigh_ratio_is_refused_naming_the_entry():
    model = shear_building([1e4] * 3, [2e7] * 3)
    with pytest.raises(InputError, match=re.escape("[model].rayleigh_zeta = -0.01: expected a "
                                                   "finite damping ratio >= 0")):
        rayleigh_damping(model, -0.01, where="[model].rayleigh_zeta")


def test_rayleigh_pair_that_leaves_a_mode_with_negative_damping_is_refused():
    # 5 % at mode 1 and 0.1 % at mode 2 needs a1 < 0, so mode 3 would get ζ < 0
    model = shear_building([1e4] * 3, [2e7] * 3)
    with pytest.raises(InputError, match="gives mode 3 .* the ratio -"):
        rayleigh_damping(model, (0.05, 0.001))


def test_negative_modal_ratio_is_refused_naming_the_mode():
    model = shear_building([1e4] * 3, [2e7] * 3)
    with pytest.raises(InputError, match=re.escape("zeta[2] = -0.02: expected")):
        modal_damping(model, [0.02, 0.02, -0.02], where="zeta")


def test_modal_damping_gives_the_requested_ratio_in_every_mode():
    model = shear_building([1e4, 2e4, 1.5e4], [3e7, 2e7, 1e7])
    for zeta in (0.01, [0.01, 0.02, 0.03]):
        C = modal_damping(model, zeta)
        got = modal_analysis(model.with_damping(C)).damping_ratio
        np.testing.assert_allclose(got, np.broadcast_to(zeta, (3,)), rtol=1e-10)
        # classical: Φᵀ C Φ diagonal
        phi = modal_analysis(model).mode_shapes
        off = phi.T @ C @ phi
        np.testing.assert_allclose(off - np.diag(np.diag(off)), 0, atol=1e-10 * np.abs(off).max())


def test_modal_command_with_zero_stiffness_exits_2_with_one_line(tmp_path, capsys):
    from shakerdesign.cli import main

    np.savetxt(tmp_path / "M.txt", GOOD_M)
    np.savetxt(tmp_path / "K.txt", np.zeros((2, 2)))
    code = main(["modal", "--mass", str(tmp_path / "M.txt"),
                 "--stiffness", str(tmp_path / "K.txt")])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""  # no "0 Hz" modes printed
    assert err.count("\n") == 1 and "rigid-body mode" in err


def test_rayleigh_damping_of_a_one_storey_model_gives_its_mode_the_ratio():
    model = shear_building([1e4], [2e7])
    C = rayleigh_damping(model, 0.03)
    np.testing.assert_allclose(modal_analysis(model.with_damping(C)).damping_ratio, [0.03],
                               rtol=1e-12)
    with pytest.raises(InputError, match="mode 3 does not exist \\(the model has 1\\)"):
        rayleigh_damping(model, 0.03, modes=(1, 3))
