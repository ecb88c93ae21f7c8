"""HMD actuator dynamics: rational fits of the measured FRF and its inverse, and compensation.

The HMD is driven by a voltage command; its absolute acceleration follows through the actuator's
own dynamics G_act(s) = A_hmd(s) / V(s). To make the HMD produce a designed acceleration, the
thesis (§2.5.2, §3.2.5, Fig. 3.24–3.25) measures the inverse FRF, approximates it by a rational
function with MATLAB's ``invfreqs`` (damped Gauss–Newton on the squared error between the
measured and the model frequency response) and runs it as a filter in front of the actuator
(Eq. 2.35 is such a fitted inverse with equal numerator and denominator orders; Eq. 2.36 its
state-space realisation).

This module provides

- the fits themselves, :func:`fit_rational` (an ``invfreqs`` equivalent) and their result
  :class:`TransferFunctionFit`, from :mod:`.transfer_function`;
- :class:`ActuatorModel`, a forward fit (V → m/s^2) and a directly fitted inverse (m/s^2 → V),
  saved as ``actuator.json``, turning a designed HMD acceleration into the voltage command;
- :func:`fit_actuator`, the whole identification from a command/acceleration record.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable as _plain
from shakerdesign.core.readers import read_json_object
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.model.transfer_function import TransferFunctionFit, fit_rational

__all__ = [
    "TransferFunctionFit",
    "fit_rational",
    "ActuatorModel",
    "fit_actuator",
    "ActuatorFitOptions",
    "load_actuator",
    "DEFAULT_BAND_HZ",
]

DEFAULT_BAND_HZ = (0.3, 10.0)
"""Default band of trust for the tower's HMD: coherence of the white-noise test is ≳ 0.8 there."""


# --------------------------------------------------------------------------------------------
# Actuator model: forward and inverse fits, compensation
# --------------------------------------------------------------------------------------------


def _band_window(freq_hz: np.ndarray, band_hz: tuple[float, float], taper: float) -> np.ndarray:
    """1 inside the band, raised-cosine to 0 at f_lo·(1−taper) and f_hi·(1+taper), 0 beyond."""
    f_lo, f_hi = band_hz
    f = np.abs(freq_hz)
    win = np.zeros_like(f)
    win[(f >= f_lo) & (f <= f_hi)] = 1.0
    lo0, hi0 = f_lo * (1 - taper), f_hi * (1 + taper)
    rise = (f > lo0) & (f < f_lo)
    win[rise] = 0.5 * (1 - np.cos(np.pi * (f[rise] - lo0) / (f_lo - lo0)))
    fall = (f > f_hi) & (f < hi0)
    win[fall] = 0.5 * (1 + np.cos(np.pi * (f[fall] - f_hi) / (hi0 - f_hi)))
    return win


