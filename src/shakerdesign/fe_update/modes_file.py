"""``modes.json``: the measured modes an update reads (as ``identify`` writes them or by hand)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.readers import read_json_object

__all__ = ["read_modes_file", "IdentifiedModes", "read_identified_modes"]


def read_modes_file(path, n_dofs: int | None = None, use_modes=None) -> dict:
    """Read and validate a ``modes.json`` (as written by ``identify`` or by hand).

    Required keys: ``natural_freq_hz`` (list of positive numbers) and ``mode_shapes`` (one list
    per mode, ``n_dofs`` finite values each, DOF order); optional ``dofs`` (floor labels) and
    ``damping_ratio``, and the per-mode ``mode_flags``, ``mode_coherence`` and
    ``mode_complexity`` an ``identify`` run writes. ``use_modes`` (1-based) selects a subset.
    Returns ``{"freq_hz": (m,), "shapes": (n, m), "dofs": [...], "damping_ratio": (m,) or
    None, "modes_used": [...]}`` plus the whole file's ``*_all`` arrays and per-mode lists.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from shakerdesign.fe_update.modes_file import read_modes_file
    >>> folder = tempfile.mkdtemp()
    >>> path = Path(folder) / "modes.json"
    >>> _ = path.write_text(json.dumps({"natural_freq_hz": [0.5, 1.7], "dofs": [1, 2],
    ...                                 "mode_shapes": [[0.5, 1.0], [1.0, -0.5]]}))
    >>> modes = read_modes_file(path)
    >>> modes["freq_hz"], modes["shapes"]
    (array([0.5, 1.7]), array([[ 0.5,  1. ],
           [ 1. , -0.5]]))
    """
    path = Path(path)
    doc = read_json_object(path, "modes file",
                           "expected a JSON object with natural_freq_hz and mode_shapes")
    for key in ("natural_freq_hz", "mode_shapes"):
        if key not in doc:
            raise InputError(f"{path}: missing key {key!r}")
    try:
        freq = np.asarray(doc["natural_freq_hz"], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{path}: 'natural_freq_hz' must be a list of numbers") from None
    if freq.ndim != 1 or freq.size == 0:
        raise InputError(f"{path}: 'natural_freq_hz' must be a non-empty list of numbers")
    for k, f in enumerate(freq):
        if not np.isfinite(f) or f <= 0:
            raise InputError(f"{path}: 'natural_freq_hz'[{k}] is {f}; expected a finite "
                             "frequency > 0 Hz")
    shapes = doc["mode_shapes"]
    if not isinstance(shapes, list) or len(shapes) != freq.size:
        n = len(shapes) if isinstance(shapes, list) else "no"
        raise InputError(f"{path}: 'mode_shapes' has {n} modes but 'natural_freq_hz' has "
                         f"{freq.size}; expected one shape list per frequency")
    rows: list[np.ndarray] = []
    for k, shape in enumerate(shapes):
        try:
            arr = np.asarray(shape, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{path}: 'mode_shapes'[{k}] must be a list of numbers") from None
        if arr.ndim != 1:
            raise InputError(f"{path}: 'mode_shapes'[{k}] must be a flat list (one value a DOF)")
        if n_dofs is not None and arr.size != n_dofs:
            raise InputError(f"{path}: 'mode_shapes'[{k}] has {arr.size} values; the model has "
                             f"{n_dofs} DOFs")
        if rows and arr.size != rows[0].size:
            raise InputError(f"{path}: 'mode_shapes'[{k}] has {arr.size} values, mode 1 has "
                             f"{rows[0].size}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{path}: 'mode_shapes'[{k}] has a non-finite value")
        if not np.any(arr):
            raise InputError(f"{path}: 'mode_shapes'[{k}] is all zeros")
        rows.append(arr)
    dofs = doc.get("dofs", list(range(1, rows[0].size + 1)))
    if not isinstance(dofs, list) or len(dofs) != rows[0].size:
        raise InputError(f"{path}: 'dofs' must list {rows[0].size} floor labels, one per value")
    zeta = doc.get("damping_ratio")
    if zeta is not None:
        try:
            zeta = np.asarray(zeta, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{path}: 'damping_ratio' must be a list of numbers") from None
        if zeta.shape != freq.shape or not np.all(np.isfinite(zeta)):
            raise InputError(f"{path}: 'damping_ratio' must have one finite value per mode")
        bad = np.flatnonzero(~((zeta >= 0) & (zeta < 1)))
        if bad.size:  # a negative ratio is a growing mode, >= 1 no vibration mode at all
            raise InputError(f"{path}: 'damping_ratio'[{bad[0]}] is {zeta[bad[0]]:g}; expected "
                             "0 <= ratio < 1")
    def per_mode(key):
        vals = doc.get(key)
        if not isinstance(vals, list) or len(vals) != freq.size:
            return None
        return vals

    def numbers(key):
        vals = per_mode(key)
        if vals is None:
            return None
        return np.array([float(v) if isinstance(v, (int, float)) else np.nan for v in vals])

    order = np.arange(freq.size)
    if use_modes is not None:
        order = np.asarray(use_modes, dtype=int) - 1
        if order.size == 0 or np.any(order < 0) or np.any(order >= freq.size):
            raise InputError(f"{path}: modes {list(use_modes)} requested; the file has "
                             f"modes 1..{freq.size}")
    shapes_all = np.column_stack(rows)
    return {
        "path": str(path),
        "freq_hz": freq[order],
        "shapes": shapes_all[:, order],
        "dofs": dofs,
        "damping_ratio": None if zeta is None else zeta[order],
        "modes_used": (order + 1).tolist(),
        "freq_hz_all": freq,
        "shapes_all": shapes_all,
        "damping_ratio_all": zeta,
        "flags": per_mode("mode_flags"),
        "coherence": numbers("mode_coherence"),
        "complexity": numbers("mode_complexity"),
        "status": per_mode("mode_status"),
        "shape_doubtful_all": per_mode("shape_doubtful"),
        "freq_cov_all": numbers("natural_freq_cov"),
        "damping_cov_all": numbers("damping_ratio_cov"),
        "shape_cov_all": numbers("mode_shape_cov"),
    }


@dataclass(frozen=True)
class IdentifiedModes:
    """The modes an identification counted, with their uncertainty and quality.

    Arrays have one entry per counted mode (candidates left out), in frequency order;
    ``mode_index`` is each one's 1-based place in the file; ``shapes`` one column per mode.
    NaN where the file has no value (a hand-written file: no COV, no MAC).
    """

    natural_freq_hz: np.ndarray
    damping_ratio: np.ndarray
    shapes: np.ndarray
    dofs: list
    freq_cov: np.ndarray
    damping_cov: np.ndarray
    shape_cov: np.ndarray
    model_mac: np.ndarray
    shape_doubtful: np.ndarray
    mode_index: list[int]
    auto_mac: np.ndarray
    #: the 1-based model mode each one matched (identified against a model), 0 where none
    model_mode: list[int] = field(default_factory=list)


def read_identified_modes(path) -> IdentifiedModes:
    """The counted modes of a ``modes.json`` with their COVs and MACs (the loop's and the
    robustness study's view of an identification).

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from shakerdesign.fe_update.modes_file import read_identified_modes
    >>> path = Path(tempfile.mkdtemp()) / "modes.json"
    >>> _ = path.write_text(json.dumps({
    ...     "natural_freq_hz": [0.5, 2.9, 3.7], "damping_ratio": [0.02, 0.01, 0.02],
    ...     "mode_shapes": [[0.5, 1.0], [1.0, 0.1], [1.0, -0.5]],
    ...     "natural_freq_cov": [0.003, 0.01, 0.004],
    ...     "mode_status": ["mode", "candidate", "mode"]}))
    >>> m = read_identified_modes(path)
    >>> m.natural_freq_hz.tolist(), m.freq_cov.tolist(), m.mode_index
    ([0.5, 3.7], [0.003, 0.004], [1, 3])
    """
    doc = read_modes_file(path)
    n = doc["freq_hz_all"].size
    status = doc.get("status") or ["mode"] * n
    idx = [k for k in range(n) if status[k] == "mode"]
    nan = np.full(n, np.nan)

    def pick(arr):
        return (nan if arr is None else np.asarray(arr, dtype=float))[idx]

    raw = read_json_object(Path(path), "modes file", "")
    model_mac = np.full(len(idx), np.nan)
    model_mode = [0] * len(idx)
    mm, mode_of = raw.get("model_mac"), raw.get("model_mode_of_mode")
    if isinstance(mm, list) and isinstance(mode_of, list) and len(mode_of) == n:
        model_mac = np.array([float(mm[k][mode_of[k] - 1]) for k in idx])
        model_mode = [int(mode_of[k]) for k in idx]
    amac = raw.get("auto_mac")
    auto = (np.asarray(amac, dtype=float)[np.ix_(idx, idx)] if isinstance(amac, list)
            and len(amac) == n else np.full((len(idx), len(idx)), np.nan))
    doubt = doc.get("shape_doubtful_all") or [False] * n
    return IdentifiedModes(
        natural_freq_hz=doc["freq_hz_all"][idx], damping_ratio=pick(doc["damping_ratio_all"]),
        shapes=doc["shapes_all"][:, idx], dofs=list(doc["dofs"]),
        freq_cov=pick(doc["freq_cov_all"]), damping_cov=pick(doc["damping_cov_all"]),
        shape_cov=pick(doc["shape_cov_all"]), model_mac=model_mac,
        shape_doubtful=np.array([bool(doubt[k]) for k in idx]),
        mode_index=[k + 1 for k in idx], auto_mac=auto, model_mode=model_mode)
