"""Partitions of one building model into a numerical and an experimental substructure.

Two kinds (thesis ch. 2 and 4):

* ``"table"`` (§2.1): the floors above an interface floor are the experimental part, standing on
  a shaking table that plays the interface floor's absolute acceleration. The whole model's
  M, C, K split into M_E, C_E, K_E (the experimental floors and the storey that joins them to
  the interface) and M_N = M − M_E, C_N = C − C_E, K_N = K − K_E (Eqs. 2.3–2.8). The interface
  force on the numerical substructure is i = −Σ m_E ÿ_E from the experimental part's absolute
  accelerations (Eq. 2.10) or from a load cell under it (§2.2, Eqs. 2.19–2.25).
* ``"drift"`` (ch. 4): a device between a floor and the one below (the ground for floor 1),
  loaded by a displacement actuator or UTM with the storey drift; the numerical substructure
  is the whole model with the measured device force f_e acting through the location vector H
  (Eq. 4.1).

The numerical substructure is the state-space model of Eqs. 2.11–2.15 / 4.5–4.7: state
z = {x, ẋ} relative to the ground, input u = {f, ÿ_g} (the measured interface force and the
prescribed ground acceleration), outputs every floor's displacement, velocity and absolute
acceleration. Everything is SI.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.model.building import BuildingModel

KINDS = ("table", "drift")
FORCE_FROM = ("accelerations", "load_cell")


@dataclass(frozen=True)
class NumericalSubstructure:
    """M_N ẍ + C_N ẋ + K_N x = −M_N 1 ÿ_g + h f (Eqs. 2.4, 2.11–2.15, 4.1–4.7), SI.

    ``h`` is the location of the measured force ``f`` (+1 at the interface floor for the
    table's interface force i of Eq. 2.10; −H for a damper force f_e resisting the drift).
    ``floors`` labels the rows. :meth:`state_space` gives the continuous model whose outputs
    are, in order, every floor's displacement (m), velocity (m/s) and absolute
    acceleration (m/s²).
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    h: np.ndarray
    floors: tuple[int, ...]

    @property
    def n(self) -> int:
        return self.M.shape[0]

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of Eqs. 2.12–2.15 with all floors' x, ẋ, ÿ_abs as outputs."""
        n = self.n
        Minv = np.linalg.inv(self.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ self.K, -Minv @ self.C]])
        B = np.zeros((2 * n, 2))
        B[n:, 0] = Minv @ self.h
        B[n:, 1] = -1.0
        C = np.vstack([np.hstack([np.eye(n), np.zeros((n, n))]),
                       np.hstack([np.zeros((n, n)), np.eye(n)]),
                       np.hstack([-Minv @ self.K, -Minv @ self.C])])
        D = np.zeros((3 * n, 2))
        D[2 * n:, 0] = Minv @ self.h  # absolute acceleration: the ground term cancels
        return A, B, C, D

    def output_names(self) -> list[str]:
        return ([f"displacement:{f}" for f in self.floors]
                + [f"velocity:{f}" for f in self.floors]
                + [f"acceleration:{f}" for f in self.floors])


@dataclass(frozen=True)
class Partition:
    """A partition of ``model``: the numerical substructure, the experimental part's linear
    matrices (``"table"``) and the interface.

    ``reference`` names the quantity the transfer system must impose: ``"acceleration"`` (the
    interface floor's absolute acceleration, §2.1) or ``"displacement"`` (the storey drift,
    ch. 4). ``m_E``, ``C_E``, ``K_E`` are the experimental floors' mass, damping and stiffness
    on the interface taken as their ground (``"table"`` only), ``r_E`` their influence vector.
    """

    kind: str
    model: BuildingModel
    numerical: NumericalSubstructure
    interface_floor: int
    reference: str
    experimental_floors: tuple[int, ...] = ()
    M_E: np.ndarray | None = None
    C_E: np.ndarray | None = None
    K_E: np.ndarray | None = None
    force_from: str = "accelerations"
    inertia_compensation: bool = False

    @property
    def experimental_mass_kg(self) -> float:
        return float(np.trace(self.M_E)) if self.M_E is not None else 0.0

    @property
    def reference_row(self) -> np.ndarray:
        """Row of the numerical substructure's outputs that is the reference (Eq. 2.14/4.7)."""
        n = self.numerical.n
        row = np.zeros(3 * n)
        j = self.numerical.floors.index(self.interface_floor)
        if self.reference == "acceleration":
            row[2 * n + j] = 1.0
        else:
            row[j] = 1.0
            if j > 0:
                row[j - 1] = -1.0
        return row

    def reference_rows(self) -> np.ndarray:
        """Rows of the reference's displacement, velocity and acceleration (drift) or the
        acceleration alone (table)."""
        n = self.numerical.n
        if self.reference == "acceleration":
            return self.reference_row[None, :]
        base = self.reference_row[:n]
        rows = np.zeros((3, 3 * n))
        for q in range(3):
            rows[q, q * n:(q + 1) * n] = base
        return rows

    def describe(self) -> dict:
        d = {"kind": self.kind, "interface_floor": self.interface_floor,
             "reference": self.reference, "numerical_floors": list(self.numerical.floors),
             "numerical_mass_kg": float(np.trace(self.numerical.M))}
        if self.kind == "table":
            d.update(experimental_floors=list(self.experimental_floors),
                     experimental_mass_kg=self.experimental_mass_kg,
                     force_from=self.force_from,
                     inertia_compensation=self.inertia_compensation)
        return d


