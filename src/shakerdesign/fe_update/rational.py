"""The one rational-fraction engine: Levy's linearisation refined by Sanathanan-Koerner.

Fits H_o(s) = B_o(s) / A(s) for one or more outputs o with one common, monic denominator A of
degree ``na`` and numerators of degree ``nb``, in a normalised variable s = j w / w_ref. Levy
(1959) minimises sum_o sum_k |r_ok (B_o(s_k) - H_ok A(s_k))|^2, which is linear in the
coefficients; Sanathanan & Koerner (1963) repeat it with the row weights divided by the previous
|A(s_k)|, so that the minimised misfit tends to the output error |B/A - H|.

Used by the modal identification's band fits (:mod:`.modal_id`) and by the HMD actuator's
transfer-function fit (:mod:`shakerdesign.model.actuator`, which refines the result further by
Gauss-Newton); each wraps the coefficients in its own result type.
"""

from __future__ import annotations

import numpy as np

__all__ = ["levy_sk"]


def levy_sk(
    s: np.ndarray,
    h: np.ndarray,
    row_weight: np.ndarray,
    nb: int,
    na: int,
    *,
    sk_iterations: int = 5,
    solver: str = "normal",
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
    solver : {"normal", "svd"}
        ``"normal"``: the normal equations built block by block (SVD of the stacked matrix
        only when they are ill-conditioned); ``"svd"``: always the SVD of the dense stacked
        matrix (the earlier implementation, kept for comparison).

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
    nbb = nb + 1
    sk = np.ones(n_f)
    a = np.concatenate([[1.0], np.zeros(na)])
    b = np.zeros((n_out, nbb))
    if solver not in ("normal", "svd"):
        raise ValueError(f"levy_sk: solver {solver!r}; expected 'normal' or 'svd'")
    for _ in range(max(int(sk_iterations), 0) + 1):
        if solver == "svd":
            theta = _dense_solve(s, h, rw / sk[None, :], vb, va, na)
            b = theta[: n_out * nbb].reshape(n_out, nbb)
            a = np.concatenate([[1.0], theta[n_out * nbb:]])
            sk = np.maximum(np.abs(np.polyval(a, s)), 1e-12)
            continue
        # The equations of output o: [W vb, -W H_o va] theta_o = W H_o s^na. The least-squares
        # normal matrix Re(A^H A) is built block by block (each output's rows touch only its
        # own numerator and the shared denominator), which is much cheaper than the dense
        # product of the mostly-zero stacked matrix.
        w2 = (rw / sk[None, :]) ** 2  # (n_out, n_f)
        hva = h[:, :, None] * va[None, :, :]  # (n_out, n_f, na)
        rhs_c = h * s[None, :] ** na  # (n_out, n_f)
        gram = np.zeros((n_par, n_par))
        vec = np.zeros(n_par)
        g_bb = np.einsum("of,fi,fj->oij", w2, vb.conj(), vb).real
        g_ba = -np.einsum("of,fi,ofj->oij", w2, vb.conj(), hva).real
        g_aa = np.einsum("of,ofi,ofj->ij", w2, hva.conj(), hva).real
        v_b = np.einsum("of,fi,of->oi", w2, vb.conj(), rhs_c).real
        v_a = -np.einsum("of,ofi,of->i", w2, hva.conj(), rhs_c).real
        for o in range(n_out):
            sl = slice(o * nbb, (o + 1) * nbb)
            gram[sl, sl] = g_bb[o]
            gram[sl, n_out * nbb:] = g_ba[o]
            gram[n_out * nbb:, sl] = g_ba[o].T
            vec[sl] = v_b[o]
        gram[n_out * nbb:, n_out * nbb:] = g_aa
        vec[n_out * nbb:] = v_a
        # Column scaling keeps the problem well conditioned whatever the FRF's magnitude; the
        # normal equations square the condition number, so beyond cond^2 = 1e10 the dense
        # problem is solved by SVD instead.
        col = np.sqrt(np.maximum(np.diag(gram), 0.0))
        col[col == 0] = 1.0
        scaled = gram / np.outer(col, col)
        eig = np.linalg.eigvalsh(scaled)
        if eig[0] > 1e-10 * eig[-1]:
            theta = np.linalg.solve(scaled, vec / col) / col
        else:
            theta = _dense_solve(s, h, rw / sk[None, :], vb, va, na)
        b = theta[: n_out * nbb].reshape(n_out, nbb)
        a = np.concatenate([[1.0], theta[n_out * nbb:]])
        sk = np.maximum(np.abs(np.polyval(a, s)), 1e-12)
    return b, a


def _dense_solve(s, h, rw, vb, va, na) -> np.ndarray:
    """The same least-squares problem by SVD of the stacked real matrix (ill-conditioned case)."""
    n_out, n_f = h.shape
    nbb = vb.shape[1]
    n_par = n_out * nbb + va.shape[1]
    mat = np.zeros((n_out * n_f, n_par), dtype=complex)
    rhs = np.zeros(n_out * n_f, dtype=complex)
    for o in range(n_out):
        wo = rw[o][:, None]
        rows = slice(o * n_f, (o + 1) * n_f)
        mat[rows, o * nbb:(o + 1) * nbb] = wo * vb
        mat[rows, n_out * nbb:] = -wo * h[o][:, None] * va
        rhs[rows] = wo[:, 0] * h[o] * s**na
    mat_r = np.vstack([mat.real, mat.imag])
    rhs_r = np.concatenate([rhs.real, rhs.imag])
    col = np.linalg.norm(mat_r, axis=0)
    col[col == 0] = 1.0
    return np.linalg.lstsq(mat_r / col, rhs_r, rcond=None)[0] / col
