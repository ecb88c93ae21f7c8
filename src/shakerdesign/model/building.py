"""The building model: mass, damping and stiffness matrices with floor labels, validated.

Everything inside is SI (kg, N/m, N*s/m). Readers take explicit units and convert at the edge.
DOF ``i`` is the lateral displacement of floor ``dofs[i]`` (1 = lowest floor).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from shakerdesign.core.errors import InputError
from shakerdesign.core.readers import read_array, split_spec
from shakerdesign.core.shared_work import shared
from shakerdesign.core.units import to_si

SYMMETRY_RTOL = 1e-8
#: Eigenvalues of K and C above ``-DEFINITE_RTOL * largest`` count as non-negative (round-off).
DEFINITE_RTOL = 1e-9
#: Squared natural frequencies below ``RIGID_BODY_RTOL * largest`` are rigid-body modes.
RIGID_BODY_RTOL = 1e-12

MATRIX_LABELS = {"mass": "mass matrix M", "stiffness": "stiffness matrix K",
                 "damping": "damping matrix C"}
SI_UNITS = {"mass": "kg", "stiffness": "N/m", "damping": "N*s/m"}
_DEFINITENESS = {"mass": "positive", "stiffness": "semi", "damping": "semi"}


# Kept under its old name: the job reader and the provenance code import it from here.
_split_spec = split_spec


def read_matrix(spec: str, *, quantity: str = "stiffness", unit: str | None = None) -> np.ndarray:
    """Read a matrix from a file, convert it to SI and check it.

    Parameters
    ----------
    spec : str
        ``FILE.txt``/``.csv`` (whitespace or comma separated), ``FILE.npy``, ``FILE.npz[:NAME]``,
        ``FILE.mat:VARIABLE`` (MATLAB v4–v7.2 via scipy.io), ``FILE.h5:/dataset`` (HDF5); see
        :func:`shakerdesign.core.readers.read_array`.
    quantity : {"mass", "stiffness", "damping"}
        What the matrix is, for the unit table and the checks of :func:`check_matrix` (M
        positive definite, K and C positive semi-definite), whose messages name the file.
    unit : str, optional
        Unit of the values in the file (e.g. ``"t"``, ``"kN/m"``); SI when omitted.
    """
    path, _ = split_spec(spec)
    factor = to_si(quantity, unit, where=f"{path} ({quantity} unit)") if unit else 1.0
    values = read_array(spec, what=f"{quantity} matrix")
    if values.ndim == 1 and values.size == 1:
        values = values.reshape(1, 1)
    if values.ndim != 2:
        raise InputError(f"{path}: {quantity} matrix has {values.ndim} dimensions; expected 2")
    values = values * factor
    if quantity in _DEFINITENESS:
        # Checked where it is read, so every caller (the update command too) gets the message
        # naming the file rather than a failure deep in a solver.
        values = check_matrix(values, f"{path}: {MATRIX_LABELS[quantity]}",
                              definite=_DEFINITENESS[quantity], unit=SI_UNITS[quantity])
    return values


def check_matrix(a: np.ndarray, label: str, *, size: int | None = None,
                 rtol: float = SYMMETRY_RTOL, definite: str | None = None,
                 unit: str = "") -> np.ndarray:
    """Check one structural matrix and return its symmetric part.

    Square, finite, of the given size, symmetric within ``rtol`` of its largest entry and, with
    ``definite="positive"``, positive definite (a mass matrix: every DOF carries mass) or, with
    ``definite="semi"``, positive semi-definite within :data:`DEFINITE_RTOL` (stiffness, damping:
    a negative eigenvalue is a storey that pushes or a damper that feeds energy in, an unstable
    building). Messages start with ``label`` and give the offending eigenvalue in ``unit``.

    Parameters
    ----------
    a : array_like
        The matrix.
    label : str
        Start of every message, e.g. ``"K.txt: stiffness matrix K"``.
    size : int, optional
        Required number of rows and columns (that of the mass matrix).
    rtol : float
        Symmetry tolerance, relative to the largest entry.
    definite : {"positive", "semi"}, optional
        Positive definite or positive semi-definite; not checked when omitted.
    unit : str
        Unit of the entries, for the messages (``"kg"``, ``"N/m"``).

    Returns
    -------
    ndarray
        ``(a + a.T) / 2``, float64.
    """
    if np.iscomplexobj(a) or np.iscomplexobj(np.asarray(a)):
        raise InputError(f"{label}: complex entries; expected real {unit or 'SI'} values (a "
                         "loss factor belongs in the damping matrix)")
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
    sym = 0.5 * (a + a.T)
    if definite is not None:
        _check_definite(sym, label, definite, unit)
    return sym


def _passes_cholesky(a: np.ndarray, shift: float) -> bool:
    """Whether ``a + shift I`` has a Cholesky factor: positive definite, at a third of the cost
    of an eigenvalue decomposition (which is only computed for the message of a failure)."""
    try:
        np.linalg.cholesky(a + shift * np.eye(a.shape[0]))
    except np.linalg.LinAlgError:
        return False
    return True


def _check_definite(a: np.ndarray, label: str, definite: str, unit: str) -> None:
    # semi-definite within DEFINITE_RTOL: the largest entry bounds the largest eigenvalue of a
    # positive semi-definite matrix from below, so the shift is at most that fraction of it
    shift = 0.0 if definite == "positive" else DEFINITE_RTOL * float(np.max(np.abs(a)))
    if a.size and _passes_cholesky(a, shift):
        return
    eigs = np.linalg.eigvalsh(a)
    u = f" {unit}" if unit else ""
    if definite == "positive":
        if eigs[0] > 0:
            return
        diag = np.diag(a)
        if np.any(diag <= 0):
            i = int(np.argmin(diag))
            raise InputError(f"{label}: not positive definite: diagonal entry [{i},{i}] is "
                             f"{diag[i]:.6g}{u}; expected a positive mass on every DOF")
        raise InputError(f"{label}: not positive definite (smallest eigenvalue {eigs[0]:.4g}{u}; "
                         "expected every eigenvalue > 0)")
    if eigs[0] < -DEFINITE_RTOL * max(abs(eigs[-1]), abs(eigs[0])):
        raise InputError(f"{label}: not positive semi-definite (smallest eigenvalue "
                         f"{eigs[0]:.4g}{u}, largest {eigs[-1]:.4g}{u}; expected every "
                         "eigenvalue >= 0: a negative one makes the building unstable)")


@dataclass
class BuildingModel:
    """Mass, damping and stiffness of a building, SI units, DOF i = floor ``dofs[i]``.

    Validation happens on construction: square and matching shapes, finite, symmetric (relative
    tolerance :data:`SYMMETRY_RTOL`), M positive definite, K and C positive semi-definite and no
    rigid-body mode (K φ = ω² M φ has no ω ≈ 0: the building stands on the ground).

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> model = sd.BuildingModel(M=np.diag([1000.0, 1000.0]),
    ...                          K=np.array([[3e6, -1e6], [-1e6, 1e6]]), dofs=[1, 2], name="two")
    >>> model.n_dofs, model.C is None
    (2, True)
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray | None = None
    dofs: list[int] = field(default_factory=list)
    name: str = ""
    source: dict = field(default_factory=dict)

    def __post_init__(self):
        self.M = check_matrix(self.M, MATRIX_LABELS["mass"], definite="positive",
                              unit=SI_UNITS["mass"])
        n = self.M.shape[0]
        # K's definiteness is read from K phi = w^2 M phi below (same signs as K's eigenvalues)
        self.K = check_matrix(self.K, MATRIX_LABELS["stiffness"], size=n)
        if self.C is not None:
            self.C = check_matrix(self.C, MATRIX_LABELS["damping"], size=n, definite="semi",
                                  unit=SI_UNITS["damping"])
        if not self.dofs:
            self.dofs = list(range(1, n + 1))
        self.dofs = [int(d) for d in self.dofs]
        if len(self.dofs) != n:
            raise InputError(f"model: {len(self.dofs)} DOF labels for {n} DOFs")
        if len(set(self.dofs)) != n:
            raise InputError("model: DOF labels (floor numbers) must be unique")
        self._check_grounded()

    def _check_grounded(self) -> None:
        """Refuse rigid-body modes: K φ = ω² M φ with ω ≈ 0 (a building fixed to the ground)."""
        lam = sla.eigh(self.K, self.M, eigvals_only=True)
        if lam[0] < -DEFINITE_RTOL * max(abs(lam[0]), abs(lam[-1])):
            # Sylvester's law of inertia: K has a negative eigenvalue too; name it
            _check_definite(self.K, MATRIX_LABELS["stiffness"], "semi", SI_UNITS["stiffness"])
        top = max(abs(lam[-1]), 0.0)
        n_rigid = int(np.sum(lam <= RIGID_BODY_RTOL * top)) if top > 0 else lam.size
        if n_rigid:
            raise InputError(
                f"stiffness matrix K: singular (smallest eigenvalue of K phi = w^2 M phi is "
                f"{lam[0]:.4g} 1/s^2, largest {lam[-1]:.4g} 1/s^2): the model has {n_rigid} "
                "rigid-body mode(s) at 0 Hz; a building fixed to the ground has none: expected a "
                "positive definite K (check the storey stiffnesses and the stiffness unit)")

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

    Examples
    --------
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])   # kg, N/m per storey
    >>> model.n_dofs, model.dofs
    (2, [1, 2])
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
    """Solve K φ = ω² M φ (symmetric-definite, scipy.linalg.eigh).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> modes = sd.modal_analysis(sd.shear_building([1000.0, 1000.0], [2e6, 1e6]))
    >>> [round(float(f), 3) for f in modes.natural_freq_hz]
    [3.852, 9.3]
    """
    # one decomposition per model in a sweep (core.shared_work); each caller gets its own copy
    omega, phi, zeta = shared("modal_analysis", (model.K, model.M, model.C),
                              lambda: _decompose(model.K, model.M, model.C))
    return ModalResult(omega.copy(), phi.copy(), None if zeta is None else zeta.copy())


