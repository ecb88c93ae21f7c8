"""HMD actuator dynamics: rational fits of the measured FRF and its inverse, and compensation.

The HMD is driven by a voltage command; its absolute acceleration follows through the actuator's
own dynamics G_act(s) = A_hmd(s) / V(s). To make the HMD produce a designed acceleration, the
thesis (§2.5.2, §3.2.5, Fig. 3.24–3.25) measures the inverse FRF, approximates it by a rational
function with MATLAB's ``invfreqs`` (damped Gauss–Newton on the squared error between the
measured and the model frequency response) and runs it as a filter in front of the actuator
(Eq. 2.35 is such a fitted inverse with equal numerator and denominator orders; Eq. 2.36 its
state-space realisation).

This module provides

- :func:`fit_rational`, an ``invfreqs`` equivalent: Levi's linearised least squares refined by
  a few Sanathanan–Koerner re-weightings (the engine shared with the modal identification,
  :func:`shakerdesign.fe_update.rational.levy_sk`), then Levenberg–Marquardt damped
  Gauss–Newton on the true complex error, with a stability guard;
- :class:`TransferFunctionFit`, the fitted s-domain transfer function with its fit errors over
  the band, its evaluation, inverse, discretisation and filtering;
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
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable as _plain
from shakerdesign.core.readers import read_json_object
from shakerdesign.fe_update.rational import levy_sk

__all__ = [
    "TransferFunctionFit",
    "fit_rational",
    "ActuatorModel",
    "fit_actuator",
    "load_actuator",
    "DEFAULT_BAND_HZ",
]

DEFAULT_BAND_HZ = (0.3, 10.0)
"""Default band of trust for the tower's HMD: coherence of the white-noise test is ≳ 0.8 there."""


# --------------------------------------------------------------------------------------------
# Rational transfer function fit (invfreqs equivalent)
# --------------------------------------------------------------------------------------------


