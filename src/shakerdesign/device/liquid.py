"""Floor-mounted auxiliary-mass devices (TLD, TLCD, TMD) and their coupling to a building.

Every device has one internal coordinate u (the sloshing mode, the liquid column or the mass)
and the form

    m_d ü + c_lin u̇ + k_lin u + f_nl(u, u̇) = −m_c ÿ_floor,
    F_floor = −(m_tot ÿ_floor + m_c ü),

where ÿ_floor is the floor's absolute acceleration and F_floor the force the device puts on the
floor (what a load cell under it measures, Eqs. 2.19–2.25). m_tot is everything that moves with
the floor (liquid, tank), m_c the coupling mass, m_d the modal mass; f_nl is the nonlinear
remainder (amplitude-dependent stiffness and damping of the TLD, the |u̇|u̇ head loss of the
TLCD). Its equivalent TMD (:class:`EquivalentTMD`) has mass m_c²/m_d and frequency
sqrt(k_lin/m_d)/2π: the linear limit.

:func:`coupled_matrices` builds the whole structure with the device (the conventional test),
:func:`simulate_coupled` integrates it: the linear part exactly (first-order hold of the ground,
zero-order hold of f_nl over sub-steps), f_nl explicit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.model.modal import foh_step_matrices

G = 9.81
RHO_WATER = 1000.0


@dataclass(frozen=True)
class EquivalentTMD:
    """The device's small-amplitude tuned mass: frequency (Hz), mass (kg), damping ratio."""

    freq_hz: float
    mass_kg: float
    zeta: float


@dataclass(frozen=True)
class ForcedExcitation:
    """A force load on a fixed-base structure: ``samples`` (one a step, e.g. an exciter's
    command) times ``pattern`` (N per unit of the samples on each DOF) — the pseudo-test, in
    place of a ground acceleration. The ground does not move, so accelerations are absolute.

    Examples
    --------
    >>> import numpy as np
    >>> f = ForcedExcitation(np.zeros(10), np.array([0.0, -1500.0]))  # an HMD on floor 2
    >>> f.pattern.tolist()
    [0.0, -1500.0]
    """

    samples: np.ndarray
    pattern: np.ndarray


@dataclass(frozen=True)
class DeviceMasses:
    """m_tot (moves with the floor), m_c (coupling), m_d (modal), k_lin (N/m), c_lin (N s/m)."""

    m_tot: float
    m_c: float
    m_d: float
    k_lin: float
    c_lin: float

    @property
    def equivalent(self) -> EquivalentTMD:
        w = math.sqrt(self.k_lin / self.m_d)
        return EquivalentTMD(w / (2 * math.pi), self.m_c ** 2 / self.m_d,
                             self.c_lin / (2 * self.m_d * w))


class TMDState:
    """A linear tuned mass: no nonlinear remainder; ``amplitude`` its peak displacement."""

    def __init__(self, device):
        self.device = device
        self.peak = 0.0

    def force(self, u: float, ud: float) -> float:  # noqa: ARG002 - the device protocol
        return 0.0

    def update(self, u: float, ud: float, dt: float) -> None:  # noqa: ARG002
        self.peak = max(self.peak, abs(u))


