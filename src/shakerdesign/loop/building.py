"""Test buildings: the building a command is played on, never the model it was designed on.

A test building is a :class:`~shakerdesign.model.building.BuildingModel` read from a TOML file whose
``[model]`` table has a job's ``[model]`` format (matrix files or a built-in model), optionally
perturbed by a ``[perturb]`` table (all keys optional)::

    [model]
    mass = "${SHAKERDESIGN_DATA}/tower5/initial_M.txt"        # kg
    stiffness = "${SHAKERDESIGN_DATA}/tower5/initial_K.txt"   # N/m
    damping = "../data/tower5/C5.txt"                         # relative to this file
    damping_unit = "kN*s/m"

    [perturb]
    storey_stiffness_scale = [1.02, 0.97, 1.0, 1.0, 0.99]  # one factor per storey, floor 1 first
    storey_stiffness_spread = 0.05   # or: every storey scaled by a factor uniform in 1 ± 0.05
    frequency_scale = 1.01           # every natural frequency × 1.01 (K × 1.01², C × 1.01)
    damping_scale = 1.5              # C × 1.5 (damping ratios × 1.5)
    seed = 1                         # of storey_stiffness_spread

A building with its exciters on it (several exciters in one drive, :mod:`.multi_play`) lists
them as a job does, one ``[[exciter]]`` table each (``type``, ``floor``, ``mass_kg``, an ATMD's
``freq_hz`` / ``damping_ratio``, and the ``label`` of the command channel that drives it;
default type and floor, ``hmd3``); a building without them takes the exciters a command file
records.

Instead of ``[model]``, ``model_from_job = "job.toml"`` takes the ``[model]`` table of a job (a
perturbation of the very model a command was designed on); paths are relative to the file
that holds them.

Storey stiffness scaling works for any K, not only a shear building's: with D the drift operator
((D x)_i = x_i − x_{i−1}, x_0 = 0) the storey stiffness matrix is K_s = D⁻ᵀ K D⁻¹ (diagonal, the
storey stiffnesses, for a shear building), scaled as S^½ K_s S^½ and mapped back, K' = Dᵀ K_s' D;
symmetry and definiteness are kept. Scaling K by s² and C by s multiplies every natural frequency
by s and keeps the damping ratios.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.model.building import BuildingModel

PERTURB_KEYS = ("storey_stiffness_scale", "storey_stiffness_spread", "frequency_scale",
                "damping_scale", "seed")


@dataclass
class TestBuilding:
    """The building a command is played on, and how it was made (JSON-able ``to_dict``)."""

    __test__ = False  # not a pytest class

    model: BuildingModel
    perturbation: dict = field(default_factory=dict)
    source: str = ""
    exciters: tuple = ()  # (label, Exciter) pairs of its [[exciter]] tables

    def to_dict(self) -> dict:
        from shakerdesign.model.building import modal_analysis

        return {"source": self.source, "perturbation": dict(self.perturbation),
                "model": self.model.to_dict(),
                "exciters": [dict(ex.to_dict(), label=lb) for lb, ex in self.exciters],
                "natural_freq_hz": modal_analysis(self.model).natural_freq_hz[:10].tolist()}


def drift_operator(n: int) -> np.ndarray:
    """D with (D x)_i = x_i − x_{i−1} (x_0 = 0, the ground): storey drifts from floor motions."""
    return np.eye(n) - np.eye(n, k=-1)


def scale_storeys(K: np.ndarray, scales) -> np.ndarray:
    """K with storey i's stiffness × ``scales[i]`` (exact for a shear building; module doc)."""
    s = np.asarray(scales, dtype=float)
    n = K.shape[0]
    D = drift_operator(n)
    D_inv = np.linalg.inv(D)
    Ks = D_inv.T @ K @ D_inv
    r = np.sqrt(s)
    out = D.T @ (r[:, None] * Ks * r[None, :]) @ D
    return 0.5 * (out + out.T)


