"""The building model: mass, damping and stiffness matrices with floor labels, validated.

Everything inside is SI (kg, N/m, N*s/m). Readers take explicit units and convert at the edge.
DOF ``i`` is the lateral displacement of floor ``dofs[i]`` (1 = lowest floor).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from .errors import InputError
from .units import to_si

SYMMETRY_RTOL = 1e-8


def _split_spec(spec: str) -> tuple[Path, str | None]:
    """``FILE:VARIABLE`` / ``FILE:/dataset`` → (path, name); a plain path → (path, None)."""
    text = str(spec)
    for suffix in (".mat", ".h5", ".hdf5", ".npz"):
        idx = text.lower().find(suffix + ":")
        if idx >= 0:
            cut = idx + len(suffix)
            return Path(text[:cut]), text[cut + 1 :] or None
    return Path(text), None


def read_matrix(spec: str, *, quantity: str = "stiffness", unit: str | None = None) -> np.ndarray:
    """Read a matrix from a file and convert it to SI.

    Parameters
    ----------
    spec : str
        ``FILE.txt``/``.csv`` (whitespace or comma separated), ``FILE.npy``, ``FILE.npz[:NAME]``,
        ``FILE.mat:VARIABLE`` (MATLAB v4–v7.2 via scipy.io), ``FILE.h5:/dataset`` (HDF5).
    quantity : {"mass", "stiffness", "damping"}
        What the matrix is, for the unit table.
    unit : str, optional
        Unit of the values in the file (e.g. ``"t"``, ``"kN/m"``); SI when omitted.
    """
    path, name = _split_spec(spec)
    factor = to_si(quantity, unit, where=f"{path} ({quantity} unit)") if unit else 1.0
    if not path.exists():
        raise InputError(f"{path}: {quantity} matrix file not found")
    suffix = path.suffix.lower()
    try:
        if suffix == ".mat":
            values = _read_mat(path, name, quantity)
        elif suffix in (".h5", ".hdf5"):
            values = _read_h5(path, name, quantity)
        elif suffix == ".npy":
            values = np.load(path, allow_pickle=False)
        elif suffix == ".npz":
            values = _read_npz(path, name, quantity)
        else:
            values = _read_text(path)
    except InputError:
        raise
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the {quantity} matrix ({exc})") from None
    values = np.asarray(values, dtype=float)
    if values.ndim == 1 and values.size == 1:
        values = values.reshape(1, 1)
    if values.ndim != 2:
        raise InputError(f"{path}: {quantity} matrix has {values.ndim} dimensions; expected 2")
    return values * factor


def _read_text(path: Path) -> np.ndarray:
    text = path.read_text()
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.split("#", 1)[0].replace(",", " ").split()
        if not stripped:
            continue
        try:
            rows.append([float(tok) for tok in stripped])
        except ValueError:
            bad = next(t for t in stripped if not _is_float(t))
            raise InputError(f"{path}: line {lineno}: {bad!r} is not a number") from None
        if len(rows[-1]) != len(rows[0]):
            raise InputError(
                f"{path}: line {lineno} has {len(rows[-1])} values; expected {len(rows[0])} "
                "like the first row"
            )
    if not rows:
        raise InputError(f"{path}: no numbers found")
    return np.array(rows)


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _read_mat(path: Path, name: str | None, quantity: str) -> np.ndarray:
    import scipy.io

    try:
        contents = scipy.io.loadmat(path)
    except (NotImplementedError, ValueError, TypeError) as exc:
        raise InputError(f"{path}: not a MATLAB file scipy can read ({exc})") from None
    names = [k for k in contents if not k.startswith("__")]
    if name is None:
        raise InputError(f"{path}: name the {quantity} variable as FILE.mat:VARIABLE (found: "
                         f"{', '.join(names)})")
    if name not in contents:
        raise InputError(f"{path}: no variable {name!r}; found {', '.join(names) or 'none'}")
    return contents[name]


def _read_h5(path: Path, name: str | None, quantity: str) -> np.ndarray:
    import h5py

    with h5py.File(path, "r") as handle:
        if name is None:
            raise InputError(f"{path}: name the {quantity} dataset as FILE.h5:/dataset")
        if name not in handle or not isinstance(handle[name], h5py.Dataset):
            raise InputError(f"{path}: no dataset {name!r}")
        return handle[name][()]


def _read_npz(path: Path, name: str | None, quantity: str) -> np.ndarray:
    with np.load(path, allow_pickle=False) as contents:
        keys = list(contents.keys())
        if name is None:
            if len(keys) != 1:
                raise InputError(f"{path}: name the {quantity} array as FILE.npz:NAME "
                                 f"(found: {', '.join(keys)})")
            name = keys[0]
        if name not in keys:
            raise InputError(f"{path}: no array {name!r}; found {', '.join(keys)}")
        return contents[name]


def check_matrix(a: np.ndarray, label: str, *, size: int | None = None,
                 rtol: float = SYMMETRY_RTOL) -> np.ndarray:
    """Check one structural matrix: square, finite, of the given size, symmetric within rtol."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise InputError(f"{label}: shape {a.shape} is not square")
    if size is not None and a.shape[0] != size:
        raise InputError(f"{label}: shape {a.shape} does not match the mass matrix ({size}x{size})")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        i, j = bad[0]
        raise InputError(f"{label}: entry [{i},{j}] is {a[i, j]}; expected a finite number")
    scale = np.max(np.abs(a)) or 1.0
    asym = np.abs(a - a.T)
    i, j = np.unravel_index(np.argmax(asym), asym.shape)
    if asym[i, j] > rtol * scale:
        raise InputError(
            f"{label}: not symmetric: entry [{i},{j}] = {a[i, j]:.6g} but "
            f"[{j},{i}] = {a[j, i]:.6g} "
            f"(difference {asym[i, j] / scale:.2e} of the largest entry; tolerance {rtol:.0e})"
        )
    return 0.5 * (a + a.T)


