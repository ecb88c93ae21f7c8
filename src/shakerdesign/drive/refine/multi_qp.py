"""The refinement QP of several exciters: one stacked command vector, every exciter's bounds.

The single-exciter QP of :mod:`.formulations` with m inputs: per time step the variables are
``[z_k (n), v_k (m), e_k (p)]`` (modal states, the m scaled commands, the tracking residuals),

    minimise   w * ( sum_k ||e_k||^2 + reg_u sum_k ||v_k||^2
                     + reg_rate sum_k ||v_{k+1} - v_k||^2 )
    subject to z_0 = 0,  z_{k+1} = A z_k + B v_k,  e_k = Cy z_k + Dy v_k - r_k,
               |v_j[k]| <= vb_j[k],  |v_j[k+1] - v_j[k]| <= dv_j,
               lo_i[k] <= Cb_i z_k + Db_i v_k <= hi_i[k]      (each exciter's stroke, ...)
               Ce z_{L-1} + De v_{L-1} = 0                    (every exciter at rest)

``v_j = u_j / s_j``, ``s_j`` exciter j's command limit (or its warm command's peak), so N and
m/s^2 commands weigh alike. The model is the coupled plant's (:func:`~shakerdesign.model.\
exciter_array.couple_exciters`) in real block-diagonal form, truncated where every input's
response is static over the band (a block is dropped only when the single-input criterion of
:func:`~shakerdesign.drive._truncation.truncate` drops it for each input: dropping a subset of
what each input allows errs less than that input's bound), its DC gain kept as feedthrough.
The KKT matrix is banded as in the single-exciter form: an iteration costs O(N).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from shakerdesign.core.shared_work import shared
from shakerdesign.drive._truncation import block_diagonalize, sparse_block_matrix, truncate
from shakerdesign.drive.refine.formulations import QPCost, QPData, _csc32, hermite_bound_rows
from shakerdesign.drive.refine.problem import auto_band


@dataclass(frozen=True)
class MultiBound:
    """``|c x[k] + d u[k]| <= limit`` (``d``: one entry per input), with its derivative rows
    for the Hermite bound between knots (``between`` points per interval, 0: none)."""

    name: str
    c: np.ndarray
    d: np.ndarray
    limit: float
    c_rate: np.ndarray | None = None
    d_rate: np.ndarray | None = None
    between: int = 0


@dataclass(frozen=True)
class MultiQPModel:
    """The plant at the knots: state matrix, inputs, tracked, bounded and zero-end rows."""

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    D: np.ndarray
    bounded: tuple
    Ce: np.ndarray
    De: np.ndarray
    dt: float


@dataclass
class PreparedMultiQP:
    """The scaled, block-diagonal, truncated model of one multi-exciter QP."""

    u_s: np.ndarray  # (m,) command scales
    row_w: np.ndarray  # (p,) tracking rows' weights
    A: sp.csr_matrix
    B: np.ndarray  # (n_r, m)
    Cy: np.ndarray
    Dy: np.ndarray
    Cb: np.ndarray
    Db: np.ndarray
    Cbr: np.ndarray
    Dbr: np.ndarray
    Ce: np.ndarray
    De: np.ndarray
    between: tuple
    n_full: int
    band_hz: float | None
    error_bound: float


def simulate_inputs(A, B, C, D, V):
    """Outputs and states of ``x[k+1] = A x[k] + B v[k]``, ``y = C x + D v`` from rest.

    Parameters
    ----------
    A : (n, n) array or sparse matrix
    B : (n, m) array
    C, D : (p, n), (p, m) arrays
    V : (m, L) array
        The inputs.

    Returns
    -------
    (Y, X)
        Outputs (p, L) and states (n, L).
    """
    A = A.toarray() if sp.issparse(A) else np.asarray(A)
    BV = np.asarray(B) @ V
    X = np.empty((A.shape[0], V.shape[1]))
    x = np.zeros(A.shape[0])
    for k in range(V.shape[1]):
        X[:, k] = x
        x = A @ x + BV[:, k]
    return C @ X + D @ V, X


def prepare_multi(model: MultiQPModel, r: np.ndarray, w: np.ndarray, u0: np.ndarray,
                  u_s: np.ndarray, *, band_hz, tol: float) -> PreparedMultiQP:
    """Scale (commands by ``u_s``, bounded rows by their limits, tracking rows by the
    reference's RMS), block-diagonalise, truncate and scale the modal states by their RMS
    response to the warm commands.

    Parameters
    ----------
    model : MultiQPModel
        The plant at the knots with its tracked, bounded and zero-end rows.
    r : (p, L) array
        References at the knots.
    w : (p,) array
        Target weights.
    u0 : (m, L) array
        Warm commands at the knots (their spectra judge the truncation).
    u_s : (m,) array
        Command scales.
    band_hz : float, "auto" or None
        Band of the truncation (:class:`~.options.RefineOptions`).
    tol : float
        The truncation's allowed error.

    Returns
    -------
    PreparedMultiQP
    """
    Ad, Bd, dt = model.Ad, model.Bd, model.dt
    n, m = Bd.shape
    L = r.shape[1]
    ref_energy = float(np.sum(w * np.sum(r**2, axis=1))) or float(np.sum(w)) * L
    rms = np.sqrt(ref_energy / (L * np.sum(w)))
    row_w = np.sqrt(w / np.sum(w)) / rms
    B_v = Bd * u_s[None, :]
    Cy, Dy = row_w[:, None] * model.C, row_w[:, None] * model.D * u_s[None, :]
    bs = model.bounded
    inv = np.array([1.0 / b.limit for b in bs])
    Cb = np.array([b.c for b in bs]).reshape(-1, n) * inv[:, None] if bs else np.zeros((0, n))
    Db = np.array([b.d for b in bs]).reshape(-1, m) * inv[:, None] * u_s[None, :] \
        if bs else np.zeros((0, m))
    Cbr = np.array([np.zeros(n) if b.c_rate is None else b.c_rate for b in bs]).reshape(-1, n)
    Dbr = np.array([np.zeros(m) if b.d_rate is None else b.d_rate for b in bs]).reshape(-1, m)
    if bs:
        Cbr, Dbr = Cbr * inv[:, None], Dbr * inv[:, None] * u_s[None, :]
    De = model.De * u_s[None, :]
    form = shared("block_diagonal", (Ad,), lambda: block_diagonalize(Ad))
    Bm = form.Tinv @ B_v
    rows = np.vstack([Cy, Cb, model.Ce, Cbr]) @ form.T
    drows = np.vstack([Dy, Db, De, Dbr])
    band = auto_band(r, w, dt) if band_hz == "auto" else (
        None if band_hz is None else float(band_hz))
    v0 = u0 / u_s[:, None]
    dropped: set | None = None
    bound = 0.0
    for j in range(m):
        spectrum = (np.fft.rfftfreq(L, dt), np.abs(np.fft.rfft(v0[j]))) if np.any(v0[j]) \
            else None
        tm = truncate(form, Bm[:, j], rows, drows[:, j], dt=dt, band_hz=band, tol=tol,
                      input_spectrum=spectrum)
        dropped = set(tm.dropped) if dropped is None else dropped & set(tm.dropped)
        bound = max(bound, float(np.max(tm.error_bound, initial=0.0)))
    dropped = dropped or set()
    kept = [i for i in range(len(form.blocks)) if i not in dropped]
    D_eff = drows.copy()
    for i in sorted(dropped):
        blk, sl = form.blocks[i], form.slices[i]
        D_eff += (rows[:, sl] @ np.linalg.solve(np.eye(blk.shape[0]) - blk, Bm[sl])).real
    idx = np.asarray(np.concatenate([np.arange(form.n)[form.slices[i]] for i in kept])
                     if kept else [], dtype=int)
    A_k = sparse_block_matrix([form.blocks[i] for i in kept])
    B_k, C_k = Bm[idx], rows[:, idx]
    # each modal state scaled by its RMS response to the warm commands (else unit scale)
    _, Z = simulate_inputs(A_k, B_k, C_k[:1], D_eff[:1], v0)
    scale = np.sqrt(np.mean(Z**2, axis=1))
    scale = np.where(scale > 0, scale, 1.0)
    A_s = A_k.multiply(1.0 / scale[:, None]).multiply(scale[None, :]).tocsr()
    Cs = C_k * scale[None, :]
    p, nb, ne = Cy.shape[0], Cb.shape[0], model.Ce.shape[0]
    e0, r0 = p + nb, p + nb + ne
    return PreparedMultiQP(u_s, row_w, A_s, B_k / scale[:, None], Cs[:p], D_eff[:p],
                           Cs[p:e0], D_eff[p:e0], Cs[r0:], D_eff[r0:], Cs[e0:r0],
                           D_eff[e0:r0], tuple(int(b.between) for b in bs), n, band, bound)


@dataclass(frozen=True)
class MultiQPBounds:
    """One solve's bounds in scaled units: ``vb`` (m, L) on |v_j[k]|, ``dv`` (m,) on its
    increments (None: none), ``lo``/``hi`` (nb, L) on the bounded rows."""

    vb: np.ndarray
    dv: np.ndarray | None
    lo: np.ndarray
    hi: np.ndarray


def multi_sparse_qp(pm: PreparedMultiQP, r_s: np.ndarray, bounds: MultiQPBounds,
                    cost: QPCost, h: float) -> QPData:
    """OSQP/CLARABEL data of the stacked QP (see the module docstring).

    Parameters
    ----------
    pm : PreparedMultiQP
    r_s : (p, L) array
        Scaled references.
    bounds : MultiQPBounds
    cost : QPCost
    h : float
        Knot step, s (the Hermite bound's derivative rows).

    Returns
    -------
    QPData
        The matrices the solvers read; its ``split`` is the single-input one: use
        :func:`commands_of` for the m commands.
    """
    A_m, B_m, Cy, Dy = pm.A, pm.B, pm.Cy, pm.Dy
    n, m = B_m.shape
    p, L = Cy.shape[0], r_s.shape[1]
    s = n + m + p
    diag = np.concatenate([np.zeros(n), np.full(m, cost.reg_u), np.ones(p)])
    P = sp.diags(np.tile(diag, L))
    sel = [sp.csr_matrix((np.ones(L), (np.arange(L), np.arange(L) * s + n + j)),
                         shape=(L, L * s)) for j in range(m)]
    Dif = sp.diags([-np.ones(L - 1), np.ones(L - 1)], [0, 1], shape=(L - 1, L))
    if cost.reg_rate > 0 and L > 1:
        for Sv in sel:
            P = P + cost.reg_rate * (Sv.T @ (Dif.T @ Dif) @ Sv)
    P = _csc32(sp.triu(2.0 * cost.weight * P, format="csc"))
    blocks, lo, hi, rows_bounded = [], [], [], []
    sel_z = sp.hstack([sp.identity(n), sp.csr_matrix((n, m + p))])
    step = sp.hstack([sp.csr_matrix(A_m), sp.csr_matrix(B_m), sp.csr_matrix((n, p))])
    shift = sp.diags(np.ones(L - 1), -1, shape=(L, L))
    blocks.append(sp.kron(sp.identity(L), sel_z) - sp.kron(shift, step))
    lo.append(np.zeros(n * L))
    hi.append(np.zeros(n * L))
    blocks.append(sp.kron(sp.identity(L), sp.csr_matrix(np.hstack([Cy, Dy, -np.eye(p)]))))
    lo.append(r_s.T.reshape(-1))
    hi.append(r_s.T.reshape(-1))
    for j, Sv in enumerate(sel):
        blocks.append(Sv)
        lo.append(-bounds.vb[j])
        hi.append(bounds.vb[j])
        if bounds.dv is not None and np.isfinite(bounds.dv[j]) and L > 1:
            blocks.append(Dif @ Sv)
            lo.append(np.full(L - 1, -bounds.dv[j]))
            hi.append(np.full(L - 1, bounds.dv[j]))
    start = sum(b.shape[0] for b in blocks)
    for i in range(pm.Cb.shape[0]):
        val = np.concatenate([pm.Cb[i], pm.Db[i], np.zeros(p)])
        blocks.append(sp.kron(sp.identity(L), sp.csr_matrix(val[None, :])))
        lo.append(bounds.lo[i])
        hi.append(bounds.hi[i])
        rows_bounded.append(slice(start, start + L))
        start += L
        count = pm.between[i]
        if not count or L < 2:
            continue
        # the bound on the output's cubic Hermite interpolant between the knots
        der = h * np.concatenate([pm.Cbr[i], pm.Dbr[i], np.zeros(p)])
        rows, lo_r, hi_r = hermite_bound_rows(val, der, bounds.lo[i], bounds.hi[i], count)
        blocks += rows
        lo += lo_r
        hi += hi_r
        start += count * (L - 1)
    if pm.Ce.shape[0]:
        last = sp.csr_matrix(([1.0], ([0], [L - 1])), shape=(1, L))
        blocks.append(sp.kron(last, sp.csr_matrix(np.hstack([pm.Ce, pm.De,
                                                             np.zeros((pm.Ce.shape[0], p))]))))
        lo.append(np.zeros(pm.Ce.shape[0]))
        hi.append(np.zeros(pm.Ce.shape[0]))
    A = _csc32(sp.vstack(blocks, format="csc"))
    return QPData(P, np.zeros(L * s), A, np.concatenate(lo), np.concatenate(hi), n, p, L,
                  rows_bounded)


def commands_of(x: np.ndarray, pm: PreparedMultiQP, L: int) -> np.ndarray:
    """The m scaled commands (m, L) from the stacked solution."""
    n, m = pm.B.shape
    X = np.asarray(x).reshape(L, n + m + pm.Cy.shape[0])
    return X[:, n : n + m].T


def warm_point(pm: PreparedMultiQP, r_s: np.ndarray, v0: np.ndarray) -> np.ndarray:
    """The stacked vector of the warm commands ``v0`` (m, L): states, commands, residuals."""
    Y, Z = simulate_inputs(pm.A, pm.B, pm.Cy, pm.Dy, v0)
    return np.column_stack([Z.T, v0.T, (Y - r_s).T]).reshape(-1)