def _damping(model: BuildingModel) -> np.ndarray:
    if model.C is None:
        raise InputError("`model`: the partition needs a damping matrix (give `damping` or "
                         "`rayleigh_zeta` in [model])")
    return model.C


def table_partition(model: BuildingModel, interface_floor: int, *,
                    force_from: str = "accelerations",
                    inertia_compensation: bool = False) -> Partition:
    """Upper floors on a shaking table (§2.1): every floor above ``interface_floor``.

    The experimental part must hang on the interface floor alone: no mass coupling to the
    numerical floors, no spring or dashpot to the ground or to another numerical floor
    (K_EE 1 + K_E,interface = 0: it moves rigidly with the table when unloaded).
    With ``inertia_compensation`` the experimental part's known total mass Σ m_E is carried
    by the numerical interface floor and only the part of the interface force relative to the
    table, −Σ m_E (ÿ_E − ÿ_table), is fed back: the same equations (Eq. 2.10 split into
    −Σ m_E ÿ_table and the rest), with the direct loop through the table's own acceleration
    removed.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.model.building import shear_building
    >>> m = shear_building([2.0, 2.0, 1.0], [3e3, 3e3, 3e3])
    >>> m = m.with_damping(1e-3 * m.K)
    >>> p = table_partition(m, 2)
    >>> p.experimental_floors, round(p.experimental_mass_kg, 3), p.numerical.floors
    ((3,), 1.0, (1, 2))
    """
    if force_from not in FORCE_FROM:
        raise InputError(f"`force_from` {force_from!r}: expected one of {', '.join(FORCE_FROM)}")
    C = _damping(model)
    j = model.index(interface_floor)
    exp_idx = [i for i in range(model.n_dofs) if model.dofs[i] > interface_floor]
    num_idx = [i for i in range(model.n_dofs) if model.dofs[i] <= interface_floor]
    if not exp_idx:
        raise InputError(f"`interface_floor` {interface_floor}: no floor above it (floors "
                         f"{model.dofs[0]}..{model.dofs[-1]}); the experimental part would "
                         "have zero mass")
    M, K = model.M, model.K
    E, N = np.ix_(exp_idx, exp_idx), np.ix_(exp_idx, num_idx)
    scale = max(np.max(np.abs(K)), 1e-300)
    for label, mat, tol_scale in (("mass", M, np.max(np.abs(M))), ("stiffness", K, scale),
                                  ("damping", C, max(np.max(np.abs(C)), 1e-300))):
        coupling = mat[N].copy()
        others = [c for c, i in enumerate(num_idx) if i != j]
        if label == "mass":
            others = list(range(len(num_idx)))
        if others and np.max(np.abs(coupling[:, others])) > 1e-9 * tol_scale:
            raise InputError(
                f"`interface_floor` {interface_floor}: the {label} matrix couples the "
                f"experimental floors {[model.dofs[i] for i in exp_idx]} to numerical floors "
                "other than the interface; the partition does not fit this model")
    M_E = M[E]
    if not np.all(np.diag(M_E) > 0):
        raise InputError("`interface_floor`: the experimental part has zero mass")
    jcol = num_idx.index(j)
    mats = {}
    for label, mat in (("stiffness", K), ("damping", C)):
        k_ie = mat[N][:, jcol]
        rigid = mat[E] @ np.ones(len(exp_idx)) + k_ie
        tol = 1e-9 * max(np.max(np.abs(mat)), 1e-300)
        if np.max(np.abs(rigid)) > tol:
            raise InputError(
                f"`interface_floor` {interface_floor}: the experimental floors' {label} does "
                "not balance on the interface floor alone (they are tied to the ground or to "
                "another floor); the partition does not fit this model")
        mats[label] = (mat[E].copy(), float(-np.sum(k_ie)))
    K_E, k_int = mats["stiffness"]
    C_E, c_int = mats["damping"]
    Nn = np.ix_(num_idx, num_idx)
    K_N, C_N, M_N = K[Nn].copy(), C[Nn].copy(), M[Nn].copy()
    K_N[jcol, jcol] -= k_int
    C_N[jcol, jcol] -= c_int
    if inertia_compensation:
        M_N[jcol, jcol] += float(np.trace(M_E))
    h = np.zeros(len(num_idx))
    h[jcol] = 1.0
    numerical = NumericalSubstructure(M_N, C_N, K_N, h, tuple(model.dofs[i] for i in num_idx))
    return Partition("table", model, numerical, int(interface_floor), "acceleration",
                     tuple(model.dofs[i] for i in exp_idx), M_E, C_E, K_E, force_from,
                     bool(inertia_compensation))


def drift_partition(model: BuildingModel, floor: int) -> Partition:
    """A device between ``floor`` and the floor below (the ground for the lowest), driven by a
    displacement actuator with the storey drift (ch. 4, Eqs. 4.1–4.7); f_e, the force the
    device exerts against the drift, acts on the structure through −H.

    Examples
    --------
    >>> from shakerdesign.model.building import shear_building
    >>> m = shear_building([2.0, 1.0], [3e3, 3e3])
    >>> p = drift_partition(m.with_damping(1e-3 * m.K), 1)
    >>> p.reference, p.numerical.h.tolist()
    ('displacement', [-1.0, 0.0])
    """
    C = _damping(model)
    j = model.index(floor)
    h = np.zeros(model.n_dofs)  # −H: the device resists the drift x_j − x_(j−1)
    h[j] = -1.0
    if j > 0:
        h[j - 1] = 1.0
    numerical = NumericalSubstructure(model.M.copy(), C.copy(), model.K.copy(), h,
                                      tuple(model.dofs))
    return Partition("drift", model, numerical, int(floor), "displacement")
