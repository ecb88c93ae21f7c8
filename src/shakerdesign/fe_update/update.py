"""A checked model update: measured modes in, an updated model out only when it is sane.

:func:`checked_update` wraps :func:`.baruch.update_model` with what a user must not have to
check by eye (each failure is an :class:`InputError` with its numbers and the way forward):

- the initial and the updated model pass the model checks of :class:`shakerdesign.model.building.
  BuildingModel` (square, finite, symmetric, M positive definite, K positive semi-definite);
- the measured set: no duplicate modes (two frequencies within 1 %, or two shapes with
  MAC > 0.9), no more modes than DOFs, every DOF label a floor of the model and each once;
- units: when the initial model's frequencies are more than 3x off the measured ones, the
  likely unit mistake is named (K in kN/m read as N/m puts them 31.6x too low);
- acceptance: every measured mode reproduced by the updated model (MAC >= 0.8 between the
  measured shape and the updated mode at that frequency), and, for Berman-Nagy, no floor's mass
  moved by more than 50 %.

The default mode set (:func:`default_modes`) is chosen from the data: the modes the
identification did not flag, with good coherence and nearly real shapes.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from shakerdesign.core.errors import InputError
from shakerdesign.export.atomic import write_atomic, write_text_atomic
from shakerdesign.fe_update.baruch import UpdateResult, match_by_frequency, update_model
from shakerdesign.fe_update.changes import MatrixChanges, matrix_changes
from shakerdesign.fe_update.shapes import mac
from shakerdesign.model.building import BuildingModel

__all__ = ["CheckedUpdate", "default_modes", "checked_update", "save_update", "unit_hint",
           "select_modes_subset", "unused_predictions", "counted_modes", "UPDATE_OUTPUTS"]

UPDATE_OUTPUTS = ("updated_model.npz", "updated_M.txt", "updated_K.txt", "update.json",
                  "mode_shapes.png")
MAC_ACCEPT = 0.8
MASS_CHANGE_MAX = 0.5
#: Largest accepted change of a diagonal stiffness term (factor either way).
STIFFNESS_DIAGONAL_MAX = 2.0
UNIT_RATIO_MAX = 3.0


def default_modes(modes: dict, *, min_coherence: float = 0.3,
                  max_complexity: float = 0.3) -> list[int]:
    """1-based modes worth updating on: unflagged, coherent, nearly real shapes.

    Uses the ``mode_flags``, ``mode_coherence`` and ``mode_complexity`` of an ``identify``
    modes file when present; a hand-written file without them uses all its modes.

    Examples
    --------
    >>> from shakerdesign.fe_update.update import default_modes
    >>> modes = {"path": "modes.json", "freq_hz_all": [0.53, 2.94, 3.68],
    ...          "flags": [[], ["peaks only: no stable LSCF pole"], []]}
    >>> default_modes(modes)
    [1, 3]
    """
    n = len(modes["freq_hz_all"])
    flags = modes.get("flags") or [[] for _ in range(n)]
    coh = modes.get("coherence")
    cplx = modes.get("complexity")
    out = []
    for k in range(n):
        if flags[k]:
            continue
        if coh is not None and np.isfinite(coh[k]) and coh[k] < min_coherence:
            continue
        if cplx is not None and np.isfinite(cplx[k]) and cplx[k] > max_complexity:
            continue
        out.append(k + 1)
    if not out:
        raise InputError(f"{modes['path']}: no mode passes the default selection (unflagged, "
                         f"coherence >= {min_coherence}, complexity <= {max_complexity}); "
                         "choose modes with `use_modes`")
    return out


def unit_hint(ratio: float) -> str:
    """The unit mistake that scales the frequencies by ``ratio`` = f_initial / f_measured.

    f scales with sqrt(K / M): K read 1000x too small (kN/m as N/m) or M read 1000x too large
    (kg as t) puts f 31.6x too low.
    """
    k_factor = ratio**2  # K/M of the file relative to the truth
    candidates = {
        1e-3: "the stiffness is in kN/m (read as N/m): pass `stiffness_unit` kN/m, or the mass "
              "is in kg read as t",
        1e3: "the stiffness is in N/m (read as kN/m), or the mass is in t read as kg: pass "
             "`mass_unit` t",
        1e-6: "the stiffness is in MN/m (read as N/m): pass `stiffness_unit` MN/m",
        1e6: "the stiffness is in N/m read as MN/m",
    }
    best = min(candidates, key=lambda c: abs(np.log10(k_factor) - np.log10(c)))
    if abs(np.log10(k_factor) - np.log10(best)) < 0.5:
        return "likely " + candidates[best]
    return "check the units of the mass and stiffness files and the modes file"


def _check_measured(modes: dict, model: BuildingModel, where: str) -> tuple[np.ndarray, list]:
    """Shapes in the model's DOF order; refuse duplicate or misplaced modes and DOFs."""
    f = np.asarray(modes["freq_hz"], dtype=float)
    phi = np.asarray(modes["shapes"], dtype=float)
    dofs = list(modes["dofs"])
    if f.size > model.n_dofs:
        raise InputError(f"{where}: {f.size} modes for a {model.n_dofs}-DOF model; expected at "
                         "most one per DOF (choose with `use_modes`)")
    try:
        labels = [int(d) for d in dofs]
    except (TypeError, ValueError):
        raise InputError(f"{where}: 'dofs' {dofs} must be floor numbers") from None
    if len(set(labels)) != len(labels):
        raise InputError(f"{where}: 'dofs' {labels} lists a floor twice")
    missing = [d for d in labels if d not in model.dofs]
    if missing:
        raise InputError(f"{where}: 'dofs' {missing} are not floors of the model (floors "
                         f"{model.dofs[0]}..{model.dofs[-1]})")
    if sorted(labels) != sorted(model.dofs):
        absent = [d for d in model.dofs if d not in labels]
        raise InputError(f"{where}: the shapes have no value at floors {absent}; Baruch's "
                         "update needs every floor measured")
    order = [labels.index(d) for d in model.dofs]
    phi = phi[order]
    used = modes.get("modes_used", list(range(1, f.size + 1)))
    for i in range(f.size):
        for j in range(i + 1, f.size):
            if abs(f[i] - f[j]) <= 0.01 * max(f[i], f[j]):
                raise InputError(f"{where}: modes {used[i]} and {used[j]} are duplicates "
                                 f"({f[i]:.4f} and {f[j]:.4f} Hz, within 1 %); keep one "
                                 "with `use_modes`")
            m = float(mac(phi[:, i], phi[:, j])[0, 0])
            if m > 0.9:
                raise InputError(f"{where}: modes {used[i]} ({f[i]:.4f} Hz) and {used[j]} "
                                 f"({f[j]:.4f} Hz) have the same shape (MAC {m:.2f} > 0.9); "
                                 "keep one with `use_modes`")
    return phi, labels


