"""Least-squares complex-frequency (LSCF) estimation of poles, the stabilisation diagram, LSFD.

The estimator of the PolyMAX family (Guillaume et al. 2003; Peeters et al. 2004) for one
reference (one input), where the poly-reference LSCF reduces to the common-denominator LSCF:

    H_o(w_k) = B_o(z_k) / A(z_k),   z_k = exp(j w_k dt),   A(z) = sum_j alpha_j z^j,

with one denominator A for every output o. The equation error w_ok (B_o(z_k) - H_ok A(z_k)) is
linear in the coefficients; the numerators are eliminated in closed form (the "reduced normal
equations"), leaving one small real system per model order,

    M alpha = 0,  M = 2 sum_o (T_o - S_o^T R_o^-1 S_o),  alpha_n = 1,

with R_o = Re(X_o^H X_o), S_o = Re(X_o^H Y_o), T_o = Re(Y_o^H Y_o), X_o the weighted basis and
Y_o = -H_o X_o. The matrices of every lower order are the leading blocks of the highest order's,
so one pass over the data serves the whole stabilisation diagram (:mod:`.stabilisation`). A
z-domain pole z_r gives the continuous pole lambda_r = ln(z_r) / dt, the natural frequency
|lambda_r| / (2 pi) and the damping ratio -Re(lambda_r) / |lambda_r|.

Weights: w_ok = 1 / sigma(H_ok) with the random error of H1 estimated from the coherence
(sigma^2 = (1 - gamma^2) / (2 n_avg gamma^2) |H|^2, Bendat & Piersol), so noisy bins and channels
count less, and a dead channel (coherence ~ 0) not at all.

The mode shapes then come from a least-squares frequency-domain fit (LSFD) of the residues with
the selected poles fixed, plus lower and upper residual terms for the modes outside the band:

    H_o(s) = sum_r [ R_or / (s - lambda_r) + conj(R_or) / (s - conj(lambda_r)) ]
             + L_o / s^2 + U_o + U1_o s

(the upper residual U1_o s absorbs the slope of the modes above the band).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shakerdesign.core.errors import InputError

__all__ = [
    "frf_weights",
    "pole_freq_damping",
    "LSCFNormalEquations",
    "lscf_normal_equations",
    "lsfd_residues",
    "LSFDFit",
]


def frf_weights(coherence: np.ndarray, h: np.ndarray, n_averages: int,
                coherence_cap: float = 0.995) -> np.ndarray:
    """1 / sigma(H1) from the coherence: sqrt(2 n gamma^2 / (1 - gamma^2)) / |H|.

    The coherence is capped (default 0.995) so that a bin of near-perfect coherence does not get
    an unbounded weight; bins with zero FRF or coherence get weight 0.
    """
    g2 = np.clip(np.nan_to_num(np.asarray(coherence, dtype=float)), 0.0, coherence_cap)
    mag = np.abs(np.nan_to_num(np.asarray(h, dtype=complex)))
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.sqrt(2.0 * max(int(n_averages), 1) * g2 / (1.0 - g2)) / mag
    return np.where(np.isfinite(w) & (mag > 0), w, 0.0)


def pole_freq_damping(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequency |lambda| / (2 pi) (Hz) and damping ratio -Re(lambda) / |lambda|."""
    wn = np.abs(lam)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(wn > 0, -lam.real / wn, np.nan)
    return wn / (2 * np.pi), zeta


