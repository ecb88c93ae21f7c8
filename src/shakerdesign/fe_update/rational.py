"""The one rational-fraction engine: Levy's linearisation refined by Sanathanan-Koerner.

Fits H_o(s) = B_o(s) / A(s) for one or more outputs o with one common, monic denominator A of
degree ``na`` and numerators of degree ``nb``, in a normalised variable s = j w / w_ref. Levy
(1959) minimises sum_o sum_k |r_ok (B_o(s_k) - H_ok A(s_k))|^2, which is linear in the
coefficients; Sanathanan & Koerner (1963) repeat it with the row weights divided by the previous
|A(s_k)|, so that the minimised misfit tends to the output error |B/A - H|.

Used by the modal identification's band fits (:mod:`.modal_id`) and by the HMD actuator's
transfer-function fit (:mod:`shakerdesign.actuator`, which refines the result further by
Gauss-Newton); each wraps the coefficients in its own result type.
"""

from __future__ import annotations

import numpy as np

__all__ = ["levy_sk"]


def _solve_ls(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares min |a x - b|: normal equations when ``a`` is well conditioned, else SVD.

    The Gram matrix is small (parameters x parameters) and cheap to factor, while the SVD of the
    tall matrix is what costs time; the normal equations square the condition number, so they
    are used only up to cond(a)^2 = 1e10 (8 significant digits kept of 16).
    """
    gram = a.T @ a
    eig = np.linalg.eigvalsh(gram)
    if eig[0] > 1e-10 * eig[-1]:
        return np.linalg.solve(gram, a.T @ b)
    return np.linalg.lstsq(a, b, rcond=None)[0]


def levy_sk(
    s: np.ndarray,
    h: np.ndarray,
    row_weight: np.ndarray,
    nb: int,
    na: int,
    *,
    sk_iterations: int = 5,
) -> tuple[np.ndarray, np.ndarray]:
    """Common-denominator Levy fit with ``sk_iterations`` Sanathanan-Koerner re-weightings.

    Parameters
    ----------
    s : ndarray, complex (n_f,)
        Normalised Laplace variable at the data points (j w / w_ref).
    h : ndarray, complex (n_out, n_f)
        Frequency responses.
    row_weight : ndarray (n_out, n_f)
        Non-negative weight of each equation (the square root of a least-squares weight).
    nb, na : int
        Numerator and denominator degrees.
    sk_iterations : int
        Re-weightings after the first (Levy) solve; 0 gives plain Levy.

    Returns
    -------
    b : ndarray (n_out, nb + 1)
        Numerator coefficients, highest power first.
    a : ndarray (na + 1,)
        Monic denominator coefficients, highest power first.
    """
    s = np.asarray(s, dtype=complex)
    h = np.atleast_2d(np.asarray(h, dtype=complex))
    rw = np.atleast_2d(np.asarray(row_weight, dtype=float))
    n_out, n_f = h.shape
    vb = s[:, None] ** np.arange(nb, -1, -1)  # s^nb ... s^0
    va = s[:, None] ** np.arange(na - 1, -1, -1)  # s^(na-1) ... s^0 (A is monic)
    n_par = n_out * (nb + 1) + na
    sk = np.ones(n_f)
    a = np.concatenate([[1.0], np.zeros(na)])
    b = np.zeros((n_out, nb + 1))
    for _ in range(max(int(sk_iterations), 0) + 1):
        mat = np.zeros((n_out * n_f, n_par), dtype=complex)
        rhs = np.zeros(n_out * n_f, dtype=complex)
        for o in range(n_out):
            wo = (rw[o] / sk)[:, None]
            rows = slice(o * n_f, (o + 1) * n_f)
            mat[rows, o * (nb + 1):(o + 1) * (nb + 1)] = wo * vb
            mat[rows, n_out * (nb + 1):] = -wo * h[o][:, None] * va
            rhs[rows] = wo[:, 0] * h[o] * s**na
        mat_r = np.vstack([mat.real, mat.imag])
        rhs_r = np.concatenate([rhs.real, rhs.imag])
        # Column scaling keeps the problem well conditioned whatever the FRF's magnitude.
        col = np.linalg.norm(mat_r, axis=0)
        col[col == 0] = 1.0
        theta = _solve_ls(mat_r / col, rhs_r) / col
        b = theta[: n_out * (nb + 1)].reshape(n_out, nb + 1)
        a = np.concatenate([[1.0], theta[n_out * (nb + 1):]])
        sk = np.maximum(np.abs(np.polyval(a, s)), 1e-12)
    return b, a
