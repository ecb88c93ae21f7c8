"""Optimal matrix updating from measured modes (Baruch & Bar-Itzhack; Berman & Nagy).

Baruch's update (thesis Eqs. 3.12-3.16) keeps the analytical mass M_a, first makes the measured
modes M_a-orthonormal with the smallest weighted change (Eq. 3.15), then finds the stiffness K
closest to K_a in the M_a^-1/2-weighted Frobenius norm (Eq. 3.14) that is symmetric (Eq. 3.13)
and reproduces the measured modes and frequencies exactly, K Phi = M_a Phi Lambda (Eq. 3.12).
It works with any number m <= n of measured modes; the other modes of the model change as
little as the constraints allow.

Berman & Nagy's mass update is the analogous minimum-change correction of M so that the
measured modes become M-orthonormal; the stiffness is then updated by Eq. 3.16 with the
corrected mass.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.shapes import mac

__all__ = [
    "orthogonalize_modes",
    "baruch_update",
    "berman_nagy_mass_update",
    "UpdateResult",
    "update_model",
    "symmetric_inverse_sqrt",
]


def symmetric_inverse_sqrt(a: np.ndarray) -> np.ndarray:
    """A^(-1/2) of a symmetric positive-definite matrix, by its eigen-decomposition."""
    a = 0.5 * (a + a.T)
    w, v = np.linalg.eigh(a)
    if w[0] <= 0:
        raise InputError(
            "measured modes are linearly dependent (Phi_m^T M Phi_m is singular): check that no "
            "two measured shapes are the same mode"
        )
    return (v / np.sqrt(w)) @ v.T


def _check_inputs(M_a, phi_m, K_a=None):
    M_a = np.asarray(M_a, dtype=float)
    phi = np.asarray(phi_m, dtype=float)
    if phi.ndim == 1:
        phi = phi[:, None]
    n = M_a.shape[0]
    if M_a.shape != (n, n):
        raise InputError(f"mass matrix: shape {M_a.shape}; expected square")
    if K_a is not None and np.shape(K_a) != (n, n):
        raise InputError(f"stiffness matrix: shape {np.shape(K_a)}; expected {n}x{n} like M")
    if phi.shape[0] != n:
        raise InputError(f"measured mode shapes have {phi.shape[0]} DOFs; the model has {n}")
    if phi.shape[1] > n:
        raise InputError(f"{phi.shape[1]} measured modes for a {n}-DOF model; expected at most {n}")
    if not np.all(np.isfinite(phi)):
        raise InputError("measured mode shapes contain non-finite values")
    return M_a, phi


def orthogonalize_modes(phi_m, M) -> np.ndarray:
    """Measured modes made M-orthonormal with minimum change (Eq. 3.15).

    Phi = Phi_m (Phi_m^T M Phi_m)^(-1/2), with the symmetric inverse square root, so that
    Phi^T M Phi = I exactly (Baruch & Bar-Itzhack 1978). Columns keep their order and (for
    nearly orthogonal input) their sign.
    """
    M, phi = _check_inputs(M, phi_m)
    return phi @ symmetric_inverse_sqrt(phi.T @ M @ phi)


def _eigenvalues(freq_hz_measured, m: int) -> np.ndarray:
    f = np.atleast_1d(np.asarray(freq_hz_measured, dtype=float))
    if f.shape != (m,):
        raise InputError(f"{f.size} measured frequencies for {m} measured mode shapes")
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise InputError(f"measured frequencies {f.tolist()}; expected finite and > 0 Hz")
    return (2 * np.pi * f) ** 2


def baruch_update(K_a, M_a, phi_m, freq_hz_measured) -> np.ndarray:
    """Baruch's minimum-change symmetric stiffness update (Eq. 3.16).

    K = K_a - K_a Phi Phi^T M_a - M_a Phi Phi^T K_a + M_a Phi Phi^T K_a Phi Phi^T M_a
        + M_a Phi Lambda Phi^T M_a,

    with Phi the M_a-orthonormalised measured modes (Eq. 3.15) and Lambda = diag((2 pi f)^2).

    Parameters
    ----------
    K_a, M_a : ndarray (n, n)
        Analytical stiffness (N/m) and mass (kg).
    phi_m : ndarray (n, m), m <= n
        Measured mode shapes, one column per mode (any scaling).
    freq_hz_measured : array_like (m,)
        Measured natural frequencies, Hz.

    Returns
    -------
    K : ndarray (n, n)
        Updated stiffness, exactly symmetric; K Phi = M_a Phi Lambda.

    Examples
    --------
    >>> import numpy as np
    >>> import scipy.linalg as sla
    >>> M = np.diag([1000.0, 1000.0])
    >>> K = np.array([[2.0, -1.0], [-1.0, 1.0]]) * 1e6
    >>> w2, phi = sla.eigh(1.1 * K, M)  # "measured": a building 10 % stiffer
    >>> f_measured = np.sqrt(w2) / (2 * np.pi)
    >>> from shakerdesign.fe_update.baruch import baruch_update
    >>> np.allclose(baruch_update(K, M, phi, f_measured), 1.1 * K)  # every mode measured
    True
    """
    M_a, phi_raw = _check_inputs(M_a, phi_m, K_a)
    K_a = np.asarray(K_a, dtype=float)
    lam = _eigenvalues(freq_hz_measured, phi_raw.shape[1])
    phi = orthogonalize_modes(phi_raw, M_a)
    P = M_a @ phi  # n x m: M_a Phi, so that Phi Phi^T M_a = phi P^T
    KaPhi = K_a @ phi
    K = (
        K_a
        - KaPhi @ P.T
        - P @ KaPhi.T
        + P @ (phi.T @ KaPhi) @ P.T
        + (P * lam) @ P.T
    )
    # The formula is symmetric in exact arithmetic; symmetrise the round-off.
    return 0.5 * (K + K.T)


def berman_nagy_mass_update(M_a, phi_m) -> np.ndarray:
    """Berman & Nagy's minimum-change mass update making the measured modes M-orthonormal.

    M = M_a + M_a Phi m_a^-1 (I - m_a) m_a^-1 Phi^T M_a, with m_a = Phi^T M_a Phi the measured
    modes' analytical modal mass (Berman & Nagy 1983). Then Phi^T M Phi = I, and the change is
    the smallest in the M_a^-1/2-weighted norm.
    """
    M_a, phi = _check_inputs(M_a, phi_m)
    m_a = 0.5 * (phi.T @ M_a @ phi + (phi.T @ M_a @ phi).T)
    try:
        inv = np.linalg.inv(m_a)
    except np.linalg.LinAlgError:
        raise InputError("measured modes are linearly dependent (singular modal mass)") from None
    P = M_a @ phi
    M = M_a + P @ inv @ (np.eye(phi.shape[1]) - m_a) @ inv @ P.T
    M = 0.5 * (M + M.T)
    if np.linalg.eigvalsh(M)[0] <= 0:
        raise InputError(
            "Berman-Nagy mass update is not positive definite: the measured mode scaling "
            "is far from the model's; use the Baruch stiffness update instead"
        )
    return M


def _scale_to_mass(phi: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Measured shapes scaled to unit modal mass (a prerequisite of Berman & Nagy)."""
    return phi / np.sqrt(np.einsum("ij,ik,kj->j", phi, M, phi))