@dataclass
class LSCFNormalEquations:
    """The reduced normal-equation blocks of one FRF set, up to ``max_order``.

    ``r`` (n_out, n+1, n+1), ``s`` (n_out, n+1, n+1), ``t`` (n_out, n+1, n+1) are the
    real-valued blocks of the highest order; ``dt`` is the z-domain sampling time (s).
    """

    r: np.ndarray
    s: np.ndarray
    t: np.ndarray
    dt: float
    max_order: int

    def solve(self, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Poles (rad/s, continuous), numerator coefficients (n_out, order+1) and alpha.

        The denominator is normalised with alpha_order = 1 (the constraint of Eq. M alpha = 0).
        """
        if not 1 <= order <= self.max_order:
            raise InputError(f"LSCF: order {order}; expected 1..{self.max_order}")
        k = order + 1
        r, s, t = self.r[:, :k, :k], self.s[:, :k, :k], self.t[:, :k, :k]
        rinv_s = np.linalg.solve(r, s)  # (n_out, k, k)
        m = 2.0 * np.sum(t - np.einsum("oji,ojk->oik", s, rinv_s), axis=0)
        alpha = np.ones(k)
        alpha[:order] = np.linalg.solve(m[:order, :order], -m[:order, order])
        beta = -np.einsum("oij,j->oi", rinv_s, alpha)
        z = np.roots(alpha[::-1])
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.log(z.astype(complex)) / self.dt
        return lam, beta, alpha


def lscf_normal_equations(freq_hz: np.ndarray, h: np.ndarray, weight: np.ndarray,
                          max_order: int, *, dt: float | None = None) -> LSCFNormalEquations:
    """Build the reduced normal equations of the LSCF estimator (see the module docstring).

    Parameters
    ----------
    freq_hz : ndarray (n_f,)
        Frequencies of the band, Hz.
    h : ndarray, complex (n_out, n_f) or (batch, n_out, n_f)
        FRFs; a leading batch dimension (e.g. bootstrap resamples) is carried through.
    weight : ndarray
        Non-negative weights, the shape of ``h``.
    max_order : int
        Highest model order (degree of the common denominator).
    dt : float, optional
        z-domain sampling time, s; default 1 / (2 f_max), which maps the band onto the upper
        half of the unit circle.

    Returns
    -------
    LSCFNormalEquations
        The blocks R, S, T of ``max_order`` (every lower order uses their leading blocks).
    """
    freq = np.asarray(freq_hz, dtype=float)
    h = np.asarray(h, dtype=complex)
    w = np.asarray(weight, dtype=float)
    if h.shape != w.shape or h.shape[-1] != freq.size:
        raise InputError(f"LSCF: FRF {h.shape}, weights {w.shape} and {freq.size} frequencies "
                         "do not match")
    if 2 * freq.size < max_order + 1:
        raise InputError(f"LSCF: {freq.size} frequency bins are too few for order {max_order}")
    if dt is None:
        dt = 1.0 / (2.0 * float(freq.max()))
    k = np.arange(max_order + 1)
    # Toeplitz structure: X_o^H X_o [i, j] = sum_k w^2 z_k^(j - i), so only the 2n+1 lags are
    # summed over frequency; the same for the H-weighted products.
    lags = np.arange(-max_order, max_order + 1)
    zl = np.exp(1j * 2 * np.pi * freq[None, :] * dt * lags[:, None])  # (2n+1, n_f)
    w2 = w**2
    c_r = np.einsum("...f,lf->...l", w2, zl)
    c_s = np.einsum("...f,lf->...l", -w2 * h, zl)
    c_t = np.einsum("...f,lf->...l", w2 * np.abs(h) ** 2, zl)
    idx = k[None, :] - k[:, None] + max_order  # lag j - i at [i, j]
    return LSCFNormalEquations(r=c_r[..., idx].real, s=c_s[..., idx].real,
                               t=c_t[..., idx].real, dt=float(dt), max_order=int(max_order))


@dataclass
class LSFDFit:
    """Residues of the selected poles and the residual terms, fitted to the measured FRFs.

    ``residues`` (n_out, n_modes) complex, per output and mode; ``lower`` / ``upper`` /
    ``upper_slope`` (n_out,) the residual terms; ``poles`` (n_modes,) rad/s.
    """

    poles: np.ndarray
    residues: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    upper_slope: np.ndarray

    def evaluate(self, freq_hz) -> np.ndarray:
        """The fitted FRFs (n_out, n_f) at ``freq_hz``."""
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        basis = (1.0 / (s[:, None] - self.poles[None, :]),
                 1.0 / (s[:, None] - np.conj(self.poles)[None, :]))
        h = self.residues @ basis[0].T + np.conj(self.residues) @ basis[1].T
        with np.errstate(divide="ignore", invalid="ignore"):
            low = np.where(s != 0, 1.0 / s**2, 0.0)
        return h + np.outer(self.lower, low) + self.upper[:, None] + np.outer(self.upper_slope,
                                                                              s)

    def mode_term(self, k: int, freq_hz) -> np.ndarray:
        """The contribution of mode ``k`` alone (n_out, n_f)."""
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        lam = self.poles[k]
        r = self.residues[:, k][:, None]
        return r / (s - lam)[None, :] + np.conj(r) / (s - np.conj(lam))[None, :]


def lsfd_residues(freq_hz: np.ndarray, h: np.ndarray, weight: np.ndarray,
                  poles: np.ndarray) -> LSFDFit:
    """Least-squares residues of fixed poles, output by output (LSFD), with residual terms.

    Unknowns per output: the complex residue of every pole (its conjugate pole gets the
    conjugate residue, so the fitted impulse response is real) and real lower / upper residual
    terms; weighted linear least squares on the real and imaginary parts.
    """
    freq = np.asarray(freq_hz, dtype=float)
    h = np.atleast_2d(np.asarray(h, dtype=complex))
    w = np.atleast_2d(np.asarray(weight, dtype=float))
    poles = np.asarray(poles, dtype=complex)
    s = 2j * np.pi * freq
    p1 = 1.0 / (s[:, None] - poles[None, :])
    p2 = 1.0 / (s[:, None] - np.conj(poles)[None, :])
    # Re(R) multiplies p1 + p2, Im(R) multiplies j (p1 - p2).
    cols = [p1 + p2, 1j * (p1 - p2), (1.0 / s**2)[:, None], np.ones((s.size, 1)), s[:, None]]
    basis = np.hstack(cols)
    n_m = poles.size
    res = np.zeros((h.shape[0], n_m), dtype=complex)
    low = np.zeros(h.shape[0])
    up = np.zeros(h.shape[0])
    up1 = np.zeros(h.shape[0])
    for o in range(h.shape[0]):
        wo = np.where(np.isfinite(h[o]), w[o], 0.0)
        a = basis * wo[:, None]
        b = np.nan_to_num(h[o]) * wo
        a_r = np.vstack([a.real, a.imag])
        b_r = np.concatenate([b.real, b.imag])
        scale = np.linalg.norm(a_r, axis=0)
        scale[scale == 0] = 1.0
        theta = np.linalg.lstsq(a_r / scale, b_r, rcond=None)[0] / scale
        res[o] = theta[:n_m] + 1j * theta[n_m:2 * n_m]
        # The imaginary unit of the s-slope column is in the basis: U1 is real.
        low[o], up[o], up1[o] = theta[2 * n_m:2 * n_m + 3]
    return LSFDFit(poles=poles, residues=res, lower=low, upper=up, upper_slope=up1)
