"""The experimental part of a hybrid test and the rig it stands in.

A specimen and the transfer system that moves it form the *rig*: a continuous linear part
(:class:`LinearRig`: the transfer system's state, the linear specimen's state) and, for a
nonlinear device, the device model beside it. The controller sees the rig's measured channels
at each sample: the experimental floors' absolute accelerations and the table's (Eq. 2.10), or
a load cell's force and the actuator's displacement (ch. 4).

* :class:`TableSpecimen`: the experimental floors M_E, C_E, K_E on the table, in coordinates
  q relative to the table: M_E q̈ + C_E q̇ + K_E q = −M_E 1 ÿ_table (Eq. 2.3 with Eq. 2.7).
* :class:`BoucWen`: the simple Bouc–Wen model of an MR damper, f = α z + c ẋ + k x + f0 with
  ż = −γ |ẋ| z |z|^(n−1) − β ẋ |z|^n + A ẋ (Eqs. 4.10–4.11; Eq. 4.13's parameters at 0 A in
  :data:`EQ_4_13`).
* :class:`LinearDevice`: a spring and dashpot, f = c ẋ + k x.
* :class:`MRDamperDevice`: ``count`` MR dampers of :mod:`shakerdesign.device.mrdamper`
  (Spencer et al.'s modified Bouc–Wen model) at a constant current.

A nonlinear device's state object has ``force(x, v)`` (the force the linear rig does not
carry, N) and ``advance(x0, v0, x1, v1, dt)`` (the imposed motion over a sub-step, linear in
between).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.device.boucwen import EQ_4_13, BoucWenState  # noqa: F401 - re-exported
from shakerdesign.device.boucwen import BoucWen as _BoucWenModel


@dataclass(frozen=True)
class LinearRig:
    """ẋ = A x + B c; measured y = C x + D c (``channels``, ``units``); ``motion`` rows give
    the actuator's displacement and velocity (``motion_C`` x + ``motion_D`` c) where a
    nonlinear device rides on it; ``force_channel`` is where that device's force goes."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    channels: tuple[str, ...]
    units: tuple[str, ...]
    motion_C: np.ndarray | None = None
    motion_D: np.ndarray | None = None
    force_channel: int | None = None
    # rows of extra outputs recorded in the rehearsal (the experimental floors' motion)
    extra_C: np.ndarray | None = None
    extra_D: np.ndarray | None = None
    extra_names: tuple[str, ...] = ()