def perturb_model(model: BuildingModel, spec: dict, where: str = "[perturb]") -> BuildingModel:
    """``model`` perturbed by a ``[perturb]`` table (module doc); InputError naming the key."""
    unknown = set(spec) - set(PERTURB_KEYS)
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; expected "
                         f"{', '.join(PERTURB_KEYS)}")
    n = model.n_dofs
    K = model.K.copy()
    C = None if model.C is None else model.C.copy()
    if "storey_stiffness_scale" in spec and "storey_stiffness_spread" in spec:
        raise InputError(f"{where}: give storey_stiffness_scale or storey_stiffness_spread, "
                         "not both")
    scales = None
    if "storey_stiffness_scale" in spec:
        scales = np.asarray(spec["storey_stiffness_scale"], dtype=float).ravel()
        if scales.size != n:
            raise InputError(f"{where}.storey_stiffness_scale: {scales.size} factors for {n} "
                             "storeys; expected one per storey, floor 1 first")
    elif "storey_stiffness_spread" in spec:
        spread = _positive(spec, "storey_stiffness_spread", where, allow_zero=True)
        if spread >= 1:
            raise InputError(f"{where}.storey_stiffness_spread = {spread:g}: expected < 1 "
                             "(factors uniform in 1 ± spread)")
        seed = spec.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise InputError(f"{where}.seed = {seed!r}: expected a whole number")
        scales = np.random.default_rng(seed).uniform(1 - spread, 1 + spread, n)
    if scales is not None:
        if not np.all(np.isfinite(scales)) or np.any(scales <= 0):
            raise InputError(f"{where}: storey stiffness factors must be finite and > 0")
        K = scale_storeys(K, scales)
    f = _positive(spec, "frequency_scale", where, default=1.0)
    K = K * f**2
    if C is not None:
        C = C * f * _positive(spec, "damping_scale", where, default=1.0)
    elif "damping_scale" in spec:
        raise InputError(f"{where}.damping_scale: the model has no damping matrix to scale")
    source = dict(model.source, perturbation={k: spec[k] for k in spec})
    if scales is not None:
        source["storey_stiffness_factors"] = [float(v) for v in scales]
    return BuildingModel(model.M.copy(), K, C, list(model.dofs), model.name or "test building",
                         source)


def _positive(spec, key, where, default=None, allow_zero=False) -> float:
    if key not in spec:
        return default
    value = spec[key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        raise InputError(f"{where}.{key} = {value!r}: expected a positive number")
    return float(value)


def load_building(path) -> TestBuilding:
    """A test building from a TOML file with ``[model]`` and optional ``[perturb]`` tables.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = Path(tmp) / "building.toml"
    ...     _ = path.write_text('[model]\\nbuiltin = "tower5"\\n')
    ...     load_building(path).model.dofs
    [1, 2, 3, 4, 5]
    """
    from shakerdesign.core.readers import read_toml
    from shakerdesign.jobs.job import model_from_table

    path = Path(path)
    raw = read_toml(path, "job file")
    unknown = set(raw) - {"model", "perturb", "name", "model_from_job", "exciter"}
    if unknown:
        raise InputError(f"{path}: unknown table(s) {', '.join(sorted(unknown))}; expected "
                         "[model] (or model_from_job) and optionally [perturb] and "
                         "[[exciter]]")
    if ("model" in raw) == ("model_from_job" in raw):
        raise InputError(f"{path}: give a [model] table (a job's [model] format) or "
                         "model_from_job = \"JOB.toml\", one of them")
    if "model" in raw:
        table, base, where = raw["model"], path.parent, f"{path} [model]"
    else:
        from shakerdesign.core.data_path import expand

        job = expand(str(raw["model_from_job"]))
        job = job if job.is_absolute() else path.parent / job
        table, base, where = read_toml(job, "job file").get("model"), job.parent, \
            f"{job} [model]"
    model = model_from_table(table, base, where)
    spec = raw.get("perturb", {})
    if spec:
        model = perturb_model(model, spec, f"{path} [perturb]")
    exciters = _exciters(raw.get("exciter"), model, str(path))
    return TestBuilding(model, dict(spec), str(path), exciters)


def _exciters(tables, model: BuildingModel, where: str) -> tuple:
    """(label, Exciter) of each ``[[exciter]]`` table, on a floor of ``model``."""
    from shakerdesign.model.exciter_array import checked_labels
    from shakerdesign.model.exciters import make_exciter

    if tables is None:
        return ()
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise InputError(f"{where}: `exciter` must be [[exciter]] tables, one per exciter")
    exciters = []
    for i, table in enumerate(tables, 1):
        place = f"{where} [[exciter]] #{i}"
        ex = make_exciter({k: v for k, v in table.items() if k != "label"}, place)
        try:
            model.index(ex.floor)
        except InputError as exc:
            raise InputError(f"{place}: {exc}") from None
        exciters.append(ex)
    given = [t.get("label") for t in tables]
    labels = checked_labels(exciters, None if not any(given) else
                            [g or lb for g, lb in zip(given, checked_labels(exciters, None),
                                                      strict=True)])
    return tuple(zip(labels, exciters, strict=True))
