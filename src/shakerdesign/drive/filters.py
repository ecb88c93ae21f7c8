"""Band-stop filter, band limits and the envelope (Eqs. 3.5–3.7, Fig. 3.2).

The notch implemented is Eq. 3.6 with the ω₁ offset (as printed, Eq. 3.6 lacks it): inside [ω₁, ω₂]

    G(ω) = ½ (1 − a) cos(2π (ω − ω₁) / (ω₂ − ω₁)) + ½ (1 + a),   a = 0 inside, 1 outside,

so G = 1 at ω₁, ω₂ and outside, and G = 0 at mid-band. As printed (without the offset), Eq. 3.6
would not equal 1 at the band edges.

A notch cannot remove a zero at the origin (G(0) = 1 for a band starting at 0), so band limits are
separate half-cosine edges: a high-pass edge rising from 0 at ``lo_stop`` to 1 at ``lo_pass`` and
a low-pass edge falling from 1 at ``hi_pass`` to 0 at ``hi_stop``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shakerdesign.core.errors import InputError


def notch_gain(omega, w1: float, w2: float) -> np.ndarray:
    """Eq. 3.6 (with the ω₁ offset) for one band [w1, w2] in rad/s."""
    omega = np.asarray(omega, dtype=float)
    if not 0 <= w1 < w2:
        raise InputError(f"band-stop band [{w1}, {w2}] rad/s: expected 0 <= w1 < w2")
    inside = (omega >= w1) & (omega <= w2)
    gain = np.ones_like(omega)
    gain[inside] = 0.5 * np.cos(2 * np.pi * (omega[inside] - w1) / (w2 - w1)) + 0.5
    return gain


def bandstop_gain(omega, bands) -> np.ndarray:
    """Product of the notches of all ``bands`` [[w1, w2], ...] (rad/s); 1 with no bands."""
    gain = np.ones_like(np.asarray(omega, dtype=float))
    for w1, w2 in bands or ():
        gain = gain * notch_gain(omega, w1, w2)
    return gain


def merge_bands(bands) -> list[list[float]]:
    """Overlapping or touching bands [[w1, w2], ...] merged into disjoint ones, ascending."""
    merged: list[list[float]] = []
    for a, b in sorted(bands):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    return merged


@dataclass
class BandLimit:
    """Half-cosine high-pass and/or low-pass edges, rad/s (``None`` = no edge).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> band = sd.BandLimit(lo_stop=0.1, lo_pass=0.15, hi_pass=8.0, hi_stop=10.0)   # Hz
    >>> band.hi_pass
    8.0
    """

    lo_stop: float | None = None
    lo_pass: float | None = None
    hi_pass: float | None = None
    hi_stop: float | None = None

    @classmethod
    def from_hz(cls, lo_hz: float | None, hi_hz: float | None, taper: float = 0.2) -> BandLimit:
        """Pass band [lo_hz, hi_hz]: gain 1 inside, edges over a relative width ``taper``
        outside it (0 below lo·(1 − taper), 0 above hi·(1 + taper))."""
        two_pi = 2 * np.pi
        lo = None if lo_hz in (None, 0) else two_pi * float(lo_hz)
        hi = None if hi_hz is None else two_pi * float(hi_hz)
        if lo is not None and hi is not None and not lo < hi:
            raise InputError(f"band limit [{lo_hz}, {hi_hz}] Hz: expected low < high")
        return cls(
            None if lo is None else lo * (1 - taper), lo,
            hi, None if hi is None else hi * (1 + taper),
        )

    @property
    def active(self) -> bool:
        return self.lo_pass is not None or self.hi_pass is not None

    def gain(self, omega) -> np.ndarray:
        omega = np.asarray(omega, dtype=float)
        g = np.ones_like(omega)
        if self.lo_pass is not None:
            a, b = _edge(self.lo_stop, self.lo_pass, "high-pass")
            g = np.where(omega <= a, 0.0, g)
            ramp = (omega > a) & (omega < b)
            g = np.where(ramp, 0.5 - 0.5 * np.cos(np.pi * (omega - a) / (b - a)), g)
        if self.hi_pass is not None:
            a, b = _edge(self.hi_pass, self.hi_stop, "low-pass")
            g = np.where(omega >= b, 0.0, g)
            ramp = (omega > a) & (omega < b)
            g = np.where(ramp, g * (0.5 + 0.5 * np.cos(np.pi * (omega - a) / (b - a))), g)
        return g

    def to_dict(self) -> dict:
        return {"lo_stop_rad_s": self.lo_stop, "lo_pass_rad_s": self.lo_pass,
                "hi_pass_rad_s": self.hi_pass, "hi_stop_rad_s": self.hi_stop}


def _edge(lo: float | None, hi: float | None, what: str) -> tuple[float, float]:
    if lo is None or hi is None or not lo < hi:
        raise InputError(f"band limit {what} edge [{lo}, {hi}] rad/s: expected two values, "
                         "the first below the second")
    return float(lo), float(hi)


def envelope(n_samples: int, fs: float, t1: float, t2: float, shape: str = "cosine") -> np.ndarray:
    """Envelope (Fig. 3.2b): rises from 0 over the first ``t1`` s, falls to 0 over the last ``t2``.

    ``shape="cosine"`` (default) uses half-cosine ramps, whose slope is zero at both ends so the
    command also starts and ends with zero rate; ``"linear"`` uses straight ramps. The first and
    the last sample are exactly 0 whenever t1, t2 > 0.

    Parameters
    ----------
    n_samples : int
        Length of the signal.
    fs : float
        Sample rate, Hz.
    t1, t2 : float
        Ramp-up and ramp-down, s.
    shape : {"cosine", "linear"}
        Shape of the ramps.

    Returns
    -------
    (n_samples,) array
        The envelope, 0 at both ends and 1 between the ramps.
    """
    if t1 < 0 or t2 < 0:
        raise InputError(f"envelope [{t1}, {t2}] s: ramps must be >= 0")
    n1, n2 = int(round(t1 * fs)), int(round(t2 * fs))
    if n1 + n2 > n_samples:
        raise InputError(f"envelope ramps {t1} s + {t2} s are longer than the signal "
                         f"({n_samples / fs:g} s)")
    w = np.ones(n_samples)

    def ramp(m):
        x = np.arange(m) / m
        return 0.5 - 0.5 * np.cos(np.pi * x) if shape == "cosine" else x

    if shape not in ("cosine", "linear"):
        raise InputError(f"envelope shape {shape!r}: expected 'cosine' or 'linear'")
    if n1:
        w[:n1] = ramp(n1)
    if n2:
        w[n_samples - n2 :] = ramp(n2)[::-1] * w[n_samples - n2 :]
    return w