@dataclass(frozen=True)
class TableSpecimen:
    """The experimental floors on the table (§2.1): M_E, C_E, K_E and their floor labels."""

    M_E: np.ndarray
    C_E: np.ndarray
    K_E: np.ndarray
    floors: tuple[int, ...]
    force_from: str = "accelerations"

    def rig(self, transfer) -> LinearRig:
        """The table (``transfer``: command -> table acceleration) with the floors on it.

        Measured: the floors' absolute accelerations and the table's (``"accelerations"``),
        or the load cell's base shear −Σ m_E ÿ_E and the table's (``"load_cell"``).
        """
        At, Bt, Ct, Dt = transfer.A, transfer.B, transfer.C, transfer.D
        nt, nl = At.shape[0], self.M_E.shape[0]
        Minv = np.linalg.inv(self.M_E)
        one = np.ones(nl)
        A = np.zeros((nt + 2 * nl, nt + 2 * nl))
        B = np.zeros((nt + 2 * nl, 1))
        A[:nt, :nt] = At
        B[:nt, 0] = Bt[:, 0]
        A[nt:nt + nl, nt + nl:] = np.eye(nl)
        A[nt + nl:, nt:nt + nl] = -Minv @ self.K_E
        A[nt + nl:, nt + nl:] = -Minv @ self.C_E
        A[nt + nl:, :nt] = -np.outer(one, Ct[0])
        B[nt + nl:, 0] = -one * Dt[0, 0]
        # absolute accelerations q̈ + ÿ_table = −M_E⁻¹ (K_E q + C_E q̇): no table term
        acc = np.zeros((nl, nt + 2 * nl))
        acc[:, nt:nt + nl] = -Minv @ self.K_E
        acc[:, nt + nl:] = -Minv @ self.C_E
        table = np.zeros((1, nt + 2 * nl))
        table[0, :nt] = Ct[0]
        if self.force_from == "accelerations":
            Cm = np.vstack([acc, table])
            names = tuple(f"acceleration:{f}" for f in self.floors) + ("table acceleration",)
            units = ("m/s^2",) * (nl + 1)
        else:
            shear = -np.diag(self.M_E) @ acc
            Cm = np.vstack([shear[None, :], table])
            names, units = ("load cell force", "table acceleration"), ("N", "m/s^2")
        Dm = np.zeros((Cm.shape[0], 1))
        Dm[-1, 0] = Dt[0, 0]
        extra = np.zeros((2 * nl, nt + 2 * nl))
        extra[:nl, nt:nt + nl] = np.eye(nl)
        extra[nl:] = acc
        return LinearRig(A, B, Cm, Dm, names, units, extra_C=extra,
                         extra_D=np.zeros((2 * nl, 1)),
                         extra_names=tuple(f"relative displacement:{f}" for f in self.floors)
                         + tuple(f"acceleration:{f}" for f in self.floors))

    def force_weights(self, inertia_compensation: bool) -> np.ndarray:
        """Row that turns the measured channels into the interface force (Eq. 2.10);
        with inertia compensation the table's own Σ m_E ÿ_table is added back."""
        m = np.diag(self.M_E)
        if self.force_from == "accelerations":
            w = np.concatenate([-m, [0.0]])
        else:
            w = np.array([1.0, 0.0])
        if inertia_compensation:
            w[-1] = float(np.sum(m))
        return w


def _motion_rig(transfer, n_device_states: int):
    """A displacement actuator (strictly proper: it cannot jump) and its motion rows."""
    At, Bt, Ct, Dt = transfer.A, transfer.B, transfer.C, transfer.D
    if abs(Dt[0, 0]) > 0:
        raise InputError("`transfer`: a displacement actuator's transfer function must be "
                         "strictly proper (its displacement cannot jump with the command)")
    nt = At.shape[0]
    n = nt + n_device_states
    motion_C = np.zeros((2, n))
    motion_C[0, :nt] = Ct[0]
    motion_C[1, :nt] = Ct[0] @ At
    motion_D = np.array([[0.0], [float(Ct[0] @ Bt[:, 0])]])
    return At, Bt, nt, n, motion_C, motion_D


@dataclass(frozen=True)
class LinearDevice:
    """f = c ẋ + k x between two floors (N, m, s)."""

    k_N_m: float = 0.0
    c_Ns_m: float = 0.0

    @property
    def linear_kc(self) -> tuple[float, float]:
        return self.k_N_m, self.c_Ns_m

    def rig(self, transfer, *, linearised: bool = False) -> LinearRig:
        At, Bt, nt, n, mC, mD = _motion_rig(transfer, 0)
        force = self.k_N_m * mC[0] + self.c_Ns_m * mC[1]
        Cm = np.vstack([force, mC[0]])
        Dm = np.vstack([self.c_Ns_m * mD[1], [0.0]])
        return LinearRig(At.copy(), Bt.copy(), Cm, Dm, ("load cell force", "actuator "
                         "displacement"), ("N", "m"), mC, mD, None)

    def nonlinear(self):
        return None


