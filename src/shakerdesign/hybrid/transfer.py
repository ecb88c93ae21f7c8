"""The transfer system: the table or actuator from its command to the interface motion it
imposes, identified with the specimen in place (§2.5.2, §4.2.2).

A :class:`TransferSystem` is a continuous SISO model (A, B, C, D) with an optional pure delay,
built from a rational function of s (:func:`transfer_from_rational`), a state-space model
(:func:`transfer_from_state_space`), a white-noise test record (:func:`identify_transfer`, the
project's rational fit :func:`shakerdesign.fe_update.rational.levy_sk`), or a preset
(:data:`PRESETS`):

* ``"table-eq-2.35"``: the shaking table of §2.5, the reciprocal of the inverse transfer
  function of Eq. 2.35 (the plant that ITRF was fitted to), command -> table acceleration;
* ``"utm-servo"``: a UTM as a second-order servo, command -> displacement, damping ratio 0.7
  and natural frequency 7.41 Hz, so that its phase lag at 5 Hz is the 60° §4.2.2 measured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal as ss

from shakerdesign.core.errors import InputError

QUANTITIES = {"acceleration": "m/s^2", "displacement": "m"}

#: Eq. 2.35, the shaking table's inverse transfer function (numerator, denominator in s)
EQ_2_35 = ([0.6, 94.0, 10746.0, 498200.0, 167124.0, 108216.0],
           [1.0, 204.0, 15900.0, 8252.0, 4676.0, 405.0])
#: Eq. 4.8, the UTM's inverse transfer function (numerator, denominator in s)
EQ_4_8 = ([7.1945, 636.4862, 27368.6533], [1.0, 412.4726, 27758.6756])

UTM_ZETA = 0.7
UTM_PHASE_AT_5HZ_DEG = 60.0


def _utm_natural_freq_hz(zeta: float = UTM_ZETA, lag_deg: float = UTM_PHASE_AT_5HZ_DEG,
                         f_hz: float = 5.0) -> float:
    """fn of ωn²/(s² + 2ζωn s + ωn²) whose phase lag at ``f_hz`` is ``lag_deg``."""
    t = math.tan(math.radians(lag_deg))
    r = (-2 * zeta + math.sqrt(4 * zeta**2 + 4 * t**2)) / (2 * t)  # t r² + 2ζ r − t = 0
    return f_hz / r


@dataclass(frozen=True)
class TransferSystem:
    """Command -> measured interface motion: ẋ = A x + B c, y = C x + D c, then ``delay_s``.

    ``quantity`` is what it imposes (``"acceleration"`` or ``"displacement"``); the command
    is in the same unit (a perfect transfer system is y = c).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    quantity: str
    delay_s: float = 0.0
    name: str = ""

    def __post_init__(self):
        if self.quantity not in QUANTITIES:
            raise InputError(f"`quantity` {self.quantity!r}: expected one of "
                             f"{', '.join(QUANTITIES)}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise InputError(f"`delay_s` {self.delay_s}: expected a delay >= 0 s")
        A = np.atleast_2d(np.asarray(self.A, float))
        for label, mat in (("A", A), ("B", self.B), ("C", self.C), ("D", self.D)):
            if not np.all(np.isfinite(mat)):
                raise InputError(f"`transfer` {label}: non-finite entries")
        if A.size:
            poles = np.linalg.eigvals(A)
            if np.max(poles.real) >= 0:
                p = poles[np.argmax(poles.real)]
                raise InputError(f"`transfer`: unstable (pole {p.real:.4g}{p.imag:+.4g}j "
                                 "rad/s); a transfer system must be stable")

    @property
    def unit(self) -> str:
        return QUANTITIES[self.quantity]

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def freqresp(self, freq_hz) -> np.ndarray:
        """G(j 2π f) with the pure delay."""
        s = 2j * np.pi * np.asarray(freq_hz, float)
        n = self.A.shape[0]
        out = np.empty(s.shape, complex)
        for i, si in enumerate(s):
            out[i] = (self.C @ np.linalg.solve(si * np.eye(n) - self.A, self.B))[0, 0] \
                + self.D[0, 0] if n else self.D[0, 0]
        return out * np.exp(-s * self.delay_s)

    def with_delay(self, delay_s: float) -> TransferSystem:
        return TransferSystem(self.A, self.B, self.C, self.D, self.quantity, delay_s, self.name)

    def to_dict(self) -> dict:
        num, den = ss.ss2tf(self.A, self.B, self.C, self.D) if self.order else \
            (np.array([[self.D[0, 0]]]), np.array([1.0]))
        return {"name": self.name, "quantity": self.quantity, "unit": self.unit,
                "order": self.order, "delay_s": self.delay_s,
                "numerator": [float(x) for x in np.atleast_2d(num)[0]],
                "denominator": [float(x) for x in den]}


def _check_rational(num, den, where: str):
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if den.size == 0 or num.size == 0:
        raise InputError(f"{where}: empty numerator or denominator")
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise InputError(f"{where}: non-finite coefficients")
    if num.size > den.size:
        raise InputError(f"{where}: improper (numerator degree {num.size - 1} > denominator "
                         f"degree {den.size - 1}); a physical transfer function is proper")
    return num, den


def transfer_from_rational(num, den, quantity: str, *, delay_s: float = 0.0,
                           name: str = "rational") -> TransferSystem:
    """G(s) = num(s) / den(s).

    Parameters
    ----------
    num, den : array_like
        Coefficients, highest power first; proper (deg num <= deg den) and stable.
    quantity : str
        ``"acceleration"`` or ``"displacement"``: what it imposes.
    delay_s : float
        A pure delay, s.
    name : str
        A label.

    Returns
    -------
    TransferSystem

    Examples
    --------
    >>> g = transfer_from_rational([100.0], [1.0, 14.0, 100.0], "displacement")
    >>> round(float(abs(g.freqresp([0.0])[0])), 6)
    1.0
    """
    num, den = _check_rational(num, den, "`transfer`")
    A, B, C, D = ss.tf2ss(num, den)
    return TransferSystem(A, B, C, D, quantity, delay_s, name)


def transfer_from_state_space(A, B, C, D, quantity: str, *, delay_s: float = 0.0,
                              name: str = "state space") -> TransferSystem:
    """A SISO state-space model.

    Parameters
    ----------
    A, B, C, D : array_like
        Shapes n×n, n×1, 1×n, 1×1; A stable.
    quantity : str
        ``"acceleration"`` or ``"displacement"``.
    delay_s : float
        A pure delay, s.
    name : str
        A label.

    Returns
    -------
    TransferSystem
    """
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    B = np.asarray(B, float).reshape(n, 1)
    C = np.asarray(C, float).reshape(1, n)
    D = np.asarray(D, float).reshape(1, 1)
    if A.shape != (n, n):
        raise InputError(f"`transfer` A: shape {A.shape}; expected square")
    return TransferSystem(A, B, C, D, quantity, delay_s, name)


def preset_transfer(name: str) -> TransferSystem:
    """One of :data:`PRESETS`."""
    if name == "table-eq-2.35":
        return transfer_from_rational(EQ_2_35[1], EQ_2_35[0], "acceleration", name=name)
    if name == "utm-servo":
        wn = 2 * math.pi * _utm_natural_freq_hz()
        return transfer_from_rational([wn**2], [1.0, 2 * UTM_ZETA * wn, wn**2], "displacement",
                                      name=name)
    if name in ("perfect-acceleration", "perfect-displacement"):
        q = name.split("-")[1]
        return TransferSystem(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)),
                              np.ones((1, 1)), q, 0.0, name)
    raise InputError(f"`transfer` {name!r}: expected one of {', '.join(PRESETS)}")


