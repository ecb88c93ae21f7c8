"""Compensation of the transfer system, designed from its model.

* :func:`itrf_compensator` — the thesis's inverse transfer function (ITRF): a stable, proper
  rational fit C(s) ≈ 1/G(s) over the band (Eqs. 2.35 and 4.8 as presets ``"eq-2.35"``,
  ``"eq-4.8"``), refused with the reason when the fit is unstable or non-minimum-phase.
* :func:`feedforward_compensator` — model-based feedforward of the inverse plant: the command
  is Σ g_i r⁽ⁱ⁾, the reference's displacement, velocity and acceleration taken from the
  numerical substructure itself (exact outputs of Eqs. 4.5–4.7, not differentiated signals),
  with g fitted by least squares so that G(jω) · hold · delay · Σ g_i (jω)ⁱ = 1 over the band;
  plus a proportional feedback on the measured tracking error whose gain is a quarter of the
  tracking loop's critical gain (a 12 dB gain margin). Nothing is tuned by hand.

Both run in discrete time at the controller rate with one sample of computation delay; the
continuous parts are discretised with the triangle-hold (first-order hold) equivalent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal as ss

from shakerdesign.core.errors import InputError
from shakerdesign.hybrid.transfer import EQ_2_35, EQ_4_8, TransferSystem
from shakerdesign.model.modal import foh_step_matrices

ITRF_PRESETS = {"eq-2.35": EQ_2_35, "eq-4.8": EQ_4_8}
CONTROLLERS = ("itrf", "feedforward")
#: feedback gain as a fraction of the tracking loop's critical gain (12 dB gain margin)
FEEDBACK_FRACTION = 0.25


@dataclass(frozen=True)
class Compensator:
    """What the controller does between the reference and the command.

    ``kind`` ``"itrf"``: the continuous C(s) = ``num``/``den`` on the reference;
    ``"feedforward"``: c = Σ ``gains``[i] r⁽ⁱ⁾ + ``feedback_gain`` (r − y_measured).
    ``total_delay_s`` is the delay the design saw (computation, hold, the model's own delay).
    """

    kind: str
    num: tuple[float, ...] = ()
    den: tuple[float, ...] = ()
    gains: tuple[float, ...] = ()
    feedback_gain: float = 0.0
    lead_s: float = 0.0
    source: str = ""

    @property
    def n_derivatives(self) -> int:
        return len(self.gains)

    def to_dict(self) -> dict:
        d: dict = {"kind": self.kind, "source": self.source}
        if self.kind == "itrf":
            d.update(numerator=list(self.num), denominator=list(self.den),
                     lead_s=self.lead_s)
        else:
            d.update(gains=list(self.gains), feedback_gain=self.feedback_gain)
        return d


def hold_response(freq_hz, fs: float, delay_s: float) -> np.ndarray:
    """The sampled loop's delay seen by a sinusoid: one computation sample, the zero-order
    hold ((1 − e^(−jωT))/(jωT)) and ``delay_s`` beyond them."""
    w = 2 * np.pi * np.asarray(freq_hz, float)
    T = 1.0 / fs
    wt = np.where(w == 0, 1.0, w * T)
    zoh = np.where(w == 0, 1.0, (1 - np.exp(-1j * wt)) / (1j * wt))
    return np.exp(-1j * w * (T + delay_s)) * zoh


def _check_stable_minimum_phase(num, den, what: str) -> None:
    poles = np.roots(den)
    if poles.size and np.max(poles.real) >= 0:
        p = poles[np.argmax(poles.real)]
        raise InputError(f"{what} is unstable (pole {p.real:.4g}{p.imag:+.4g}j rad/s): it "
                         "would drive the table without bound; lower its order or narrow "
                         "the band, or use `controller` feedforward")
    zeros = np.roots(num)
    if zeros.size and np.max(zeros.real) > 0:
        z = zeros[np.argmax(zeros.real)]
        raise InputError(f"{what} is non-minimum-phase (zero {z.real:.4g}{z.imag:+.4g}j "
                         "rad/s): the transfer system would need an unstable inverse; use "
                         "`controller` feedforward")


def itrf_compensator(transfer: TransferSystem, *, preset: str | None = None,
                     band_hz=(0.1, 10.0), order=(2, 2)) -> Compensator:
    """The ITRF: a preset (Eq. 2.35, Eq. 4.8) or a rational fit of 1/G over ``band_hz``.

    Examples
    --------
    >>> from shakerdesign.hybrid.transfer import preset_transfer
    >>> c = itrf_compensator(preset_transfer("utm-servo"), preset="eq-4.8")
    >>> c.kind, c.num[0]
    ('itrf', 7.1945)
    """
    if preset is not None:
        if preset not in ITRF_PRESETS:
            raise InputError(f"`itrf` {preset!r}: expected one of {', '.join(ITRF_PRESETS)}")
        num, den = ITRF_PRESETS[preset]
        _check_stable_minimum_phase(num, den, f"the ITRF {preset}")
        return Compensator("itrf", tuple(num), tuple(den), source=f"preset {preset}")
    from shakerdesign.fe_update.rational import levy_sk

    lo, hi = band_hz
    nb, na = int(order[0]), int(order[1])
    if nb > na:
        raise InputError(f"`itrf_order` {order}: an ITRF must be proper (nb <= na)")
    f = np.linspace(max(lo, 1e-3), hi, 400)
    g = transfer.with_delay(0.0).freqresp(f)
    w_ref = 2 * math.pi * hi
    b, a = levy_sk(2j * np.pi * f / w_ref, (1.0 / g)[None, :], np.ones((1, f.size)), nb, na,
                   sk_iterations=8)
    num = b[0] / w_ref ** np.arange(nb, -1, -1)
    den = a / w_ref ** np.arange(na, -1, -1)
    _check_stable_minimum_phase(num, den, f"the fitted ITRF (order {nb}/{na} over "
                                f"{lo:g}-{hi:g} Hz)")
    return Compensator("itrf", tuple(float(x) for x in num), tuple(float(x) for x in den),
                       source=f"fit of 1/G, order {nb}/{na}, {lo:g}-{hi:g} Hz")


def _critical_gain(transfer: TransferSystem, fs: float, delay_s: float) -> float:
    """The proportional gain at which the tracking loop k G e^(−sτ) hold reaches −180°."""
    f = np.linspace(1e-3, fs / 2, 4000)
    p = transfer.freqresp(f) * hold_response(f, fs, delay_s)
    ph = np.unwrap(np.angle(p))
    cross = np.nonzero(ph <= -np.pi)[0]
    if cross.size == 0:
        return math.inf
    return 1.0 / max(abs(p[cross[0]]), 1e-300)


def feedforward_compensator(transfer: TransferSystem, fs: float, *, n_derivatives: int,
                            band_hz=(0.0, 10.0), extra_delay_s: float = 0.0) -> Compensator:
    """Least-squares inverse of G · hold · delay by Σ g_i (jω)ⁱ, and the feedback gain.

    Parameters
    ----------
    transfer : TransferSystem
        The transfer system's model (its own delay included in G).
    fs : float
        Controller rate, Hz (one sample of computation delay and the hold are inverted too).
    n_derivatives : int
        How many of the reference's derivatives the command uses (3: displacement,
        velocity, acceleration).
    band_hz : (float, float)
        The band of the fit, Hz.
    extra_delay_s : float
        A delay beyond the computation sample and the transfer system's own, s.

    Returns
    -------
    Compensator
        ``kind`` "feedforward", the gains g_i and the feedback gain (a quarter of the
        tracking loop's critical gain).

    Examples
    --------
    >>> from shakerdesign.hybrid.transfer import preset_transfer
    >>> c = feedforward_compensator(preset_transfer("utm-servo"), 1000.0, n_derivatives=3)
    >>> [round(g, 4) for g in c.gains]
    [0.9995, 0.0302, 0.0005]
    """
    lo, hi = band_hz
    f = np.linspace(max(lo, 0.05), hi, 400)
    s = 2j * np.pi * f
    p = transfer.freqresp(f) * hold_response(f, fs, extra_delay_s)
    V = np.stack([s**i for i in range(n_derivatives)], axis=1) * p[:, None]
    A = np.vstack([V.real, V.imag])
    rhs = np.concatenate([np.ones(f.size), np.zeros(f.size)])
    gains = np.linalg.lstsq(A, rhs, rcond=None)[0]
    k_crit = _critical_gain(transfer, fs, extra_delay_s)
    k_fb = 0.0 if not math.isfinite(k_crit) else FEEDBACK_FRACTION * k_crit
    return Compensator("feedforward", gains=tuple(float(g) for g in gains),
                       feedback_gain=float(min(k_fb, 1.0 / max(abs(p[0]), 1e-12))),
                       source=f"least squares over {max(lo, 0.05):g}-{hi:g} Hz at {fs:g} Hz, "
                       f"feedback {FEEDBACK_FRACTION:g} x critical gain")


def compensated_response(comp: Compensator, transfer: TransferSystem, fs: float, freq_hz,
                         extra_delay_s: float = 0.0) -> np.ndarray:
    """Reference -> measured interface motion of the compensated transfer system.

    Parameters
    ----------
    comp : Compensator
        The compensation.
    transfer : TransferSystem
        The transfer system.
    fs : float
        Controller rate, Hz.
    freq_hz : array_like
        Frequencies, Hz.
    extra_delay_s : float
        Delay beyond the computation sample and the transfer system's own, s.

    Returns
    -------
    ndarray, complex
        The response at ``freq_hz`` (1 is perfect), the reference's derivatives taken as
        exact and the sampled loop's delays included.
    """
    f = np.asarray(freq_hz, float)
    p = transfer.freqresp(f) * hold_response(f, fs, extra_delay_s)
    if comp.kind == "itrf":
        z = np.exp(2j * np.pi * f / fs)
        bd, ad = _discrete_tf(comp, fs)
        c = np.polyval(bd, z) / np.polyval(ad, z)
        return p * c
    s = 2j * np.pi * f
    ff = sum(g * s**i for i, g in enumerate(comp.gains))
    k = comp.feedback_gain
    return p * (ff + k) / (1 + k * p)


def _discrete_tf(comp: Compensator, fs: float):
    A, B, C, D = discrete_compensator(comp, fs)
    if A.shape[0] == 0:
        return np.array([D[0, 0]]), np.array([1.0])
    num, den = ss.ss2tf(A, B, C, D)
    return num[0], den


def foh_discretise(A, B, C, D, T: float):
    """The causal triangle-hold (first-order hold) equivalent of (A, B, C, D).

    Parameters
    ----------
    A, B, C, D : ndarray
        The continuous model.
    T : float
        Sample time, s.

    Returns
    -------
    tuple of ndarray
        (Φ, Φ Γ1 + Γ0, C, C Γ1 + D, Γ1): with ξ_k = x_k − Γ1 u_k,
        ξ_{k+1} = Φ ξ_k + (Φ Γ1 + Γ0) u_k and y_k = C ξ_k + (C Γ1 + D) u_k, exact for u
        linear between samples.
    """
    phi, g0, g1 = foh_step_matrices(A, B, T)
    return phi, phi @ g1 + g0, C, C @ g1 + D, g1


def discrete_compensator(comp: Compensator, fs: float):
    """The ITRF's discrete (A, B, C, D) from the reference to the command."""
    if comp.kind != "itrf":
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1))
    num, den = np.asarray(comp.num, float), np.asarray(comp.den, float)
    if np.trim_zeros(den, "f").size == 1:  # a static gain has no state
        return (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)),
                np.array([[num[-1] / den[-1]]]))
    A, B, C, D = ss.tf2ss(num, den)
    if A.shape[0] == 0:
        return A, B.reshape(0, 1), C.reshape(1, 0), np.atleast_2d(D)
    Ad, Bd, Cd, Dd, _ = foh_discretise(A, B, C, D, 1.0 / fs)
    return Ad, Bd, Cd, Dd