@dataclass(frozen=True)
class TMD:
    """A tuned mass on springs and a dashpot (the TLMD's TMD direction, Eq. 2.33).

    Examples
    --------
    >>> t = TMD(75.0, 1990.0, 0.08)
    >>> round(t.equivalent_tmd().freq_hz, 3)
    0.82
    """

    mass_kg: float
    k_N_m: float
    zeta: float = 0.0
    stroke_m: float = 0.1

    def __post_init__(self):
        if not (self.mass_kg > 0 and self.k_N_m > 0 and self.zeta >= 0):
            raise InputError("[tmd]: expected mass_kg > 0, k_N_m > 0, zeta >= 0")

    @property
    def masses(self) -> DeviceMasses:
        c = 2 * self.zeta * math.sqrt(self.k_N_m * self.mass_kg)
        return DeviceMasses(self.mass_kg, self.mass_kg, self.mass_kg, self.k_N_m, c)

    def equivalent_tmd(self) -> EquivalentTMD:
        return self.masses.equivalent

    def state(self) -> TMDState:
        return TMDState(self)

    def validity(self, state) -> dict:
        """Beyond the rubber columns' linear stroke the model is extrapolated."""
        return {"measure": "peak displacement", "value_m": state.peak,
                "limit_m": self.stroke_m, "within": state.peak <= self.stroke_m}

    def describe(self) -> dict:
        e = self.equivalent_tmd()
        return {"type": "tmd", "mass_kg": self.mass_kg, "k_N_m": self.k_N_m,
                "zeta": self.zeta, "freq_hz": e.freq_hz}


def coupled_matrices(M, C, K, floor_index: int, masses: DeviceMasses, load=None):
    """The structure (relative coordinates) with the device on row ``floor_index``.

    Returns (A, B, Cy, Dy): state [x, u, ẋ, u̇]; inputs [ÿ_g, f_nl]; outputs every floor's
    absolute acceleration, then the device force on the floor F_floor and ü. With ``load``
    (a force pattern, N per unit input, on the structure's DOFs) the first input is that load's
    amplitude on a fixed base instead of ÿ_g.

    Parameters
    ----------
    M, C, K : ndarray
        The structure, relative coordinates (kg, N s/m, N/m).
    floor_index : int
        The device's row.
    masses : DeviceMasses
        The device.
    load : ndarray, optional
        Force pattern of the first input (fixed base); None: the ground acceleration.

    Returns
    -------
    tuple of ndarray
        (A, B, Cy, Dy) as described above.
    """
    n = M.shape[0]
    e = np.zeros(n)
    e[floor_index] = 1.0
    d = masses
    Ma = np.zeros((n + 1, n + 1))
    Ma[:n, :n] = M + d.m_tot * np.outer(e, e)
    Ma[:n, n] = d.m_c * e
    Ma[n, :n] = d.m_c * e
    Ma[n, n] = d.m_d
    Ka = np.zeros((n + 1, n + 1))
    Ka[:n, :n] = K
    Ka[n, n] = d.k_lin
    Ca = np.zeros((n + 1, n + 1))
    Ca[:n, :n] = C
    Ca[n, n] = d.c_lin
    if load is None:
        rg = np.concatenate([M @ np.ones(n) + d.m_tot * e, [d.m_c]])
        base = 1.0  # absolute = relative + ground
    else:  # M ẍ + ... = p s: the same form with r_g = −p, on a ground at rest
        rg = np.concatenate([-np.asarray(load, float), [0.0]])
        base = 0.0
    rn = np.zeros(n + 1)
    rn[n] = 1.0
    Mi = np.linalg.inv(Ma)
    N = n + 1
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-Mi @ Ka, -Mi @ Ca]])
    B = np.zeros((2 * N, 2))
    B[N:, 0] = -Mi @ rg
    B[N:, 1] = -Mi @ rn
    acc_rows = np.hstack([-Mi @ Ka, -Mi @ Ca])  # relative accelerations of [x, u]
    acc_D = np.column_stack([-Mi @ rg, -Mi @ rn])
    Cy = np.zeros((n + 2, 2 * N))
    Dy = np.zeros((n + 2, 2))
    Cy[:n] = acc_rows[:n]
    Dy[:n] = acc_D[:n]
    Dy[:n, 0] += base
    # F_floor = −(m_tot ÿ_abs,j + m_c ü)
    Cy[n] = -(d.m_tot * acc_rows[floor_index] + d.m_c * acc_rows[n])
    Dy[n] = -(d.m_tot * (acc_D[floor_index] + np.array([base, 0.0])) + d.m_c * acc_D[n])
    Cy[n + 1] = acc_rows[n]
    Dy[n + 1] = acc_D[n]
    return A, B, Cy, Dy