@dataclass
class CheckedUpdate:
    """The update, its model, and the acceptance figures that were checked."""

    result: UpdateResult
    model: BuildingModel
    mac_measured: np.ndarray  # MAC(measured shape, updated mode at its frequency), per mode
    mass_change: np.ndarray  # relative change of each floor's mass (diagonal of M)
    freq_ratio_initial: np.ndarray  # f_initial / f_measured of the matched modes
    modes_used: list[int]
    changes: MatrixChanges | None = None
    unused: list[dict] = field(default_factory=list)

    @property
    def natural_freq_hz(self) -> np.ndarray:
        """The updated model's natural frequencies, Hz."""
        return self.result.natural_freq_hz_updated

    def to_dict(self) -> dict:
        doc = self.result.to_dict()
        doc.update({
            "mac_measured_vs_updated": self.mac_measured.tolist(),
            "mass_change_rel": self.mass_change.tolist(),
            "freq_ratio_initial_to_measured": self.freq_ratio_initial.tolist(),
            "modes_used": list(self.modes_used),
            "acceptance": {"mac_min": MAC_ACCEPT, "mass_change_max": MASS_CHANGE_MAX,
                           "stiffness_diagonal_factor_max": STIFFNESS_DIAGONAL_MAX},
            "unused_modes": [dict(r) for r in self.unused],
        })
        if self.changes is not None:
            doc["stiffness_changes"] = self.changes.to_dict()
            doc["non_physical"] = self.changes.flags
        return doc


