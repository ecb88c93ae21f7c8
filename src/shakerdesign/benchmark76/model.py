"""The 76-story wind benchmark building: loading its matrices and reducing them (thesis §3.1.2).

The benchmark (Yang, Agrawal, Samali & Wu, "Benchmark problem for response control of
wind-excited tall buildings", J. Eng. Mech. 130(4), 2004) is a 306.1 m, 76-story office tower in
Melbourne with a 42 m square plan. Its lateral (across-wind) model has one DOF per floor, floor 1
lowest, floor 76 the roof. The matrices come in ``76dof_MKC_matrix.mat`` (variables ``M76``,
``K76``, ``C76`` in tonnes, kN/m and kN*s/m; see the data set's SOURCE.md for its provenance);
they are converted to SI on reading and never copied into the repository.

The thesis reduces the model to 23 DOFs (after Yang et al. 2004b) and lumps the wind forces of
the dropped floors onto the retained ones. :func:`guyan_reduce` does the reduction by static
(Guyan) condensation; :func:`lumping_matrix` offers three ways to move the forces:

``"consistent"``
    ``f_r = T^T f`` with the Guyan transformation T: the forces do the same work on the
    condensed displacements. The static response of the reduced model at the kept floors then
    equals the full model's exactly.
``"linear"``
    The force of a dropped floor is split between the nearest kept floors below and above in
    inverse proportion to the distance (lever rule), which preserves the total force and the
    overturning moment: "lumping wind forces on adjacent floors" with statics intact.
``"nearest"``
    Each dropped floor's force goes whole to the nearest kept floor (ties split equally): the
    plain reading of the thesis sentence.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from shakerdesign.core.data_path import data_file
from shakerdesign.core.errors import InputError
from shakerdesign.model.building import BuildingModel, read_matrix

__all__ = [
    "ENV_VAR",
    "N_FLOORS",
    "HEIGHT",
    "WIDTH",
    "DEFAULT_KEPT_FLOORS",
    "benchmark76_path",
    "load_benchmark76",
    "guyan_reduce",
    "lumping_matrix",
    "lump_wind",
]

ENV_VAR = "SHAKERDESIGN_BENCHMARK76"
N_FLOORS = 76
HEIGHT = 306.1  # m
WIDTH = 42.0  # m, square plan

# 23 floors: those the thesis uses (1, 30, 50, 55, 60, 65, 70, 75, 76; it does not list the rest of
# Yang et al.'s 23, so the others are this project's choice) plus every 3rd–4th floor
# below 50 and two more near the top, where the mode shapes curve most and the exciter and the
# targets sit. Spacing of 3–5 storeys keeps the first five modes within 0.03 % (see the tests).
DEFAULT_KEPT_FLOORS: tuple[int, ...] = (
    1, 4, 8, 12, 16, 20, 24, 27, 30, 33, 36, 39, 42, 45, 48, 50, 55, 60, 65, 70, 73, 75, 76,
)

_VARIABLES = (("M76", "mass", "t"), ("K76", "stiffness", "kN/m"), ("C76", "damping", "kN*s/m"))


def benchmark76_path(path=None) -> Path:
    """The matrices file: ``path``, else ``$SHAKERDESIGN_BENCHMARK76``, else the shared data set."""
    if path:
        return Path(path)
    if os.environ.get(ENV_VAR):
        return Path(os.environ[ENV_VAR])
    return data_file("benchmark76", "76dof_MKC_matrix.mat")


def load_benchmark76(path=None) -> BuildingModel:
    """Load the benchmark's 76-DOF M, K, C and convert them to SI (kg, N/m, N*s/m).

    Parameters
    ----------
    path : path-like, optional
        The ``.mat`` file with ``M76`` (t), ``K76`` (kN/m) and ``C76`` (kN*s/m), each 76 x 76.
        Default: :func:`benchmark76_path`.

    Returns
    -------
    BuildingModel
        DOF labels 1..76 (floor 1 lowest), ``name="benchmark76"``.

    Raises
    ------
    InputError
        One line naming the file and the variable: file missing, not a MAT file, variable
        absent, or not 76 x 76.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> path = sd.data_file("benchmark76", "76dof_MKC_matrix.mat")
    >>> not path.exists() or sd.load_benchmark76(path).n_dofs == 76     # the shared data set
    True
    """
    path = benchmark76_path(path)
    if not path.exists():
        raise InputError(f"{path}: benchmark76 matrices file not found (pass the path or set "
                         f"{ENV_VAR})")
    if path.suffix.lower() != ".mat":
        raise InputError(f"{path}: expected a MATLAB .mat file with M76, K76, C76")
    mats = {}
    for var, quantity, unit in _VARIABLES:
        values = read_matrix(f"{path}:{var}", quantity=quantity, unit=unit)
        if values.shape != (N_FLOORS, N_FLOORS):
            shape = "x".join(str(s) for s in values.shape)
            raise InputError(f"{path}: variable {var} is {shape}; expected "
                             f"{N_FLOORS}x{N_FLOORS}")
        mats[var] = values
    source = {"file": str(path), "variables": {v: u for v, _, u in _VARIABLES},
              "reference": "Yang, Agrawal, Samali & Wu (2004), J. Eng. Mech. 130(4):437-446"}
    try:
        return BuildingModel(mats["M76"], mats["K76"], mats["C76"],
                             list(range(1, N_FLOORS + 1)), name="benchmark76", source=source)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def _kept_indices(model: BuildingModel, keep_floors) -> list[int]:
    keep = [int(f) for f in keep_floors]
    if not keep:
        raise InputError("guyan_reduce: keep at least one floor")
    if len(set(keep)) != len(keep):
        raise InputError(f"guyan_reduce: kept floors repeat: {keep}")
    return [model.index(f) for f in sorted(keep)]


def guyan_reduce(model: BuildingModel, keep_floors=DEFAULT_KEPT_FLOORS
                 ) -> tuple[BuildingModel, np.ndarray]:
    """Static (Guyan) condensation onto the kept floors.

    With the DOFs split into kept (m) and dropped (s), the dropped DOFs follow the kept ones
    statically, ``x_s = -K_ss^{-1} K_sm x_m``, so ``x = T x_m`` with T = [I; -K_ss^{-1} K_sm]
    (rows in the full model's order) and

        M_r = T^T M T,   K_r = T^T K T,   C_r = T^T C T.

    Parameters
    ----------
    model : BuildingModel
        The full model.
    keep_floors : sequence of int
        Floor labels to keep (default :data:`DEFAULT_KEPT_FLOORS`); sorted ascending.

    Returns
    -------
    reduced : BuildingModel
        DOF labels = the kept floors, ascending.
    T : ndarray, shape (n_full, n_kept)
        x_full = T x_reduced; T^T maps full-model forces to work-consistent reduced forces.
    """
    kept = _kept_indices(model, keep_floors)
    n = model.n_dofs
    dropped = [i for i in range(n) if i not in set(kept)]
    T = np.zeros((n, len(kept)))
    T[kept, np.arange(len(kept))] = 1.0
    if dropped:
        K = model.K
        T[dropped, :] = -np.linalg.solve(K[np.ix_(dropped, dropped)], K[np.ix_(dropped, kept)])
    reduced = BuildingModel(
        T.T @ model.M @ T, T.T @ model.K @ T,
        None if model.C is None else T.T @ model.C @ T,
        [model.dofs[i] for i in kept],
        name=f"{model.name or 'model'} (Guyan, {len(kept)} DOF)",
        source={**model.source, "reduction": "Guyan static condensation",
                "kept_floors": [model.dofs[i] for i in kept]},
    )
    return reduced, T


def lumping_matrix(all_floors, keep_floors, *, method: str = "consistent",
                   T: np.ndarray | None = None) -> np.ndarray:
    """Matrix L (n_kept x n_all) moving floor forces onto the kept floors: f_r = L f.

    Parameters
    ----------
    all_floors : sequence of int
        Floor labels of the force rows (the full model's DOFs).
    keep_floors : sequence of int
        Floors that remain (any order; rows of L follow them sorted ascending).
    method : {"consistent", "linear", "nearest"}
        See the module docstring. ``"consistent"`` needs the Guyan ``T`` and returns ``T.T``.
    T : ndarray, optional
        The transformation from :func:`guyan_reduce`, for ``"consistent"``.

    Every column of a ``"linear"`` or ``"nearest"`` matrix sums to 1 (total force preserved);
    ``"linear"`` also preserves the overturning moment for floors between kept ones.
    """
    floors = [int(f) for f in all_floors]
    keep = sorted(int(f) for f in keep_floors)
    missing = sorted(set(keep) - set(floors))
    if missing:
        raise InputError(f"lumping: kept floors {missing} are not among the load's floors")
    if method == "consistent":
        if T is None or T.shape != (len(floors), len(keep)):
            raise InputError("lumping 'consistent' needs the Guyan T of shape "
                             f"({len(floors)}, {len(keep)})")
        return np.array(T.T, dtype=float)
    if method not in ("linear", "nearest"):
        raise InputError(f"lumping method {method!r}; expected consistent, linear or nearest")
    kept = np.array(keep, dtype=float)
    L = np.zeros((len(keep), len(floors)))
    for j, floor in enumerate(floors):
        pos = int(np.searchsorted(kept, floor))
        if pos < len(keep) and kept[pos] == floor:
            L[pos, j] = 1.0
        elif pos == 0 or pos == len(keep):
            # Below the lowest or above the highest kept floor: all to the end one.
            L[min(pos, len(keep) - 1), j] = 1.0
        else:
            below, above = kept[pos - 1], kept[pos]
            if method == "linear":
                w_above = (floor - below) / (above - below)
                L[pos - 1, j], L[pos, j] = 1.0 - w_above, w_above
            else:
                d_below, d_above = floor - below, above - floor
                if d_below == d_above:
                    L[pos - 1, j] = L[pos, j] = 0.5
                else:
                    L[pos - 1 if d_below < d_above else pos, j] = 1.0
    return L


def lump_wind(load, keep_floors, *, method: str = "consistent", T: np.ndarray | None = None):
    """Wind forces lumped onto the kept floors (a new :class:`~shakerdesign.loads.wind.WindLoad`).

    ``load.metadata["lumping"]`` records the method and the kept floors.
    """
    L = lumping_matrix(load.floors, keep_floors, method=method, T=T)
    keep = sorted(int(f) for f in keep_floors)
    return load.transformed(L, keep, lumping={"method": method, "kept_floors": keep,
                                              "from_floors": list(load.floors)})
