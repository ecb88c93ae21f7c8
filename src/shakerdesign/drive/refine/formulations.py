"""The refinement QP written out: the sparse modal state-space form and the dense reference.

Both minimise (module :mod:`.problem` scales every quantity)

    w * ( sum_k ||Cy z[k] + dy v[k] - r[k]||^2 + reg_u sum_k v[k]^2
          + reg_rate sum_k (v[k+1] - v[k])^2 )

subject to the dynamics, ``|v[k]| <= vb[k]``, ``|v[k+1] - v[k]| <= dv_max``,
``lo_j[k] <= Cb_j z[k] + db_j v[k] <= hi_j[k]`` and ``Ce z[L-1] + de v[L-1] = 0``.

:func:`sparse_qp` builds ``(P, q, A, l, u)`` directly with scipy.sparse, variables ordered by
time, ``x = [z_0, v_0, e_0, z_1, v_1, e_1, ...]`` (states, command, tracking residuals): with n
modal states and p targets every step adds n + 1 + p variables and O(n p) nonzeros
(block-diagonal dynamics), so the KKT matrix is banded and an iteration of either solver (an
ADMM step of OSQP, a Newton step of CLARABEL) costs O(N) — linear in the record length.
:func:`dense_problem` is the cvxpy impulse-response (Markov-parameter) form, N x N per output,
for short records and tests only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp


@dataclass
class QPData:
    """``min 1/2 x'Px + q'x  s.t.  l <= A x <= u`` (P upper triangular) and where v sits in x."""

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    l: np.ndarray
    u: np.ndarray
    n_states: int
    n_track: int
    n_steps: int
    rows_bounded: list[slice]  # rows of A of each bounded output

    @property
    def v_index(self) -> np.ndarray:
        s = self.n_states + 1 + self.n_track
        return np.arange(self.n_steps) * s + self.n_states

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Z (n, L), v (L,)) from the stacked solution."""
        X = np.asarray(x).reshape(self.n_steps, self.n_states + 1 + self.n_track)
        return X[:, : self.n_states].T, X[:, self.n_states]

    def stack(self, Z: np.ndarray, v: np.ndarray, E: np.ndarray) -> np.ndarray:
        """The stacked vector of states (n, L), command (L,) and residuals (p, L)."""
        return np.column_stack([np.asarray(Z).T, np.asarray(v), np.asarray(E).T]).reshape(-1)


def _csc32(M) -> sp.csc_matrix:
    # OSQP's C interface takes int32 indices
    M = sp.csc_matrix(M)
    M.sum_duplicates()
    return sp.csc_matrix((M.data, M.indices.astype(np.int32), M.indptr.astype(np.int32)),
                         shape=M.shape)


@dataclass(frozen=True)
class QPBounds:
    """The bounds of one solve, in scaled units (see the module docstring).

    Attributes
    ----------
    vb : (L,) ndarray
        Bound on |v[k]| (inf: none; 0: v[k] = 0).
    dv_max : float or None
        Bound on |v[k+1] - v[k]|.
    lo, hi : (nb, L) ndarray
        Lower and upper bounds of the bounded rows (normally -1 and 1).
    """

    vb: np.ndarray
    dv_max: float | None
    lo: np.ndarray
    hi: np.ndarray


@dataclass(frozen=True)
class QPCost:
    """The objective's weight and regularisation of the scaled command and its increments."""

    reg_u: float
    reg_rate: float
    weight: float


class QPModel(Protocol):
    """The scaled model one QP is written on (the prepared model of :mod:`.problem`).

    ``A`` (n, n) sparse, ``b`` (n,): the scaled block-diagonal state matrix and its input
    column; ``Cy``, ``dy`` (p, n), (p,): the tracking rows (scaled and weighted); ``Cb``,
    ``db`` (nb, n), (nb,): the bounded rows divided by their limits; ``Cbr``, ``dbr``: their
    derivative rows; ``Ce``, ``de`` (ne, n), (ne,): rows that must be zero at the last step.
    """

    A: Any
    b: np.ndarray
    Cy: np.ndarray
    dy: np.ndarray
    Cb: np.ndarray
    db: np.ndarray
    Cbr: np.ndarray
    dbr: np.ndarray
    Ce: np.ndarray
    de: np.ndarray