def _apply_tf_fft(fit: TransferFunctionFit, x: np.ndarray, fs: float, window_band,
                  taper) -> np.ndarray:
    """x filtered by fit(jω)·W(ω) through a zero-padded FFT (two-sided, non-causal if needed).

    Evaluating the rational function on the jω axis gives the unique bounded (two-sided)
    impulse response: causal for left-half-plane poles, anti-causal for right-half-plane ones.
    The record is zero-padded on both sides by the slowest pole's settling time so that the
    circular convolution equals the linear one; the padding is dropped again.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    poles = fit.poles
    slow = np.min(np.abs(poles.real)) if poles.size else np.inf
    settle = 9.0 / slow if np.isfinite(slow) and slow > 0 else 0.0  # e^-9 ≈ 1e-4
    n_pad = int(min(np.ceil(settle * fs), 20 * n)) + 16
    total = int(2 ** np.ceil(np.log2(n + 2 * n_pad)))
    padded = np.zeros(x.shape[:-1] + (total,))
    padded[..., n_pad:n_pad + n] = x
    freq = np.fft.rfftfreq(total, 1 / fs)
    resp = fit(freq)
    if window_band is not None:
        resp = resp * _band_window(freq, window_band, taper)
    # The Nyquist bin of a real signal must stay real.
    if total % 2 == 0:
        resp[-1] = resp[-1].real
    y = np.fft.irfft(np.fft.rfft(padded, axis=-1) * resp, total, axis=-1)
    return y[..., n_pad:n_pad + n]


def _consistent_inverse(forward: TransferFunctionFit, inverse_orders=None) -> TransferFunctionFit:
    """The compensator: the inverse of the forward fit itself, so G_fit·G_inv ≡ 1 in band.

    For equal orders it is the algebraic inverse (right-half-plane zeros of G kept: they are
    handled by the non-causal application). Otherwise 1/G_fit is fitted over the band on a
    dense grid with orders (na, na), which makes it proper.
    """
    nb, na = forward.order
    if nb == na and inverse_orders in (None, (na, nb)):
        inv = forward.inverse(reflect_zeros=None)
        inv.notes.append("algebraic inverse of the forward fit")
    else:
        f_lo, f_hi = forward.band_hz
        grid = np.geomspace(max(f_lo, 1e-3 * f_hi), f_hi, 400)
        ni, di = inverse_orders or (na, na)
        inv = fit_rational(grid, 1.0 / forward(grid), ni, di, band=forward.band_hz,
                           stable=False, iterations=60)
        inv.notes.append("fit of the forward fit's inverse (noise-free) over the band")
    errs = inv.errors_against(*_dense(forward))
    for key, val in errs.items():
        setattr(inv, key, val)
    return inv


def _dense(forward: TransferFunctionFit):
    f_lo, f_hi = forward.band_hz
    grid = np.geomspace(max(f_lo, 1e-3 * f_hi), f_hi, 400)
    return grid, 1.0 / forward(grid)


@dataclass
class ActuatorModel:
    """HMD actuator dynamics and their compensation (thesis §3.2.5, Fig. 3.24–3.25).

    Attributes
    ----------
    forward : TransferFunctionFit
        G_fit(s): command volts → HMD absolute acceleration (m/s^2 per V), fitted to the
        measured FRF over ``band_hz``.
    inverse : TransferFunctionFit
        The compensator used by :meth:`command_voltage` (m/s^2 → V): the inverse of
        ``forward`` itself (exact for equal orders), so that G_fit·G_inv = 1 in the band.
        Its poles are G's zeros; those in the right half-plane are kept and realised
        anti-causally, which an offline command computation can do.
    inverse_measured : TransferFunctionFit or None
        The thesis's way (Eq. 2.35): 1/H measured, fitted directly with its own orders. Kept
        for Fig. 3.25 and as a check (its product with ``forward`` is ≈ 1 within both fits'
        errors), not used for the command: two independent fits of a noisy FRF disagree by
        their fit errors (tenths of a dB, degrees), which alone would be several per cent of
        the command.
    fs : float
        Sampling rate of the identification (the rig's rate), Hz.
    band_hz : (f_lo, f_hi)
        Band where the FRF was measured with good coherence and the fits are trusted.
    taper : float
        Relative width of the raised-cosine roll-off outside the band (see command_voltage).
    frf : dict
        Summary of the FRF estimate (nperseg, averages, channels, coherence in band, file).
    """

    forward: TransferFunctionFit
    inverse: TransferFunctionFit
    fs: float
    band_hz: tuple[float, float]
    inverse_measured: TransferFunctionFit | None = None
    taper: float = 0.5
    frf: dict[str, Any] = field(default_factory=dict)

    @property
    def settle_s(self) -> float:
        """Time (s) the compensator's response extends on either side of its input.

        9/min|Re p| over the inverse's poles (e^-9 ≈ 1e-4): right-half-plane poles give an
        anti-causal response, so a command must have this much quiet lead (and tail) around
        the designed acceleration for the voltage to start (and end) at rest; pad the
        designed acceleration with zeros, or the command loses what falls outside the record.
        """
        slow = np.min(np.abs(self.inverse.poles.real)) if self.inverse.poles.size else np.inf
        return float(9.0 / slow) if slow > 0 and np.isfinite(slow) else 0.0

    def band_limited(self, accel, fs: float | None = None) -> np.ndarray:
        """The part of ``accel`` the actuator model can reproduce: the band window applied."""
        fs = self.fs if fs is None else fs
        ones = TransferFunctionFit(num=np.ones(1), den=np.ones(1), band_hz=self.band_hz)
        return _apply_tf_fft(ones, accel, fs, self.band_hz, self.taper)

    def command_voltage(self, accel_cmd, fs: float | None = None) -> np.ndarray:
        """Voltage command making the HMD produce ``accel_cmd`` (m/s^2), along the last axis.

        V(ω) = W(ω)·G_inv(jω)·A(ω), computed offline in the frequency domain on the
        zero-padded record. W is 1 over ``band_hz`` and falls as a raised cosine to 0 at
        f_lo·(1 − taper) and f_hi·(1 + taper): outside the band the measured FRF has poor
        coherence and the fitted inverse is an extrapolation (at low frequency it grows
        like 1/ω², the actuator being an accelerating mass on a spring), so it is not applied
        there. The non-causal evaluation realises the right-half-plane poles of G_inv (the
        actuator's non-minimum-phase zeros) as an anti-causal, bounded response: the voltage
        starts before the acceleration it produces, so give ``accel_cmd`` a quiet lead and
        tail of :attr:`settle_s` (the output has the input's length).
        """
        fs = self.fs if fs is None else fs
        self._check_fs(fs)
        return _apply_tf_fft(self.inverse, accel_cmd, fs, self.band_hz, self.taper)

    def predict_acceleration(self, volts, fs: float | None = None, *,
                             method: str = "frequency") -> np.ndarray:
        """HMD acceleration (m/s^2) the forward model predicts for the voltage ``volts``.

        ``method="frequency"`` evaluates G_fit(jω) exactly on the zero-padded record (no band
        window: the forward model is stable and causal); ``"filter"`` runs the bilinear
        discrete filter of :meth:`TransferFunctionFit.to_discrete` (what a real-time rig would run;
        its frequency warping adds a small error near the band's top).
        """
        fs = self.fs if fs is None else fs
        self._check_fs(fs)
        if method == "frequency":
            return _apply_tf_fft(self.forward, volts, fs, None, self.taper)
        if method == "filter":
            return self.forward.filter(volts, fs)
        raise InputError(f"predict_acceleration: method {method!r}; expected frequency or filter")

    def _check_fs(self, fs):
        if not (np.isfinite(fs) and fs > 2 * self.band_hz[1] * (1 + self.taper)):
            raise InputError(
                f"sampling rate {fs} Hz too low for the actuator band {self.band_hz} Hz "
                f"(need > 2·f_hi·(1+taper) = {2 * self.band_hz[1] * (1 + self.taper):g} Hz)"
            )

    def product_in_band(self, n: int = 200) -> dict[str, float]:
        """Max deviation of G_fit·G_inv from 1 over the band (|·| in dB, phase in deg)."""
        out = {}
        grid = np.geomspace(self.band_hz[0], self.band_hz[1], n)
        for key, inv in (("inverse", self.inverse), ("inverse_measured", self.inverse_measured)):
            if inv is None:
                continue
            prod = self.forward(grid) * inv(grid)
            out[f"{key}_mag_db_max"] = float(np.max(np.abs(20 * np.log10(np.abs(prod)))))
            out[f"{key}_phase_deg_max"] = float(np.max(np.abs(np.degrees(np.angle(prod)))))
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "shakerdesign.actuator",
            "version": 1,
            "description": "HMD actuator: command volts -> HMD absolute acceleration (m/s^2)",
            "input_unit": "V",
            "output_unit": "m/s^2",
            "fs_hz": self.fs,
            "band_hz": list(self.band_hz),
            "taper": self.taper,
            "forward": self.forward.to_dict(),
            "inverse": self.inverse.to_dict(),
            "inverse_measured": None if self.inverse_measured is None
            else self.inverse_measured.to_dict(),
            "product_in_band": self.product_in_band(),
            "frf": _plain(self.frf),
        }

    def save_json(self, path) -> Path:
        """Write ``actuator.json`` atomically (an existing file is replaced)."""
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"
        return write_text_atomic(path, text, force=True)


def load_actuator(path) -> ActuatorModel:
    """Read ``actuator.json``; InputError naming the file and the key when it is invalid.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from scipy import signal
    >>> from shakerdesign.model.actuator import ActuatorFitOptions, fit_actuator, load_actuator
    >>> volts = np.random.default_rng(0).standard_normal(20000)
    >>> accel = signal.lfilter(*signal.butter(2, 15.0, fs=100.0), volts)
    >>> model, _ = fit_actuator(volts, accel, 100.0, ActuatorFitOptions(order=(2, 2)))
    >>> path = model.save_json(Path(tempfile.mkdtemp()) / "actuator.json")
    >>> again = load_actuator(path)
    >>> again.band_hz, np.allclose(again.forward.den, model.forward.den)
    ((0.3, 10.0), True)
    """
    path = Path(path)
    data = read_json_object(path, "actuator model")
    for key in ("fs_hz", "band_hz", "forward", "inverse"):
        if key not in data:
            raise InputError(f"{path}: missing key {key!r}")
    try:
        fs = float(data["fs_hz"])
    except (TypeError, ValueError):
        raise InputError(f"{path}: fs_hz: expected a number in Hz") from None
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(f"{path}: fs_hz: expected a positive finite number, got {data['fs_hz']}")
    try:
        band = np.asarray(data["band_hz"], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{path}: band_hz: expected [f_lo, f_hi] in Hz") from None
    if band.shape != (2,) or not np.all(np.isfinite(band)) or not 0 < band[0] < band[1] < fs / 2:
        raise InputError(f"{path}: band_hz: expected finite [f_lo, f_hi], 0 < f_lo < f_hi < fs/2")
    taper = data.get("taper", 0.5)
    if not isinstance(taper, (int, float)) or not 0 < taper < 1:
        raise InputError(f"{path}: taper: expected a number between 0 and 1")
    forward = TransferFunctionFit.from_dict(data["forward"], f"{path}: forward")
    if not forward.stable:
        raise InputError(f"{path}: forward.den: the actuator model must be stable")
    inverse = TransferFunctionFit.from_dict(data["inverse"], f"{path}: inverse")
    measured = data.get("inverse_measured")
    measured = None if measured is None else TransferFunctionFit.from_dict(
        measured, f"{path}: inverse_measured")
    return ActuatorModel(forward=forward, inverse=inverse, fs=fs,
                         band_hz=(float(band[0]), float(band[1])), inverse_measured=measured,
                         taper=float(taper), frf=dict(data.get("frf") or {}))


@dataclass(frozen=True)
class ActuatorFitOptions:
    """How :func:`fit_actuator` fits the actuator.

    Attributes
    ----------
    order : (nb, na)
        Degrees of the forward fit G (default 5/5, the orders of the thesis's Eq. 2.35; equal
        orders give an exact proper inverse).
    inverse_order : (nb, na), optional
        Degrees of the directly fitted inverse of the measured FRF (default (na, na)).
    band_hz : (f_lo, f_hi)
        Fit band (default 0.3–10 Hz, where the tower's test has coherence ≳ 0.8).
    nperseg : int
        Welch segment length of the FRF estimate, samples.
    iterations : int
        Most Gauss–Newton iterations of each fit.

    Examples
    --------
    >>> from shakerdesign.model.actuator import ActuatorFitOptions
    >>> ActuatorFitOptions(order=(4, 4)).band_hz
    (0.3, 10.0)
    """

    order: tuple[int, int] = (5, 5)
    inverse_order: tuple[int, int] | None = None
    band_hz: tuple[float, float] = DEFAULT_BAND_HZ
    nperseg: int = 1024
    iterations: int = 30


def fit_actuator(
    command,
    accel,
    fs: float,
    options: ActuatorFitOptions | None = None,
    *,
    source: dict[str, Any] | None = None,
) -> tuple[ActuatorModel, Any]:
    """Identify the actuator from a record of the command (V) and the HMD acceleration (m/s^2).

    The FRF is H1 = S_va/S_vv (:func:`shakerdesign.fe_update.frf.estimate_frf`), unbiased by
    noise on the accelerometer. Both fits use the weight γ²·(relative error), so bins of low
    coherence count less: w = γ²/|H|² for G and w = γ²·|H|² for 1/H.

    Parameters
    ----------
    command, accel : array_like (N,)
        The command (V) and the HMD absolute acceleration (m/s^2), one sample each per 1/fs.
    fs : float
        Sampling rate, Hz.
    options : ActuatorFitOptions, optional
        Orders, band, segment length and iterations (default the thesis's 5/5 over 0.3-10 Hz).
    source : dict, optional
        Where the record came from (kept in ``model.frf["source"]``).

    Returns
    -------
    (ActuatorModel, FRFEstimate)

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> from shakerdesign.model.actuator import ActuatorFitOptions, fit_actuator
    >>> fs = 100.0
    >>> volts = np.random.default_rng(0).standard_normal(20000)
    >>> accel = signal.lfilter(*signal.butter(2, 15.0, fs=fs), volts)  # a low-pass "actuator"
    >>> model, frf = fit_actuator(volts, accel, fs, ActuatorFitOptions(order=(2, 2)))
    >>> model.forward.order, model.forward.mag_err_db_max < 0.5
    ((2, 2), True)
    """
    from shakerdesign.fe_update.frf import estimate_frf

    opts = options or ActuatorFitOptions()
    order, inverse_order, band_hz = opts.order, opts.inverse_order, opts.band_hz
    nperseg, iterations = opts.nperseg, opts.iterations

    if not (0 < band_hz[0] < band_hz[1] < fs / 2):
        raise InputError(f"band {band_hz} Hz; expected 0 < f_lo < f_hi < fs/2 = {fs / 2:g} Hz")
    frf = estimate_frf(command, accel, fs, nperseg=nperseg, input_name="command",
                       output_names=["hmd"])
    freq, h, coh = frf.freq, frf.h1[0], frf.coherence[0]
    ok = np.abs(h) > 0
    freq, h, coh = freq[ok], h[ok], coh[ok]
    nb, na = order
    forward = fit_rational(freq, h, nb, na, weight=coh / np.abs(h) ** 2, band=band_hz,
                           iterations=iterations, stable=True)
    ib, ia = inverse_order or (na, na)
    measured = fit_rational(freq, 1.0 / h, ib, ia, weight=coh * np.abs(h) ** 2, band=band_hz,
                            iterations=iterations, stable=False)
    if not measured.stable:
        measured.notes.append(
            "unstable poles (the actuator's non-minimum-phase zeros): not realisable as a "
            "causal filter; the compensation applies the inverse non-causally"
        )
    inverse = _consistent_inverse(forward)
    in_band = (freq >= band_hz[0]) & (freq <= band_hz[1])
    summary = {
        "estimator": "H1 (Welch, hann, 50% overlap)",
        "nperseg": frf.nperseg,
        "n_averages": frf.n_averages,
        "df_hz": frf.df,
        "input": "command [V]",
        "output": "hmd absolute acceleration [m/s^2]",
        "coherence_in_band_min": float(np.min(coh[in_band])),
        "coherence_in_band_mean": float(np.mean(coh[in_band])),
        "n_points_in_band": int(np.count_nonzero(in_band)),
        "source": source or {},
    }
    model = ActuatorModel(forward=forward, inverse=inverse, fs=float(fs),
                          band_hz=(float(band_hz[0]), float(band_hz[1])),
                          inverse_measured=measured, frf=summary)
    return model, frf
