"""Real block-diagonal (modal) form of a discrete state space, and modal truncation.

The QP refinement (:mod:`shakerdesign.drive.refine`) writes the dynamics of every time step as a
constraint ``z[k+1] = A z[k] + b u[k]``. In the physical coordinates of a building ``A`` is dense
(n x n per step), so the constraint matrix of a full record would hold N n^2 entries; in modal
coordinates ``A`` is block diagonal with 1x1 and 2x2 blocks and the constraint matrix stays at
about 3 N n entries. A plant coupled to a linear mass shaker has a rigid-body double integrator
(the shaker mass is held by the actuator only), so ``A`` has a Jordan block at eigenvalue 1 and is
not diagonalisable: an eigen-decomposition would return two parallel eigenvectors. The
decomposition here therefore never asks for eigenvectors. It orders a real Schur form by clusters
of eigenvalues and decouples the clusters by Sylvester equations, so a defective cluster simply
stays one small dense block (Golub & Van Loan, Matrix Computations, 4th ed., §7.6.3, "block
diagonalization").

Modal truncation drops blocks whose response over the band of interest is indistinguishable from
their static (DC) response, and keeps that static response as a feedthrough term: the discrete
analogue of the mode-acceleration method. The error it makes is bounded, block by block, in the
frequency domain, and is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp


@dataclass
class BlockDiagonalForm:
    """``A = T @ blkdiag(blocks) @ Tinv``; ``slices[i]`` are the state indices of ``blocks[i]``.

    ``eigenvalues[i]`` are the eigenvalues of ``blocks[i]`` (for the truncation criterion).
    """

    blocks: list[np.ndarray]
    slices: list[slice]
    T: np.ndarray
    Tinv: np.ndarray
    eigenvalues: list[np.ndarray]

    @property
    def n(self) -> int:
        return self.T.shape[0]

    def dense(self) -> np.ndarray:
        return sla.block_diag(*self.blocks) if self.blocks else np.zeros((0, 0))


def _clusters(eig: np.ndarray, tol: float) -> np.ndarray:
    """Cluster label of each eigenvalue; a complex eigenvalue and its conjugate share a label.

    Two eigenvalues closer than ``tol * max(1, |lambda|)`` join one cluster (transitively): a
    Sylvester decoupling between them would be ill conditioned, and a Jordan block (computed as
    two eigenvalues differing by about sqrt(eps)) must stay together.
    """
    n = eig.size
    key = eig.real + 1j * np.abs(eig.imag)  # fold conjugates onto the upper half plane
    parent = np.arange(n)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    scale = np.maximum(1.0, np.abs(key))
    for i in range(n):
        close = np.nonzero(np.abs(key - key[i]) <= tol * scale)[0]
        for j in close:
            ri, rj = find(i), find(j)
            if ri != rj:
                parent[rj] = ri
    roots = np.array([find(i) for i in range(n)])
    _, labels = np.unique(roots, return_inverse=True)
    return labels


def _split_schur(S, first_labels, label_of):
    """Similarity splitting ``S`` into (eigenvalues in ``first_labels``, the rest).

    Returns ``(S1, S2, V1, V2, W1, W2)`` with ``S [V1 V2] = [V1 V2] diag(S1, S2)`` and
    ``[W1; W2] = [V1 V2]^-1``: a sorted real Schur form ``[[T11, T12], [0, T22]]`` whose coupling
    ``T12`` is removed by ``[[I, X], [0, I]]``, ``T11 X - X T22 = -T12`` (a Sylvester equation).
    """
    T, Q, k1 = sla.schur(S, output="real", sort=lambda re, im: label_of(re, im) in first_labels)
    T11, T12, T22 = T[:k1, :k1], T[:k1, k1:], T[k1:, k1:]
    X = sla.solve_sylvester(T11, -T22, -T12)
    V1, V2 = Q[:, :k1], Q[:, :k1] @ X + Q[:, k1:]
    W1, W2 = Q[:, :k1].T - X @ Q[:, k1:].T, Q[:, k1:].T
    return T11, T22, V1, V2, W1, W2


def block_diagonalize(A: np.ndarray, cluster_tol: float = 1e-5) -> BlockDiagonalForm:
    """Real block-diagonal similarity of ``A``, one block per eigenvalue cluster.

    Parameters
    ----------
    A : (n, n) ndarray
        Real square matrix (a discrete state matrix); may be defective.
    cluster_tol : float
        Relative distance below which eigenvalues are kept in one block (see :func:`_clusters`).

    Returns
    -------
    BlockDiagonalForm
        With ``T @ blkdiag(blocks) @ Tinv == A`` to rounding (checked by the caller on outputs).

    Notes
    -----
    Simple eigenvalues (a real one or a conjugate pair alone in its cluster) get 1x1 or real 2x2
    blocks from the eigenvectors: for ``A (v_r + i v_i) = (s + i w)(v_r + i v_i)``,
    ``A [v_r, v_i] = [v_r, v_i] [[s, w], [-w, s]]``. Clustered eigenvalues (a Jordan block, a
    repeated mode) have no reliable eigenvectors; a sorted Schur form and a Sylvester equation
    first split them off as one invariant subspace, which is then split cluster by cluster the
    same way.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if n == 0:
        return BlockDiagonalForm([], [], np.zeros((0, 0)), np.zeros((0, 0)), [])
    eig = np.linalg.eigvals(A)
    labels = _clusters(eig, cluster_tol)
    key = eig.real + 1j * np.abs(eig.imag)
    counts = np.bincount(labels)
    # a cluster is simple if it is one real eigenvalue or one conjugate pair whose members are
    # themselves well apart (a Jordan block at 1 may come out as 1 +- 1e-8 i: not simple)
    multi = set()
    for c in range(counts.size):
        members = eig[labels == c]
        if members.size == 1:
            continue
        pair = members.size == 2 and abs(members[0].imag) > cluster_tol * max(1.0, abs(members[0]))
        if not pair:
            multi.add(c)

    def label_of(re, im):
        return labels[np.argmin(np.abs(key - (re + 1j * abs(im))))]

    blocks: list[np.ndarray] = []
    bases: list[np.ndarray] = []
    left: list[np.ndarray] = []
    if multi and len(multi) < counts.size:
        S1, S2, V1, V2, W1, W2 = _split_schur(A, multi, label_of)
        parts = [(S1, V1, W1, True), (S2, V2, W2, False)]
    else:
        parts = [(A, np.eye(n), np.eye(n), bool(multi))]
    for S, V, W, clustered in parts:
        if clustered:
            members = sorted({int(label_of(e.real, e.imag)) for e in np.linalg.eigvals(S)})
            stack = [(S, V, W, members)]
            while stack:
                S_, V_, W_, mem = stack.pop()
                if len(mem) == 1:
                    blocks.append(S_)
                    bases.append(V_)
                    left.append(W_)
                    continue
                first = set(mem[: len(mem) // 2])
                S1, S2, V1, V2, W1, W2 = _split_schur(S_, first, label_of)
                stack.append((S2, V_ @ V2, W2 @ W_, [m for m in mem if m not in first]))
                stack.append((S1, V_ @ V1, W1 @ W_, [m for m in mem if m in first]))
            continue
        lam, vec = np.linalg.eig(S)
        cols, blks = [], []
        for j in np.argsort(-np.abs(lam), kind="stable"):
            if lam[j].imag < 0:
                continue
            if lam[j].imag == 0:
                cols.append(vec[:, j : j + 1].real)
                blks.append(np.array([[lam[j].real]]))
            else:
                cols.append(np.column_stack([vec[:, j].real, vec[:, j].imag]))
                sg, om = lam[j].real, lam[j].imag
                blks.append(np.array([[sg, om], [-om, sg]]))
        # orthonormal columns within each block ([v_r, v_i] can be nearly parallel): with
        # [v_r, v_i] = Q R the block becomes R blk R^-1, still 2x2, and the basis well conditioned
        for jc, col in enumerate(cols):
            qm, rr = np.linalg.qr(col)
            cols[jc] = qm
            blks[jc] = rr @ blks[jc] @ np.linalg.inv(rr)
        R = np.hstack(cols)
        Rinv = np.linalg.inv(R)
        Vs, Ws = V @ R, Rinv @ W
        start = 0
        for blk in blks:
            k = blk.shape[0]
            blocks.append(blk)
            bases.append(Vs[:, start : start + k])
            left.append(Ws[start : start + k])
            start += k

    # order blocks by decreasing spectral radius: slow modes first, reproducibly
    radius = [np.max(np.abs(np.linalg.eigvals(b))) for b in blocks]
    order = np.argsort(-np.asarray(radius), kind="stable")
    blocks = [blocks[i] for i in order]
    T = np.hstack([bases[i] for i in order])
    Tinv = np.vstack([left[i] for i in order])
    slices, start = [], 0
    for blk in blocks:
        slices.append(slice(start, start + blk.shape[0]))
        start += blk.shape[0]
    eigs = [np.linalg.eigvals(b) for b in blocks]
    return BlockDiagonalForm(blocks, slices, T, Tinv, eigs)


def sparse_block_matrix(blocks: list[np.ndarray]) -> sp.csr_matrix:
    """The block-diagonal matrix as scipy.sparse (what keeps cvxpy's kron(I, A) small)."""
    if not blocks:
        return sp.csr_matrix((0, 0))
    return sp.block_diag(blocks, format="csr")


@dataclass
class TruncatedModel:
    """A block-diagonal model after truncation: ``z[k+1] = A z[k] + B u[k]``, ``y = C z + D u``.

    ``kept`` are the indices of the kept blocks; ``error_bound`` is, per output row, the bound on
    ``max_f |H(f) - H_trunc(f)|`` over the band, relative to ``max_f |H(f)|`` over the band.
    """

    A: sp.csr_matrix
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    kept: list[int]
    dropped: list[int]
    error_bound: np.ndarray
    block_sizes: list[int]


def _resolvent_times(blk: np.ndarray, b: np.ndarray, zs: np.ndarray) -> np.ndarray:
    """``(z I - blk)^-1 b`` for every z, as a (k, len(zs)) array.

    Small blocks: one batched solve. Larger (clustered) blocks: their complex Schur form
    ``blk = Q T Q^H`` once, then one triangular solve per z, O(k^2) instead of O(k^3).
    """
    k = blk.shape[0]
    if k > 4:
        T, Q = sla.schur(blk.astype(complex), output="complex")
        c = Q.conj().T @ b
        eye = np.eye(k)
        cols = [sla.solve_triangular(z * eye - T, c) for z in zs]
        return Q @ np.array(cols).T
    M = zs[:, None, None] * np.eye(k)[None] - blk[None]
    return np.linalg.solve(M, np.broadcast_to(b, (zs.size, k))[..., None])[..., 0].T


#: Frequencies on the band at which a block's response is compared with its static gain.
TRUNCATION_FREQUENCIES = 400


def truncate(
    form: BlockDiagonalForm,
    Bm: np.ndarray,
    Cm: np.ndarray,
    D: np.ndarray,
    *,
    dt: float,
    band_hz: float | None,
    tol: float,
    input_spectrum: tuple[np.ndarray, np.ndarray] | None = None,
) -> TruncatedModel:
    """Drop blocks whose band-limited response is static to within ``tol``; keep their DC gain.

    Parameters
    ----------
    form : BlockDiagonalForm
    Bm : (n,) ndarray
        Input column in block coordinates (``Tinv @ B``).
    Cm : (p, n) ndarray
        Output rows in block coordinates (``C @ T``), for every output the QP uses.
    D : (p,) ndarray
        Feedthrough.
    dt : float
        Sample time, s.
    band_hz : float or None
        Upper edge of the band of interest, Hz. None keeps every block.
    tol : float
        Allowed error per output over the band, relative to the output's peak gain there (or,
        with ``input_spectrum``, relative to the output's RMS under that input).
    input_spectrum : (freq_hz, amplitude), optional
        An input's amplitude spectrum (e.g. ``rfftfreq``, ``|rfft(u)|``): the error is then the
        relative RMS of the output error under that input, ``||dH U|| / ||H U||`` on the band,
        instead of the worst frequency relative to the peak gain.

    Returns
    -------
    TruncatedModel

    Notes
    -----
    A block ``(A_i, b_i, c_i)`` contributes ``H_i(z) = c_i (zI - A_i)^-1 b_i``. Replacing it by
    its DC gain ``H_i(1)`` errs by ``|H_i(e^{j w dt}) - H_i(1)|`` at w; the errors of the dropped
    blocks add (triangle inequality), so blocks are dropped smallest error first while the summed
    error stays below ``tol`` times the output's peak gain ``max_w |H(e^{j w dt})|`` on the band.
    Blocks with an eigenvalue at (or within 1e-6 of) 1 have no DC gain and are always kept.
    """
    nb = len(form.blocks)
    p = Cm.shape[0]
    if band_hz is None or nb == 0:
        kept = list(range(nb))
        dropped: list[int] = []
        err = np.zeros(p)
    else:
        freq = np.linspace(0.0, min(band_hz, 0.5 / dt), TRUNCATION_FREQUENCIES)
        zs = np.exp(1j * 2 * np.pi * freq * dt)
        H_blocks = np.zeros((nb, p, TRUNCATION_FREQUENCIES), dtype=complex)
        dc = np.zeros((nb, p))
        static_ok = np.ones(nb, dtype=bool)
        for i, (blk, sl) in enumerate(zip(form.blocks, form.slices, strict=True)):
            k = blk.shape[0]
            b, c = Bm[sl], Cm[:, sl]
            if np.min(np.abs(form.eigenvalues[i] - 1.0)) < 1e-6:
                static_ok[i] = False
                continue
            H_blocks[i] = c @ _resolvent_times(blk, b, zs)
            dc[i] = (c @ np.linalg.solve(np.eye(k) - blk, b)).real
        H_total = H_blocks.sum(axis=0) + D[:, None]
        # rigid-body blocks are not in H_blocks: add them for the reference gain
        for i in (int(j) for j in np.nonzero(~static_ok)[0]):
            blk, sl = form.blocks[i], form.slices[i]
            H_total[:, 1:] += Cm[:, sl] @ _resolvent_times(blk, Bm[sl], zs[1:])
        if input_spectrum is None:
            peak = np.max(np.abs(H_total[:, 1:]), axis=1)
            peak = np.where(peak > 0, peak, 1.0)
            err_i = np.max(np.abs(H_blocks - dc[:, :, None]), axis=2) / peak[None, :]
        else:
            # the input's power binned onto the grid (cumulative power, differenced), so that
            # sums over the grid approximate the integrals of |H U|^2 over the band
            f_in, amp = (np.asarray(a, dtype=float) for a in input_spectrum)
            cum = np.concatenate([[0.0], np.cumsum(amp**2)])
            edges = np.concatenate([[0.0], 0.5 * (freq[1:] + freq[:-1]), [freq[-1]]])
            idx = np.searchsorted(f_in, edges)
            power = np.maximum(np.diff(cum[np.clip(idx, 0, f_in.size)]), 0.0)[1:]
            ref = np.sqrt(np.sum(np.abs(H_total[:, 1:]) ** 2 * power[None, :], axis=1))
            ref = np.where(ref > 0, ref, 1.0)
            dH = np.abs(H_blocks[:, :, 1:] - dc[:, :, None]) ** 2
            err_i = np.sqrt(np.sum(dH * power[None, None, :], axis=2)) / ref[None, :]
        err_i[~static_ok] = np.inf
        order = np.argsort(np.max(err_i, axis=1))
        total = np.zeros(p)
        dropped = []
        for i in order:
            if not np.isfinite(err_i[i]).all() or np.any(total + err_i[i] > tol):
                break
            total += err_i[i]
            dropped.append(int(i))
        kept = [i for i in range(nb) if i not in set(dropped)]
        err = total
    D_eff = D.astype(float).copy()
    for i in dropped:
        blk, sl = form.blocks[i], form.slices[i]
        D_eff += (Cm[:, sl] @ np.linalg.solve(np.eye(blk.shape[0]) - blk, Bm[sl])).real
    idx = np.asarray(np.concatenate([np.arange(form.n)[form.slices[i]] for i in kept])
                     if kept else [], dtype=int)
    A_k = sparse_block_matrix([form.blocks[i] for i in kept])
    return TruncatedModel(
        A=A_k,
        B=Bm[idx],
        C=Cm[:, idx],
        D=D_eff,
        kept=kept,
        dropped=sorted(dropped),
        error_bound=err,
        block_sizes=[form.blocks[i].shape[0] for i in kept],
    )


def simulate(A, B, C, D, u, x0=None):
    """Outputs ``y[:, k] = C x[k] + D u[k]``, ``x[k+1] = A x[k] + B u[k]`` (also returns x).

    A plain loop: for the sizes here (n <= a few hundred, N ~ 1e4) it costs well under a second,
    and it is exactly the recursion of the first-order-hold simulation
    (:mod:`shakerdesign.model.modal`).
    """
    u = np.asarray(u, dtype=float)
    N = u.size
    A_dense = A.toarray() if sp.issparse(A) else np.asarray(A)
    B = np.asarray(B, dtype=float).reshape(-1)
    n = B.size
    X = np.empty((n, N))
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).copy()
    for k in range(N):
        X[:, k] = x
        x = A_dense @ x + B * u[k]
    C = np.atleast_2d(C)
    Y = C @ X + np.asarray(D, dtype=float).reshape(-1, 1) * u[None, :]
    return Y, X, x