@dataclass(frozen=True)
class BoucWen(_BoucWenModel):
    """The simple Bouc–Wen damper of :mod:`shakerdesign.device.boucwen` (Eqs. 4.10–4.13) as a
    hybrid-test specimen: the same model, with the rig it rides on.

    Examples
    --------
    >>> bw = BoucWen.eq_4_13()
    >>> round(bw.z_max, 4)
    0.0892
    """

    def rig(self, transfer, *, linearised: bool = False) -> LinearRig:
        """The actuator with the damper's linear terms c ẋ + k x; ``linearised`` adds the
        pre-yield hysteretic stiffness α A (z = A x for small motion: the loop's
        small-amplitude model, and its stiffest)."""
        At, Bt, nt, n, mC, mD = _motion_rig(transfer, 0)
        k = self.k_N_m + (self.alpha_N_m * self.A if linearised else 0.0)
        force = k * mC[0] + self.c_Ns_m * mC[1]
        Cm = np.vstack([force, mC[0]])
        Dm = np.vstack([self.c_Ns_m * mD[1], [0.0]])
        return LinearRig(At.copy(), Bt.copy(), Cm, Dm, ("load cell force",
                         "actuator displacement"), ("N", "m"), mC, mD,
                         None if linearised else 0)


@dataclass(frozen=True)
class MRDamperDevice:
    """``count`` dampers of :class:`shakerdesign.device.mrdamper.MRDamperParams` at
    ``current_A`` (the coil current, held), between two floors."""

    params: Any
    current_A: float = 0.0
    count: int = 1

    @property
    def linear_kc(self) -> tuple[float, float]:
        return 0.0, 0.0

    def _at_current(self):
        p = self.params
        u = self.current_A
        return (p.alpha_a_N_m + p.alpha_b_N_m_A * u, p.c0a_Ns_m + p.c0b_Ns_m_A * u,
                p.c1a_Ns_m + p.c1b_Ns_m_A * u, p.k0_N_m, p.k1_N_m, p.A)

    def rig(self, transfer, *, linearised: bool = False) -> LinearRig:
        """The actuator; the whole damper force comes from the nonlinear model, or, when
        ``linearised``, from its pre-yield form (z = A (x − y), the internal y one state):
        ẏ = [(α A + k0)(x − y) + c0 ẋ] / (c0 + c1), F = c1 ẏ + k1 x, times ``count``."""
        At, Bt, nt, n, mC, mD = _motion_rig(transfer, 1 if linearised else 0)
        A = np.zeros((n, n))
        A[:nt, :nt] = At
        B = np.zeros((n, 1))
        B[:nt] = Bt
        force = np.zeros(n)
        force_d = 0.0
        if linearised:
            alpha, c0, c1, k0, k1, a_bw = self._at_current()
            ks = alpha * a_bw + k0
            row = (ks * mC[0] + c0 * mC[1]) / (c0 + c1)
            row[nt] = -ks / (c0 + c1)
            A[nt] = row
            B[nt, 0] = c0 * mD[1, 0] / (c0 + c1)
            force = self.count * (c1 * row + k1 * mC[0])
            force_d = self.count * c1 * B[nt, 0]
        Cm = np.vstack([force, mC[0]])
        Dm = np.array([[force_d], [0.0]])
        return LinearRig(A, B, Cm, Dm, ("load cell force", "actuator displacement"),
                         ("N", "m"), mC, mD, None if linearised else 0)

    def nonlinear(self) -> MRDamperState:
        return MRDamperState(self)


@dataclass
class MRDamperState:
    """The dampers' internal state (y, z, coil current) advanced by
    :meth:`shakerdesign.device.mrdamper.MRDamper.advance`."""

    device: MRDamperDevice
    damper: Any = None

    def __post_init__(self):
        from shakerdesign.device.mrdamper import MRDamper

        self.damper = MRDamper(self.device.params)

    def force(self, x: float, v: float) -> float:
        return self.device.count * self.damper.force(x, v)

    def advance(self, x0: float, v0: float, x1: float, v1: float, dt: float) -> None:
        """Advance the dampers over one sub-step at the held current.

        Parameters
        ----------
        x0, v0, x1, v1 : float
            Imposed displacement (m) and velocity (m/s) at the sub-step's ends, linear in
            between.
        dt : float
            The sub-step, s.

        Returns
        -------
        None
        """
        self.damper.advance(x0, v0, x1, v1, self.device.current_A, dt)