@dataclass
class UpdateResult:
    """An updated model and how it compares with the initial model and the measurement.

    ``mac`` is MAC(updated, measured) for the measured modes; ``mac_initial`` the same for the
    initial model. ``mode_shapes_*`` are mass-normalised columns.
    """

    M: np.ndarray
    K: np.ndarray
    method: str
    natural_freq_hz_initial: np.ndarray
    natural_freq_hz_measured: np.ndarray
    natural_freq_hz_updated: np.ndarray
    mac: np.ndarray
    mac_initial: np.ndarray
    mode_shapes_initial: np.ndarray
    mode_shapes_measured: np.ndarray
    mode_shapes_updated: np.ndarray
    dofs: list = field(default_factory=list)
    matched_updated: list[int] = field(default_factory=list)
    matched_initial: list[int] = field(default_factory=list)

    @property
    def modes_used(self) -> int:
        return int(self.natural_freq_hz_measured.size)

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "dofs": list(self.dofs),
            "natural_freq_hz_initial": self.natural_freq_hz_initial.tolist(),
            "natural_freq_hz_measured": self.natural_freq_hz_measured.tolist(),
            "natural_freq_hz_updated": self.natural_freq_hz_updated.tolist(),
            "mac": np.diag(self.mac).tolist(),
            "mac_matrix": self.mac.tolist(),
            "mac_initial": np.diag(self.mac_initial).tolist(),
            "updated_mode_of_measured": [i + 1 for i in self.matched_updated],
            "initial_mode_of_measured": [i + 1 for i in self.matched_initial],
            "mode_shapes_updated": self.mode_shapes_updated.T.tolist(),
            "mode_shapes_measured": self.mode_shapes_measured.T.tolist(),
        }


