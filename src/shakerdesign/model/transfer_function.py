"""A continuous transfer function fitted to a measured frequency response (``invfreqs``).

:func:`fit_rational` fits B(s)/A(s) to an FRF: Levi's linearised least squares refined by a few
Sanathanan–Koerner re-weightings, then Levenberg–Marquardt damped Gauss–Newton on the true
complex error, with a stability guard — the package's one rational fit,
:func:`shakerdesign.fe_update.rational.fit_rational_fraction`, with one output.
:class:`TransferFunctionFit` is the result: its fit errors over the band, its evaluation,
inverse, discretisation and filtering (the HMD actuator of :mod:`.actuator` is two of them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.rational import OutputErrorRefinement, fit_rational_fraction

__all__ = ["TransferFunctionFit", "fit_rational"]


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
        return np.polyval(self.num, s) / np.polyval(self.den, s)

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
            raise InputError(
                f"inverse of a strictly proper fit (orders {nb}/{na}) is improper; "
                "fit 1/H directly with its own orders"
            )
        zeros = self.zeros
        notes = []
        if np.any(zeros.real > 0) and reflect_zeros is not None:
            if not reflect_zeros:
                raise InputError(
                    f"fit is not minimum phase ({int(np.sum(zeros.real > 0))} right-half-plane "
                    "zeros): its inverse is unstable; pass `reflect_zeros`=True or fit 1/H "
                    "directly"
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
            raise InputError(f"improper transfer function (orders {nb}/{na}) has no filter")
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
            raise InputError(f"discretised filter is unstable (max |pole| {np.abs(poles).max()}): "
                             "the fit has right-half-plane poles")
        return sos

    def filter(self, x, fs: float, *, method: str = "bilinear") -> np.ndarray:
        """Apply the discrete filter to ``x`` along the last axis (causal, zero initial state)."""
        return signal.sosfilt(self.to_discrete(fs, method=method), np.asarray(x, dtype=float))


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

    Returns
    -------
    TransferFunctionFit

    Notes
    -----
    The fit is :func:`shakerdesign.fe_update.rational.fit_rational_fraction` with one output:
    1. Levi (1959): minimise Σ w|B(jω) − H·A(jω)|^2, linear in the coefficients; then
       Sanathanan & Koerner (1963, five re-weightings): repeat with weights w/|A_prev(jω)|^2,
       which converges towards the true error's minimum. 2. Damped Gauss–Newton (Dennis &
       Schnabel 1983, as in ``invfreqs``) on the true complex error r = √w·(B/A − H), with the
       Levenberg–Marquardt step control. 3. Frequencies are normalised by ω_ref = max ω in the
       band, so the powers of jω/ω_ref stay within [0, 1] and the normal equations stay well
       conditioned; the coefficients are scaled back at the end.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.model.actuator import fit_rational
    >>> f = np.linspace(0.1, 5.0, 100)
    >>> s = 2j * np.pi * f
    >>> fit = fit_rational(f, 40.0 / (s**2 + 2.5 * s + 40.0), 0, 2)
    >>> fit.num.round(6), fit.den.round(6), fit.stable
    (array([40.]), array([ 1. ,  2.5, 40. ]), True)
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
    lin = fit_rational_fraction(f_b, h_b, np.sqrt(w_b), orders=(nb, na), omega_ref=omega_ref,
                                sk_iterations=5,
                                refine=OutputErrorRefinement(iterations, stable))
    b, a = lin.b[0], lin.a
    # Undo the frequency normalisation: s_n = s/ω_ref, and make A monic in s.
    num = b * omega_ref ** (na - np.arange(nb, -1, -1)).astype(float)
    den = a * omega_ref ** (na - np.arange(na, -1, -1)).astype(float)
    fit = TransferFunctionFit(num=num, den=den, band_hz=(float(band[0]), float(band[1])),
                              n_reflected_poles=lin.n_reflected, iterations=lin.iterations,
                              cost=lin.cost)
    fit.stable = bool(na == 0 or np.all(fit.poles.real < 0))
    if lin.n_reflected:
        fit.notes.append(f"stability guard reflected {lin.n_reflected} right-half-plane pole(s)")
    errs = fit.errors_against(f_b, h_b)
    for key, val in errs.items():
        setattr(fit, key, val)
    return fit