PRESETS = ("table-eq-2.35", "utm-servo", "perfect-acceleration", "perfect-displacement")


def identify_transfer(command, measured, fs: float, quantity: str, *, order=(2, 2),
                      band_hz=(0.2, 10.0), nperseg: int | None = None,
                      name: str = "identified") -> TransferSystem:
    """Fit G(s) = B(s)/A(s) to the H1 estimate of a white-noise test.

    Parameters
    ----------
    command, measured : array_like
        The command played and the interface motion measured, at ``fs``.
    fs : float
        Their rate, Hz.
    quantity : str
        ``"acceleration"`` or ``"displacement"``.
    order : (int, int)
        Numerator and denominator degrees.
    band_hz : (float, float)
        The band of the fit, Hz.
    nperseg : int, optional
        Welch segment length (default: about 20 periods of the band's lower edge).
    name : str
        A label.

    Returns
    -------
    TransferSystem
        Refused (InputError) when the fit is unstable: the record does not determine the
        poles (a longer record, a narrower band or a lower order).

    Examples
    --------
    >>> import numpy as np, scipy.signal as ss
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(40000)
    >>> y = ss.lfilter(*ss.bilinear([400.0], [1.0, 28.0, 400.0], 200.0), u)
    >>> g = identify_transfer(u, y, 200.0, "displacement", order=(0, 2), band_hz=(0.2, 8.0))
    >>> round(float(abs(g.freqresp([1.0])[0])), 2)
    1.0
    """
    from shakerdesign.fe_update.rational import levy_sk

    u = np.asarray(command, float)
    y = np.asarray(measured, float)
    if u.shape != y.shape or u.ndim != 1 or u.size < 64:
        raise InputError("`command`, `measured`: expected two equal 1-D records of >= 64 "
                         "samples")
    nb, na = (int(order[0]), int(order[1]))
    if nb > na or na < 1:
        raise InputError(f"`order` {order}: expected numerator degree <= denominator degree")
    lo, hi = band_hz
    if not 0 <= lo < hi <= fs / 2:
        raise InputError(f"`band_hz` {band_hz}: expected 0 <= lo < hi <= fs/2 = {fs / 2:g}")
    nps = nperseg or min(u.size, int(2 ** round(math.log2(max(64, 20 * fs / max(lo, 0.1))))))
    f, puu = ss.welch(u, fs, nperseg=nps)
    _, puy = ss.csd(u, y, fs, nperseg=nps)
    sel = (f >= lo) & (f <= hi) & (f > 0)
    h = puy[sel] / puu[sel]
    w_ref = 2 * math.pi * hi
    s = 2j * np.pi * f[sel] / w_ref
    b, a = levy_sk(s, h[None, :], np.ones((1, sel.sum())), nb, na, sk_iterations=8)
    # back to s in rad/s: coefficient of s^k divided by w_ref^k
    num = b[0] / w_ref ** np.arange(nb, -1, -1)
    den = a / w_ref ** np.arange(na, -1, -1)
    poles = np.roots(den)
    if np.max(poles.real) >= 0:
        raise InputError(f"`order` {order}: the fitted transfer function is unstable (pole "
                         f"{poles[np.argmax(poles.real)]:.4g} rad/s); use a longer record, a "
                         "narrower `band_hz` or a lower order")
    return transfer_from_rational(num, den, quantity, name=name)