def hermite_bound_rows(val: np.ndarray, der: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray,
                       count: int) -> tuple[list, list, list]:
    """The rows bounding one output's cubic Hermite interpolant between the knots (see
    OutputBound), shared by the single and the multi-exciter QP.

    Parameters
    ----------
    val : (n_x,) array
        The output at a knot as a row on one knot's decision variables.
    der : (n_x,) array
        Its derivative times the knot interval, the same way.
    lo_b, hi_b : (L,) array
        The output's bounds at the knots; between two knots the tighter of the two holds.
    count : int
        Points bounded inside each of the L − 1 intervals.

    Returns
    -------
    blocks, lo, hi : list
        One sparse block of L − 1 rows per point, over the L knots' variables, and its bounds.
    """
    L = lo_b.size
    S0 = sp.hstack([sp.identity(L - 1), sp.csr_matrix((L - 1, 1))])
    S1 = sp.hstack([sp.csr_matrix((L - 1, 1)), sp.identity(L - 1)])
    lo_i = np.maximum(lo_b[:-1], lo_b[1:])
    hi_i = np.minimum(hi_b[:-1], hi_b[1:])
    blocks, lo, hi = [], [], []
    for i in range(1, count + 1):
        t = i / (count + 1)
        h00, h10 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t
        h01, h11 = -2 * t**3 + 3 * t**2, t**3 - t**2
        blocks.append(sp.kron(S0, sp.csr_matrix((h00 * val + h10 * der)[None, :]))
                      + sp.kron(S1, sp.csr_matrix((h01 * val + h11 * der)[None, :])))
        lo.append(lo_i)
        hi.append(hi_i)
    return blocks, lo, hi


def sparse_qp(model: QPModel, r, bounds: QPBounds, cost: QPCost, between=None) -> QPData:
    """OSQP data of the sparse formulation (see the module docstring).

    Parameters
    ----------
    model : QPModel
        The scaled model (states, tracked, bounded and zero-end rows).
    r : (p, L) ndarray
        References (scaled and weighted).
    bounds : QPBounds
    cost : QPCost
    between : (counts, h), optional
        How many points inside each interval to bound on the bounded outputs' cubic Hermite
        interpolant (through ``model.Cbr``, ``model.dbr``; 0: none), and the step h, s.

    Returns
    -------
    QPData
    """
    A_m, b_m, Cy, dy = model.A, model.b, model.Cy, model.dy
    Cb, db, Ce, de = model.Cb, model.db, model.Ce, model.de
    vb, dv_max, bounds_lo, bounds_hi = bounds.vb, bounds.dv_max, bounds.lo, bounds.hi
    reg_u, reg_rate, weight = cost.reg_u, cost.reg_rate, cost.weight
    n, L = b_m.size, r.shape[1]
    p = Cy.shape[0]
    s = n + 1 + p
    # variables per step [z_k (n), v_k, e_k (p)], e_k = Cy z_k + dy v_k - r_k (a constraint),
    # so P is diagonal but for the rate term: the objective is sum e^2 + reg_u v^2 + rate
    diag = np.concatenate([np.zeros(n), [reg_u], np.ones(p)])
    P = sp.diags(np.tile(diag, L))
    Sv = sp.csr_matrix((np.ones(L), (np.arange(L), np.arange(L) * s + n)), shape=(L, L * s))
    if reg_rate > 0 and L > 1:
        D = sp.diags([-np.ones(L - 1), np.ones(L - 1)], [0, 1], shape=(L - 1, L))
        P = P + reg_rate * (Sv.T @ (D.T @ D) @ Sv)
    P = _csc32(sp.triu(2.0 * weight * P, format="csc"))
    q = np.zeros(L * s)

    blocks, lo, hi, rows_bounded = [], [], [], []
    # dynamics: z_0 = 0, z_{k+1} - A z_k - b v_k = 0
    sel_z = sp.hstack([sp.identity(n), sp.csr_matrix((n, 1 + p))])
    step = sp.hstack([sp.csr_matrix(A_m), sp.csr_matrix(b_m.reshape(-1, 1)),
                      sp.csr_matrix((n, p))])
    shift = sp.diags(np.ones(L - 1), -1, shape=(L, L))
    blocks.append(sp.kron(sp.identity(L), sel_z) - sp.kron(shift, step))
    lo.append(np.zeros(n * L))
    hi.append(np.zeros(n * L))
    # residuals: Cy z_k + dy v_k - e_k = r_k
    blocks.append(sp.kron(sp.identity(L), sp.csr_matrix(np.hstack([Cy, dy[:, None],
                                                                   -np.eye(p)]))))
    lo.append(r.T.reshape(-1))
    hi.append(r.T.reshape(-1))
    # command bounds (one row per step; also carries v = 0 at the ends)
    blocks.append(Sv)
    lo.append(-vb)
    hi.append(vb)
    if dv_max is not None and L > 1:
        D = sp.diags([-np.ones(L - 1), np.ones(L - 1)], [0, 1], shape=(L - 1, L))
        blocks.append(D @ Sv)
        lo.append(np.full(L - 1, -dv_max))
        hi.append(np.full(L - 1, dv_max))
    start = sum(b.shape[0] for b in blocks)
    for j in range(Cb.shape[0]):
        row = sp.csr_matrix(np.concatenate([Cb[j], [db[j]], np.zeros(p)])[None, :])
        blocks.append(sp.kron(sp.identity(L), row))
        lo.append(bounds_lo[j])
        hi.append(bounds_hi[j])
        rows_bounded.append(slice(start, start + L))
        start += L
    if between is not None and L > 1:
        Cbr, dbr = model.Cbr, model.dbr
        counts, h = between
        for j, count in enumerate(counts):
            if not count:
                continue
            val = np.concatenate([Cb[j], [db[j]], np.zeros(p)])
            der = h * np.concatenate([Cbr[j], [dbr[j]], np.zeros(p)])
            rows, lo_r, hi_r = hermite_bound_rows(val, der, bounds_lo[j], bounds_hi[j], count)
            blocks += rows
            lo += lo_r
            hi += hi_r
            start += count * (L - 1)
    if Ce.shape[0]:
        last = sp.csr_matrix(([1.0], ([0], [L - 1])), shape=(1, L))
        blocks.append(sp.kron(last, sp.csr_matrix(np.hstack([Ce, de[:, None],
                                                             np.zeros((Ce.shape[0], p))]))))
        lo.append(np.zeros(Ce.shape[0]))
        hi.append(np.zeros(Ce.shape[0]))
    A = _csc32(sp.vstack(blocks, format="csc"))
    return QPData(P, q, A, np.concatenate(lo), np.concatenate(hi), n, p, L, rows_bounded)


