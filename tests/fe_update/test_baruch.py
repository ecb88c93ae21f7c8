"""Baruch's stiffness update and Berman-Nagy's mass update (Eqs. 3.12-3.16)."""

import numpy as np
import pytest
import scipy.linalg as sla

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.baruch import (
    baruch_update,
    berman_nagy_mass_update,
    orthogonalize_modes,
    update_model,
)
from tests.conftest import shared


def random_model(n, seed):
    """A random stable model: diagonal positive masses, a positive-definite K."""
    rng = np.random.default_rng(seed)
    M = np.diag(rng.uniform(1e3, 2e4, n))
    A = rng.normal(size=(n, n))
    K = A @ A.T * 1e6 + n * 1e6 * np.eye(n)
    return M, K


# ---------------------------------------------------------------- Baruch (property tests) ---
@pytest.mark.parametrize("n,m,seed", [(3, 1, 1), (5, 3, 2), (8, 4, 3), (12, 12, 4), (20, 7, 5)])
def test_baruch_reproduces_measured_modes_exactly_and_stays_symmetric(n, m, seed):
    M, K_a = random_model(n, seed)
    rng = np.random.default_rng(100 + seed)
    # "Measured" modes: the model's own lowest modes perturbed, frequencies shifted by +-10 %.
    lam, phi = sla.eigh(K_a, M)
    phi_m = phi[:, :m] + 0.05 * rng.normal(size=(n, m)) * np.abs(phi[:, :m]).max(0)
    f_m = np.sqrt(lam[:m]) / (2 * np.pi) * rng.uniform(0.9, 1.1, m)
    K = baruch_update(K_a, M, phi_m, f_m)
    Phi = orthogonalize_modes(phi_m, M)
    Lam = np.diag((2 * np.pi * f_m) ** 2)
    # Eq. 3.12: K Phi = M Phi Lambda, to round-off relative to the size of the terms.
    assert np.linalg.norm(K @ Phi - M @ Phi @ Lam) <= 1e-9 * np.linalg.norm(M @ Phi @ Lam)
    assert np.allclose(Phi.T @ M @ Phi, np.eye(m), atol=1e-12)
    assert np.array_equal(K, K.T)  # Eq. 3.13, exactly


@pytest.mark.parametrize("n,m,seed", [(4, 2, 11), (6, 6, 12), (10, 3, 13)])
def test_baruch_returns_K_unchanged_for_the_models_own_modes(n, m, seed):
    M, K_a = random_model(n, seed)
    lam, phi = sla.eigh(K_a, M)
    rng = np.random.default_rng(seed)
    # Any scaling of the model's own modes: Eq. 3.15 restores the mass normalisation.
    phi_m = phi[:, :m] * rng.uniform(0.1, 10, m)
    K = baruch_update(K_a, M, phi_m, np.sqrt(lam[:m]) / (2 * np.pi))
    assert np.linalg.norm(K - K_a) <= 1e-10 * np.linalg.norm(K_a)


def test_baruch_with_fewer_modes_keeps_the_measured_frequencies_as_eigenvalues():
    M, K_a = random_model(6, 21)
    lam, phi = sla.eigh(K_a, M)
    f_m = np.sqrt(lam[:2]) / (2 * np.pi) * np.array([1.05, 0.97])
    K = baruch_update(K_a, M, phi[:, :2], f_m)
    f = np.sqrt(sla.eigh(K, M, eigvals_only=True)) / (2 * np.pi)
    assert all(np.min(np.abs(f - fm)) <= 1e-9 * fm for fm in f_m)


def test_orthogonalize_modes_is_mass_orthonormal_and_minimal_for_orthogonal_input():
    M, K = random_model(5, 31)
    _, phi = sla.eigh(K, M)
    assert np.allclose(orthogonalize_modes(phi[:, :3] * 3.0, M), phi[:, :3], atol=1e-12)


def test_berman_nagy_mass_makes_measured_modes_orthonormal():
    M, K = random_model(6, 41)
    rng = np.random.default_rng(41)
    _, phi = sla.eigh(K, M)
    phi_m = phi[:, :3] + 0.02 * rng.normal(size=(6, 3)) * np.abs(phi[:, :3]).max(0)
    phi_m /= np.sqrt(np.einsum("ij,ik,kj->j", phi_m, M, phi_m))
    M_u = berman_nagy_mass_update(M, phi_m)
    assert np.allclose(phi_m.T @ M_u @ phi_m, np.eye(3), atol=1e-10)
    assert np.array_equal(M_u, M_u.T)
    result = update_model(K, M, phi_m, [1.0, 2.0, 3.0], method="berman-nagy")
    assert np.allclose(result.natural_freq_hz_updated[:3], [1.0, 2.0, 3.0], rtol=1e-9)


def test_baruch_rejects_a_shape_with_the_wrong_number_of_dofs():
    M, K = random_model(4, 1)
    with pytest.raises(InputError, match="3 DOFs; the model has 4"):
        baruch_update(K, M, np.ones((3, 1)), [1.0])



def test_tower5_baruch_update_reproduces_measured_modes(tower_ident):
    M_a = np.loadtxt(shared("tower5", "initial_M.txt"))
    K_a = np.loadtxt(shared("tower5", "initial_K.txt"))
    f_m = tower_ident.natural_freq_hz[:3]
    res = update_model(K_a, M_a, tower_ident.mode_shapes[:, :3], f_m)
    assert np.array_equal(res.K, res.K.T)
    assert np.allclose(res.natural_freq_hz_updated[:3], f_m, rtol=1e-6)
    assert np.allclose(res.natural_freq_hz_initial, [0.5023, 1.5626, 2.7405, 3.9108, 4.8309],
                       rtol=2e-4)
    assert np.all(np.diag(res.mac) >= 0.95)
