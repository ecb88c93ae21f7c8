"""Controllers of ch. 4 for the simple Bouc–Wen MR damper on a numerical substructure whose state
is known (§4.3.3): passive, clipped-optimal (Eq. 4.18) and modulated homogeneous friction
(Eqs. 4.19–4.21).

Each controller gives the current (A, within 0–3 A, the calibrated range of Eqs. 4.14–4.16)
from the structure's state z = {x, ẋ} (relative to the ground), the damper's deformation and the
measured damper force, once a controller sample. The hybrid and the conventional test pass the
command through the same first-order current driver (10 ms,
:data:`shakerdesign.hybrid.device_tests.DRIVER_RATE_1_S`).

* ``passive:I`` — I A, held.
* ``co`` / ``co:thesis`` — clipped optimal, i = i_max H((f_c − f) f) (Eq. 4.18), f_c = −K_c z:
  ``co`` the LQR gain designed here (:func:`lqr_gain`), ``co:thesis`` the printed K_c of §4.3.3
  (:data:`THESIS_KC`, the five-story model's ten states).
* ``mhf:g`` — f_n = g_n |P[Δ]| (Eq. 4.20, P the prior local peak of the deformation),
  i = i_max H(f_n − |f|) (Eq. 4.21); the thesis's g_n = 150 kN/m (:data:`MHF_GAIN_N_M`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.device.boucwen import CURRENT_RANGE_A

#: §4.3.3's LQR gain on the five-story state [x1..x5, v1..v5]
THESIS_KC = np.array([-98301479.1, 110902868.9, -36659599.6, 24569454.5, -12841877.0,
                      -4926535.9, -3813412.5, -331115.5, -1239172.8, -1309155.8])
MHF_GAIN_N_M = 150e3
KINDS = ("passive", "co", "mhf")


@dataclass(frozen=True)
class ControllerChoice:
    """A parsed controller: kind, its number (current, gain) and a label."""

    kind: str
    value: float | None
    label: str
    preset: str | None = None


def parse_semiactive(text: str) -> ControllerChoice:
    """``passive:1.5``, ``co``, ``co:thesis``, ``mhf``, ``mhf:150e3``.

    Examples
    --------
    >>> parse_semiactive("mhf:150e3").value
    150000.0
    >>> parse_semiactive("passive:4")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: `controller` 'passive:4': 4 A is outside the ...
    """
    kind, _, arg = str(text).partition(":")
    lo, hi = CURRENT_RANGE_A
    if kind == "passive":
        try:
            i = float(arg or 0.0)
        except ValueError:
            raise InputError(f"`controller` {text!r}: expected passive:CURRENT_A") from None
        if not lo <= i <= hi:
            raise InputError(f"`controller` {text!r}: {i:g} A is outside the calibrated range "
                             f"{lo:g}-{hi:g} A")
        return ControllerChoice("passive", i, f"passive {i:g} A")
    if kind == "co":
        if arg not in ("", "thesis"):
            raise InputError(f"`controller` {text!r}: expected co or co:thesis")
        return ControllerChoice("co", None, "clipped optimal" + (" (thesis K_c)" if arg
                                                                  else ""), arg or None)
    if kind == "mhf":
        try:
            g = float(arg) if arg else MHF_GAIN_N_M
        except ValueError:
            raise InputError(f"`controller` {text!r}: expected mhf:GAIN_N_PER_M") from None
        if not g > 0:
            raise InputError(f"`controller` {text!r}: expected a gain > 0 N/m")
        return ControllerChoice("mhf", g, f"MHF g_n = {g / 1e3:g} kN/m")
    raise InputError(f"`controller` {text!r}: expected passive:I, co, co:thesis or mhf:GAIN")


def lqr_gain(M, C, K, h, *, drift_weight: float = 1e14, r: float = 1.0) -> np.ndarray:
    """LQR state feedback f_c = −K_c z for a force f acting through ``h`` on M ẍ + C ẋ + K x,
    weighting the inter-storey drifts (``drift_weight`` per m², r per N²).

    Parameters
    ----------
    M, C, K : ndarray
        The structure.
    h : ndarray
        Where the force acts.
    drift_weight : float
        Weight on each drift², 1/m².
    r : float
        Weight on the force², 1/N².

    Returns
    -------
    ndarray
        K_c (2n), f_c = −K_c z.

    Examples
    --------
    >>> import numpy as np
    >>> M, K = np.eye(1), np.array([[100.0]])
    >>> lqr_gain(M, 0.1 * np.eye(1), K, np.array([-1.0])).shape
    (2,)
    """
    import scipy.linalg as sla

    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    B = np.concatenate([np.zeros(n), Mi @ h])[:, None]
    D = np.eye(n) - np.eye(n, k=-1)
    Q = np.zeros((2 * n, 2 * n))
    Q[:n, :n] = drift_weight * D.T @ D
    P = sla.solve_continuous_are(A, B, Q, np.array([[r]]))
    return (B.T @ P / r)[0]


class SemiActive:
    """The controller's state (the prior local peak for MHF); :meth:`current` once a sample."""

    def __init__(self, choice: ControllerChoice, gain: np.ndarray | None = None):
        self.choice = choice
        self.gain = gain
        self.i_max = CURRENT_RANGE_A[1]
        self.peak = 0.0
        self._prev = 0.0
        self._dir = 0.0

    def current(self, z: np.ndarray, drift: float, force: float) -> float:
        c = self.choice
        if c.kind == "passive":
            return float(c.value or 0.0)
        if c.kind == "co":
            assert self.gain is not None, "clipped optimal needs its gain"
            fc = -float(self.gain @ z)
            return self.i_max if (fc - force) * force > 0 else 0.0
        d = drift - self._prev
        if d != 0.0:
            s = math.copysign(1.0, d)
            if self._dir != 0.0 and s != self._dir:
                self.peak = self._prev  # a local extreme of the deformation (P[Δ])
            self._dir = s
        self._prev = drift
        fn = float(c.value or 0.0) * abs(self.peak)
        return self.i_max if fn - abs(force) > 0 else 0.0


def make_semiactive(choice: ControllerChoice, M, C, K, h) -> SemiActive:
    """The controller for a structure (M, C, K) with the damper acting through ``h``.

    Parameters
    ----------
    choice : ControllerChoice
        From :func:`parse_semiactive`.
    M, C, K : ndarray
        The structure.
    h : ndarray
        Where the damper force acts.

    Returns
    -------
    SemiActive
        The controller.
    """
    gain = None
    if choice.kind == "co":
        if choice.preset == "thesis":
            if 2 * M.shape[0] != THESIS_KC.size:
                raise InputError(f"`controller` co:thesis: the printed K_c has "
                                 f"{THESIS_KC.size} states; the model has {2 * M.shape[0]}")
            gain = THESIS_KC
        else:
            gain = lqr_gain(M, C, K, h)
    return SemiActive(choice, gain)
