"""Stability of the hybrid loop before the lab: the linearised loop at the controller rate.

The loop is the integrated controller (discrete), the rig (transfer system and specimen,
continuous, the device linearised) and the delay between them: one sample of computation,
the transfer system's own delay and any extra delay. A delay τ = (d + φ) T is discretised
exactly (the held command switches φT into each interval), so the closed loop is one matrix
whose eigenvalues are the loop's poles at the controller rate. From it:

* the closed-loop poles (z, and as s = fs ln z: frequency and damping ratio);
* the **delay margin**: the smallest extra delay at which the spectral radius reaches 1;
* the **gain margin**: the factor on the command at which it does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from shakerdesign.core.errors import InputError
from shakerdesign.hybrid.controller import IntegratedController
from shakerdesign.hybrid.specimen import LinearRig

#: largest extra delay searched for the delay margin, in controller samples
MAX_DELAY_SAMPLES = 200
MAX_GAIN = 100.0


def delay_matrices(A: np.ndarray, B: np.ndarray, T: float, delay_s: float):
    """(Φ, Γ_old, Γ_new, d, φ) of x_{k+1} = Φ x_k + Γ_old c_{k−d−1} + Γ_new c_{k−d} for a
    command held over each interval and delayed by ``delay_s`` = (d + φ) T."""
    n = A.shape[0]
    q = delay_s / T
    d = int(math.floor(q + 1e-12))
    phi_frac = max(q - d, 0.0)
    if phi_frac < 1e-12:
        phi_frac = 0.0

    def integral(t):
        big = np.zeros((n + 1, n + 1))
        big[:n, :n] = A * t
        big[:n, n:] = B * t
        e = expm(big)
        return e[:n, :n], e[:n, n:]

    Phi, _ = integral(T)
    e_rest, g_new = integral((1.0 - phi_frac) * T)
    _, g_first = integral(phi_frac * T)
    g_old = e_rest @ g_first
    return Phi, g_old, g_new, d, phi_frac


@dataclass(frozen=True)
class LoopSystem:
    """The closed loop as one discrete system on Z = [controller, rig, past commands]:
    Z_{k+1} = A Z_k + B e_k with e_k = [ground acceleration, additive terms on each measured
    channel (noise, a device's hysteretic force)]; the controller's outputs are
    C Z_k + D e_k, the measured channels (without the additive terms) Y Z_k, the rig's
    extra outputs X Z_k. ``substep_motion`` rows give a device's imposed displacement (the
    first half) and velocity (the second) at the ends of each sub-step of the interval after
    sample k, from Z_k."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Y: np.ndarray
    X: np.ndarray | None
    substep_motion: np.ndarray | None


def loop_system(ctrl: IntegratedController, rig: LinearRig, delay_s: float,
                gain: float = 1.0, substeps: int = 0) -> LoopSystem:
    """The closed loop as one discrete system.

    Parameters
    ----------
    ctrl : IntegratedController
        The controller.
    rig : LinearRig
        The rig (linearised device).
    delay_s : float
        Between the controller's sample and the held command reaching the transfer system,
        s (at least one sample, the computation).
    gain : float
        Factor on the command (the gain margin's).
    substeps : int
        Sub-steps for a device's imposed displacement (0: none).

    Returns
    -------
    LoopSystem
        The loop's matrices (see the class).
    """
    T = ctrl.Ts
    Phi, g_old, g_new, d, phi = delay_matrices(rig.A, rig.B, T, delay_s)
    if d < 1:
        raise InputError("the loop needs at least one sample of delay (the controller's "
                         "computation)")
    nc, nr = ctrl.n_states, rig.A.shape[0]
    nb = d + 1  # c_{k-1} ... c_{k-d-1}
    n = nc + nr + nb
    n_m = rig.C.shape[0]
    live = d if phi > 0 else d - 1  # c(t_k+): c_{k-d-1} while φ > 0, else c_{k-d}
    Y = np.zeros((n_m, n))
    Y[:, nc:nc + nr] = rig.C
    Y[:, nc + nr + live] += rig.D[:, 0]
    Dy, Dg = ctrl.D[:, :n_m], ctrl.D[:, n_m]
    By, Bg = ctrl.B[:, :n_m], ctrl.B[:, n_m]
    Cout = np.zeros((ctrl.C.shape[0], n))
    Cout[:, :nc] = ctrl.C
    Cout += Dy @ Y
    Dout = np.hstack([Dg[:, None], Dy])
    A = np.zeros((n, n))
    A[:nc, :nc] = ctrl.A
    A[:nc] += By @ Y
    A[nc:nc + nr, nc:nc + nr] = Phi
    A[nc:nc + nr, nc + nr + d] += g_old[:, 0]
    A[nc:nc + nr, nc + nr + d - 1] += g_new[:, 0]
    A[nc + nr] = gain * Cout[0]
    for i in range(1, nb):
        A[nc + nr + i, nc + nr + i - 1] = 1.0
    B = np.zeros((n, 1 + n_m))
    B[:nc, 0] = Bg
    B[:nc, 1:] = By
    B[nc + nr] = gain * Dout[0]
    X = None
    if rig.extra_C is not None:
        X = np.zeros((rig.extra_C.shape[0], n))
        X[:, nc:nc + nr] = rig.extra_C
        if rig.extra_D is not None:
            X[:, nc + nr + live] += rig.extra_D[:, 0]
    motion = None
    if substeps and rig.motion_C is not None and rig.motion_D is not None:
        mC, mC1, mD1 = rig.motion_C[0], rig.motion_C[1], float(rig.motion_D[1, 0])
        motion = np.zeros((2 * substeps, n))
        h = T / substeps
        sw = phi * T
        for j in range(substeps):
            t_end = (j + 1) * h
            old_len = min(sw, t_end)
            P_o, g_o = _piece(rig.A, rig.B, old_len)
            P_n, g_n = _piece(rig.A, rig.B, t_end - old_len)
            for row, (cx, dx) in ((j, (mC, 0.0)), (substeps + j, (mC1, mD1))):
                motion[row, nc:nc + nr] = cx @ P_n @ P_o
                motion[row, nc + nr + d] += cx @ P_n @ g_o[:, 0]
                motion[row, nc + nr + d - 1] += cx @ g_n[:, 0]
                # a velocity with a direct term follows the command in effect at the end
                motion[row, nc + nr + (d - 1 if t_end > sw else d)] += dx
    return LoopSystem(A, B, Cout, Dout, Y, X, motion)


def _piece(A, B, t):
    n = A.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = A * t
    big[:n, n:] = B * t
    e = expm(big)
    return e[:n, :n], e[:n, n:]


def closed_loop_matrix(ctrl: IntegratedController, rig: LinearRig, delay_s: float,
                       gain: float = 1.0) -> np.ndarray:
    """The closed loop's state matrix (:class:`LoopSystem` ``A``)."""
    return loop_system(ctrl, rig, delay_s, gain).A


def spectral_radius(ctrl, rig, delay_s: float, gain: float = 1.0) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(ctrl, rig, delay_s,
                                                                      gain)))))


