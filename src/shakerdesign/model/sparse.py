"""Large building models as sparse matrices: M, K (C optional) and a map of the floors' DOFs.

A finite-element model has thousands of DOFs of which the design needs a handful: the lateral
motion of each floor (one node per floor, or the master node of a rigid diaphragm) in the
direction of excitation. :class:`SparseModel` keeps the sparse matrices in SI, the floor map
(``floor -> DOF index``, 0-based) and the ground's influence vector r (1 on every DOF that moves
with a rigid translation of the ground in the excitation direction, 0 elsewhere), so that the
relative motion obeys M x'' + C x' + K x = -M r a_g (thesis Eq. 3.2 with r in place of 1).

:func:`newmark` steps the full model in time (average acceleration, one sparse LU factor), the
check of a design made on the reduced model (:mod:`shakerdesign.model.reduction`).

Every factor of a symmetric matrix here is SuperLU's symmetric mode (a minimum-degree ordering
of A + A^T, diagonal pivots): on a building's frame its fill is about twenty times smaller than
that of the default column ordering, and so is each solve.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from shakerdesign.core.errors import InputError
from shakerdesign.core.readers import read_rows, read_sparse
from shakerdesign.core.units import to_si

#: Relative asymmetry refused in a sparse matrix (of its largest entry).
SPARSE_SYMMETRY_RTOL = 1e-8


def _check_sparse(a, label: str, n: int | None = None):
    a = sp.csr_matrix(a, dtype=float)
    if a.shape[0] != a.shape[1]:
        raise InputError(f"{label}: shape {a.shape} is not square")
    if n is not None and a.shape[0] != n:
        raise InputError(f"{label}: shape {a.shape} does not match the mass matrix ({n}x{n})")
    scale = abs(a).max() if a.nnz else 1.0
    asym = abs(a - a.T)
    if asym.nnz and asym.max() > SPARSE_SYMMETRY_RTOL * scale:
        raise InputError(f"{label}: not symmetric (largest difference {asym.max() / scale:.2e} "
                         f"of the largest entry; tolerance {SPARSE_SYMMETRY_RTOL:.0e})")
    return ((a + a.T) * 0.5).tocsr()


def factor_symmetric(a, pivot: float = 0.0):
    """A sparse LU factor of a (real or complex) symmetric matrix, diagonal pivots preferred:
    with ``pivot`` 0 always (a positive definite matrix, or a shifted K - s M whose inertia is
    read from it: U's diagonal is then D of L D L^T); else an off-diagonal pivot where the
    diagonal is below ``pivot`` times its column's largest entry (a dynamic stiffness)."""
    return spla.splu(sp.csc_matrix(a), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=pivot,
                     options={"SymmetricMode": True})


def count_below(M, K, omega2: float) -> int:
    """How many eigenvalues of K phi = omega^2 M phi lie below ``omega2`` (Sylvester's law of
    inertia: the negative pivots of K - omega2 M)."""
    try:
        lu = factor_symmetric(K - omega2 * M)
    except RuntimeError:  # a zero pivot: omega2 is an eigenvalue; count just above it
        lu = factor_symmetric(K - omega2 * (1 + 1e-9) * M)
    return int(np.count_nonzero(lu.U.diagonal() < 0))


@dataclass
class SparseModel:
    """A large model: sparse M, K (C optional) in SI, floors mapped to DOFs, ground influence.

    Parameters
    ----------
    M, K : sparse matrices
        Mass (may be singular on massless rotations) and stiffness (positive definite: the
        model is fixed to the ground).
    floor_dofs : dict of int -> int
        Floor label -> DOF index (0-based) of that floor's lateral motion.
    C : sparse matrix, optional
        Damping; or give it afterwards with :meth:`with_rayleigh`.
    influence : ndarray, optional
        The ground's influence vector r (default: 1 on every DOF, a shear-building model).

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> from shakerdesign.model.sparse import SparseModel
    >>> m = SparseModel(sp.diags([1e3, 1e3]), sp.csr_matrix([[3e6, -1e6], [-1e6, 1e6]]),
    ...                 {1: 0, 2: 1})
    >>> m.n_dofs, m.floors
    (2, [1, 2])
    """

    M: sp.csr_matrix
    K: sp.csr_matrix
    floor_dofs: dict[int, int]
    C: sp.csr_matrix | None = None
    influence: np.ndarray | None = None
    name: str = ""
    damping: dict = field(default_factory=dict)
    source: dict = field(default_factory=dict)

    def __post_init__(self):
        self.M = _check_sparse(self.M, "mass matrix M")
        n = self.M.shape[0]
        self.K = _check_sparse(self.K, "stiffness matrix K", n)
        if self.C is not None:
            self.C = _check_sparse(self.C, "damping matrix C", n)
        if not self.floor_dofs:
            raise InputError("model: the DOF map names no floor")
        self.floor_dofs = {int(f): int(d) for f, d in self.floor_dofs.items()}
        for floor, dof in self.floor_dofs.items():
            if not 0 <= dof < n:
                raise InputError(f"DOF map: floor {floor} -> DOF {dof + 1} (1-based); the "
                                 f"model has {n} DOFs")
        if len(set(self.floor_dofs.values())) != len(self.floor_dofs):
            raise InputError("DOF map: two floors share one DOF")
        r = np.ones(n) if self.influence is None else np.asarray(self.influence, float)
        if r.shape != (n,):
            raise InputError(f"influence vector: {r.size} values for {n} DOFs")
        self.influence = r

    @property
    def n_dofs(self) -> int:
        return self.M.shape[0]

    @property
    def floors(self) -> list[int]:
        return sorted(self.floor_dofs)

    def dof(self, floor: int) -> int:
        try:
            return self.floor_dofs[int(floor)]
        except KeyError:
            raise InputError(f"floor {floor} is not in the model's DOF map (floors "
                             f"{self.floors[0]}..{self.floors[-1]})") from None

    def with_rayleigh(self, a0: float, a1: float) -> SparseModel:
        """The model with C = a0 M + a1 K (its coefficients kept for the reduction)."""
        return SparseModel(self.M, self.K, dict(self.floor_dofs), (a0 * self.M + a1 * self.K),
                           self.influence, self.name, {"rayleigh": (float(a0), float(a1))},
                           dict(self.source))


def memory_bytes(n: int, nnz: int) -> int:
    """Bytes a sparse model of ``n`` DOFs and ``nnz`` stored entries of K needs to be reduced:
    its matrices, a sparse LU factor (taken as 20 x nnz of K, a banded building's fill) and the
    basis (n x 200)."""
    return int(8 * (3 * nnz + 20 * nnz + 200 * n) + 12 * 3 * nnz)


def check_memory(model: SparseModel, available: int | None = None) -> None:
    """Refuse a model whose reduction cannot fit in the memory available (the numbers given)."""
    need = memory_bytes(model.n_dofs, model.K.nnz)
    if available is None:
        available = _available_memory()
    if available and need > available:
        raise InputError(f"model {model.name}: {model.n_dofs} DOFs, {model.K.nnz} nonzeros in K "
                         f"need about {need / 2**30:.2f} GiB to be reduced; "
                         f"{available / 2**30:.2f} GiB are available")


def _available_memory() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def read_dof_map(spec) -> dict[int, int]:
    """``floor dof`` per line (the DOF 1-based, as in Matrix Market) -> {floor: 0-based DOF}."""
    out: dict[int, int] = {}
    for line, values in read_rows(spec):
        if len(values) != 2 or values[1] < 1 or values[0] != int(values[0]):
            raise InputError(f"{spec}:{line}: expected 'FLOOR DOF' (the DOF 1-based)")
        out[int(values[0])] = int(values[1]) - 1
    if not out:
        raise InputError(f"{spec}: the DOF map names no floor")
    return out


def read_sparse_model(mass: str, stiffness: str, dof_map, *, damping: str | None = None,
                      influence: str | None = None, units: tuple[str, str] = ("kg", "N/m"),
                      name: str = "") -> SparseModel:
    """Read sparse M, K (C) from Matrix Market, NPZ, MAT or HDF5 files and a DOF map.

    Parameters
    ----------
    mass, stiffness, damping : str
        Matrix files (:func:`shakerdesign.core.readers.read_sparse`).
    dof_map : str or dict
        A file of ``FLOOR DOF`` lines (DOF 1-based) or ``{floor: dof}`` (0-based).
    influence : str, optional
        A file of n values, the ground's influence vector (default all ones).
    units : (str, str)
        Units of the mass and stiffness files; damping is in the stiffness's force unit * s/m.
    name : str
        A label for the model.

    Returns
    -------
    SparseModel
        M, K (and C) in SI with the floors' DOFs.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import scipy.io, scipy.sparse as sp
    >>> from shakerdesign.model.sparse import read_sparse_model
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> scipy.io.mmwrite(str(d / "M.mtx"), sp.diags([1.0, 1.0]).tocsr())
    >>> scipy.io.mmwrite(str(d / "K.mtx"), sp.csr_matrix([[3e3, -1e3], [-1e3, 1e3]]))
    >>> _ = (d / "map.txt").write_text("1 1\\n2 2\\n")
    >>> m = read_sparse_model(str(d / "M.mtx"), str(d / "K.mtx"), str(d / "map.txt"),
    ...                       units=("t", "kN/m"))
    >>> float(m.K[0, 0]), m.floor_dofs
    (3000000.0, {1: 0, 2: 1})
    """
    m_unit, k_unit = units
    M = read_sparse(mass, what="mass matrix") * to_si("mass", m_unit, where="mass unit")
    K = read_sparse(stiffness, what="stiffness matrix") * to_si("stiffness", k_unit,
                                                                  where="stiffness unit")
    C = None
    if damping:
        c_unit = k_unit.replace("/m", "*s/m")
        C = read_sparse(damping, what="damping matrix") * to_si("damping", c_unit,
                                                                where="damping unit")
    floors = dof_map if isinstance(dof_map, dict) else read_dof_map(dof_map)
    r = None
    if influence:
        from shakerdesign.core.readers import read_array

        r = read_array(influence, what="influence vector").ravel()
    source = {"mass": str(mass), "stiffness": str(stiffness), "damping": damping,
              "dof_map": str(dof_map) if not isinstance(dof_map, dict) else "given"}
    return SparseModel(M, K, floors, C, r, name, {}, source)


def synthetic_frame(n_floors: int = 40, grid: int = 13, *, floor_mass_kg: float = 4e5,
                    f1_hz: float = 0.6, name: str = "") -> SparseModel:
    """A synthetic 3-D lattice building: ``grid x grid`` nodes per floor, 3 DOFs per node.

    Every node is joined to its neighbours by axial springs in x, y, z; the storeys' lateral
    springs are scaled so the first sway mode is near ``f1_hz``. Floor ``i``'s DOF is the x
    motion of its central node. 3 * grid^2 * n_floors DOFs (20,280 with the defaults), classical
    Rayleigh damping is left to the caller.

    Parameters
    ----------
    n_floors, grid : int
        Floors, and nodes per side of a floor.
    floor_mass_kg : float
        Each floor's mass, shared by its nodes.
    f1_hz : float
        The first sway frequency the storeys are scaled to, Hz.
    name : str
        A label for the model.

    Returns
    -------
    SparseModel

    Examples
    --------
    >>> from shakerdesign.model.sparse import synthetic_frame
    >>> m = synthetic_frame(3, 3)
    >>> m.n_dofs, m.floors
    (81, [1, 2, 3])
    """
    if n_floors < 1 or grid < 1:
        raise InputError(f"synthetic_frame: {n_floors} floors of {grid}x{grid}: expected >= 1")
    g2 = grid * grid
    n_nodes = g2 * n_floors
    node_mass = floor_mass_kg / g2
    # shear-building estimate: f1 ~ sqrt(k/m) / (4 n) * 2 ... for a uniform cantilever shear beam
    w1 = 2 * np.pi * f1_hz
    k_storey = (w1 * 2 * (2 * n_floors + 1) / np.pi) ** 2 * floor_mass_kg / 4
    k_lat = k_storey / g2
    k_in = 50 * k_lat  # floor in-plane stiffness: a stiff slab
    k_ax = 20 * k_lat  # column axial
    rows, cols, vals = [], [], []

    def spring(a: int, b: int, comp: int, k: float) -> None:
        ia = 3 * a + comp
        rows.extend([ia, ia])
        cols.extend([ia, 3 * b + comp] if b >= 0 else [ia, ia])
        vals.extend([k, -k] if b >= 0 else [k, 0.0])
        if b >= 0:
            ib = 3 * b + comp
            rows.extend([ib, ib])
            cols.extend([ib, ia])
            vals.extend([k, -k])

    idx = np.arange(n_nodes).reshape(n_floors, grid, grid)
    for f in range(n_floors):
        for i in range(grid):
            for j in range(grid):
                a = int(idx[f, i, j])
                below = int(idx[f - 1, i, j]) if f > 0 else -1
                spring(a, below, 0, k_lat)
                spring(a, below, 1, k_lat)
                spring(a, below, 2, k_ax)
                for b in ((int(idx[f, i + 1, j]),) if i + 1 < grid else ()) + (
                        (int(idx[f, i, j + 1]),) if j + 1 < grid else ()):
                    for comp in range(3):
                        spring(a, b, comp, k_in if comp < 2 else k_lat)
    n = 3 * n_nodes
    K = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    M = sp.diags(np.full(n, node_mass)).tocsr()
    c = grid // 2
    floors = {f + 1: 3 * int(idx[f, c, c]) for f in range(n_floors)}
    r = np.zeros(n)
    r[0::3] = 1.0
    return SparseModel(M, K, floors, None, r, name or f"synthetic {n} DOFs")


@dataclass(frozen=True)
class Forcing:
    """Inputs of a time-stepping run: spatial patterns (n, k) and histories (k, N) at ``dt``."""

    patterns: np.ndarray
    histories: np.ndarray
    dt: float


def newmark(M, C, K, forcing: Forcing, observe: list[int], *, substeps: int = 10,
            each: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Displacements and accelerations of DOFs ``observe`` under ``forcing``, from rest.

    Average-acceleration Newmark (gamma = 1/2, beta = 1/4; unconditionally stable, no
    numerical damping) with ``substeps`` steps per sample, the input linear between samples
    (as the reduced model's first-order hold); one sparse LU factor of
    K + 2/h C + 4/h^2 M.

    Parameters
    ----------
    M, C, K : sparse matrices
        The full model, SI.
    forcing : Forcing
        Load patterns and their histories at the sample time ``forcing.dt``.
    observe : list of int
        The DOFs returned.
    substeps : int
        Newmark steps per sample.
    each : bool
        The response to each pattern apart (stepped together, one solve of k right-hand
        sides a step) instead of their sum.

    Returns
    -------
    (ndarray, ndarray)
        Displacements and accelerations of ``observe``, each (len(observe), N) (relative
        motion), or (k, len(observe), N) with ``each``.
    """
    h = forcing.dt / substeps
    a0, a1 = 4.0 / h**2, 2.0 / h
    lu = factor_symmetric(K + a1 * C + a0 * M)
    n = M.shape[0]
    N = forcing.histories.shape[1]
    P = np.asarray(forcing.patterns, float).reshape(n, -1)
    cols = P.shape[1] if each else 1
    x = np.zeros((n, cols))
    v = np.zeros((n, cols))
    a = np.zeros((n, cols))
    disp = np.zeros((cols, len(observe), N))
    acc = np.zeros((cols, len(observe), N))
    hist = np.asarray(forcing.histories, float)
    prev = hist[:, 0]
    for k in range(1, N):
        nxt = hist[:, k]
        for s in range(1, substeps + 1):
            u = prev + (nxt - prev) * (s / substeps)
            load = P * u if each else (P @ u)[:, None]
            rhs = load + M @ (a0 * x + (4.0 / h) * v + a) + C @ (a1 * x + v)
            x_new = lu.solve(rhs)
            v_new = a1 * (x_new - x) - v
            a = a0 * (x_new - x) - (4.0 / h) * v - a
            x, v = x_new, v_new
        prev = nxt
        disp[:, :, k] = x[observe].T
        acc[:, :, k] = a[observe].T
    return (disp, acc) if each else (disp[0], acc[0])
