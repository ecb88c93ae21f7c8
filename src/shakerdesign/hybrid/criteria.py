"""The criteria of the hybrid-testing literature, on a rehearsal and its reference.

* tracking delay: the lag (ms) that maximises the cross-correlation of the measured interface
  motion with the reference, refined between samples by a parabola through the peak;
* normalised RMS and peak tracking error: rms(y − r)/rms(r) and max|y − r|/max|r|, in %;
* every floor's normalised RMS and peak error of displacement and acceleration against the
  monolithic reference, in %, the same two ratios.
"""

from __future__ import annotations

import numpy as np


def nrms_pct(x: np.ndarray, ref: np.ndarray) -> float:
    """100 · rms(x − ref) / rms(ref).

    Examples
    --------
    >>> import numpy as np
    >>> round(nrms_pct(np.array([1.0, -1.0]) * 1.1, np.array([1.0, -1.0])), 6)
    10.0
    """
    den = float(np.sqrt(np.mean(ref**2)))
    return float(100 * np.sqrt(np.mean((x - ref) ** 2)) / den) if den > 0 else float("nan")


def npeak_pct(x: np.ndarray, ref: np.ndarray) -> float:
    """100 · max|x − ref| / max|ref|."""
    den = float(np.max(np.abs(ref)))
    return float(100 * np.max(np.abs(x - ref)) / den) if den > 0 else float("nan")


def tracking_delay_s(measured: np.ndarray, reference: np.ndarray, fs: float,
                     max_lag_s: float = 0.5) -> float:
    """The delay of ``measured`` behind ``reference`` by cross-correlation, s.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(2000) / 1000.0
    >>> r = np.sin(2 * np.pi * 2 * t) * np.exp(-t)
    >>> round(1e3 * tracking_delay_s(np.roll(r, 7), r, 1000.0), 1)
    7.0
    """
    m = measured - np.mean(measured)
    r = reference - np.mean(reference)
    n = m.size
    L = int(min(max_lag_s * fs, n - 1))
    lags = np.arange(-L, L + 1)
    spec = np.fft.rfft(m, 2 * n) * np.conj(np.fft.rfft(r, 2 * n))
    xc = np.fft.irfft(spec, 2 * n)
    vals = np.concatenate([xc[-L:], xc[:L + 1]]) if L else xc[:1]
    i = int(np.argmax(vals))
    frac = 0.0
    if 0 < i < vals.size - 1:
        a, b, c = vals[i - 1], vals[i], vals[i + 1]
        den = a - 2 * b + c
        frac = 0.5 * (a - c) / den if den != 0 else 0.0
    return float((lags[i] + frac) / fs)


def floor_errors(hybrid_disp, hybrid_acc, ref_disp, ref_acc, floors) -> list[dict]:
    """Per floor: nRMS and peak errors (%) of displacement and acceleration.

    Parameters
    ----------
    hybrid_disp, hybrid_acc : ndarray (n_floors, N)
        The rehearsal's floor displacements (m) and absolute accelerations (m/s²).
    ref_disp, ref_acc : ndarray (n_floors, N)
        The monolithic reference's.
    floors : sequence of int
        The floor labels of the rows.

    Returns
    -------
    list of dict
        One row per floor: ``displacement_nrms_pct``, ``displacement_peak_pct``,
        ``acceleration_nrms_pct``, ``acceleration_peak_pct``.
    """
    rows = []
    for i, f in enumerate(floors):
        rows.append({"floor": int(f),
                     "displacement_nrms_pct": nrms_pct(hybrid_disp[i], ref_disp[i]),
                     "displacement_peak_pct": npeak_pct(hybrid_disp[i], ref_disp[i]),
                     "acceleration_nrms_pct": nrms_pct(hybrid_acc[i], ref_acc[i]),
                     "acceleration_peak_pct": npeak_pct(hybrid_acc[i], ref_acc[i])})
    return rows


def growth_rate_per_s(x: np.ndarray, fs: float, start: int, window_s: float = 1.0) -> float:
    """The exponential growth rate (1/s) of ``x`` after sample ``start``: the slope of
    log RMS over consecutive windows, fitted over the later half (negative: decaying).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 60, 0.01)
    >>> round(growth_rate_per_s(np.exp(0.05 * t) * np.sin(9 * t), 100.0, 0), 3)
    0.05
    """
    w = max(int(round(window_s * fs)), 2)
    tail = x[start:]
    nwin = tail.size // w
    if nwin < 4:
        return float("nan")
    rms = np.sqrt(np.mean(tail[: nwin * w].reshape(nwin, w) ** 2, axis=1))
    t = (np.arange(nwin) + 0.5) * window_s
    half = nwin // 2
    keep = rms[half:] > 0
    if keep.sum() < 2:
        return float("nan")
    return float(np.polyfit(t[half:][keep], np.log(rms[half:][keep]), 1)[0])