def _first_crossing(fun, lo: float, hi: float, steps: int, geometric: bool, tol: float):
    """Smallest x in (lo, hi] with fun(x) >= 1 (scan then bisection), or None."""
    grid = (np.geomspace(max(lo, 1e-12), hi, steps) if geometric
            else np.linspace(lo, hi, steps))
    prev = lo
    for x in grid:
        if fun(x) >= 1.0:
            a, b = prev, x
            while b - a > tol * max(1.0, abs(b)):
                m = 0.5 * (a + b)
                if fun(m) >= 1.0:
                    b = m
                else:
                    a = m
            return 0.5 * (a + b)
        prev = x
    return None


@dataclass(frozen=True)
class StabilityReport:
    """The linearised loop's verdict and numbers (delays in s, frequencies in Hz)."""

    stable: bool
    spectral_radius: float
    fs: float
    delay_s: float
    delay_margin_s: float | None
    gain_margin: float | None
    dominant_pole_hz: float
    dominant_damping: float
    stable_gain_below: float | None = None
    poles_z: np.ndarray = field(default_factory=lambda: np.zeros(0, complex), repr=False)

    @property
    def growth_rate(self) -> float:
        """The dominant pole's growth rate σ = fs ln|z|, 1/s (negative: decaying)."""
        return self.fs * math.log(self.spectral_radius) if self.spectral_radius > 0 else -math.inf

    @property
    def gain_margin_db(self) -> float | None:
        return None if self.gain_margin is None else 20 * math.log10(self.gain_margin)

    def to_dict(self) -> dict:
        return {"stable": self.stable, "spectral_radius": self.spectral_radius,
                "fs_hz": self.fs, "loop_delay_s": self.delay_s,
                "delay_margin_s": self.delay_margin_s,
                "delay_margin_ms": None if self.delay_margin_s is None
                else 1e3 * self.delay_margin_s,
                "gain_margin": self.gain_margin, "gain_margin_db": self.gain_margin_db,
                "dominant_pole_hz": self.dominant_pole_hz,
                "dominant_damping_ratio": self.dominant_damping,
                "growth_rate_1_s": self.growth_rate,
                "stable_gain_below": self.stable_gain_below}

    def describe(self) -> str:
        if self.stable:
            dm = ("> searched" if self.delay_margin_s is None
                  else f"{1e3 * self.delay_margin_s:.3g} ms")
            gm = ("> searched" if self.gain_margin is None
                  else f"{self.gain_margin:.3g} ({self.gain_margin_db:.1f} dB)")
            return (f"stable: spectral radius {self.spectral_radius:.6f}, delay margin {dm}, "
                    f"gain margin {gm}")
        g = ("" if self.stable_gain_below is None else
             f"; stable only with the loop gain below {self.stable_gain_below:.3g}")
        return (f"unstable: spectral radius {self.spectral_radius:.4f} at {self.fs:g} Hz, "
                f"growing pole at {self.dominant_pole_hz:.3g} Hz (damping ratio "
                f"{self.dominant_damping:.3g}){g}")