def checked_update(initial: BuildingModel, modes: dict, *, method: str = "baruch",
                   where: str = "modes file") -> CheckedUpdate:
    """Update ``initial`` from the measured ``modes`` (as :func:`.modes_file.read_modes_file`
    returns them) with every check of the module docstring; InputError on any failure.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> import scipy.linalg as sla
    >>> from shakerdesign.fe_update.modes_file import read_modes_file
    >>> from shakerdesign.fe_update.update import checked_update
    >>> from shakerdesign.model.building import BuildingModel
    >>> M = np.diag([1000.0, 1000.0])
    >>> K = np.array([[2.0, -1.0], [-1.0, 1.0]]) * 1e6
    >>> w2, phi = sla.eigh(1.1 * K, M)  # "measured": a building 10 % stiffer
    >>> path = Path(tempfile.mkdtemp()) / "modes.json"
    >>> _ = path.write_text(json.dumps({"natural_freq_hz": (np.sqrt(w2) / (2 * np.pi)).tolist(),
    ...                                 "mode_shapes": phi.T.tolist(), "dofs": [1, 2]}))
    >>> upd = checked_update(BuildingModel(M, K, None, [1, 2]), read_modes_file(path))
    >>> np.allclose(upd.model.K, 1.1 * K), upd.mac_measured.round(6).tolist()
    (True, [1.0, 1.0])
    """
    phi, _ = _check_measured(modes, initial, where)
    f_meas = np.asarray(modes["freq_hz"], dtype=float)
    lam0, phi0 = sla.eigh(initial.K, initial.M)
    f0 = np.sqrt(np.clip(lam0, 0, None)) / (2 * np.pi)
    # Initial mode of each measured one by shape (MAC), which units do not change: matching
    # by frequency would pair the wrong modes exactly when the units are wrong.
    macs = mac(phi, phi0)
    idx0 = [-1] * f_meas.size
    used: set[int] = set()
    for k in np.argsort(-macs.max(axis=1)):  # the most certain pairs first
        j = max((j for j in range(f0.size) if j not in used), key=lambda j: macs[k, j])
        idx0[int(k)] = j
        used.add(j)
    ratio = f0[idx0] / f_meas
    worst = int(np.argmax(np.abs(np.log(ratio))))
    if not 1 / UNIT_RATIO_MAX <= ratio[worst] <= UNIT_RATIO_MAX:
        raise InputError(
            f"{where}: the initial model's frequencies are {ratio[worst]:.3g}x the measured "
            f"(mode {modes['modes_used'][worst]}: {f0[idx0[worst]]:.4g} Hz vs "
            f"{f_meas[worst]:.4g} Hz; more than {UNIT_RATIO_MAX:g}x off): "
            f"{unit_hint(float(np.exp(np.mean(np.log(ratio)))))}")
    result = update_model(initial.K, initial.M, phi, f_meas, method=method,
                          dofs=list(initial.dofs))
    try:
        updated = BuildingModel(result.M, result.K, None, list(initial.dofs),
                                name=f"{initial.name} updated ({result.method})",
                                source={"initial": initial.source, "modes": where})
    except InputError as exc:
        raise InputError(f"{where}: the {result.method} update gives an invalid model: {exc}; "
                         "use fewer or better modes (`use_modes`)") from None
    dm = np.diag(result.M) / np.diag(initial.M) - 1.0
    if result.method == "berman-nagy" and np.max(np.abs(dm)) > MASS_CHANGE_MAX:
        k = int(np.argmax(np.abs(dm)))
        raise InputError(
            f"{where}: Berman-Nagy moves floor {initial.dofs[k]}'s mass from "
            f"{initial.M[k, k] / 1e3:.4g} t to {result.M[k, k] / 1e3:.4g} t "
            f"({100 * dm[k]:+.0f} %, more than {100 * MASS_CHANGE_MAX:g} %): the measured "
            "shapes are not mass-scaled for this model; use `method` baruch")
    f1 = result.natural_freq_hz_updated
    idx1 = match_by_frequency(f1, f_meas)
    shapes1 = result.mode_shapes_updated[:, idx1]
    mac_meas = np.array([float(mac(phi[:, k], shapes1[:, k])[0, 0])
                         for k in range(f_meas.size)])
    bad = int(np.argmin(mac_meas))
    if mac_meas[bad] < MAC_ACCEPT:
        raise InputError(
            f"{where}: the updated model does not reproduce measured mode "
            f"{modes['modes_used'][bad]} ({f_meas[bad]:.4f} Hz): MAC {mac_meas[bad]:.3f} < "
            f"{MAC_ACCEPT:g} (Eq. 3.15 had to distort the shapes: they are not "
            "mass-orthogonal); drop that mode or others with `use_modes`")
    changes = matrix_changes(initial.K, result.K, initial.dofs)
    k = int(np.argmax(np.abs(np.log(np.abs(changes.diagonal_ratio)))))
    if not 1 / STIFFNESS_DIAGONAL_MAX <= changes.diagonal_ratio[k] <= STIFFNESS_DIAGONAL_MAX:
        raise InputError(
            f"{where}: the {result.method} update moves floor {initial.dofs[k]}'s stiffness "
            f"K[{initial.dofs[k]},{initial.dofs[k]}] by x{changes.diagonal_ratio[k]:.3g} "
            f"(accepted 1/{STIFFNESS_DIAGONAL_MAX:g}..{STIFFNESS_DIAGONAL_MAX:g}): use the "
            "parametric update (`method` parametric), or fewer, better modes (`use_modes`)")
    return CheckedUpdate(result=result, model=updated, mac_measured=mac_meas,
                         mass_change=dm, freq_ratio_initial=ratio,
                         modes_used=list(modes["modes_used"]), changes=changes,
                         unused=unused_predictions(modes, result.K, result.M,
                                                   _order(modes, initial)))