@dataclass
class BuildingModel:
    """Mass, damping and stiffness of a building, SI units, DOF i = floor ``dofs[i]``.

    Validation happens on construction: square and matching shapes, finite, symmetric (relative
    tolerance :data:`SYMMETRY_RTOL`), M positive definite, K positive semi-definite.
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray | None = None
    dofs: list[int] = field(default_factory=list)
    name: str = ""
    source: dict = field(default_factory=dict)

    def __post_init__(self):
        self.M = check_matrix(self.M, "mass matrix M")
        n = self.M.shape[0]
        self.K = check_matrix(self.K, "stiffness matrix K", size=n)
        if self.C is not None:
            self.C = check_matrix(self.C, "damping matrix C", size=n)
        if not self.dofs:
            self.dofs = list(range(1, n + 1))
        self.dofs = [int(d) for d in self.dofs]
        if len(self.dofs) != n:
            raise InputError(f"model: {len(self.dofs)} DOF labels for {n} DOFs")
        if len(set(self.dofs)) != n:
            raise InputError("model: DOF labels (floor numbers) must be unique")
        mass_eigs = np.linalg.eigvalsh(self.M)
        if mass_eigs[0] <= 0:
            raise InputError(f"mass matrix M: not positive definite (smallest eigenvalue "
                             f"{mass_eigs[0]:.4g} kg)")
        stiff_eigs = np.linalg.eigvalsh(self.K)
        if stiff_eigs[0] < -1e-9 * abs(stiff_eigs[-1]):
            raise InputError(f"stiffness matrix K: not positive semi-definite (smallest "
                             f"eigenvalue {stiff_eigs[0]:.4g} N/m)")

    @property
    def n_dofs(self) -> int:
        return self.M.shape[0]

    def index(self, floor: int) -> int:
        """Row index of a floor label; InputError naming the floors available."""
        try:
            return self.dofs.index(int(floor))
        except ValueError:
            raise InputError(
                f"floor {floor} is not a DOF of the model (floors {self.dofs[0]}..{self.dofs[-1]})"
            ) from None

    def with_damping(self, C: np.ndarray) -> BuildingModel:
        return BuildingModel(self.M, self.K, C, list(self.dofs), self.name, dict(self.source))

    def to_dict(self) -> dict:
        return {"name": self.name, "n_dofs": self.n_dofs, "dofs": self.dofs,
                "has_damping": self.C is not None, "source": self.source}


def shear_building(masses, stiffnesses, *, dofs=None) -> BuildingModel:
    """A shear building from floor masses (kg) and storey stiffnesses (N/m), floor 1 first.

    Storey i connects floor i-1 (the ground for i = 1) to floor i.
    """
    m = np.asarray(masses, dtype=float)
    k = np.asarray(stiffnesses, dtype=float)
    if m.shape != k.shape or m.ndim != 1:
        raise InputError("shear_building: masses and stiffnesses must be 1-D of equal length")
    n = m.size
    K = np.zeros((n, n))
    for i in range(n):
        K[i, i] += k[i]
        if i > 0:
            K[i - 1, i - 1] += k[i]
            K[i - 1, i] -= k[i]
            K[i, i - 1] -= k[i]
    return BuildingModel(np.diag(m), K, None, list(dofs or range(1, n + 1)))


@dataclass
class ModalResult:
    """Undamped modes of (M, K), mass-normalised (Φᵀ M Φ = I), ascending frequency.

    ``damping_ratio`` is ζ_i = φ_iᵀ C φ_i / (2 ω_i) when the model has C (the modal damping of
    the diagonal of ΦᵀCΦ; exact when C is classical).
    """

    omega: np.ndarray
    mode_shapes: np.ndarray
    damping_ratio: np.ndarray | None = None

    @property
    def natural_freq_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def to_dict(self) -> dict:
        out = {"natural_freq_hz": self.natural_freq_hz.tolist()}
        if self.damping_ratio is not None:
            out["damping_ratio"] = self.damping_ratio.tolist()
        return out


def modal_analysis(model: BuildingModel) -> ModalResult:
    """Solve K φ = ω² M φ (symmetric-definite, scipy.linalg.eigh)."""
    lam, phi = sla.eigh(model.K, model.M)
    lam = np.clip(lam, 0.0, None)
    omega = np.sqrt(lam)
    zeta = None
    if model.C is not None:
        modal_c = np.einsum("ij,ik,kj->j", phi, model.C, phi)
        with np.errstate(divide="ignore", invalid="ignore"):
            zeta = np.where(omega > 0, modal_c / (2 * omega), np.nan)
    return ModalResult(omega, phi, zeta)


def rayleigh_damping(model: BuildingModel, zeta: float | tuple[float, float],
                     modes: tuple[int, int] = (1, 2)) -> np.ndarray:
    """C = a0 M + a1 K with damping ratio(s) ``zeta`` at the two given modes (1-based)."""
    z1, z2 = (zeta, zeta) if np.isscalar(zeta) else zeta
    omega = modal_analysis(model).omega
    w1, w2 = omega[modes[0] - 1], omega[modes[1] - 1]
    a1 = 2 * (z2 * w2 - z1 * w1) / (w2**2 - w1**2)
    a0 = 2 * z1 * w1 - a1 * w1**2
    return a0 * model.M + a1 * model.K


def modal_damping(model: BuildingModel, zeta) -> np.ndarray:
    """Classical damping with ratio ``zeta`` (scalar or one per mode): C = M Φ diag(2ζω) Φᵀ M."""
    modes = modal_analysis(model)
    z = np.broadcast_to(np.asarray(zeta, dtype=float), modes.omega.shape)
    MPhi = model.M @ modes.mode_shapes
    return MPhi @ np.diag(2 * z * modes.omega) @ MPhi.T


def read_model(mass: str, stiffness: str, damping: str | None = None, *,
               mass_unit: str = "kg", stiffness_unit: str = "N/m",
               damping_unit: str | None = None, name: str = "") -> BuildingModel:
    """Read M, K (and C) from files; damping unit default: the stiffness unit's force unit."""
    M = read_matrix(mass, quantity="mass", unit=mass_unit)
    K = read_matrix(stiffness, quantity="stiffness", unit=stiffness_unit)
    C = None
    if damping:
        if damping_unit is None:
            damping_unit = stiffness_unit.replace("/m", "*s/m")
        C = read_matrix(damping, quantity="damping", unit=damping_unit)
    source = {"mass": str(mass), "stiffness": str(stiffness), "damping": damping,
              "mass_unit": mass_unit, "stiffness_unit": stiffness_unit}
    try:
        return BuildingModel(M, K, C, name=name, source=source)
    except InputError as exc:
        # Say which file the offending matrix came from.
        text = str(exc)
        files = {"mass matrix": mass, "stiffness matrix": stiffness, "damping matrix": damping}
        for label, path in files.items():
            if text.startswith(label):
                raise InputError(f"{_split_spec(path)[0]}: {text}") from None
        raise
