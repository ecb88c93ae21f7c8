"""Modal identification from measured FRFs: frequencies, damping ratios, mode shapes, MAC.

Two estimators per mode, restricted to frequency bands around the peaks:

- peak picking with the half-power bandwidth (zeta = (f2 - f1) / (2 f_n)) on a composite FRF,
  quick but biased by the frequency resolution and the window's leakage;
- a global rational-fraction fit (one common denominator for all outputs, the numerators per
  output; Levy's linearisation refined by Sanathanan-Koerner iterations, coherence weighted),
  whose poles give the natural frequency and damping ratio. By default each mode is fitted
  together with its neighbouring peaks (an MDOF fit over the span between them), so that their
  tails are modelled rather than leaking into the mode's residue.

Mode shapes follow the thesis's Eqs. 3.17-3.18: near resonance each floor's FRF is the mode's
resonant term scaled by the floor's modal amplitude, so the ratio of two floors' FRFs at the
resonance is the ratio of their modal amplitudes, and the sign comes from the relative phase
(in phase: same sign; in anti-phase: opposite). The resonant term is taken from the fit (its
residue), which removes the other modes' background.

The uncertainty of f_n and zeta is the coefficient of variation over a bootstrap of the Welch
segments (resample the averaged segments with replacement, re-average, refit), the counterpart
of the COV column of the thesis's Table 3.4.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.frf import FRFEstimate
from shakerdesign.fe_update.lscf import LSFDFit, StabilisationDiagram
from shakerdesign.fe_update.rational import levy_sk

__all__ = [
    "ModeEstimate",
    "ModalIdentification",
    "SegmentSpectra",
    "segment_spectra",
    "mode_indicator",
    "pick_peaks",
    "half_power",
    "fit_rational_fraction",
    "mode_shape_from_residues",
    "identify_modes",
    "identify_modes_peaks",
    "mac",
    "parse_band",
]


# --------------------------------------------------------------------------------------------
# Per-segment spectra (for the bootstrap over averages)
# --------------------------------------------------------------------------------------------
@dataclass
class SegmentSpectra:
    """Windowed DFTs of every Welch segment of one input and its outputs.

    ``x`` has shape (n_seg, n_freq) and ``y`` (n_seg, n_out, n_freq). Averaging any subset of
    segments gives H1 = sum(conj(X) Y) / sum(|X|^2), the same estimator as :func:`estimate_frf`.
    """

    freq: np.ndarray
    x: np.ndarray
    y: np.ndarray
    fs: float
    nperseg: int
    input_name: str = "input"
    output_names: list[str] = field(default_factory=list)

    @property
    def n_segments(self) -> int:
        return int(self.x.shape[0])

    def frf(self, segments: np.ndarray | None = None) -> FRFEstimate:
        """H1, H2 and coherence averaged over ``segments`` (indices, repeats allowed)."""
        x = self.x if segments is None else self.x[segments]
        y = self.y if segments is None else self.y[segments]
        sxx = np.sum(np.abs(x) ** 2, axis=0)
        syy = np.sum(np.abs(y) ** 2, axis=0)
        sxy = np.sum(np.conj(x)[:, None, :] * y, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            h1 = sxy / sxx[None, :]
            h2 = syy / np.conj(sxy)
            coh = np.abs(sxy) ** 2 / (sxx[None, :] * syy)
        return FRFEstimate(
            freq=self.freq,
            h1=h1,
            h2=h2,
            coherence=np.clip(np.nan_to_num(coh), 0.0, 1.0),
            nperseg=self.nperseg,
            n_averages=int(x.shape[0]),
            input_name=self.input_name,
            output_names=list(self.output_names),
            fs=self.fs,
        )


def segment_spectra(
    x,
    y,
    fs: float,
    *,
    nperseg: int = 8192,
    window: str = "hann",
    overlap: float = 0.5,
    detrend: str = "constant",
    input_name: str = "input",
    output_names: Sequence[str] | None = None,
) -> SegmentSpectra:
    """Windowed, detrended DFT of every segment (the building block of Welch's average).

    Parameters
    ----------
    x : array_like (N,)
        Input record.
    y : array_like (n_out, N)
        Output records, time along the last axis.
    fs : float
        Sampling rate, Hz.
    nperseg : int
        Segment length, samples.
    window : str
        Window name for ``scipy.signal.get_window``.
    overlap : float
        Overlap of consecutive segments, 0 <= overlap < 1.
    detrend : str
        Per-segment detrending (``scipy.signal.detrend`` type), or "" for none.
    input_name : str
        Name of the input channel.
    output_names : sequence of str, optional
        Names of the outputs (default output1, output2, ...).

    Returns
    -------
    SegmentSpectra
    """
    x = np.asarray(x, dtype=float)
    y = np.atleast_2d(np.asarray(y, dtype=float))
    if y.shape[-1] != x.size:
        raise InputError(f"segment spectra: outputs {y.shape} do not match input length {x.size}")
    nperseg = int(nperseg)
    if not 8 <= nperseg <= x.size:
        raise InputError(f"segment spectra: nperseg={nperseg}; expected 8..{x.size}")
    step = nperseg - int(round(overlap * nperseg))
    starts = np.arange(0, x.size - nperseg + 1, step)
    win = signal.get_window(window, nperseg)
    idx = starts[:, None] + np.arange(nperseg)[None, :]
    xs = signal.detrend(x[idx], axis=-1, type=detrend) if detrend else x[idx]
    ys = y[:, idx].transpose(1, 0, 2)  # (n_seg, n_out, nperseg)
    ys = signal.detrend(ys, axis=-1, type=detrend) if detrend else ys
    freq = np.fft.rfftfreq(nperseg, 1.0 / fs)
    names = list(output_names) if output_names is not None else [
        f"output{i + 1}" for i in range(y.shape[0])
    ]
    return SegmentSpectra(
        freq=freq,
        x=np.fft.rfft(xs * win, axis=-1),
        y=np.fft.rfft(ys * win, axis=-1),
        fs=float(fs),
        nperseg=nperseg,
        input_name=input_name,
        output_names=names,
    )


# --------------------------------------------------------------------------------------------
# Peaks and half-power bandwidth
# --------------------------------------------------------------------------------------------
def mode_indicator(frf: FRFEstimate) -> np.ndarray:
    """Composite FRF magnitude: sqrt(sum_i gamma_i^2 |H1_i|^2) over the outputs.

    Weighting by coherence keeps bins dominated by noise from creating peaks.
    """
    return np.sqrt(np.nansum(np.abs(frf.h1) ** 2 * frf.coherence, axis=0))


def parse_band(text: str) -> tuple[float, float]:
    """``"F1-F2"`` (Hz) -> (F1, F2), InputError if not two increasing positive numbers."""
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


# --------------------------------------------------------------------------------------------
# Rational-fraction fit
# --------------------------------------------------------------------------------------------
@dataclass
class CommonDenominatorFit:
    """A common-denominator rational fit H_i(s) = B_i(s) / A(s) over one band.

    Polynomials are in the scaled variable s / omega_c (highest power first); poles in rad/s.
    """

    omega_c: float
    a: np.ndarray  # denominator, monic, highest power first
    b: np.ndarray  # numerators, shape (n_out, n_b)
    poles: np.ndarray
    freq: np.ndarray
    residual: float  # weighted relative RMS misfit

    def evaluate(self, freq_hz) -> np.ndarray:
        s = 2j * np.pi * np.asarray(freq_hz) / self.omega_c
        den = np.polyval(self.a, s)
        return np.array([np.polyval(bi, s) for bi in self.b]) / den[None, :]

    def residues(self, pole: complex) -> np.ndarray:
        """Residue of every output at ``pole`` (rad/s), in the scaled variable."""
        p = pole / self.omega_c
        da = np.polyval(np.polyder(self.a), p)
        return np.array([np.polyval(bi, p) for bi in self.b]) / da


def fit_rational_fraction(
    freq: np.ndarray,
    h: np.ndarray,
    weight: np.ndarray | None = None,
    *,
    n_modes: int = 1,
    n_iter: int = 8,
    solver: str = "normal",
) -> CommonDenominatorFit:
    """Fit H_i(s) = B_i(s) / A(s) with one denominator of order 2 n_modes for all outputs.

    Levy's linearisation B_i(s_k) - H_ik A(s_k) = 0 (A monic) is solved in weighted least
    squares; Sanathanan-Koerner iterations divide by the previous |A(s_k)| so that the misfit
    minimised tends to the true output error |H - B/A|. Numerators have the denominator's order,
    which lets a constant and slowly varying background from out-of-band modes be absorbed.

    Parameters
    ----------
    freq : ndarray (n_f,)
        Frequencies of the band, Hz.
    h : ndarray, complex (n_out, n_f)
        Measured FRFs.
    weight : ndarray (n_out, n_f), optional
        Non-negative weights (e.g. coherence).
    n_modes : int
        Modes in the band (denominator degree 2 n_modes).
    n_iter : int
        Levy solve plus Sanathanan-Koerner re-weightings, in all.
    solver : {"normal", "svd"}
        Least-squares solver (:func:`.rational.levy_sk`).

    Returns
    -------
    CommonDenominatorFit
    """
    freq = np.asarray(freq, dtype=float)
    h = np.atleast_2d(np.asarray(h, dtype=complex))
    n_out, n_f = h.shape
    w = np.ones_like(h, dtype=float) if weight is None else np.atleast_2d(weight).astype(float)
    w = np.where(np.isfinite(h), w, 0.0)
    h = np.nan_to_num(h)
    na = 2 * n_modes
    nb = na + 1
    if n_f * n_out * 2 < n_out * nb + na + 2:
        raise InputError(f"rational fit: {n_f} frequency bins are too few for {n_modes} mode(s)")
    omega_c = 2 * np.pi * float(np.mean(freq))
    s = 2j * np.pi * freq / omega_c
    b, a = levy_sk(s, h, w, na, na, sk_iterations=n_iter - 1, solver=solver)
    poles = np.roots(a) * omega_c
    fit = CommonDenominatorFit(omega_c=omega_c, a=a, b=b, poles=poles, freq=freq, residual=np.nan)
    model = fit.evaluate(freq)
    fit.residual = float(
        np.sqrt(np.sum(w * np.abs(h - model) ** 2) / max(np.sum(w * np.abs(h) ** 2), 1e-300))
    )
    return fit


def _pick_pole(poles: np.ndarray, band: tuple[float, float], f_guess: float) -> complex | None:
    """The stable, under-damped pole in ``band`` closest to ``f_guess`` (upper half-plane)."""
    cand = [p for p in poles if p.imag > 0 and p.real < 0]
    cand = [p for p in cand if band[0] <= abs(p) / (2 * np.pi) <= band[1]]
    if not cand:
        return None
    return min(cand, key=lambda p: abs(abs(p) / (2 * np.pi) - f_guess))


def mode_shape_from_residues(residues: np.ndarray, ref: int | None = None) -> np.ndarray:
    """Real mode shape from complex resonant amplitudes (Eqs. 3.17-3.18).

    phi_i / phi_ref = |R_i| / |R_ref| with the sign of cos(angle R_i - angle R_ref): in phase
    with the reference floor -> same sign, in anti-phase -> opposite. Normalised to a largest
    component of +1.
    """
    r = np.asarray(residues, dtype=complex)
    if ref is None:
        ref = int(np.argmax(np.abs(r)))
    rel = r * np.exp(-1j * np.angle(r[ref]))
    phi = np.abs(r) * np.sign(np.cos(np.angle(rel)))
    phi[phi == 0] = 0.0
    big = phi[np.argmax(np.abs(phi))]
    return phi / big if big != 0 else phi


def _complexity(residues: np.ndarray) -> float:
    """Mode complexity 0 (all components in or out of phase) .. 1 (90 deg apart).

    1 - MPC, MPC being the modal phase collinearity of the complex shape.
    """
    r = np.asarray(residues, dtype=complex)
    sxx = np.sum(r.real**2)
    syy = np.sum(r.imag**2)
    sxy = np.sum(r.real * r.imag)
    if sxx + syy == 0:
        return float("nan")
    ev = np.linalg.eigvalsh(np.array([[sxx, sxy], [sxy, syy]]))
    return float(1.0 - ((ev[1] - ev[0]) / (ev[1] + ev[0])) ** 2)


# --------------------------------------------------------------------------------------------
# The identification
# --------------------------------------------------------------------------------------------
@dataclass
class ModeEstimate:
    """One identified mode (frequencies Hz, damping as a ratio, not %)."""

    natural_freq_hz: float
    damping_ratio: float
    mode_shape: np.ndarray
    band_hz: tuple[float, float]
    peak_freq_hz: float
    halfpower_freq_hz: float
    halfpower_damping_ratio: float
    freq_cov: float = float("nan")
    damping_cov: float = float("nan")
    fit_residual: float = float("nan")
    complexity: float = float("nan")
    method: str = "rational-fraction"
    fit_band_hz: tuple[float, float] | None = None
    flags: list[str] = field(default_factory=list)
    n_stable: int = 0
    coherence: float = float("nan")

    def to_dict(self) -> dict:
        return {
            "flags": list(self.flags),
            "n_stable": self.n_stable,
            "coherence": self.coherence,
            "natural_freq_hz": self.natural_freq_hz,
            "damping_ratio": self.damping_ratio,
            "mode_shape": self.mode_shape.tolist(),
            "band_hz": list(self.band_hz),
            "peak_freq_hz": self.peak_freq_hz,
            "halfpower_freq_hz": self.halfpower_freq_hz,
            "halfpower_damping_ratio": self.halfpower_damping_ratio,
            "freq_cov": self.freq_cov,
            "damping_cov": self.damping_cov,
            "fit_residual": self.fit_residual,
            "complexity": self.complexity,
            "method": self.method,
            "fit_band_hz": None if self.fit_band_hz is None else list(self.fit_band_hz),
        }


@dataclass
class ModalIdentification:
    """Identified modes of a structure from one FRF set.

    ``mode_shapes`` has one column per mode, rows in ``dofs`` order (each column's largest
    component is +1).
    """

    modes: list[ModeEstimate]
    dofs: list
    output_names: list[str]
    input_name: str
    nperseg: int
    n_averages: int
    n_bootstrap: int
    method: str = "peaks"
    band_hz: tuple[float, float] | None = None
    channels: list = field(default_factory=list)
    rejected: list = field(default_factory=list)
    cross_check: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    diagram: StabilisationDiagram | None = None
    fit: LSFDFit | None = None

    @property
    def natural_freq_hz(self) -> np.ndarray:
        return np.array([m.natural_freq_hz for m in self.modes])

    @property
    def damping_ratio(self) -> np.ndarray:
        return np.array([m.damping_ratio for m in self.modes])

    @property
    def mode_shapes(self) -> np.ndarray:
        return np.column_stack([m.mode_shape for m in self.modes])

    def to_dict(self) -> dict:
        """The ``modes.json`` format (plus per-mode uncertainty and fit details)."""
        ms = self.modes
        return {
            "natural_freq_hz": [m.natural_freq_hz for m in ms],
            "damping_ratio": [m.damping_ratio for m in ms],
            "mode_shapes": [m.mode_shape.tolist() for m in ms],
            "dofs": list(self.dofs),
            "natural_freq_cov": [m.freq_cov for m in ms],
            "damping_ratio_cov": [m.damping_cov for m in ms],
            "fit_residual": [m.fit_residual for m in ms],
            "mode_complexity": [m.complexity for m in ms],
            "halfpower_freq_hz": [m.halfpower_freq_hz for m in ms],
            "halfpower_damping_ratio": [m.halfpower_damping_ratio for m in ms],
            "bands_hz": [list(m.band_hz) for m in ms],
            "fit_bands_hz": [list(m.fit_band_hz or m.band_hz) for m in ms],
            "method": [m.method for m in ms],
            "output_names": list(self.output_names),
            "input_name": self.input_name,
            "nperseg": self.nperseg,
            "n_averages": self.n_averages,
            "n_bootstrap": self.n_bootstrap,
            "uncertainty": "COV = std/mean over a bootstrap of the Welch segments",
            "identification_method": self.method,
            "band_hz": None if self.band_hz is None else list(self.band_hz),
            "mode_flags": [list(m.flags) for m in ms],
            "n_stable_orders": [m.n_stable for m in ms],
            "mode_coherence": [m.coherence for m in ms],
            "channels": [c.to_dict() for c in self.channels],
            "rejected_poles": [c.to_dict() for c in self.rejected],
            "cross_check": list(self.cross_check),
            "warnings": list(self.warnings),
        }


def _fit_band(frf: FRFEstimate, fit_band, own_band, f_guess, n_modes=1, n_iter=8,
              solver="normal"):
    """Fit ``n_modes`` over ``fit_band``; return the fit and the pole lying in ``own_band``."""
    sel = frf.band(*fit_band)
    fit = fit_rational_fraction(
        frf.freq[sel], frf.h1[:, sel], frf.coherence[:, sel], n_modes=n_modes, n_iter=n_iter,
        solver=solver,
    )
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


def identify_modes(
    spectra: SegmentSpectra | FRFEstimate,
    *,
    method: str = "lscf",
    n_modes: int | None = None,
    bands: Sequence[tuple[float, float]] | None = None,
    f_range: tuple[float, float] = (0.15, 8.0),
    n_bootstrap: int = 50,
    seed: int = 0,
    dofs: Sequence | None = None,
    progress: bool = False,
    **options,
) -> ModalIdentification:
    """Identify natural frequencies, damping ratios and mode shapes from measured FRFs.

    Parameters
    ----------
    spectra : SegmentSpectra or FRFEstimate
        Segment spectra (enables the bootstrap COV) or an already averaged FRF.
    method : {"lscf", "peaks"}
        ``"lscf"`` (default): the stabilisation-diagram method of :mod:`.polymax` with the peak
        picking as a cross-check; ``"peaks"``: peak picking with band fits alone
        (:func:`identify_modes_peaks`; with ``bands`` always this one).
    n_modes : int, optional
        Most modes to keep (default: one per live output).
    bands : list of (f1, f2), optional
        One mode per band (Hz), peak-picking method.
    f_range : (f1, f2)
        Band searched, Hz (the thesis used 0.15-8 Hz).
    n_bootstrap : int
        Bootstrap resamples of the segments for the COV (0 to skip).
    seed : int
        Seed of the bootstrap.
    dofs : sequence, optional
        Floor label of every output.
    progress : bool
        Progress lines on stderr.
    **options
        ``settings`` (:class:`.polymax.LSCFSettings`) for ``"lscf"``; ``half_width`` and
        ``fit`` for ``"peaks"``.

    Returns
    -------
    ModalIdentification
    """
    if method == "peaks" or bands:
        return identify_modes_peaks(spectra, n_modes=n_modes, bands=bands, f_range=f_range,
                                    n_bootstrap=n_bootstrap, seed=seed, dofs=dofs, **options)
    if method != "lscf":
        raise InputError(f"identification method {method!r}; expected 'lscf' or 'peaks'")
    from shakerdesign.fe_update.polymax import identify_modes_lscf

    return identify_modes_lscf(spectra, n_modes=n_modes, f_range=f_range,
                               n_bootstrap=n_bootstrap, seed=seed, dofs=dofs,
                               progress=progress, **options)


def identify_modes_peaks(
    spectra: SegmentSpectra | FRFEstimate,
    *,
    n_modes: int | None = None,
    bands: Sequence[tuple[float, float]] | None = None,
    f_range: tuple[float, float] = (0.15, 8.0),
    half_width: float = 0.12,
    fit: str = "mdof",
    n_bootstrap: int = 50,
    seed: int = 0,
    dofs: Sequence | None = None,
    bootstrap_modes: Sequence[int] | None = None,
    solver: str = "normal",
) -> ModalIdentification:
    """Peak picking with band fits (the cross-check of the LSCF method, and its fallback).

    Parameters
    ----------
    spectra : SegmentSpectra or FRFEstimate
        Segment spectra (enables the bootstrap COV) or an already averaged FRF.
    n_modes : int, optional
        Number of modes to pick without ``bands`` (default: the number of outputs).
    bands : list of (f1, f2), optional
        One mode per band (Hz); the fit is restricted to the band.
    f_range : (f1, f2)
        Search range for automatic peak picking (the thesis used 0.15-8 Hz).
    half_width : float
        Relative half width of the band attributed to each automatically picked peak (cut at
        the midpoints to the neighbouring peaks); the mode's pole must lie in it.
    fit : {"mdof", "sdof"}
        Without ``bands``: ``"mdof"`` fits each mode together with its neighbouring peaks over
        the span between them; ``"sdof"`` fits one mode over its own band. With ``bands``, one
        mode is fitted per band.
    n_bootstrap : int
        Bootstrap resamples of the segments for the COV (0 to skip).
    bootstrap_modes : sequence of int, optional
        Indices (0-based, in frequency order) of the modes the bootstrap refits (default all).
    solver : {"normal", "svd"}
        Least-squares solver of the band fits (:func:`.rational.levy_sk`); ``"svd"`` is the
        implementation before the LSCF method, kept for the benchmark.

    Returns
    -------
    ModalIdentification
    """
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
                complexity=_complexity(shape_src),
                method=method,
                fit_band_hz=fit_band,
            )
        )
    if n_bootstrap > 0 and isinstance(spectra, SegmentSpectra) and spectra.n_segments > 1:
        rng = np.random.default_rng(seed)
        samples: list[list[tuple[float, float]]] = [[] for _ in modes]
        for _ in range(n_bootstrap):
            pick = rng.integers(0, spectra.n_segments, spectra.n_segments)
            frf_b = spectra.frf(pick)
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
            arr = np.array(smp, dtype=float).reshape(-1, 2)
            if arr.shape[0] >= 3:
                mean = np.nanmean(arr, axis=0)
                std = np.nanstd(arr, axis=0, ddof=1)
                mode.freq_cov, mode.damping_cov = (std / mean).tolist()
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


def mac(phi_a, phi_b) -> np.ndarray:
    """Modal assurance criterion matrix MAC[i, j] between columns phi_a[:, i] and phi_b[:, j].

    MAC = |phi_a^H phi_b|^2 / ((phi_a^H phi_a)(phi_b^H phi_b)), 1 for parallel shapes.
    """
    a = np.asarray(phi_a)
    b = np.asarray(phi_b)
    a = a[:, None] if a.ndim == 1 else a
    b = b[:, None] if b.ndim == 1 else b
    if a.shape[0] != b.shape[0]:
        raise InputError(f"MAC: shapes have {a.shape[0]} and {b.shape[0]} DOFs; expected equal")
    num = np.abs(np.conj(a).T @ b) ** 2
    den = np.real(np.sum(np.conj(a) * a, axis=0))[:, None] * np.real(
        np.sum(np.conj(b) * b, axis=0)
    )[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / den, 0.0)
