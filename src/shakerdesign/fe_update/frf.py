"""Frequency response function estimation from measured input/output records.

H1 = S_xy / S_xx (unbiased by output noise), H2 = S_yy / S_yx (unbiased by input noise) and the
ordinary coherence gamma^2 = |S_xy|^2 / (S_xx S_yy), all from Welch-averaged spectra
(``scipy.signal.csd`` / ``welch``). The thesis's Fig. 3.20 is H1 from the HMD absolute
acceleration to each floor's absolute acceleration.

The per-segment spectra (:class:`SegmentSpectra`) keep every windowed Welch segment, so that
any resample of the segments gives the same H1 again (the bootstrap of the identification), and
:func:`check_channels` tells a dead or noisy output from its coherence and power.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.testdata import floor_channel

__all__ = ["FRFEstimate", "WelchWindow", "estimate_frf", "lowpass", "SegmentSpectra",
           "segment_spectra", "ChannelCheck", "check_channels", "subset_outputs"]


@dataclass
class FRFEstimate:
    """Averaged FRF estimates from one input to one or more outputs.

    Attributes
    ----------
    freq : ndarray, shape (n_freq,)
        Frequencies, Hz.
    h1, h2 : ndarray, complex, shape (n_out, n_freq)
        H1 = Syx/Sxx and H2 = Syy/Sxy (output units per input unit).
    coherence : ndarray, shape (n_out, n_freq)
        Ordinary coherence, 0..1.
    nperseg : int
        Segment length, samples.
    n_averages : int
        Number of (overlapping) segments averaged.
    input_name : str
    output_names : list of str
    fs : float
        Sampling rate of the record, Hz.
    """

    freq: np.ndarray
    h1: np.ndarray
    h2: np.ndarray
    coherence: np.ndarray
    nperseg: int
    n_averages: int
    input_name: str = "input"
    output_names: list[str] = field(default_factory=list)
    fs: float = float("nan")
    window: str = "hann"
    overlap: float = 0.5

    @property
    def df(self) -> float:
        """Frequency resolution, Hz."""
        return float(self.freq[1] - self.freq[0]) if self.freq.size > 1 else float("nan")

    def output(self, name: str) -> int:
        """Row index of an output channel by name (a floor's in any spelling
        :func:`~.testdata.floor_channel` reads)."""
        try:
            if name in self.output_names:
                return self.output_names.index(name)
            return [floor_channel(n) for n in self.output_names].index(floor_channel(name))
        except ValueError:
            raise InputError(
                f"FRF: no output {name!r}; available: {', '.join(self.output_names)}"
            ) from None

    def band(self, f_lo: float, f_hi: float) -> np.ndarray:
        """Boolean mask of the frequencies in [f_lo, f_hi] Hz."""
        return (self.freq >= f_lo) & (self.freq <= f_hi)

    def to_dict(self) -> dict:
        """JSON-able summary with the FRFs as magnitude/phase lists."""
        return {
            "input_name": self.input_name,
            "output_names": list(self.output_names),
            "fs": self.fs,
            "nperseg": self.nperseg,
            "n_averages": self.n_averages,
            "window": self.window,
            "overlap": self.overlap,
            "freq_hz": self.freq.tolist(),
            "h1_abs": np.abs(self.h1).tolist(),
            "h1_phase_rad": np.angle(self.h1).tolist(),
            "coherence": self.coherence.tolist(),
        }


@dataclass(frozen=True)
class WelchWindow:
    """How the Welch segments are cut: the window (``scipy.signal.get_window`` name), the
    overlap of consecutive segments (0 <= overlap < 1) and the per-segment detrending
    (``"constant"``, ``"linear"``, or False / "" for none)."""

    window: str = "hann"
    overlap: float = 0.5
    detrend: str | bool = "constant"


def lowpass(x: np.ndarray, fs: float, cutoff_hz: float, order: int = 8) -> np.ndarray:
    """Zero-phase Butterworth low-pass along the last axis (the author's 8 Hz pre-filter)."""
    if not 0 < cutoff_hz < fs / 2:
        raise InputError(f"low-pass cutoff {cutoff_hz} Hz; expected between 0 and fs/2 = {fs / 2}")
    sos = signal.butter(order, cutoff_hz, btype="low", fs=fs, output="sos")
    pad = 3 * (2 * len(sos) + 1)  # what sosfiltfilt pads either end with (its default)
    if np.shape(x)[-1] <= pad:
        raise InputError(f"low-pass at {cutoff_hz:g} Hz: the record has {np.shape(x)[-1]} "
                         f"sample(s); the zero-phase filter needs more than {pad}")
    return signal.sosfiltfilt(sos, x, axis=-1)


def _n_segments(n: int, nperseg: int, noverlap: int) -> int:
    return 1 + (n - nperseg) // (nperseg - noverlap)


def estimate_frf(
    x,
    y,
    fs: float,
    *,
    nperseg: int = 4096,
    welch: WelchWindow | None = None,
    lowpass_hz: float | None = None,
    input_name: str = "input",
    output_names: Sequence[str] | None = None,
) -> FRFEstimate:
    """Estimate H1, H2 and coherence from input ``x`` to outputs ``y`` (Welch averaging).

    Parameters
    ----------
    x : array_like, shape (N,)
        Input record (e.g. HMD absolute acceleration, m/s^2).
    y : array_like, shape (N,) or (n_out, N)
        Output record(s), time along the last axis.
    fs : float
        Sampling rate, Hz.
    nperseg : int
        Segment length (frequency resolution fs/nperseg).
    welch : WelchWindow, optional
        Window, overlap and detrending of the segments (default Hann, 50 %, mean removed).
    lowpass_hz : float, optional
        Zero-phase low-pass applied to input and outputs first (the thesis used 8 Hz).
    input_name : str
        Name of the input channel.
    output_names : sequence of str, optional
        Names of the outputs (default output1, output2, ...).

    Returns
    -------
    FRFEstimate

    Examples
    --------
    A record through a pure gain of 2 (with a little output noise): H1 is 2 and the coherence
    close to 1.

    >>> import numpy as np
    >>> from shakerdesign.fe_update.frf import estimate_frf
    >>> rng = np.random.default_rng(0)
    >>> x = rng.standard_normal(4096)
    >>> frf = estimate_frf(x, 2 * x + 0.01 * rng.standard_normal(4096), 100.0, nperseg=256)
    >>> frf.n_averages, round(float(np.median(np.abs(frf.h1))), 3)
    (31, 2.0)
    >>> bool(np.median(frf.coherence) > 0.99)
    True
    """
    w = welch or WelchWindow()
    window, overlap, detrend = w.window, w.overlap, w.detrend
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 1:
        raise InputError(f"FRF input must be one channel (1-D), got shape {x.shape}")
    y2 = np.atleast_2d(y)
    if y2.ndim != 2 or y2.shape[-1] != x.size:
        raise InputError(
            f"FRF outputs of shape {y.shape} do not match the input length {x.size} "
            "(expected time along the last axis)"
        )
    if not (fs > 0 and np.isfinite(fs)):
        raise InputError(f"FRF: sampling rate fs={fs!r}; expected > 0 Hz")
    nperseg = int(nperseg)
    if not 8 <= nperseg <= x.size:
        raise InputError(f"FRF: nperseg={nperseg}; expected between 8 and the record length "
                         f"{x.size}")
    if not 0 <= overlap < 1:
        raise InputError(f"FRF: overlap={overlap}; expected 0 <= overlap < 1")
    if output_names is None:
        output_names = [f"output{i + 1}" for i in range(y2.shape[0])]
    output_names = list(output_names)
    if len(output_names) != y2.shape[0]:
        raise InputError(f"FRF: {len(output_names)} output names for {y2.shape[0]} outputs")
    if lowpass_hz is not None:
        x = lowpass(x, fs, lowpass_hz)
        y2 = lowpass(y2, fs, lowpass_hz)
    noverlap = int(round(overlap * nperseg))
    kw = dict(fs=fs, window=window, nperseg=nperseg, noverlap=noverlap, detrend=detrend)
    freq, sxx = signal.welch(x, **kw)
    _, syy = signal.welch(y2, axis=-1, **kw)
    # scipy's csd(x, y) = E[conj(X) Y] = S_xy in the convention H1 = S_xy / S_xx.
    _, sxy = signal.csd(x[None, :], y2, axis=-1, **kw)
    with np.errstate(divide="ignore", invalid="ignore"):
        h1 = sxy / sxx[None, :]
        h2 = syy / np.conj(sxy)
        coh = np.abs(sxy) ** 2 / (sxx[None, :] * syy)
    return FRFEstimate(
        freq=freq,
        h1=h1,
        h2=h2,
        coherence=np.clip(np.real(coh), 0.0, 1.0),
        nperseg=nperseg,
        n_averages=_n_segments(x.size, nperseg, noverlap),
        input_name=input_name,
        output_names=output_names,
        fs=float(fs),
        window=window,
        overlap=float(overlap),
    )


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
    welch: WelchWindow | None = None,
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
    welch : WelchWindow, optional
        Window, overlap and detrending of the segments (default Hann, 50 %, mean removed).
    input_name : str
        Name of the input channel.
    output_names : sequence of str, optional
        Names of the outputs (default output1, output2, ...).

    Returns
    -------
    SegmentSpectra
    """
    w = welch or WelchWindow()
    window, overlap, detrend = w.window, w.overlap, w.detrend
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



@dataclass
class ChannelCheck:
    """Per-output health: median coherence in the band, the verdict and why."""

    name: str
    median_coherence: float
    status: str  # "ok" | "noisy" | "dead"
    why: str = ""

    def to_dict(self) -> dict:
        return {"name": self.name, "median_coherence": self.median_coherence,
                "status": self.status, "why": self.why}



def check_channels(frf: FRFEstimate, band_hz: tuple[float, float], *,
                   power: np.ndarray | None = None, noisy_ratio: float = 0.35,
                   dead_power: float = 1e-6) -> list[ChannelCheck]:
    """Dead and noisy outputs.

    Dead: a power in the band below ``dead_power`` times the median of the outputs' (a cable
    off reads a constant), no finite FRF, or a median coherence below 1.5 / n_averages (noise
    alone gives about 1 / n_averages; not applied when the averaging is unknown). Noisy: a
    median coherence below ``noisy_ratio`` times the best channel's.

    Parameters
    ----------
    frf : FRFEstimate
        The measured FRFs and coherence.
    band_hz : (f_lo, f_hi)
        Band of the check, Hz.
    power : ndarray (n_out,), optional
        Mean output power in the band (from the segment spectra).
    noisy_ratio : float
        Share of the best channel's median coherence below which a channel is noisy.
    dead_power : float
        Share of the median channel power below which a channel is dead.

    Returns
    -------
    list of ChannelCheck
    """
    sel = frf.band(*band_hz)
    coh = np.nan_to_num(frf.coherence[:, sel])
    med = np.median(coh, axis=1)
    h = frf.h1[:, sel]
    flat = ~np.all(np.isfinite(h), axis=1) | np.all(np.abs(np.nan_to_num(h)) == 0, axis=1)
    floor = 1.5 / max(frf.n_averages, 1)
    ref_power = float(np.median(power)) if power is not None else 0.0
    best = float(np.max(med)) if med.size else 0.0
    out = []
    for i, name in enumerate(frf.output_names):
        status, why = "ok", ""
        if power is not None and power[i] < dead_power * ref_power:
            status, why = "dead", (f"power {power[i] / ref_power:.1e} of the median channel's "
                                   "in the band")
        elif flat[i]:
            status, why = "dead", "no finite, non-zero FRF value in the band"
        elif frf.n_averages > 1 and med[i] < floor:
            status, why = "dead", (f"median coherence {med[i]:.3f}, at the level of noise "
                                   f"({floor:.3f} for {frf.n_averages} averages)")
        elif med[i] < noisy_ratio * best:
            status, why = "noisy", (f"median coherence {med[i]:.2f} against {best:.2f} for the "
                                    "best channel")
        out.append(ChannelCheck(name=name, median_coherence=float(med[i]), status=status,
                                why=why))
    return out



def subset_outputs(frf: FRFEstimate, keep: np.ndarray) -> FRFEstimate:
    """The FRFs of the outputs where ``keep`` is True (the others left out)."""
    return FRFEstimate(freq=frf.freq, h1=frf.h1[keep], h2=frf.h2[keep],
                       coherence=frf.coherence[keep], nperseg=frf.nperseg,
                       n_averages=frf.n_averages, input_name=frf.input_name,
                       output_names=[n for n, k in zip(frf.output_names, keep, strict=True)
                                     if k],
                       fs=frf.fs, window=frf.window, overlap=frf.overlap)



#: Damping ratio assumed for the lowest mode when the segment length is chosen (a lightly
#: damped building: the thesis's tower identified 1.5-3.8 %).
WELCH_DAMPING = 0.02
#: Frequency bins the lowest mode's half-power band should span (2 zeta f / df), and the
#: fewest it may span (the parametric fit still resolves the pole, with a damping bias).
WELCH_BINS_PER_BANDWIDTH = 1.5
WELCH_MIN_BINS_PER_BANDWIDTH = 0.75
#: Fewest Welch averages (50 % overlap) for a usable coherence and H1 bias.
WELCH_MIN_AVERAGES = 6


@dataclass(frozen=True)
class WelchSettings:
    """Segment length chosen from the record length and the lowest mode's bandwidth."""

    nperseg: int
    overlap: float
    n_averages: int
    df_hz: float
    lowest_mode_hz: float
    bandwidth_hz: float

    def to_dict(self) -> dict:
        return {"nperseg": self.nperseg, "overlap": self.overlap,
                "n_averages": self.n_averages, "df_hz": self.df_hz,
                "lowest_mode_hz": self.lowest_mode_hz, "bandwidth_hz": self.bandwidth_hz,
                "assumed_damping_ratio": WELCH_DAMPING,
                "bins_per_bandwidth": self.bandwidth_hz / self.df_hz}

    def describe(self, fs: float) -> str:
        return (f"Welch: {self.nperseg} samples a segment ({self.nperseg / fs:.1f} s, df "
                f"{self.df_hz:.4g} Hz), {100 * self.overlap:.0f} % overlap, {self.n_averages} "
                f"averages; lowest mode ~{self.lowest_mode_hz:.3g} Hz, half-power band "
                f"{self.bandwidth_hz:.3g} Hz at {100 * WELCH_DAMPING:g} % damping = "
                f"{self.bandwidth_hz / self.df_hz:.1f} bins")