def _order(modes: dict, model: BuildingModel) -> list[int]:
    labels = [int(d) for d in modes["dofs"]]
    return [labels.index(int(d)) for d in model.dofs]


def unused_predictions(modes: dict, K, M, order: Sequence[int]) -> list[dict]:
    """Measured modes of the file that the update did not use, against the updated model:
    the model mode of highest MAC (nearest in frequency when no MAC reaches 0.5 or the
    identification calls the shape doubtful), its
    frequency, the relative error and the MAC.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.fe_update.update import unused_predictions
    >>> modes = {"freq_hz_all": [1.0, 2.0], "shapes_all": [[1.0, 1.0], [1.0, -1.0]],
    ...          "modes_used": [1]}
    >>> K = np.array([[2.0, -1.0], [-1.0, 2.0]]) * (2 * np.pi) ** 2
    >>> [round(r["freq_model_hz"], 4) for r in unused_predictions(modes, K, np.eye(2), [0, 1])]
    [1.7321]
    """
    f_all = np.asarray(modes["freq_hz_all"], dtype=float)
    shapes = np.asarray(modes["shapes_all"], dtype=float)[list(order)]
    used = set(modes.get("modes_used", []))
    doubtful = modes.get("shape_doubtful_all") or [False] * f_all.size
    lam, phi = sla.eigh(K, M)
    f = np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)
    rows = []
    for k in range(f_all.size):
        if k + 1 in used:
            continue
        m = mac(shapes[:, k], phi)[0]
        # A doubtful shape (the same as another mode's) is paired by frequency.
        by_mac = m.max() >= 0.5 and not doubtful[k]
        j = int(np.argmax(m)) if by_mac else int(np.argmin(np.abs(f - f_all[k])))
        rows.append({"mode": k + 1, "freq_measured_hz": float(f_all[k]),
                     "model_mode": j + 1, "freq_model_hz": float(f[j]),
                     "freq_error": float(f[j] / f_all[k] - 1), "mac": float(m[j])})
    return rows


