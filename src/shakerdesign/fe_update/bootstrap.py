"""The bootstrap of the Welch segments: the uncertainty (COV) of frequencies and damping ratios.

The segments averaged into the FRF are resampled with replacement, re-averaged and refitted;
the coefficient of variation (std / mean) over the resamples is the counterpart of the COV
column of the thesis's Table 3.4. :func:`resampled_frfs` gives the resampled FRFs one by one
(the peak picking refits each); :func:`bootstrap_poles` builds all the LSCF resamples and their
normal equations at once, one small solve per resample and model order.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from shakerdesign.fe_update.frf import FRFEstimate, SegmentSpectra
from shakerdesign.fe_update.lscf import (
    LSCFNormalEquations,
    frf_weights,
    lscf_normal_equations,
    pole_freq_damping,
)
from shakerdesign.fe_update.stabilisation import Candidate, LSCFSettings, physical_poles

__all__ = ["resampled_frfs", "resampled_band_spectra", "bootstrap_poles", "cov_of_found",
           "cov_ignoring_nan"]


def resampled_frfs(spectra: SegmentSpectra, n_bootstrap: int, seed: int
                   ) -> Iterator[FRFEstimate]:
    """``n_bootstrap`` FRFs, each averaged over the segments drawn with replacement."""
    rng = np.random.default_rng(seed)
    for _ in range(n_bootstrap):
        pick = rng.integers(0, spectra.n_segments, spectra.n_segments)
        yield spectra.frf(pick)


def resampled_band_spectra(spectra: SegmentSpectra, band_hz: tuple[float, float], keep,
                           n_bootstrap: int, seed: int
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All ``n_bootstrap`` resamples at once: the Welch segments drawn with replacement (as
    counts per segment), and each resample's H1 and coherence over the band.

    Parameters
    ----------
    spectra : SegmentSpectra
        Per-segment Fourier transforms of input and outputs (same units as the record).
    band_hz : tuple of float
        Frequency band (low, high) kept, Hz.
    keep : array_like of int or None
        Outputs kept (None: all).
    n_bootstrap : int
        Number of resamples.
    seed : int
        Seed of the resampling, so that a run repeats.

    Returns
    -------
    sel : ndarray of bool
        The band's bins of ``spectra.freq``.
    h, coh : ndarray
        H1 and coherence of shape (n_bootstrap, n_outputs, n_bins); NaN where a resample's
        input power is 0.
    """
    rng = np.random.default_rng(seed)
    n_seg = spectra.n_segments
    counts = np.zeros((n_bootstrap, n_seg))
    for b in range(n_bootstrap):
        np.add.at(counts[b], rng.integers(0, n_seg, n_seg), 1.0)
    sel = (spectra.freq >= band_hz[0]) & (spectra.freq <= band_hz[1]) & (spectra.freq > 0)
    x = spectra.x[:, sel]
    y = spectra.y[:, :, sel] if keep is None else spectra.y[:, keep][:, :, sel]
    sxx = counts @ np.abs(x) ** 2  # (B, f)
    syy = np.einsum("bs,sof->bof", counts, np.abs(y) ** 2)
    sxy = np.einsum("bs,sof->bof", counts, np.conj(x)[:, None, :] * y)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = sxy / sxx[:, None, :]
        coh = np.abs(sxy) ** 2 / (sxx[:, None, :] * syy)
    return sel, h, coh


def cov_ignoring_nan(samples: Sequence[tuple[float, float]]) -> tuple[float, float] | None:
    """COV of frequency and damping over the resamples, a missing value (NaN) skipped.

    None with fewer than 3 resamples.
    """
    arr = np.array(samples, dtype=float).reshape(-1, 2)
    if arr.shape[0] < 3:
        return None
    mean = np.nanmean(arr, axis=0)
    std = np.nanstd(arr, axis=0, ddof=1)
    freq_cov, damping_cov = (std / mean).tolist()
    return freq_cov, damping_cov


def cov_of_found(samples: np.ndarray) -> tuple[float, float]:
    """COV (std / mean) of frequency and damping over the resamples that found the mode."""
    ok = np.all(np.isfinite(samples), axis=1)
    if np.count_nonzero(ok) < 3:
        return float("nan"), float("nan")
    arr = samples[ok]
    cov = np.std(arr, axis=0, ddof=1) / np.mean(arr, axis=0)
    return float(cov[0]), float(cov[1])


def bootstrap_poles(spectra: SegmentSpectra, band_hz: tuple[float, float],
                    modes: Sequence[Candidate], n_bootstrap: int, seed: int,
                    settings: LSCFSettings, *, keep: np.ndarray | None = None) -> np.ndarray:
    """Frequency and damping of every mode over a bootstrap of the Welch segments.

    All resampled FRFs and normal equations are built at once; each resample then needs one
    small solve per model order used.

    Parameters
    ----------
    spectra : SegmentSpectra
        The Welch segments.
    band_hz : (f_lo, f_hi)
        Fitted band, Hz.
    modes : sequence of Candidate
        The selected modes (their ``order`` is refitted).
    n_bootstrap : int
        Resamples (segments drawn with replacement).
    seed : int
        Random seed.
    settings : LSCFSettings
        ``tol_freq`` sets the matching distance (2 tol_freq).
    keep : ndarray of bool, optional
        Outputs to use (dead ones left out).

    Returns
    -------
    ndarray (n_bootstrap, n_modes, 2)
        Frequency (Hz) and damping ratio per resample and mode, NaN where none matched.
    """
    n_seg = spectra.n_segments
    sel, h, coh = resampled_band_spectra(spectra, band_hz, keep, n_bootstrap, seed)
    w = frf_weights(coh, h, n_seg)
    freq = spectra.freq[sel]
    out = np.full((n_bootstrap, len(modes), 2), np.nan)
    orders = sorted({m.order for m in modes})
    eq = lscf_normal_equations(freq, np.nan_to_num(h), w, max(orders))
    for b in range(n_bootstrap):
        eq_b = LSCFNormalEquations(r=eq.r[b], s=eq.s[b], t=eq.t[b], dt=eq.dt,
                                   max_order=eq.max_order)
        for n in orders:
            lam = eq_b.solve(n)[0]
            lam = lam[physical_poles(lam, band_hz, 1.0)]
            f, z = pole_freq_damping(lam)
            for k, m in enumerate(modes):
                if m.order != n or f.size == 0:
                    continue
                j = int(np.argmin(np.abs(f - m.freq_hz)))
                if abs(f[j] - m.freq_hz) <= 2 * settings.tol_freq * m.freq_hz:
                    out[b, k] = (f[j], z[j])
    return out