def welch_settings(n_samples: int, fs: float, lowest_mode_hz: float) -> WelchSettings:
    """Segment length from the record length and the lowest mode's half-power band.

    The band 2 zeta f (zeta = :data:`WELCH_DAMPING`) should span
    :data:`WELCH_BINS_PER_BANDWIDTH` bins: the shortest power-of-two segment that does,
    shortened (by powers of two) until the record gives :data:`WELCH_MIN_AVERAGES` averages
    at 50 % overlap; refused when the band then spans fewer than
    :data:`WELCH_MIN_BINS_PER_BANDWIDTH` bins.

    Examples
    --------
    The tower's 409.6 s record at 100 Hz, lowest mode 0.52 Hz:

    >>> from shakerdesign.fe_update.frf import welch_settings
    >>> w = welch_settings(40960, 100.0, 0.52)
    >>> w.nperseg, w.n_averages
    (8192, 9)
    """
    if not lowest_mode_hz > 0:
        raise InputError(f"`lowest_mode_hz` {lowest_mode_hz}: expected a frequency > 0 Hz")
    bw = 2 * WELCH_DAMPING * lowest_mode_hz
    nperseg = int(2 ** np.ceil(np.log2(max(fs * WELCH_BINS_PER_BANDWIDTH / bw, 16))))
    while nperseg > 16 and (n_samples < nperseg or
                            _n_segments(n_samples, nperseg, nperseg // 2) < WELCH_MIN_AVERAGES):
        nperseg //= 2
    n_avg = _n_segments(n_samples, nperseg, nperseg // 2) if n_samples >= nperseg else 0
    if bw / (fs / nperseg) < WELCH_MIN_BINS_PER_BANDWIDTH or n_avg < WELCH_MIN_AVERAGES:
        need = int(2 ** np.ceil(np.log2(fs * WELCH_MIN_BINS_PER_BANDWIDTH / bw)))
        need_s = (need + (WELCH_MIN_AVERAGES - 1) * need // 2) / fs
        raise InputError(
            f"record {n_samples / fs:.1f} s is too short for the lowest mode at "
            f"{lowest_mode_hz:.3g} Hz: its half-power band ({bw:.3g} Hz at "
            f"{100 * WELCH_DAMPING:g} % damping) needs segments of {need / fs:.1f} s (df "
            f"{fs / need:.3g} Hz) and {WELCH_MIN_AVERAGES} averages at 50 % overlap, i.e. "
            f"at least {need_s:.0f} s; record longer, or raise the band's lower limit "
            "(`f_range`) above that mode")
    return WelchSettings(nperseg=nperseg, overlap=0.5, n_averages=n_avg, df_hz=fs / nperseg,
                         lowest_mode_hz=float(lowest_mode_hz), bandwidth_hz=bw)


def lowest_resonance_hz(x: np.ndarray, y: np.ndarray, fs: float,
                        f_range: tuple[float, float]) -> float:
    """The lowest resonance in ``f_range`` from a coarse cross spectrum (8 segments).

    A local maximum of the summed |G_xy| above a tenth of the band's largest, the lowest one.
    """
    n = x.size
    nperseg = int(2 ** np.floor(np.log2(max(n // 4, 16))))
    f, g = signal.csd(x[None, :], np.atleast_2d(y), fs=fs, nperseg=nperseg)
    mag = np.sum(np.abs(g), axis=0)
    sel = np.flatnonzero((f >= max(f_range[0], 2 * fs / nperseg)) & (f <= f_range[1]))
    if sel.size < 3:
        return float(max(f_range[0], fs / nperseg))
    m = mag[sel]
    peaks = [i for i in range(1, m.size - 1) if m[i] >= m[i - 1] and m[i] >= m[i + 1]
             and m[i] >= 0.1 * m.max()]
    return float(f[sel[peaks[0]]]) if peaks else float(f[sel[int(np.argmax(m))]])
