"""Entry-by-entry changes of an updated stiffness matrix and their physical flags."""

import numpy as np

from shakerdesign.fe_update.changes import matrix_changes


def test_a_negligible_coupling_that_becomes_significant_with_the_other_sign_is_flagged():
    k0 = np.array([[6.7, -4.9, 0.0174], [-4.9, 9.0, -5.1], [0.0174, -5.1, 3.8]]) * 1e6
    k1 = k0.copy()
    k1[0, 2] = k1[2, 0] = -0.84e6
    ch = matrix_changes(k0, k1, dofs=[1, 2, 5])
    assert ch.sign_changes == [(0, 2)] and ch.grown == [(0, 2)]
    assert ch.flags[0] == "K[1,5] changes sign: +0.0174 -> -0.84 MN/m"


def test_a_uniform_scaling_changes_no_sign_and_every_diagonal_by_the_factor():
    k0 = np.array([[2.0, -1.0], [-1.0, 1.0]]) * 1e6
    ch = matrix_changes(k0, 1.3 * k0)
    assert ch.sign_changes == [] and ch.grown == [] and np.allclose(ch.diagonal_ratio, 1.3)