@dataclass
class CoupledResponse:
    """The conventional test: every floor's absolute acceleration and displacement relative to
    the ground, the device force on its floor and its coordinate u, at ``fs``."""

    fs: float
    acceleration: np.ndarray
    displacement: np.ndarray
    device_force: np.ndarray | None
    device_u: np.ndarray | None
    validity: dict | None = None


def simulate_coupled(M, C, K, ground, fs: float, *, device=None, floor_index: int = 0,
                     substeps: int = 4) -> CoupledResponse:
    """The structure with (or, ``device`` None, without) the device under ``ground`` (m/s² at
    ``fs``, linear between samples), or under a :class:`ForcedExcitation` on a fixed base.

    Parameters
    ----------
    M, C, K : ndarray
        The structure (kg, N s/m, N/m).
    ground : array_like or ForcedExcitation
        Ground acceleration, m/s², at ``fs``; or a force load (the pseudo-test's command).
    fs : float
        Sample rate, Hz.
    device : TLD, TLCD or TMD, optional
        The device; None for the bare structure.
    floor_index : int
        The device's row.
    substeps : int
        Sub-steps per sample.

    Returns
    -------
    CoupledResponse
        Floors' accelerations and displacements, the device force, u and the validity.

    Examples
    --------
    >>> import numpy as np
    >>> M, K = np.array([[169.7]]), np.array([[9914.3]])
    >>> C = np.array([[14.6]])
    >>> g = np.sin(2 * np.pi * 1.23 * np.arange(500) / 100.0)
    >>> bare = simulate_coupled(M, C, K, g, 100.0)
    >>> tmd = simulate_coupled(M, C, K, g, 100.0, device=TMD(3.4, 3.4 * (2 * np.pi * 1.2) ** 2,
    ...                        0.07))
    >>> bool(np.max(np.abs(tmd.acceleration)) < np.max(np.abs(bare.acceleration)))
    True
    """
    M, C, K = (np.atleast_2d(np.asarray(a, float)) for a in (M, C, K))
    n = M.shape[0]
    load = None
    if isinstance(ground, ForcedExcitation):
        ground, load = ground.samples, ground.pattern
    ground = np.asarray(ground, float)
    N = ground.size
    masses = device.masses if device is not None else DeviceMasses(0.0, 0.0, 1.0, 1.0, 0.0)
    A, B, Cy, Dy = coupled_matrices(M, C, K, floor_index, masses, load)
    ns = substeps if device is not None else 1
    h = 1.0 / (fs * ns)
    Phi, G0, G1 = foh_step_matrices(A, B, h)
    gz = G0[:, 1] + G1[:, 1]
    g0, g1 = G0[:, 0], G1[:, 0]
    st = device.state() if device is not None else None
    x = np.zeros(A.shape[0])
    acc = np.zeros((n, N))
    disp = np.zeros((n, N))
    force = np.zeros(N)
    uu = np.zeros(N)
    nd = n + 1
    for k in range(N):
        fnl = st.force(x[n], x[nd + n]) if st is not None else 0.0
        y = Cy @ x + Dy[:, 0] * ground[k] + Dy[:, 1] * fnl
        acc[:, k] = y[:n]
        disp[:, k] = x[:n]
        force[k] = y[n]
        uu[k] = x[n]
        if k == N - 1:
            break
        ga, gb = ground[k], ground[k + 1]
        for j in range(ns):
            a0 = ga + (gb - ga) * j / ns
            a1 = ga + (gb - ga) * (j + 1) / ns
            fnl = st.force(x[n], x[nd + n]) if st is not None else 0.0
            x = Phi @ x + g0 * a0 + g1 * a1 + gz * fnl
            if st is not None:
                st.update(x[n], x[nd + n], h)
    val = device.validity(st) if device is not None else None
    return CoupledResponse(fs, acc, disp, force if device is not None else None,
                           uu if device is not None else None, val)