def toeplitz_rows(A, B, C, D, N: int) -> list[np.ndarray]:
    """Lower-triangular Toeplitz matrices of the Markov parameters of every output row.

    Parameters
    ----------
    A, B, C, D : arrays
        The discrete state-space model (one input).
    N : int
        Number of samples.

    Returns
    -------
    list of (N, N) ndarray
        One matrix per output row: its response to the input sequence is ``T @ u``.
    """
    A = A.toarray() if sp.issparse(A) else np.asarray(A)
    h = np.empty((C.shape[0], N))
    h[:, 0] = D
    x = np.asarray(B, dtype=float).copy()
    for k in range(1, N):
        h[:, k] = C @ x
        x = A @ x
    return [sla.toeplitz(h[i], np.zeros(N)) for i in range(C.shape[0])]


def dense_problem(Gy, Gb, Ge, r, bounds: QPBounds, cost: QPCost):
    """cvxpy problem of the dense formulation: outputs = Toeplitz(Markov parameters) @ v.

    Parameters
    ----------
    Gy, Gb, Ge : lists of (N, N) ndarray
        Toeplitz matrices of the tracked, bounded and zero-end rows.
    r : (p, N) ndarray
        References.
    bounds, cost
        As in :func:`sparse_qp`.

    Returns
    -------
    (cvxpy.Problem, cvxpy.Variable)
        The problem and its command variable.
    """
    import cvxpy as cp

    vb, dv_max, bounds_lo, bounds_hi = bounds.vb, bounds.dv_max, bounds.lo, bounds.hi
    reg_u, reg_rate, weight = cost.reg_u, cost.reg_rate, cost.weight
    p, N = r.shape
    v = cp.Variable(N)
    cons = [v <= vb, v >= -vb]
    if dv_max is not None:
        cons += [cp.diff(v) <= dv_max, cp.diff(v) >= -dv_max]
    for j, G in enumerate(Gb):
        cons += [G @ v <= bounds_hi[j], G @ v >= bounds_lo[j]]
    for G in Ge:
        cons.append(G[N - 1] @ v == 0)
    track = sum(cp.sum_squares(Gy[i] @ v - r[i]) for i in range(p))
    obj = weight * (track + reg_u * cp.sum_squares(v) + reg_rate * cp.sum_squares(cp.diff(v)))
    return cp.Problem(cp.Minimize(obj), cons), v