def _decompose(K: np.ndarray, M: np.ndarray, C: np.ndarray | None):
    """(ω, φ, ζ) of K φ = ω² M φ, mass-normalised φ; ζ from φᵀ C φ (None without C)."""
    lam, phi = sla.eigh(K, M)
    lam = np.clip(lam, 0.0, None)
    omega = np.sqrt(lam)
    zeta = None
    if C is not None:
        modal_c = np.einsum("ij,ik,kj->j", phi, C, phi)
        with np.errstate(divide="ignore", invalid="ignore"):
            zeta = np.where(omega > 0, modal_c / (2 * omega), np.nan)
    return omega, phi, zeta


def _check_ratios(zeta, where: str) -> np.ndarray:
    """Damping ratios must be finite and >= 0: a negative one is an unstable building."""
    z = np.atleast_1d(np.asarray(zeta, dtype=float))
    bad = np.flatnonzero(~np.isfinite(z) | (z < 0))
    if bad.size:
        value = z[bad[0]]
        entry = f"{where}[{bad[0]}]" if z.size > 1 else where
        raise InputError(f"{entry} = {value:g}: expected a finite damping ratio >= 0 "
                         "(e.g. 0.02 for 2 %); a negative ratio makes the building unstable")
    return z


def rayleigh_damping(model: BuildingModel, zeta: float | tuple[float, float],
                     modes: tuple[int, int] = (1, 2), *, where: str = "rayleigh_zeta"
                     ) -> np.ndarray:
    """C = a0 M + a1 K with damping ratio(s) ``zeta`` at the two given modes (1-based).

    Mode i then has ζ_i = a0 / (2 ω_i) + a1 ω_i / 2. Ratios below zero, or a pair whose
    coefficients give some mode a negative ratio, are refused (InputError naming ``where``).

    Examples
    --------
    >>> import dataclasses
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> damped = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> [round(float(z), 4) for z in sd.modal_analysis(damped).damping_ratio]
    [0.02, 0.02]
    """
    z = _check_ratios(zeta, where)
    if z.size not in (1, 2):
        raise InputError(f"{where}: {z.size} ratios; expected one or two")
    z1, z2 = (z[0], z[-1])
    omega = modal_analysis(model).omega
    if omega.size == 1 and tuple(modes) == (1, 2):
        modes = (1, 1)  # one storey: its one mode gets the ratio (stiffness-proportional)
    for m in modes:
        if not 1 <= int(m) <= omega.size:
            raise InputError(f"{where}: mode {m} does not exist (the model has {omega.size})")
    w1, w2 = omega[modes[0] - 1], omega[modes[1] - 1]
    if np.isclose(w1, w2, rtol=1e-12):
        a1 = 2 * z1 / w1 if z1 == z2 else np.nan
        if np.isnan(a1):
            raise InputError(f"{where}: modes {modes} have the same frequency "
                             f"{w1 / (2 * np.pi):.4g} Hz; cannot give them different ratios")
        a0 = 0.0
    else:
        a1 = 2 * (z2 * w2 - z1 * w1) / (w2**2 - w1**2)
        a0 = 2 * z1 * w1 - a1 * w1**2
    ratios = a0 / (2 * omega) + a1 * omega / 2
    worst = int(np.argmin(ratios))
    if ratios[worst] < -DEFINITE_RTOL:
        raise InputError(
            f"{where} = {tuple(float(v) for v in z)} at modes {tuple(modes)}: gives mode "
            f"{worst + 1} ({omega[worst] / (2 * np.pi):.4g} Hz) the ratio {ratios[worst]:.4g} "
            "< 0 (a0 = {a0:.4g} 1/s, a1 = {a1:.4g} s); expected ratios that keep every mode "
            "damped: bring the two ratios closer or use modal damping".format(a0=a0, a1=a1))
    return a0 * model.M + a1 * model.K


