"""Frequency response function estimation from measured input/output records.

H1 = S_xy / S_xx (unbiased by output noise), H2 = S_yy / S_yx (unbiased by input noise) and the
ordinary coherence gamma^2 = |S_xy|^2 / (S_xx S_yy), all from Welch-averaged spectra
(``scipy.signal.csd`` / ``welch``). The thesis's Fig. 3.20 is H1 from the HMD absolute
acceleration to each floor's absolute acceleration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from shakerdesign.core.errors import InputError

__all__ = ["FRFEstimate", "estimate_frf", "lowpass"]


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
        """Row index of an output channel by name."""
        try:
            return self.output_names.index(name)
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
    window: str = "hann",
    overlap: float = 0.5,
    detrend: str | bool = "constant",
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
    window : str
        Window name understood by ``scipy.signal.get_window``.
    overlap : float
        Fraction of segment overlap, 0 <= overlap < 1.
    detrend : {"constant", "linear", False}
        Per-segment detrending.
    lowpass_hz : float, optional
        Zero-phase low-pass applied to input and outputs first (the thesis used 8 Hz).

    Returns
    -------
    FRFEstimate
    """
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
