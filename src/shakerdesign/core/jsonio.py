"""Plain JSON types from the numpy scalars/arrays and paths that provenance dicts carry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def jsonable(value, *, finite_only: bool = False):
    """``value`` with dicts/lists walked and numpy scalars/arrays and paths turned into plain
    Python; with ``finite_only`` a NaN or infinite float becomes ``None`` (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v, finite_only=finite_only) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v, finite_only=finite_only) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), finite_only=finite_only)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Path):
        return str(value)
    if finite_only and isinstance(value, float) and not math.isfinite(value):
        return None
    return value