def modal_damping(model: BuildingModel, zeta, *, where: str = "modal damping ratio"
                  ) -> np.ndarray:
    """Classical damping with ratio ``zeta`` (scalar or one per mode): C = M Φ diag(2ζω) Φᵀ M.

    Ratios must be finite and >= 0 (InputError naming ``where`` otherwise).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> sd.modal_damping(model, 0.01).shape
    (2, 2)
    """
    modes = modal_analysis(model)
    z = _check_ratios(zeta, where)
    if z.size not in (1, modes.omega.size):
        raise InputError(f"{where}: {z.size} ratios for {modes.omega.size} modes; expected one "
                         "or one per mode")
    z = np.broadcast_to(z, modes.omega.shape)
    MPhi = model.M @ modes.mode_shapes
    return MPhi @ np.diag(2 * z * modes.omega) @ MPhi.T


def read_model(mass: str, stiffness: str, damping: str | None = None, *,
               mass_unit: str = "kg", stiffness_unit: str = "N/m",
               damping_unit: str | None = None, name: str = "") -> BuildingModel:
    """Read M, K (and C) from files and build the validated model.

    Parameters
    ----------
    mass, stiffness : str
        Matrix files (see :func:`read_matrix` for the forms).
    damping : str, optional
        Damping matrix file; without it the model has no C (add Rayleigh or modal damping).
    mass_unit, stiffness_unit : str
        Units of the numbers in the files (``"kg"``/``"t"``, ``"N/m"``/``"kN/m"``/``"MN/m"``).
    damping_unit : str, optional
        Unit of the damping file; default the stiffness unit's force unit (``kN*s/m`` for
        ``kN/m``).
    name : str
        Label of the model.

    Returns
    -------
    BuildingModel
        SI inside; InputError naming the file of a matrix that fails its check.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> np.savetxt(folder / "M.txt", np.diag([1.0, 1.0]))                 # tonnes
    >>> np.savetxt(folder / "K.txt", np.array([[3e3, -1e3], [-1e3, 1e3]]))  # kN/m
    >>> model = sd.read_model(str(folder / "M.txt"), str(folder / "K.txt"), mass_unit="t",
    ...                       stiffness_unit="kN/m")
    >>> float(model.M[0, 0]), float(model.K[0, 0])
    (1000.0, 3000000.0)
    """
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
            if path and text.startswith(label):
                raise InputError(f"{_split_spec(path)[0]}: {text}") from None
        raise
