"""A user's own per-floor wind-force record (a wind-tunnel test, another tool's synthesis) read
into a :class:`~shakerdesign.loads.wind.WindLoad`: MATLAB .mat, .npz, HDF5, CSV or text."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.readers import load_h5, load_mat, load_npz
from shakerdesign.core.units import to_si
from shakerdesign.loads.wind import WindLoad

_TIME_NAMES = {"t", "time", "time_s", "time(s)", "time [s]", "t [s]", "t(s)", "seconds", "sec", "s"}


def read_wind(path, *, floors=None, fs: float | None = None, unit: str = "N") -> WindLoad:
    """Read a user's per-floor force record.

    Parameters
    ----------
    path : path-like
        ``.mat`` (variables ``forces`` or ``F``, n_floors x N or N x n_floors; sampling from
        ``fs``, ``dt`` or a time vector ``t``/``time``; optional ``floors``), ``.csv`` (a header
        row; a time column named ``t``/``time``/``time_s`` and one column per floor named
        ``floor_7``, ``F7`` or ``7``), ``.h5`` (dataset ``/forces``; ``fs`` or ``dt`` attribute
        on the file or the dataset, or a ``/time`` dataset; optional ``/floors``) or ``.npz``
        (arrays ``forces``, ``fs``/``dt``/``t``, optional ``floors``, as :meth:`WindLoad.save`
        writes them).
    floors : sequence of int, optional
        Floor labels of the force channels when the file does not name them (default 1..n).
        When it does, they must agree.
    fs : float, optional
        Sampling rate, Hz, for a file that has none; must agree with the file's if it has one.
    unit : str
        Force unit of the numbers in the file (``"N"``, ``"kN"``, ``"MN"``).

    Orientation of a 2-D array: time runs along the longer axis unless ``floors`` is given and
    matches one axis, or the file names its floors.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "wind.txt"
    >>> np.savetxt(path, np.ones((20, 2)), header="floor_1 floor_2", comments="")  # kN
    >>> wind = sd.read_wind(path, fs=10.0, unit="kN")
    >>> wind.forces.shape, float(wind.forces[0, 0])
    ((2, 20), 1000.0)
    """
    path = Path(path)
    where = str(path)
    factor = to_si("force", unit, where=f"{where} (force unit)")
    if not path.exists():
        raise InputError(f"{where}: wind force file not found")
    suffix = path.suffix.lower()
    readers = {".mat": _read_mat, ".csv": _read_csv, ".txt": _read_csv, ".h5": _read_h5,
               ".hdf5": _read_h5, ".npz": _read_npz}
    if suffix not in readers:
        raise InputError(f"{where}: unknown wind file type {path.suffix!r}; expected "
                         ".mat, .csv, .h5 or .npz")
    try:
        forces, file_fs, time, file_floors, meta = readers[suffix](path)
    except InputError:
        raise
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{where}: cannot read the wind record ({exc})") from None
    forces = np.asarray(forces, dtype=float)
    if forces.ndim == 1:
        forces = forces[None, :]
    if forces.ndim != 2:
        raise InputError(f"{where}: forces have {forces.ndim} dimensions; expected 2 "
                         "(floors x samples)")
    names = file_floors if file_floors is not None else (
        None if floors is None else [int(f) for f in floors])
    forces = _orient(forces, names, time, where)
    n_ch, n = forces.shape
    if file_floors is not None and floors is not None and list(map(int, floors)) != file_floors:
        raise InputError(f"{where}: the file names floors {file_floors}, but floors="
                         f"{list(floors)} was given")
    labels = file_floors or ([int(f) for f in floors] if floors is not None
                             else list(range(1, n_ch + 1)))
    if len(labels) != n_ch:
        raise InputError(f"{where}: {len(labels)} floor labels for {n_ch} force channels")
    rate = _sampling(where, n, file_fs, time, fs)
    # A record written by WindLoad.save gets its provenance (seed, spectrum, calibration) back.
    metadata = {**(meta or {}), "file": where, "unit": unit, "scale_to_N": factor}
    metadata.setdefault("calibration", None)
    return WindLoad(forces * factor, rate, labels, metadata)


def _orient(forces, floors, time, where):
    """Put time along the last axis (see :func:`read_wind`)."""
    rows, cols = forces.shape
    if time is not None and len(time) in (rows, cols) and rows != cols:
        return forces if len(time) == cols else forces.T
    if floors is not None and len(floors) in (rows, cols) and rows != cols:
        return forces if len(floors) == rows else forces.T
    return forces if cols >= rows else forces.T


def _sampling(where, n, file_fs, time, fs):
    """The sampling rate from the file (fs / dt / time vector) or the argument, checked."""
    rate = None
    if time is not None:
        time = np.asarray(time, dtype=float).ravel()
        if time.size != n:
            raise InputError(f"{where}: time vector has {time.size} samples but the forces "
                             f"have {n}")
        if n < 2:
            raise InputError(f"{where}: fewer than 2 samples")
        step = np.diff(time)
        dt = (time[-1] - time[0]) / (n - 1)
        if not np.all(np.isfinite(time)) or dt <= 0:
            raise InputError(f"{where}: time vector is not increasing")
        # 1e-6 of a step: what a 6–7-digit CSV of time stamps can resolve.
        worst = int(np.argmax(np.abs(step - dt)))
        if abs(step[worst] - dt) > 1e-6 * dt + 1e-9 * abs(time).max():
            raise InputError(
                f"{where}: non-uniform sampling: time step {worst + 1} is {step[worst]:.6g} s, "
                f"expected {dt:.6g} s; resample the record to a constant rate")
        rate = 1.0 / dt
    if file_fs is not None:
        if rate is not None and abs(file_fs - rate) > 1e-6 * rate:
            raise InputError(f"{where}: fs = {file_fs} Hz disagrees with the time vector "
                             f"({rate:.6g} Hz)")
        rate = float(file_fs)
    if rate is None:
        if fs is None:
            raise InputError(f"{where}: no sampling information (fs, dt or a time column); "
                             "pass fs")
        rate = float(fs)
    elif fs is not None and abs(fs - rate) > 1e-6 * rate:
        raise InputError(f"{where}: the file is sampled at {rate:.6g} Hz but fs={fs} was given")
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"{where}: sampling rate {rate} Hz; expected a positive number")
    return rate


def _scalar(value):
    return float(np.asarray(value, dtype=float).ravel()[0])


def _rate_from(fs_value, dt_value):
    if fs_value is not None:
        return _scalar(fs_value)
    if dt_value is not None:
        dt = _scalar(dt_value)
        return 1.0 / dt if dt > 0 else float("nan")
    return None


def _floor_list(value):
    return None if value is None else [int(v) for v in np.asarray(value).ravel()]


def _read_mat(path):
    data = load_mat(path)
    name = next((k for k in ("forces", "F") if k in data), None)
    if name is None:
        found = ", ".join(data) or "none"
        raise InputError(f"{path}: no variable 'forces' or 'F'; found {found}")
    time = next((data[k].ravel() for k in ("t", "time") if k in data), None)
    return (data[name], _rate_from(data.get("fs"), data.get("dt")), time,
            _floor_list(data.get("floors")), {})


def _read_npz(path):
    data = load_npz(path)
    if "forces" not in data and "F" not in data:
        raise InputError(f"{path}: no array 'forces' or 'F'; found {', '.join(data)}")
    forces = data["forces"] if "forces" in data else data["F"]
    time = next((data[k] for k in ("t", "time") if k in data), None)
    meta = json.loads(str(data["metadata"])) if "metadata" in data else {}
    return (forces, _rate_from(data.get("fs"), data.get("dt")), time,
            _floor_list(data.get("floors")), meta)


def _read_h5(path):
    datasets, dattrs = load_h5(path)
    if "forces" not in datasets:
        raise InputError(f"{path}: no dataset '/forces'; found "
                         f"{', '.join(datasets) or 'none'}")
    attrs = {**dattrs[""], **dattrs["forces"]}
    time = datasets.get("time")
    floors = datasets["floors"] if "floors" in datasets else attrs.get("floors")
    meta = json.loads(attrs["metadata"]) if "metadata" in attrs else {}
    return (datasets["forces"], _rate_from(attrs.get("fs"), attrs.get("dt")), time,
            _floor_list(floors), meta)


def _read_csv(path):
    with open(path, newline="") as handle:
        sample = handle.read(4096)
        handle.seek(0)
        try:
            dialect = csv.Sniffer().sniff(sample, delimiters=",;\t ")
        except csv.Error:
            dialect = csv.excel
        rows = [r for r in csv.reader(handle, dialect) if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise InputError(f"{path}: expected a header row and at least one row of numbers")
    header = [c.strip() for c in rows[0]]
    time_col = None
    floors = []
    for j, name in enumerate(header):
        if name.lower() in _TIME_NAMES:
            time_col = j
            continue
        match = _FLOOR_COLUMN.match(name)
        if not match:
            raise InputError(f"{path}: the header of column {j + 1} is neither a time column "
                             "(t, time, time_s) nor a floor (floor_7, F7 or 7)")
        floors.append(int(match.group(1)))
    values = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"{path}: row {i} has {len(row)} values; expected {len(header)}")
        for j, cell in enumerate(row):
            try:
                values[i - 2, j] = float(cell)
            except ValueError:
                raise InputError(f"{path}: row {i}, column {j + 1}: not a number") from None
    force_cols = [j for j in range(len(header)) if j != time_col]
    time = values[:, time_col] if time_col is not None else None
    return values[:, force_cols].T, None, time, floors, {}


_FLOOR_COLUMN = re.compile(r"^(?:floor|f|dof)?[\s_\-]*(\d+)(?:\s*[\[(].*)?$", re.IGNORECASE)
