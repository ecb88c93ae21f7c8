"""Parametric model update: per-storey stiffness factors (and optionally floor masses) fitted
to measured frequencies and shapes by bounded, sensitivity-based least squares.

The parametrisation when no element data exist (a condensed FE model such as the tower's
5x5 matrices): in storey-drift coordinates d = T x (d_j = x_j - x_{j-1}, floor 1 first, the
ground fixed) the model's own stiffness is K_d = T^-T K T^-1; for a shear building K_d is
diagonal with the storey stiffnesses, for a condensed model it also carries the couplings
between storeys. A storey factor theta_j scales storey j's drift stiffness:

    K(theta) = T^T S K_d S T,   S = diag(sqrt(theta_j))                        (1)

so the drift stiffness of storey j becomes theta_j K_d,jj and the coupling of storeys i and j
sqrt(theta_i theta_j) K_d,ij: no coupling changes sign, K stays symmetric and positive
definite (a congruence), and theta = 1 is the initial model. Floor masses scale the same way,
M(alpha) = A M A with A = diag(sqrt(alpha_j)) (a diagonal M: floor j's mass times alpha_j).

The fit (the method of commercial FE-updating tools): minimise over p = log(theta, alpha)

    sum_k ((f_k(p) - f_k,meas) / f_k,meas)^2 + w_mac sum_k (1 - MAC_k(p))^2 + w_reg |p|^2

over the used modes, each paired with a model mode by MAC (by frequency for a mode whose
shape the identification calls doubtful: its frequency enters, its MAC does not), by a trust-region
Gauss-Newton iteration (:func:`scipy.optimize.least_squares`) whose Jacobian is the
sensitivity matrix by forward differences, within search bounds twice the acceptance bounds.
A fitted factor beyond the acceptance bounds (storey stiffness x2, mass +-20 % by default) is
refused with the numbers and the way forward.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import least_squares, linear_sum_assignment

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.changes import MatrixChanges, matrix_changes
from shakerdesign.fe_update.shapes import mac
from shakerdesign.model.building import BuildingModel

__all__ = ["ParametricOptions", "ParametricUpdate", "parametric_update", "drift_transform",
           "storey_stiffness"]


@dataclass(frozen=True)
class ParametricOptions:
    """What a parametric update fits and what it accepts.

    Attributes
    ----------
    masses : bool
        Also fit one mass factor per floor.
    damping : bool
        Give the updated model modal damping: the measured ratio of every used mode, the
        mean of those for the others.
    stiffness_bound : float
        Accepted storey stiffness factor range [1 / b, b] (default 2).
    mass_bound : float
        Accepted relative floor-mass change (default 0.2: +-20 %).
    mac_weight : float
        Weight of the (1 - MAC) residuals against the relative frequency residuals.
    regularisation : float
        Weight of |log factor|^2 (keeps an under-determined fit at the initial model).

    Examples
    --------
    >>> from shakerdesign.fe_update.parametric import ParametricOptions
    >>> ParametricOptions().stiffness_bound, ParametricOptions().mass_bound
    (2.0, 0.2)
    """

    masses: bool = False
    damping: bool = False
    stiffness_bound: float = 2.0
    mass_bound: float = 0.2
    mac_weight: float = 0.01
    regularisation: float = 1e-6


def drift_transform(n: int) -> np.ndarray:
    """T of Eq. (1): storey drifts d = T x of floor displacements x (floor 1 first).

    Examples
    --------
    >>> from shakerdesign.fe_update.parametric import drift_transform
    >>> drift_transform(3)
    array([[ 1.,  0.,  0.],
           [-1.,  1.,  0.],
           [ 0., -1.,  1.]])
    """
    return np.eye(n) - np.eye(n, k=-1)


def storey_stiffness(K) -> np.ndarray:
    """Storey drift stiffnesses diag(T^-T K T^-1), N/m (a shear building's storey springs).

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.fe_update.parametric import storey_stiffness
    >>> storey_stiffness(np.array([[3.0, -1.0], [-1.0, 1.0]]))
    array([2., 1.])
    """
    K = np.asarray(K, dtype=float)
    t_inv = np.linalg.inv(drift_transform(K.shape[0]))
    return np.diag(t_inv.T @ K @ t_inv).copy()


def _stiffness(Kd: np.ndarray, T: np.ndarray, theta: np.ndarray) -> np.ndarray:
    s = np.sqrt(theta)
    K = T.T @ (s[:, None] * Kd * s[None, :]) @ T
    return 0.5 * (K + K.T)


def _mass(M: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    a = np.sqrt(alpha)
    return a[:, None] * M * a[None, :]


def _modes(K, M):
    lam, phi = sla.eigh(K, M)
    return np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi), phi


def _pair(phi_meas: np.ndarray, phi_model: np.ndarray, freq: tuple | None = None,
          shape_ok: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Model mode of each measured one (each model mode once) and the MACs.

    A measured mode with a trusted shape is paired by MAC; one whose shape is doubtful
    (``shape_ok`` False) by frequency, ``freq = (f_meas, f_model)``.
    """
    m = mac(phi_meas, phi_model)
    cost = 1.0 - m
    if freq is not None and shape_ok is not None and not np.all(shape_ok):
        f_meas, f_model = freq
        by_freq = np.abs(np.log(f_model[None, :] / f_meas[:, None]))
        cost = np.where(np.asarray(shape_ok)[:, None], cost, by_freq)
    rows, cols = linear_sum_assignment(cost)
    order = np.empty(phi_meas.shape[1], dtype=int)
    order[rows] = cols
    return order, m[np.arange(order.size), order]


@dataclass
class ParametricUpdate:
    """A parametric update: the factors, the model, and every mode's measured-vs-model figures.

    ``modes`` has one row per mode of the modes file: ``mode`` (1-based), ``used``,
    ``freq_measured_hz``, ``freq_initial_hz``, ``freq_updated_hz``, ``mac_initial``,
    ``mac_updated`` (measured vs the paired model mode), ``freq_error_updated`` (relative).
    """

    model: BuildingModel
    storey_factor: np.ndarray
    mass_factor: np.ndarray
    storey_stiffness_initial: np.ndarray
    storey_stiffness_updated: np.ndarray
    modes_used: list[int]
    modes: list[dict]
    stiffness_changes: MatrixChanges
    options: ParametricOptions
    damping_ratio: np.ndarray | None = None
    iterations: int = 0
    notes: list[str] = field(default_factory=list)

    method = "parametric"

    @property
    def natural_freq_hz(self) -> np.ndarray:
        """The updated model's natural frequencies, Hz."""
        return _modes(self.model.K, self.model.M)[0]

    def storey_table(self) -> str:
        """Storey by storey: drift stiffness before and after (MN/m), factor; mass factors."""
        lines = ["storey  k initial MN/m  k updated MN/m  factor  mass factor"]
        for j, (k0, k1, t, a) in enumerate(zip(self.storey_stiffness_initial,
                                               self.storey_stiffness_updated,
                                               self.storey_factor, self.mass_factor,
                                               strict=True)):
            lines.append(f"{self.model.dofs[j]!s:>6}  {k0 / 1e6:14.4f}  {k1 / 1e6:14.4f}  "
                         f"{t:6.3f}  {a:11.3f}")
        return "\n".join(lines)

    def modes_table(self) -> str:
        """Every mode: used or not, measured / initial / updated frequency, MAC before/after."""
        lines = ["mode  used  shape  measured Hz  initial Hz  updated Hz  error %  MAC initial  "
                 "MAC updated"]
        for r in self.modes:
            lines.append(f"{r['mode']:>4}  {'yes' if r['used'] else 'no':>4}  "
                         f"{'ok' if r.get('shape_trusted', True) else 'doubt':>5}  "
                         f"{r['freq_measured_hz']:11.4f}  {r['freq_initial_hz']:10.4f}  "
                         f"{r['freq_updated_hz']:10.4f}  {100 * r['freq_error_updated']:7.2f}  "
                         f"{r['mac_initial']:11.3f}  {r['mac_updated']:11.3f}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {
            "method": "parametric",
            "parametrisation": "K = T^T S K_d S T, S = diag(sqrt(storey factor)), K_d the "
                               "initial stiffness in storey-drift coordinates",
            "dofs": list(self.model.dofs),
            "storey_factor": self.storey_factor.tolist(),
            "mass_factor": self.mass_factor.tolist(),
            "storey_stiffness_initial_n_m": self.storey_stiffness_initial.tolist(),
            "storey_stiffness_updated_n_m": self.storey_stiffness_updated.tolist(),
            "modes_used": list(self.modes_used),
            "modes": [dict(r) for r in self.modes],
            "stiffness_changes": self.stiffness_changes.to_dict(),
            "bounds": {"stiffness_factor": [1 / self.options.stiffness_bound,
                                            self.options.stiffness_bound],
                       "mass_change_rel": self.options.mass_bound},
            "damping_ratio": None if self.damping_ratio is None else self.damping_ratio.tolist(),
            "iterations": self.iterations,
            "notes": list(self.notes),
            "natural_freq_hz_updated": _modes(self.model.K, self.model.M)[0].tolist(),
        }


def parametric_update(initial: BuildingModel, modes: dict,
                      options: ParametricOptions | None = None, *,
                      where: str = "modes file") -> ParametricUpdate:
    """Fit storey stiffness factors (Eq. (1) of the module docstring) to measured modes.

    Parameters
    ----------
    initial : BuildingModel
        The initial model (floor 1 first).
    modes : dict
        As :func:`.modes_file.read_modes_file` returns it; ``freq_hz``/``shapes`` are the
        used modes, ``*_all`` every mode of the file (the unused ones are predicted).
    options : ParametricOptions, optional
        Masses, damping, bounds and weights.
    where : str
        Name of the modes file in messages.

    Returns
    -------
    ParametricUpdate

    Examples
    --------
    A two-storey shear building whose first storey is 30 % stiffer than modelled:

    >>> import numpy as np, scipy.linalg as sla
    >>> from shakerdesign.fe_update.parametric import parametric_update
    >>> from shakerdesign.model.building import BuildingModel
    >>> M = np.diag([1000.0, 1000.0])
    >>> K = lambda k1, k2: np.array([[k1 + k2, -k2], [-k2, k2]])
    >>> w2, phi = sla.eigh(K(1.3e6, 1e6), M)
    >>> f = np.sqrt(w2) / (2 * np.pi)
    >>> modes = {"freq_hz": f, "shapes": phi, "dofs": [1, 2], "modes_used": [1, 2],
    ...          "freq_hz_all": f, "shapes_all": phi}
    >>> upd = parametric_update(BuildingModel(M, K(1e6, 1e6), None, [1, 2]), modes)
    >>> upd.storey_factor.round(3)
    array([1.3, 1. ])
    """
    o = options or ParametricOptions()
    if o.stiffness_bound <= 1 or not 0 < o.mass_bound < 1:
        raise InputError(f"`stiffness_bound` {o.stiffness_bound} must exceed 1 and `mass_bound` "
                         f"{o.mass_bound} lie in (0, 1)")
    n = initial.n_dofs
    order = _dof_order(modes, initial, where)
    f_meas = np.asarray(modes["freq_hz"], dtype=float)
    phi_meas = np.asarray(modes["shapes"], dtype=float)[order]
    T = drift_transform(n)
    t_inv = np.linalg.inv(T)
    Kd = t_inv.T @ initial.K @ t_inv
    M0 = np.asarray(initial.M, dtype=float)
    n_par = n * (2 if o.masses else 1)

    def split(p):
        theta = np.exp(p[:n])
        alpha = np.exp(p[n:]) if o.masses else np.ones(n)
        return theta, alpha

    shape_ok = _shape_ok(modes, f_meas.size)

    def residuals(p):
        theta, alpha = split(p)
        f, phi = _modes(_stiffness(Kd, T, theta), _mass(M0, alpha))
        idx, macs = _pair(phi_meas, phi, (f_meas, np.maximum(f, 1e-12)), shape_ok)
        return np.concatenate([(f[idx] - f_meas) / f_meas,
                               np.sqrt(o.mac_weight) * (1 - macs) * shape_ok,
                               np.sqrt(o.regularisation) * p])

    search_k = np.log(o.stiffness_bound ** 2)
    search_m = np.log(1 + 2 * o.mass_bound)
    lo = np.r_[np.full(n, -search_k), np.full(n_par - n, np.log(1 - min(2 * o.mass_bound, 0.9)))]
    hi = np.r_[np.full(n, search_k), np.full(n_par - n, search_m)]
    sol = least_squares(residuals, np.zeros(n_par), bounds=(lo, hi), method="trf",
                        x_scale=1.0, xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=500)
    theta, alpha = split(sol.x)
    _check_bounds(theta, alpha, o, initial, where)
    K1 = _stiffness(Kd, T, theta)
    M1 = _mass(M0, alpha)
    f0, phi0 = _modes(initial.K, M0)
    f1, phi1 = _modes(K1, M1)
    zeta = _damping(modes, phi_meas, phi1, o)
    C1 = None
    if zeta is not None:
        phin = phi1  # eigh: mass-normalised columns
        w = 2 * np.pi * f1
        C1 = M1 @ phin @ np.diag(2 * zeta * w) @ phin.T @ M1
        C1 = 0.5 * (C1 + C1.T)
    model = BuildingModel(M1, K1, C1, list(initial.dofs),
                          name=f"{initial.name} updated (parametric)",
                          source={"initial": initial.source, "modes": where})
    rows = _mode_rows(modes, order, (f0, phi0), (f1, phi1))
    notes = []
    unused_bad = [r for r in rows if not r["used"] and (abs(r["freq_error_updated"]) > 0.05
                                                        or r["mac_updated"] < 0.8)]
    for r in unused_bad:
        notes.append(f"unused mode {r['mode']} ({r['freq_measured_hz']:.4f} Hz): the updated "
                     f"model predicts {r['freq_updated_hz']:.4f} Hz "
                     f"({100 * r['freq_error_updated']:+.1f} %), MAC {r['mac_updated']:.2f}")
    return ParametricUpdate(
        model=model, storey_factor=theta, mass_factor=alpha,
        storey_stiffness_initial=np.diag(Kd).copy(),
        storey_stiffness_updated=storey_stiffness(K1),
        modes_used=list(modes.get("modes_used", range(1, f_meas.size + 1))), modes=rows,
        stiffness_changes=matrix_changes(initial.K, K1, initial.dofs), options=o,
        damping_ratio=zeta, iterations=int(sol.nfev), notes=notes)


def _shape_ok(modes: dict, m: int) -> np.ndarray:
    """Per used mode: is its shape trusted (enters the MAC residuals and the pairing)?"""
    doubtful = modes.get("shape_doubtful_all")
    if doubtful is None:
        return np.ones(m, dtype=bool)
    used = modes.get("modes_used", range(1, m + 1))
    return np.array([not doubtful[k - 1] for k in used], dtype=bool)


def _dof_order(modes: dict, model: BuildingModel, where: str) -> list[int]:
    try:
        labels = [int(d) for d in modes["dofs"]]
    except (TypeError, ValueError):
        raise InputError(f"{where}: 'dofs' {modes['dofs']} must be floor numbers") from None
    if sorted(labels) != sorted(int(d) for d in model.dofs) or len(set(labels)) != len(labels):
        raise InputError(f"{where}: the shapes are given at floors {labels}; the parametric "
                         f"update needs every floor of the model ({list(model.dofs)}) once")
    return [labels.index(int(d)) for d in model.dofs]


def _check_bounds(theta, alpha, o: ParametricOptions, model: BuildingModel, where: str) -> None:
    k = int(np.argmax(np.abs(np.log(theta))))
    if not 1 / o.stiffness_bound <= theta[k] <= o.stiffness_bound:
        raise InputError(
            f"{where}: the fit needs storey {model.dofs[k]}'s stiffness x{theta[k]:.3g}, beyond "
            f"the accepted 1/{o.stiffness_bound:g}..{o.stiffness_bound:g} (`stiffness_bound`): "
            "check the units and the floor order of the model and the modes, drop a doubtful "
            "mode (`use_modes`), or fit the masses too (`masses`)")
    j = int(np.argmax(np.abs(alpha - 1)))
    if abs(alpha[j] - 1) > o.mass_bound:
        raise InputError(
            f"{where}: the fit needs floor {model.dofs[j]}'s mass {100 * (alpha[j] - 1):+.0f} %, "
            f"beyond +-{100 * o.mass_bound:g} % (`mass_bound`): check the mass file's unit and "
            "the added masses of the test (exciter, sensors), or update the stiffness only")


def _damping(modes: dict, phi_meas, phi1, o: ParametricOptions):
    zeta_meas = modes.get("damping_ratio")
    if not o.damping or zeta_meas is None:
        return None
    zeta_meas = np.asarray(zeta_meas, dtype=float)
    idx, _ = _pair(phi_meas, phi1)
    zeta = np.full(phi1.shape[1], float(np.mean(zeta_meas)))
    zeta[idx] = zeta_meas
    return zeta


def _mode_rows(modes: dict, order: Sequence[int], before, after) -> list[dict]:
    f_all = np.asarray(modes.get("freq_hz_all", modes["freq_hz"]), dtype=float)
    shapes = np.asarray(modes.get("shapes_all", modes["shapes"]), dtype=float)[list(order)]
    used = set(modes.get("modes_used", range(1, f_all.size + 1)))
    doubtful = modes.get("shape_doubtful_all")
    ok = np.ones(f_all.size, dtype=bool) if doubtful is None else ~np.asarray(doubtful, bool)
    rows = []
    pairs = []
    for f_model, phi_model in (before, after):
        if f_all.size <= f_model.size:
            # The same pairing as the fit: by MAC, by frequency for a doubtful shape.
            idx, _ = _pair(shapes, phi_model, (f_all, np.maximum(f_model, 1e-12)), ok)
        else:
            idx = np.array([int(np.argmin(np.abs(f_model - f))) for f in f_all])
        pairs.append(idx)
    (f0, phi0), (f1, phi1) = before, after
    for k in range(f_all.size):
        j0, j1 = int(pairs[0][k]), int(pairs[1][k])
        rows.append({"mode": k + 1, "used": (k + 1) in used, "shape_trusted": bool(ok[k]),
                     "freq_measured_hz": float(f_all[k]),
                     "freq_initial_hz": float(f0[j0]), "freq_updated_hz": float(f1[j1]),
                     "model_mode_initial": j0 + 1, "model_mode_updated": j1 + 1,
                     "mac_initial": float(mac(shapes[:, k], phi0[:, j0])[0, 0]),
                     "mac_updated": float(mac(shapes[:, k], phi1[:, j1])[0, 0]),
                     "freq_error_initial": float(f0[j0] / f_all[k] - 1),
                     "freq_error_updated": float(f1[j1] / f_all[k] - 1)})
    return rows