def _polyval_desc(coef: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.polyval(coef, s)


def _fit_errors(h_fit: np.ndarray, h: np.ndarray) -> dict[str, float]:
    ratio = h_fit / h
    mag_db = 20 * np.log10(np.abs(ratio))
    phase_deg = np.degrees(np.angle(ratio))
    return {
        "mag_err_db_max": float(np.max(np.abs(mag_db))),
        "mag_err_db_rms": float(np.sqrt(np.mean(mag_db**2))),
        "phase_err_deg_max": float(np.max(np.abs(phase_deg))),
        "phase_err_deg_rms": float(np.sqrt(np.mean(phase_deg**2))),
    }


@dataclass
class TransferFunctionFit:
    """A continuous transfer function B(s)/A(s) fitted to a frequency response.

    Attributes
    ----------
    num, den : ndarray
        Coefficients in s (s in rad/s), highest power first; ``den`` is monic.
    band_hz : tuple of float
        The band (Hz) over which it was fitted and its errors are reported.
    mag_err_db_max, mag_err_db_rms : float
        Max and RMS of 20·log10|H_fit/H| over the band's points, dB.
    phase_err_deg_max, phase_err_deg_rms : float
        Max and RMS of angle(H_fit/H) over the band's points, degrees.
    stable : bool
        All poles in the open left half-plane.
    n_reflected_poles : int
        Poles the stability guard moved from the right to the left half-plane.
    iterations : int
        Gauss–Newton iterations taken.
    cost : float
        Final weighted cost Σ w|B/A − H|^2.
    """

    num: np.ndarray
    den: np.ndarray
    band_hz: tuple[float, float]
    mag_err_db_max: float = float("nan")
    mag_err_db_rms: float = float("nan")
    phase_err_deg_max: float = float("nan")
    phase_err_deg_rms: float = float("nan")
    stable: bool = True
    n_reflected_poles: int = 0
    iterations: int = 0
    cost: float = float("nan")
    notes: list[str] = field(default_factory=list)

    def __post_init__(self):
        self.num = np.atleast_1d(np.asarray(self.num, dtype=float))
        self.den = np.atleast_1d(np.asarray(self.den, dtype=float))
        self.band_hz = (float(self.band_hz[0]), float(self.band_hz[1]))

    @property
    def order(self) -> tuple[int, int]:
        """(numerator degree, denominator degree)."""
        return (len(self.num) - 1, len(self.den) - 1)

    @property
    def poles(self) -> np.ndarray:
        return np.roots(self.den)

    @property
    def zeros(self) -> np.ndarray:
        return np.roots(self.num)

    @property
    def minimum_phase(self) -> bool:
        """All zeros in the closed left half-plane (the inverse is then stable)."""
        return bool(np.all(self.zeros.real <= 0))

    def __call__(self, freq_hz) -> np.ndarray:
        """H(j·2π·freq_hz)."""
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        return _polyval_desc(self.num, s) / _polyval_desc(self.den, s)

    def errors_against(self, freq_hz, h) -> dict[str, float]:
        """Magnitude (dB) and phase (deg) errors of this fit against ``h`` at ``freq_hz``."""
        return _fit_errors(self(freq_hz), np.asarray(h))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able; quantities not computed (NaN) are written as null."""

        def num_or_none(x):
            return float(x) if np.isfinite(x) else None

        return {
            "num": self.num.tolist(),
            "den": self.den.tolist(),
            "order": list(self.order),
            "band_hz": list(self.band_hz),
            "mag_err_db_max": num_or_none(self.mag_err_db_max),
            "mag_err_db_rms": num_or_none(self.mag_err_db_rms),
            "phase_err_deg_max": num_or_none(self.phase_err_deg_max),
            "phase_err_deg_rms": num_or_none(self.phase_err_deg_rms),
            "stable": self.stable,
            "minimum_phase": self.minimum_phase,
            "n_reflected_poles": self.n_reflected_poles,
            "iterations": self.iterations,
            "cost": num_or_none(self.cost),
            "notes": list(self.notes),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], where: str = "rational fit") -> TransferFunctionFit:
        """Inverse of :meth:`to_dict`; InputError naming ``where`` and the key when invalid."""
        if not isinstance(d, dict):
            raise InputError(f"{where}: expected an object with 'num', 'den' and 'band_hz'")
        for key in ("num", "den", "band_hz"):
            if key not in d:
                raise InputError(f"{where}: missing key {key!r}")
        arrays = {}
        for key in ("num", "den", "band_hz"):
            try:
                arr = np.asarray(d[key], dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"{where}.{key}: expected a list of numbers") from None
            if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
                raise InputError(f"{where}.{key}: expected a non-empty list of finite numbers")
            arrays[key] = arr
        if arrays["band_hz"].size != 2 or not 0 <= arrays["band_hz"][0] < arrays["band_hz"][1]:
            raise InputError(f"{where}.band_hz: expected [f_lo, f_hi] with 0 <= f_lo < f_hi")
        if arrays["den"][0] == 0:
            raise InputError(f"{where}.den: leading coefficient is zero")
        extras: dict[str, Any] = {}
        for key in ("mag_err_db_max", "mag_err_db_rms", "phase_err_deg_max",
                    "phase_err_deg_rms", "cost"):
            if d.get(key) is not None:
                try:
                    extras[key] = float(d[key])
                except (TypeError, ValueError):
                    raise InputError(f"{where}.{key}: expected a number") from None
        fit = cls(
            num=arrays["num"], den=arrays["den"], band_hz=tuple(arrays["band_hz"]),
            n_reflected_poles=int(d.get("n_reflected_poles", 0)),
            iterations=int(d.get("iterations", 0)), notes=list(d.get("notes", [])), **extras,
        )
        # Recomputed, not trusted from the file; whether unstable poles are acceptable is the
        # caller's decision (a compensator applied non-causally may have them).
        fit.stable = bool(np.all(fit.poles.real < 0))
        return fit

    def inverse(self, *, reflect_zeros: bool | None = False) -> TransferFunctionFit:
        """1/H: numerator and denominator swapped (errors are not carried over).

        Only a fit with equal orders has a proper inverse: the inverse of a strictly proper fit
        is improper, and :class:`ActuatorModel` therefore fits the inverse FRF directly. A zero
        in the right half-plane becomes an unstable pole of the inverse: it is an error unless
        ``reflect_zeros`` mirrors it to the left half-plane (same magnitude, different phase:
        the inverse then no longer compensates the phase exactly, noted in ``notes``).
        ``reflect_zeros=None`` keeps them: the inverse is then unstable as a causal filter but
        is still the exact inverse on the jω axis, which is what an offline, non-causal
        (frequency-domain) compensation uses (:meth:`ActuatorModel.command_voltage`).
        """
        nb, na = self.order
        if na > nb:
            raise ValueError(
                f"inverse of a strictly proper fit (orders {nb}/{na}) is improper; "
                "fit 1/H directly with its own orders"
            )
        zeros = self.zeros
        notes = []
        if np.any(zeros.real > 0) and reflect_zeros is not None:
            if not reflect_zeros:
                raise ValueError(
                    f"fit is not minimum phase ({int(np.sum(zeros.real > 0))} right-half-plane "
                    "zeros): its inverse is unstable; pass reflect_zeros=True or fit 1/H directly"
                )
            zeros = np.where(zeros.real > 0, -zeros.conj(), zeros)
            notes.append("right-half-plane zeros reflected: inverse phase not exact")
        lead = self.num[0]
        new_den = np.real(np.poly(zeros))
        # keep the magnitude: |num| = |lead| · |prod(s - z)| is unchanged by the reflection
        new_num = self.den / lead
        return TransferFunctionFit(num=new_num, den=new_den, band_hz=self.band_hz,
                           stable=bool(np.all(np.roots(new_den).real < 0)), notes=notes)

    def _prewarped_zpk(self, fs: float, prewarp_hz: float):
        z, p, k = signal.tf2zpk(self.num, self.den)
        wp = 2 * np.pi * prewarp_hz
        # Bilinear maps analog Ω to digital ω with Ω = 2fs·tan(ω/(2fs)); evaluating H at
        # s / kw with kw = 2fs·tan(wp/(2fs)) / wp makes the digital response equal H(j·wp)
        # exactly at the prewarp frequency.
        kw = 2 * fs * math.tan(wp / (2 * fs)) / wp
        return z * kw, p * kw, k * kw ** (len(p) - len(z))

    def to_discrete(
        self, fs: float, *, method: str = "bilinear", prewarp_hz: float | None = None
    ):
        """Second-order sections of the filter at sampling rate ``fs`` (Hz).

        ``method="bilinear"`` (default): Tustin with frequency prewarping at ``prewarp_hz``
        (default the geometric centre of the fitted band), so the digital response equals the
        fit exactly there and nearly across the band; it maps the stable left half-plane into
        the unit disc, so a stable fit gives a stable filter. ``"zoh"`` / ``"foh"``: hold
        equivalents by :func:`scipy.signal.cont2discrete`. Requires a proper fit.
        """
        nb, na = self.order
        if nb > na:
            raise ValueError(f"improper transfer function (orders {nb}/{na}) has no filter")
        f_hi = self.band_hz[1]
        if not fs > 2 * f_hi:
            raise InputError(f"sampling rate {fs} Hz must exceed twice the band edge {f_hi} Hz")
        if method == "bilinear":
            if prewarp_hz is None:
                lo = max(self.band_hz[0], 1e-3 * f_hi)
                prewarp_hz = math.sqrt(lo * f_hi)
            z, p, k = self._prewarped_zpk(fs, prewarp_hz)
            zd, pd, kd = signal.bilinear_zpk(z, p, k, fs)
            sos = signal.zpk2sos(zd, pd, kd)
        elif method in ("zoh", "foh"):
            num_d, den_d, _ = signal.cont2discrete((self.num, self.den), 1 / fs, method=method)
            sos = signal.tf2sos(np.ravel(num_d), np.ravel(den_d))
        else:
            raise InputError(f"discretisation method {method!r}; expected bilinear, zoh or foh")
        poles = np.concatenate([np.roots(sec[3:]) for sec in sos])
        if np.any(np.abs(poles) >= 1):
            raise ValueError(f"discretised filter is unstable (max |pole| {np.abs(poles).max()})")
        return sos

    def filter(self, x, fs: float, *, method: str = "bilinear") -> np.ndarray:
        """Apply the discrete filter to ``x`` along the last axis (causal, zero initial state)."""
        return signal.sosfilt(self.to_discrete(fs, method=method), np.asarray(x, dtype=float))


def _reflect_unstable(den: np.ndarray) -> tuple[np.ndarray, int]:
    """Mirror right-half-plane roots of a monic polynomial to the left half-plane."""
    roots = np.roots(den)
    bad = roots.real >= 0
    if not np.any(bad):
        return den, 0
    # Roots on the imaginary axis are pushed slightly left too, so the result is strictly stable.
    fixed = np.where(bad, -np.abs(roots.real) - 1e-6 * np.maximum(np.abs(roots), 1e-6)
                     + 1j * roots.imag, roots)
    return np.real(np.poly(fixed)) * den[0], int(np.sum(bad))


def fit_rational(
    freq_hz,
    H,
    nb: int,
    na: int,
    *,
    weight=None,
    band: tuple[float, float] | None = None,
    iterations: int = 30,
    stable: bool = True,
    sk_iterations: int = 5,
) -> TransferFunctionFit:
    """Fit B(s)/A(s) (degrees ``nb``, ``na``; A monic) to a frequency response: ``invfreqs``.

    Parameters
    ----------
    freq_hz : array_like
        Frequencies, Hz.
    H : array_like, complex
        Frequency response at ``freq_hz``.
    nb, na : int
        Numerator and denominator degrees.
    weight : array_like, optional
        Non-negative weight w of each point in Σ w|B/A − H|^2. Default 1/|H|^2, i.e. the
        relative error, which balances the fit in dB and degrees over the band (MATLAB's
        ``invfreqs`` default is w = 1, the absolute error).
    band : (f_lo, f_hi), optional
        Fit only the points within this band (Hz); default all points.
    iterations : int
        Maximum Gauss–Newton iterations (0: the linearised solution only).
    stable : bool
        Stability guard: reflect right-half-plane poles of the initial fit into the left
        half-plane and reject Gauss–Newton steps that would make the denominator unstable.
    sk_iterations : int
        Sanathanan–Koerner re-weightings of the linear problem (0: plain Levi).

    Returns
    -------
    TransferFunctionFit

    Notes
    -----
    1. Levi (1959): minimise Σ w|B(jω) − H·A(jω)|^2, linear in the coefficients; then
       Sanathanan & Koerner (1963): repeat with weights w/|A_prev(jω)|^2, which converges towards
       the true error's minimum. 2. Damped Gauss–Newton (Dennis & Schnabel 1983, as in
       ``invfreqs``) on the true complex error r = √w·(B/A − H), with the Levenberg–Marquardt
       step control: a step is accepted only when it lowers the cost (and, with ``stable``,
       keeps A stable), otherwise the damping grows. 3. Frequencies are normalised by
       ω_ref = max ω in the band, so the powers of jω/ω_ref stay within [0, 1] and the normal
       equations stay well conditioned; the coefficients are scaled back at the end.
    """
    freq = np.asarray(freq_hz, dtype=float).ravel()
    h = np.asarray(H, dtype=complex).ravel()
    if freq.shape != h.shape:
        raise InputError(f"fit_rational: {freq.size} frequencies but {h.size} FRF values")
    if nb < 0 or na < 0:
        raise InputError(f"fit_rational: orders must be >= 0, got {nb}/{na}")
    if weight is None:
        w = 1.0 / np.maximum(np.abs(h), 1e-300) ** 2
    else:
        w = np.broadcast_to(np.asarray(weight, dtype=float), freq.shape).copy()
        if np.any(w < 0) or not np.all(np.isfinite(w)):
            raise InputError("fit_rational: weights must be finite and non-negative")
    if band is None:
        band = (float(freq.min()), float(freq.max()))
    sel = (freq >= band[0]) & (freq <= band[1]) & np.isfinite(h) & (w > 0)
    n_par = nb + 1 + na
    if 2 * np.count_nonzero(sel) < n_par:
        raise InputError(
            f"fit_rational: {np.count_nonzero(sel)} points in band {band} Hz for {n_par} "
            "coefficients"
        )
    f_b, h_b, w_b = freq[sel], h[sel], w[sel]
    omega_ref = 2 * np.pi * float(np.max(np.abs(f_b)))
    s = 1j * 2 * np.pi * f_b / omega_ref
    # Powers of s, highest first, for B (nb..0) and the free part of A (na-1..0).
    vb = s[:, None] ** np.arange(nb, -1, -1)
    va = s[:, None] ** np.arange(na - 1, -1, -1)
    sqw = np.sqrt(w_b)

    def unpack(theta):
        b = theta[: nb + 1]
        a = np.concatenate(([1.0], theta[nb + 1:]))
        return b, a

    def cost_of(theta):
        b, a = unpack(theta)
        r = sqw * (np.polyval(b, s) / np.polyval(a, s) - h_b)
        return float(np.sum(np.abs(r) ** 2)), r

    # (1) Levi's linearised least squares, refined by Sanathanan–Koerner re-weighting.
    b_lin, a = levy_sk(s, h_b[None, :], sqw[None, :], nb, na,
                       sk_iterations=max(sk_iterations, 0))
    theta = np.concatenate([b_lin[0], a[1:]])

    b, a = unpack(theta)
    n_reflected = 0
    if stable and na > 0:
        a, n_reflected = _reflect_unstable(a)
        # Re-solve B for the reflected A (linear in B): the best numerator for these poles.
        if n_reflected:
            ab = np.polyval(a, s)
            m = vb / ab[:, None] * sqw[:, None]
            rhs = h_b * sqw
            bsol, *_ = np.linalg.lstsq(np.vstack([m.real, m.imag]),
                                       np.concatenate([rhs.real, rhs.imag]), rcond=None)
            b = bsol
        theta = np.concatenate([b, a[1:]])

    # (2) Damped Gauss–Newton (Levenberg–Marquardt) on the true complex error.
    cost, r = cost_of(theta)
    lam = 1e-3
    it_done = 0
    for it in range(iterations):
        b, a = unpack(theta)
        bs, as_ = np.polyval(b, s), np.polyval(a, s)
        jac = np.hstack([vb / as_[:, None], -(bs / as_**2)[:, None] * va]) * sqw[:, None]
        j_ri = np.vstack([jac.real, jac.imag])
        r_ri = np.concatenate([r.real, r.imag])
        jtj = j_ri.T @ j_ri
        g = j_ri.T @ r_ri
        diag = np.maximum(np.diag(jtj), 1e-30)
        improved = False
        for _ in range(30):
            try:
                step = np.linalg.solve(jtj + lam * np.diag(diag), -g)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            trial = theta + step
            new_cost, new_r = cost_of(trial)
            ok = np.isfinite(new_cost) and new_cost < cost
            if ok and stable and na > 0:
                ok = bool(np.all(np.roots(unpack(trial)[1]).real < 0))
            if ok:
                improved = True
                rel = (cost - new_cost) / max(cost, 1e-300)
                theta, cost, r = trial, new_cost, new_r
                lam = max(lam / 3, 1e-12)
                break
            lam *= 4
        it_done = it + 1
        if not improved or rel < 1e-12:
            break

    b, a = unpack(theta)
    # Undo the frequency normalisation: s_n = s/ω_ref, and make A monic in s.
    num = b * omega_ref ** (na - np.arange(nb, -1, -1)).astype(float)
    den = a * omega_ref ** (na - np.arange(na, -1, -1)).astype(float)
    fit = TransferFunctionFit(num=num, den=den, band_hz=(float(band[0]), float(band[1])),
                      n_reflected_poles=n_reflected, iterations=it_done, cost=cost)
    fit.stable = bool(na == 0 or np.all(fit.poles.real < 0))
    if n_reflected:
        fit.notes.append(f"stability guard reflected {n_reflected} right-half-plane pole(s)")
    errs = fit.errors_against(f_b, h_b)
    for key, val in errs.items():
        setattr(fit, key, val)
    return fit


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
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n")
        return path


def load_actuator(path) -> ActuatorModel:
    """Read ``actuator.json``; InputError naming the file and the key when it is invalid."""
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


def fit_actuator(
    command,
    accel,
    fs: float,
    *,
    order: tuple[int, int] = (5, 5),
    inverse_order: tuple[int, int] | None = None,
    band_hz: tuple[float, float] = DEFAULT_BAND_HZ,
    nperseg: int = 1024,
    iterations: int = 30,
    source: dict[str, Any] | None = None,
) -> tuple[ActuatorModel, Any]:
    """Identify the actuator from a record of the command (V) and the HMD acceleration (m/s^2).

    The FRF is H1 = S_va/S_vv (:func:`shakerdesign.fe_update.frf.estimate_frf`), unbiased by
    noise on the accelerometer. Both fits use the weight γ²·(relative error), so bins of low
    coherence count less: w = γ²/|H|² for G and w = γ²·|H|² for 1/H.

    Parameters
    ----------
    order : (nb, na)
        Degrees of the forward fit G (default 5/5, the orders of the thesis's Eq. 2.35; equal
        orders give an exact proper inverse).
    inverse_order : (nb, na), optional
        Degrees of the directly fitted inverse of the measured FRF (default (na, na)).
    band_hz : (f_lo, f_hi)
        Fit band (default 0.3–10 Hz, where the tower's test has coherence ≳ 0.8).

    Returns
    -------
    (ActuatorModel, FRFEstimate)
    """
    from shakerdesign.fe_update.frf import estimate_frf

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