def save_update(update, out: Path, *, modes_file: str,
                figure: bool = True) -> list[Path]:
    """Write the updated model (npz, M and K text in kg and N/m), update.json and the figure.

    ``update``: a :class:`CheckedUpdate` or a :class:`.parametric.ParametricUpdate`.
    """
    from shakerdesign.fe_update.figures import plot_update

    model = update.model
    paths = []
    arrays = {"M": model.M, "K": model.K, "dofs": np.asarray(model.dofs)}
    if model.C is not None:
        arrays["C"] = model.C

    def npz(tmp):
        with open(tmp, "wb") as fh:  # a file object: savez would append ".npz" to a name
            np.savez(fh, **arrays)

    write_atomic(out / "updated_model.npz", npz, force=True)
    write_atomic(out / "updated_M.txt", lambda tmp: np.savetxt(
        tmp, model.M, fmt="%.10e", header="updated mass matrix, kg"), force=True)
    write_atomic(out / "updated_K.txt", lambda tmp: np.savetxt(
        tmp, model.K, fmt="%.10e", header="updated stiffness matrix, N/m"), force=True)
    doc = update.to_dict()
    doc["modes_file"] = modes_file
    write_text_atomic(out / "update.json", json.dumps(doc, indent=2) + "\n", force=True)
    paths += [out / n for n in UPDATE_OUTPUTS[:4]]
    if figure and isinstance(update, CheckedUpdate):
        paths.append(plot_update(update.result, out / "mode_shapes.png"))
    return paths


def counted_modes(modes: dict) -> list[int]:
    """1-based modes the identification counted (status ``"mode"``; candidates left out).

    A hand-written file without statuses: every mode.

    Examples
    --------
    >>> from shakerdesign.fe_update.update import counted_modes
    >>> counted_modes({"freq_hz_all": [0.5, 2.9, 3.7], "status": ["mode", "candidate", "mode"]})
    [1, 3]
    """
    status = modes.get("status") or ["mode"] * len(modes["freq_hz_all"])
    return [k + 1 for k, st in enumerate(status) if st == "mode"]


def select_modes_subset(modes: dict, use: Sequence[int]) -> dict:
    """The modes dict restricted to the 1-based ``use`` list.

    Examples
    --------
    >>> from shakerdesign.fe_update.update import select_modes_subset
    >>> modes = {"path": "modes.json", "freq_hz_all": [0.5, 1.7],
    ...          "shapes_all": [[0.5, 1.0], [1.0, -0.5]]}
    >>> sub = select_modes_subset(modes, [2])
    >>> sub["freq_hz"], sub["modes_used"]
    (array([1.7]), [2])
    """
    n = len(modes["freq_hz_all"])
    order = np.asarray(use, dtype=int) - 1
    if order.size == 0 or np.any(order < 0) or np.any(order >= n):
        raise InputError(f"{modes['path']}: modes {list(use)} requested; the file has modes "
                         f"1..{n}")
    out = dict(modes)
    out["freq_hz"] = np.asarray(modes["freq_hz_all"])[order]
    out["shapes"] = np.asarray(modes["shapes_all"])[:, order]
    zeta = modes.get("damping_ratio_all")
    out["damping_ratio"] = None if zeta is None else np.asarray(zeta)[order]
    out["modes_used"] = (order + 1).tolist()
    return out