def _modes(K, M):
    lam, phi = sla.eigh(K, M)
    return np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi), phi


def match_by_frequency(freq_model: np.ndarray, freq_meas: np.ndarray) -> list[int]:
    """Index of the model mode nearest each measured frequency (each model mode used once)."""
    free = list(range(len(freq_model)))
    out = []
    for f in np.asarray(freq_meas, dtype=float):
        j = min(free, key=lambda i: abs(freq_model[i] - f))
        free.remove(j)
        out.append(j)
    return out


def _align(phi: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Flip columns of phi so each has a positive dot product with the matching ref column."""
    s = np.sign(np.sum(phi * ref, axis=0))
    s[s == 0] = 1.0
    return phi * s


def update_model(K_a, M_a, phi_m, freq_hz_measured, *, method: str = "baruch",
                 dofs=None) -> UpdateResult:
    """Update (M, K) from measured modes and compare initial / measured / updated models.

    ``method="baruch"`` keeps M_a and updates K (Eqs. 3.15-3.16); ``"berman-nagy"`` first
    corrects M so that the (mass-scaled) measured modes are M-orthonormal, then applies Eq. 3.16
    with the corrected mass. Each measured mode is compared with the updated model's mode at
    its frequency (Baruch reproduces it exactly) and with the initial model's mode nearest in
    frequency, so a measured set that skips a mode is compared correctly.

    Parameters
    ----------
    K_a, M_a : ndarray (n, n)
        Initial stiffness (N/m) and mass (kg).
    phi_m : ndarray (n, m)
        Measured mode shapes, one column per mode (any scaling).
    freq_hz_measured : array_like (m,)
        Measured natural frequencies, Hz.
    method : {"baruch", "berman-nagy"}
        Stiffness update only, or mass first, then stiffness.
    dofs : list, optional
        Floor label of every DOF.

    Returns
    -------
    UpdateResult

    Examples
    --------
    One floor of 1 t measured at 11 Hz, modelled at 10 Hz: the stiffness grows by 1.21.

    >>> import numpy as np
    >>> from shakerdesign.fe_update.baruch import update_model
    >>> K = np.diag([1000.0 * (2 * np.pi * 10.0) ** 2])
    >>> res = update_model(K, np.diag([1000.0]), np.ones((1, 1)), [11.0])
    >>> res.natural_freq_hz_updated.round(6), (res.K / K).round(6)
    (array([11.]), array([[1.21]]))
    """
    M_a, phi = _check_inputs(M_a, phi_m, K_a)
    K_a = np.asarray(K_a, dtype=float)
    m = phi.shape[1]
    f_meas = np.asarray(freq_hz_measured, dtype=float)
    _eigenvalues(f_meas, m)
    if method == "baruch":
        M = M_a.copy()
    elif method in ("berman-nagy", "berman_nagy"):
        M = berman_nagy_mass_update(M_a, _scale_to_mass(phi, M_a))
        method = "berman-nagy"
    else:
        raise InputError(f"update method {method!r}; expected 'baruch' or 'berman-nagy'")
    K = baruch_update(K_a, M, phi, f_meas)
    f0, phi0 = _modes(K_a, M_a)
    f1, phi1 = _modes(K, M)
    i1 = match_by_frequency(f1, f_meas)
    i0 = match_by_frequency(f0, f_meas)
    phi_meas = _align(_scale_to_mass(phi, M), phi1[:, i1])
    ref0 = phi0.copy()
    ref0[:, i0] = phi_meas
    phi0 = _align(phi0, ref0)
    return UpdateResult(
        M=M,
        K=K,
        method=method,
        natural_freq_hz_initial=f0,
        natural_freq_hz_measured=f_meas,
        natural_freq_hz_updated=f1,
        mac=mac(phi1[:, i1], phi_meas),
        mac_initial=mac(phi0[:, i0], phi_meas),
        mode_shapes_initial=phi0,
        mode_shapes_measured=phi_meas,
        mode_shapes_updated=phi1,
        dofs=list(dofs) if dofs is not None else list(range(1, M.shape[0] + 1)),
        matched_updated=i1,
        matched_initial=i0,
    )
