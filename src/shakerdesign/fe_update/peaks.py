"""Peak picking with band fits: the quick identification, and the LSCF method's cross-check.

Two estimators per mode, restricted to frequency bands around the peaks of the composite FRF
(:func:`mode_indicator`):

- the half-power bandwidth (zeta = (f2 - f1) / (2 f_n), :func:`half_power`), quick but biased
  by the frequency resolution and the window's leakage;
- a global rational-fraction fit (one common denominator for all outputs, the numerators per
  output; Levy's linearisation refined by Sanathanan-Koerner iterations, coherence weighted,
  :func:`.rational.fit_rational_fraction`), whose poles give the natural frequency and damping
  ratio. By default each mode is fitted together with its neighbouring peaks (an MDOF fit over
  the span between them), so that their tails are modelled rather than leaking into the mode's
  residue.

The shapes come from the fit's residues (Eqs. 3.17-3.18, :mod:`.shapes`); the COV from a
bootstrap of the Welch segments, every resample refitted (:mod:`.bootstrap`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.bootstrap import cov_ignoring_nan, resampled_frfs
from shakerdesign.fe_update.estimates import ModalIdentification, ModeEstimate
from shakerdesign.fe_update.frf import FRFEstimate, SegmentSpectra
from shakerdesign.fe_update.rational import CommonDenominatorFit, fit_rational_fraction
from shakerdesign.fe_update.shapes import mode_complexity, mode_shape_from_residues

__all__ = ["mode_indicator", "parse_band", "pick_peaks", "half_power", "PeakPicking",
           "identify_modes_peaks"]


@dataclass(frozen=True)
class PeakPicking:
    """Which peaks the peak-picking method takes and how it fits them.

    Attributes
    ----------
    n_modes : int, optional
        Number of modes to pick without ``bands`` (default: the number of outputs).
    bands : sequence of (f1, f2), optional
        One mode per band (Hz); the fit is restricted to the band.
    f_range : (f1, f2)
        Search range for automatic peak picking, Hz (the thesis used 0.15-8 Hz).
    half_width : float
        Relative half width of the band attributed to each automatically picked peak (cut at
        the midpoints to the neighbouring peaks); the mode's pole must lie in it.
    fit : {"mdof", "sdof"}
        Without ``bands``: ``"mdof"`` fits each mode together with its neighbouring peaks over
        the span between them; ``"sdof"`` fits one mode over its own band. With ``bands``, one
        mode is fitted per band.
    solver : {"normal", "svd"}
        Least-squares solver of the band fits (:func:`.rational.levy_sk`); ``"svd"`` is the
        slower reference the benchmark compares with.
    """

    n_modes: int | None = None
    bands: Sequence[tuple[float, float]] | None = None
    f_range: tuple[float, float] = (0.15, 8.0)
    half_width: float = 0.12
    fit: str = "mdof"
    solver: str = "normal"


def mode_indicator(frf: FRFEstimate) -> np.ndarray:
    """Composite FRF magnitude: sqrt(sum_i gamma_i^2 |H1_i|^2) over the outputs.

    Weighting by coherence keeps bins dominated by noise from creating peaks.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.fe_update.frf import FRFEstimate
    >>> from shakerdesign.fe_update.peaks import mode_indicator
    >>> frf = FRFEstimate(freq=np.arange(3.0), h1=np.array([[3, 4j, 0], [4, 3, 1]]),
    ...                   h2=np.zeros((2, 3)), coherence=np.array([[1, 1, 1], [1, 0, 1]]),
    ...                   nperseg=4, n_averages=1)
    >>> mode_indicator(frf)
    array([5., 4., 1.])
    """
    return np.sqrt(np.nansum(np.abs(frf.h1) ** 2 * frf.coherence, axis=0))



def parse_band(text: str) -> tuple[float, float]:
    """``"F1-F2"`` (Hz) -> (F1, F2), InputError if not two increasing positive numbers.

    Examples
    --------
    >>> from shakerdesign.fe_update.peaks import parse_band
    >>> parse_band("0.2-0.9")
    (0.2, 0.9)
    """
    parts = str(text).replace(",", "-").split("-")
    try:
        lo, hi = (float(p) for p in parts if p.strip() != "")
    except ValueError:
        raise InputError(f"band {text!r}: expected F1-F2 in Hz, e.g. 0.2-0.9") from None
    if not (0 <= lo < hi and np.isfinite(hi)):
        raise InputError(f"band {text!r}: expected 0 <= F1 < F2 (Hz)")
    return lo, hi



def pick_peaks(
    freq: np.ndarray,
    indicator: np.ndarray,
    *,
    n_modes: int | None = None,
    bands: Sequence[tuple[float, float]] | None = None,
    f_range: tuple[float, float] = (0.15, 8.0),
) -> list[int]:
    """Indices of resonance peaks, in increasing frequency.

    With ``bands``, the highest bin of each band (one mode per band). Otherwise the ``n_modes``
    most prominent local maxima of log(indicator) within ``f_range`` (prominence on a log scale
    compares a small high-frequency peak and a big low one fairly).

    Parameters
    ----------
    freq : ndarray (n_f,)
        Frequencies, Hz.
    indicator : ndarray (n_f,)
        Composite FRF magnitude (:func:`mode_indicator`).
    n_modes : int, optional
        Most peaks to return (automatic picking).
    bands : list of (f1, f2), optional
        One peak per band, Hz.
    f_range : (f1, f2)
        Search range of automatic picking, Hz.

    Returns
    -------
    list of int
        Bin indices of the peaks.
    """
    freq = np.asarray(freq)
    ind = np.asarray(indicator, dtype=float)
    if bands:
        out = []
        for lo, hi in bands:
            sel = np.flatnonzero((freq >= lo) & (freq <= hi))
            if sel.size < 3:
                raise InputError(f"band {lo}-{hi} Hz holds {sel.size} frequency bins; widen it "
                                 f"or raise nperseg (resolution {freq[1] - freq[0]:.4g} Hz)")
            out.append(int(sel[np.nanargmax(ind[sel])]))
        return sorted(out)
    sel = np.flatnonzero((freq >= f_range[0]) & (freq <= f_range[1]) & (ind > 0))
    if sel.size < 3:
        raise InputError(f"frequency range {f_range} Hz holds no usable FRF bins")
    logi = np.log(ind[sel])
    pk, props = signal.find_peaks(logi, prominence=0.0)
    if pk.size == 0:
        raise InputError(f"no resonance peak found between {f_range[0]} and {f_range[1]} Hz")
    order = np.argsort(props["prominences"])[::-1]
    if n_modes is not None:
        order = order[:n_modes]
    return sorted(int(sel[pk[o]]) for o in order)



def half_power(freq: np.ndarray, mag: np.ndarray, ipk: int) -> tuple[float, float]:
    """Natural frequency and damping ratio by the half-power bandwidth around peak ``ipk``.

    f_n is the peak bin refined by a parabola through the three bins around it (on the log
    magnitude); f1, f2 are where the magnitude crosses peak / sqrt(2), linearly interpolated;
    zeta = (f2 - f1) / (2 f_n). Returns NaN damping if a crossing is not found.
    """
    mag = np.asarray(mag, dtype=float)
    f_n = float(freq[ipk])
    if 0 < ipk < mag.size - 1 and np.all(mag[ipk - 1 : ipk + 2] > 0):
        a, b, c = np.log(mag[ipk - 1 : ipk + 2])
        den = a - 2 * b + c
        if den < 0:
            f_n += 0.5 * (a - c) / den * (freq[1] - freq[0])
    level = mag[ipk] / np.sqrt(2.0)
    lo = ipk
    while lo > 0 and mag[lo] > level:
        lo -= 1
    hi = ipk
    while hi < mag.size - 1 and mag[hi] > level:
        hi += 1
    if mag[lo] > level or mag[hi] > level:
        return f_n, float("nan")
    f1 = np.interp(level, [mag[lo], mag[lo + 1]], [freq[lo], freq[lo + 1]])
    f2 = np.interp(level, [mag[hi], mag[hi - 1]], [freq[hi], freq[hi - 1]])
    return f_n, float((f2 - f1) / (2.0 * f_n))



def _pick_pole(poles: np.ndarray, band: tuple[float, float], f_guess: float) -> complex | None:
    """The stable, under-damped pole in ``band`` closest to ``f_guess`` (upper half-plane)."""
    cand = [p for p in poles if p.imag > 0 and p.real < 0]
    cand = [p for p in cand if band[0] <= abs(p) / (2 * np.pi) <= band[1]]
    if not cand:
        return None
    return min(cand, key=lambda p: abs(abs(p) / (2 * np.pi) - f_guess))



def _fit_band(frf: FRFEstimate, fit_band, own_band, f_guess, n_modes=1, n_iter=8,
              solver="normal") -> tuple[CommonDenominatorFit, complex | None]:
    """Fit ``n_modes`` over ``fit_band``; return the fit and the pole lying in ``own_band``.

    One common denominator of order 2 ``n_modes`` for all outputs, numerators of the same
    order, coherence weighted (:func:`.rational.fit_rational_fraction`); ``n_iter`` is the
    Levy solve plus its Sanathanan-Koerner re-weightings.
    """
    sel = frf.band(*fit_band)
    n_out, n_f = frf.h1[:, sel].shape
    na = 2 * n_modes
    if n_f * n_out * 2 < n_out * (na + 1) + na + 2:
        raise InputError(f"rational fit: {n_f} frequency bins are too few for {n_modes} mode(s)")
    fit = fit_rational_fraction(frf.freq[sel], frf.h1[:, sel], frf.coherence[:, sel],
                                orders=(na, na), sk_iterations=n_iter - 1, solver=solver)
    return fit, _pick_pole(fit.poles, own_band, f_guess)


def _mdof_bands(peaks: Sequence[float], f_range) -> list[tuple[tuple[float, float], int]]:
    """Fit band of each mode: from the previous peak to the next one, with all three modes.

    Fitting a mode together with its neighbours lets their tails be modelled instead of being
    lumped into the numerator's background, which matters for weakly excited modes.
    """
    out = []
    for k, f in enumerate(peaks):
        lo = peaks[k - 1] if k > 0 else max(f_range[0], 0.5 * f)
        hi = peaks[k + 1] if k < len(peaks) - 1 else min(f_range[1], 1.5 * f)
        out.append(((float(lo), float(hi)), 1 + (k > 0) + (k < len(peaks) - 1)))
    return out



def _auto_bands(freq: np.ndarray, peaks: Sequence[float], half_width: float) -> list:
    """A band around each peak: +-half_width relative, cut at the midpoints to its neighbours."""
    bands = []
    for k, f in enumerate(peaks):
        lo, hi = f * (1 - half_width), f * (1 + half_width)
        if k > 0:
            lo = max(lo, 0.5 * (peaks[k - 1] + f))
        if k < len(peaks) - 1:
            hi = min(hi, 0.5 * (peaks[k + 1] + f))
        bands.append((float(lo), float(hi)))
    return bands



def identify_modes_peaks(
    spectra: SegmentSpectra | FRFEstimate,
    picking: PeakPicking | None = None,
    *,
    n_bootstrap: int = 50,
    seed: int = 0,
    dofs: Sequence | None = None,
    bootstrap_modes: Sequence[int] | None = None,
) -> ModalIdentification:
    """Peak picking with band fits (the cross-check of the LSCF method, and its fallback).

    Parameters
    ----------
    spectra : SegmentSpectra or FRFEstimate
        Segment spectra (enables the bootstrap COV) or an already averaged FRF.
    picking : PeakPicking, optional
        Which peaks, their bands and how they are fitted (default :class:`PeakPicking`).
    n_bootstrap : int
        Bootstrap resamples of the segments for the COV (0 to skip).
    seed : int
        Seed of the bootstrap.
    dofs : sequence, optional
        Floor label of every output (default 1..n).
    bootstrap_modes : sequence of int, optional
        Indices (0-based, in frequency order) of the modes the bootstrap refits (default all).

    Returns
    -------
    ModalIdentification
    """
    picking = picking or PeakPicking()
    n_modes, bands, f_range = picking.n_modes, picking.bands, picking.f_range
    half_width, fit, solver = picking.half_width, picking.fit, picking.solver
    if isinstance(spectra, SegmentSpectra):
        frf = spectra.frf()
    else:
        frf = spectra
        n_bootstrap = 0
    n_out = frf.h1.shape[0]
    if bands:
        ordered = sorted((float(lo), float(hi)) for lo, hi in bands)
        for (a1, a2), (b1, b2) in zip(ordered[:-1], ordered[1:], strict=True):
            if b1 < a2:  # one mode per band: two overlapping bands can fit the same mode twice
                raise InputError(f"bands {a1:g}-{a2:g} Hz and {b1:g}-{b2:g} Hz overlap; give "
                                 "one band per mode, apart")
    ind = mode_indicator(frf)
    peaks = pick_peaks(frf.freq, ind, n_modes=n_modes or n_out, bands=bands, f_range=f_range)
    fpk = [float(frf.freq[i]) for i in peaks]
    if bands:
        use_bands = sorted((float(lo), float(hi)) for lo, hi in bands)
    else:
        use_bands = _auto_bands(frf.freq, fpk, half_width)
    if fit not in ("mdof", "sdof"):
        raise InputError(f"modal fit {fit!r}; expected 'mdof' or 'sdof'")
    if bands or fit == "sdof" or len(fpk) == 1:
        fit_plan = [(band, 1) for band in use_bands]
    else:
        fit_plan = _mdof_bands(fpk, f_range)
    modes = []
    for ipk, band, f0, (fit_band, n_fit) in zip(peaks, use_bands, fpk, fit_plan, strict=True):
        f_hp, z_hp = half_power(frf.freq, ind, ipk)
        model, pole = _fit_band(frf, fit_band, band, f0, n_modes=n_fit, solver=solver)
        if pole is None:
            # No physical pole in the band: keep the half-power estimate, and shapes from the
            # FRF ratios at the peak bin (Eq. 3.18 read directly off the measurement).
            shape_src = frf.h1[:, ipk]
            f_n, zeta, method = f_hp, z_hp, "half-power"
        else:
            f_n = abs(pole) / (2 * np.pi)
            zeta = -pole.real / abs(pole)
            shape_src = model.residues(pole)
            method = "rational-fraction" + (f" ({n_fit} modes)" if n_fit > 1 else "")
        modes.append(
            ModeEstimate(
                natural_freq_hz=float(f_n),
                damping_ratio=float(zeta),
                mode_shape=mode_shape_from_residues(shape_src),
                band_hz=band,
                peak_freq_hz=f0,
                halfpower_freq_hz=float(f_hp),
                halfpower_damping_ratio=float(z_hp),
                fit_residual=model.residual,
                complexity=mode_complexity(shape_src),
                method=method,
                fit_band_hz=fit_band,
            )
        )
    if n_bootstrap > 0 and isinstance(spectra, SegmentSpectra) and spectra.n_segments > 1:
        samples: list[list[tuple[float, float]]] = [[] for _ in modes]
        for frf_b in resampled_frfs(spectra, n_bootstrap, seed):
            ind_b = mode_indicator(frf_b)
            for k, (ipk, band, mode, (fit_band, n_fit)) in enumerate(
                zip(peaks, use_bands, modes, fit_plan, strict=True)
            ):
                if bootstrap_modes is not None and k not in bootstrap_modes:
                    continue
                if mode.method.startswith("rational-fraction"):
                    _, pole = _fit_band(frf_b, fit_band, band, mode.natural_freq_hz,
                                        n_modes=n_fit, n_iter=5, solver=solver)
                    if pole is not None:
                        samples[k].append((abs(pole) / (2 * np.pi), -pole.real / abs(pole)))
                else:
                    f_b, z_b = half_power(frf_b.freq, ind_b, ipk)
                    samples[k].append((f_b, z_b))
        for mode, smp in zip(modes, samples, strict=True):
            cov = cov_ignoring_nan(smp)
            if cov is not None:
                mode.freq_cov, mode.damping_cov = cov
    return ModalIdentification(
        modes=modes,
        dofs=list(dofs) if dofs is not None else list(range(1, n_out + 1)),
        output_names=list(frf.output_names),
        input_name=frf.input_name,
        nperseg=frf.nperseg,
        n_averages=frf.n_averages,
        n_bootstrap=int(n_bootstrap),
        method="peaks",
        band_hz=(float(f_range[0]), float(f_range[1])),
    )