def analyse_loop(ctrl: IntegratedController, rig: LinearRig, delay_s: float, *,
                 margins: bool = True) -> StabilityReport:
    """Poles, delay margin and gain margin of the linearised loop (see the module doc);
    without ``margins`` only the poles."""
    T = ctrl.Ts
    Acl = closed_loop_matrix(ctrl, rig, delay_s)
    z = np.linalg.eigvals(Acl)
    rho = float(np.max(np.abs(z)))
    zi = z[np.argmax(np.abs(z))]
    s = np.log(zi) / T if abs(zi) > 0 else complex(-math.inf, 0)
    f_dom = abs(s.imag) / (2 * math.pi)
    zeta = -s.real / abs(s) if abs(s) > 0 else 1.0
    stable = rho < 1.0
    dm = gm = below = None
    if stable and margins:
        dm = _first_crossing(lambda x: spectral_radius(ctrl, rig, delay_s + x), 0.0,
                             MAX_DELAY_SAMPLES * T, 400, False, 1e-4)
        gm = _first_crossing(lambda g: spectral_radius(ctrl, rig, delay_s, g), 1.0,
                             MAX_GAIN, 200, True, 1e-4)
    elif not stable and margins:
        # the largest gain below 1 that is stable, scanning down
        for g in np.geomspace(1.0, 1e-3, 120)[1:]:
            if spectral_radius(ctrl, rig, delay_s, g) < 1.0:
                below = float(g)
                break
    return StabilityReport(stable, rho, ctrl.fs, delay_s, dm, gm, float(f_dom), float(zeta),
                           below, z)
