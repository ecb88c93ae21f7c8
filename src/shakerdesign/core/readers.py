"""One reader layer for numeric files: .txt/.csv tables, .npy, .npz, MATLAB .mat and HDF5.

Models (M, C, K), loads (wind forces, ground motions) and command files all read numbers from the
same kinds of files; this module is where the file is opened and every failure becomes one
:class:`~shakerdesign.core.errors.InputError` naming the file, the line or the variable and what was
expected. Units are not converted here: the callers do that, at the edge, with
:mod:`shakerdesign.core.units`.

A file with several arrays is named ``FILE.mat:VARIABLE``, ``FILE.h5:/group/dataset`` or
``FILE.npz:NAME`` (:func:`split_spec`).
"""

from __future__ import annotations

import math
import re
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError

#: Suffixes of containers that hold named arrays.
CONTAINER_SUFFIXES = (".mat", ".h5", ".hdf5", ".npz")
#: Relative jitter of a time column's steps still counted as uniform sampling: printed times
#: (e.g. ``%.3f`` at 1 kHz) jitter far less than a thousandth of a step.
TIME_STEP_RTOL = 1e-3


def split_spec(spec) -> tuple[Path, str | None]:
    """``FILE:VARIABLE`` / ``FILE:/dataset`` -> (path, name); a plain path -> (path, None)."""
    text = str(spec)
    for suffix in CONTAINER_SUFFIXES:
        idx = text.lower().find(suffix + ":")
        if idx >= 0:
            cut = idx + len(suffix)
            return Path(text[:cut]), text[cut + 1:] or None
    return Path(text), None


#: The largest text input read (a record of 10 million samples at 20 characters each).
MAX_TEXT_BYTES = 200_000_000
# "0,0123" or "-1,5e-3": a number written with a decimal comma, which the comma separator would
# split into two numbers.
_DECIMAL_COMMA = re.compile(r"^\s*[-+]?\d+,\d+([eE][-+]?\d+)?\s*$")


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def read_rows(path, *, skip_header: int = 0, comment: str = "#") -> list[tuple[int, list[float]]]:
    """Numbers of a text file, line by line: ``[(line_no, [values...]), ...]`` (1-based lines).

    Commas and whitespace both separate entries; ``comment`` starts a comment; blank lines are
    skipped. A token that is not a number, or is NaN/inf, is an InputError naming file, line and
    entry, never the token itself: a wrong file given as a record may hold anything (a key, a
    password), and an error message is printed and logged.
    """
    path = Path(path)
    text = read_text(path)
    no_point = "." not in text
    rows: list[tuple[int, list[float]]] = []
    for line_no, line in enumerate(text.splitlines()[skip_header:], start=skip_header + 1):
        body = line.split(comment, 1)[0]
        cells = body.split()
        # "0,01 0,02" (commas inside blank-separated cells), or commas in a file without a
        # single decimal point, or a ";" separator: numbers written with a decimal comma
        if ";" in body or (cells and all(_DECIMAL_COMMA.match(c) for c in cells)
                           and (len(cells) > 1 or no_point)):
            raise InputError(f"{path}: line {line_no}: looks like numbers with a decimal comma; "
                             "write them with a decimal point")
        tokens = body.replace(",", " ").split()
        if not tokens:
            continue
        values = []
        for entry, tok in enumerate(tokens, start=1):
            if not _is_float(tok):
                hint = (f" (a header line? skip {line_no} line(s) with skip_header = {line_no})"
                        if not rows else "")
                raise InputError(f"{path}: line {line_no}, entry {entry}: not a number{hint}")
            value = float(tok)
            if not math.isfinite(value):
                raise InputError(f"{path}: line {line_no}, entry {entry}: NaN or infinity, not a "
                                 "finite number")
            values.append(value)
        rows.append((line_no, values))
    return rows


def read_text(path) -> str:
    """A text file's contents; InputError for a missing file, a folder or binary content."""
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if path.is_dir():
        raise InputError(f"{path}: is a folder; expected a text file")
    if not stat.S_ISREG(st.st_mode):  # /dev/zero never ends, a FIFO waits for a writer
        raise InputError(f"{path}: not a regular file (a device, FIFO or socket); expected a "
                         "text file")
    if st.st_size > MAX_TEXT_BYTES:
        raise InputError(f"{path}: {st.st_size / 1e6:.0f} MB; a text input holds at most "
                         f"{MAX_TEXT_BYTES / 1e6:.0f} MB")
    try:
        return path.read_text(encoding="utf-8-sig")  # an editor's byte-order mark is not content
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder; expected a text file") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (binary content)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None


def read_toml(path, what: str = "TOML file") -> dict:
    """A TOML file's tables: the one reader of job, rig, device, grid and building files.

    InputError naming the file (and ``what`` it should be) when it is missing, a folder,
    binary, unreadable or not valid TOML.
    """
    import tomllib

    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: {what} not found")
    if path.is_dir():
        raise InputError(f"{path}: is a folder; expected a {what} (TOML)")
    text = read_text(path)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:  # arrays or inline tables nested thousands deep
        raise InputError(f"{path}: not a {what}: values nested too deep to read") from None


def read_json_object(path, what: str = "JSON file",
                     not_object: str = "expected a JSON object") -> dict:
    """A JSON file holding one object: the reader of ``modes.json`` and ``actuator.json``.

    InputError naming the file when it is missing (``what`` not found), a folder, binary,
    unreadable, not valid JSON, or valid JSON that is not an object (``not_object``).
    """
    import json

    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: {what} not found")
    try:
        doc = json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: {not_object}")
    return doc


def read_table(path, *, skip_header: int = 0) -> np.ndarray:
    """A rectangular text table (rows x columns); InputError naming the first ragged line."""
    path = Path(path)
    rows = read_rows(path, skip_header=skip_header)
    if not rows:
        raise InputError(f"{path}: no numbers found (the file is empty or only comments)")
    width = len(rows[0][1])
    for line_no, values in rows:
        if len(values) != width:
            raise InputError(f"{path}: line {line_no} has {len(values)} values; expected "
                             f"{width} like the first row")
    return np.array([values for _, values in rows], dtype=float)


def load_mat(path) -> dict[str, np.ndarray]:
    """Every variable of a MATLAB v4-v7.2 file (scipy.io), without the ``__header__`` entries."""
    import scipy.io

    path = Path(path)
    try:
        contents = scipy.io.loadmat(path)
    except NotImplementedError:
        raise InputError(f"{path}: MATLAB v7.3 (HDF5) file: save it with -v7 (or read it as "
                         "HDF5)") from None
    except (ValueError, TypeError, OSError) as exc:
        raise InputError(f"{path}: not a MATLAB file scipy can read ({exc})") from None
    return {k: v for k, v in contents.items() if not k.startswith("__")}


def load_npz(path) -> dict[str, np.ndarray]:
    """Every array of a ``.npz`` file (no pickles)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as contents:
            return {k: contents[k] for k in contents.keys()}
    except (ValueError, OSError) as exc:
        raise InputError(f"{path}: not a .npz file numpy can read ({exc})") from None


def load_h5(path) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
    """Every dataset of an HDF5 file, by path without the leading ``/``, and the attributes of
    the file (key ``""``) and of each dataset."""
    import h5py

    path = Path(path)
    datasets: dict[str, np.ndarray] = {}
    attrs: dict[str, dict] = {}
    try:
        with h5py.File(path, "r") as handle:
            attrs[""] = dict(handle.attrs)

            def visit(key, obj):
                if isinstance(obj, h5py.Dataset):
                    datasets[key] = obj[()]
                    attrs[key] = dict(obj.attrs)

            handle.visititems(visit)
    except OSError as exc:
        raise InputError(f"{path}: not an HDF5 file h5py can read ({exc})") from None
    return datasets, attrs


def _read_mat(path: Path, name: str | None, what: str) -> np.ndarray:
    contents = load_mat(path)
    names = list(contents)
    if name is None:
        if len(names) == 1:
            return contents[names[0]]
        raise InputError(f"{path}: name the {what} variable as FILE.mat:VARIABLE (found: "
                         f"{', '.join(names) or 'none'})")
    if name not in contents:
        raise InputError(f"{path}: no variable {name!r}; found {', '.join(names) or 'none'}")
    return contents[name]


def _read_h5(path: Path, name: str | None, what: str) -> np.ndarray:
    import h5py

    with h5py.File(path, "r") as handle:
        if name is None:
            datasets: list[str] = []
            handle.visititems(lambda key, obj: datasets.append(key)
                              if isinstance(obj, h5py.Dataset) else None)
            if len(datasets) == 1:
                return handle[datasets[0]][()]
            raise InputError(f"{path}: name the {what} dataset as FILE.h5:/dataset (found: "
                             f"{', '.join('/' + d for d in datasets) or 'none'})")
        if name not in handle or not isinstance(handle[name], h5py.Dataset):
            raise InputError(f"{path}: no dataset {name!r}")
        return handle[name][()]


def _read_npz(path: Path, name: str | None, what: str) -> np.ndarray:
    contents = load_npz(path)
    keys = list(contents)
    if name is None:
        if len(keys) != 1:
            raise InputError(f"{path}: name the {what} array as FILE.npz:NAME "
                             f"(found: {', '.join(keys)})")
        name = keys[0]
    if name not in keys:
        raise InputError(f"{path}: no array {name!r}; found {', '.join(keys)}")
    return contents[name]


def read_array(spec, *, what: str = "array") -> np.ndarray:
    """The numbers of a file as a float array, whatever its kind.

    Parameters
    ----------
    spec : str or path
        ``FILE.txt``/``.csv``/``.dat`` (whitespace or comma separated, ``#`` comments),
        ``FILE.npy``, ``FILE.npz[:NAME]``, ``FILE.mat[:VARIABLE]`` (MATLAB v4-v7.2 via
        scipy.io), ``FILE.h5[:/dataset]`` (HDF5). The name may be left out when the container
        holds one array.
    what : str
        What the array is, for the messages ("stiffness matrix", "wind forces").

    Returns
    -------
    ndarray
        float64, as stored (a text file gives rows x columns).
    """
    path, name = split_spec(spec)
    if not path.exists():
        raise InputError(f"{path}: {what} file not found")
    if path.is_dir():
        raise InputError(f"{path}: is a folder; expected a {what} file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: empty file (0 bytes); expected a {what}")
    suffix = path.suffix.lower()
    try:
        if suffix == ".mat":
            values = _read_mat(path, name, what)
        elif suffix in (".h5", ".hdf5"):
            values = _read_h5(path, name, what)
        elif suffix == ".npy":
            values = np.load(path, allow_pickle=False)
        elif suffix == ".npz":
            values = _read_npz(path, name, what)
        else:
            values = read_table(path)
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of a third-party reader is a bad file
        raise InputError(f"{path}: cannot read the {what} ({type(exc).__name__}: {exc})") \
            from None
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{path}: the {what} is not numeric") from None


@dataclass(frozen=True)
class TimeStep:
    """The sampling of a uniformly sampled time column: step ``dt_s`` and start ``t0_s``."""

    dt_s: float
    t0_s: float

    @property
    def fs_hz(self) -> float:
        """Sample rate, rounded to 9 significant digits (printed times carry no more)."""
        return float(f"{1.0 / self.dt_s:.9g}")


def is_time_column(values: np.ndarray) -> bool:
    """True when ``values`` increase in equal steps (within :data:`TIME_STEP_RTOL`)."""
    values = np.asarray(values, dtype=float)
    if values.size < 3:
        return False
    steps = np.diff(values)
    dt = (values[-1] - values[0]) / (values.size - 1)
    return bool(dt > 0 and np.max(np.abs(steps - dt)) <= TIME_STEP_RTOL * dt)


def time_step(time: np.ndarray, where: str, *, first_row: int = 1) -> TimeStep:
    """The step of a uniformly sampled time column (s); InputError naming the worst row.

    ``first_row`` is the row (or line) number of ``time[0]`` in the file, for the message.
    """
    time = np.asarray(time, dtype=float)
    if time.size < 2:
        raise InputError(f"{where}: need at least 2 rows to get the sample rate from the time "
                         "column")
    steps = np.diff(time)
    dt = (time[-1] - time[0]) / (time.size - 1)
    if not dt > 0:
        raise InputError(f"{where}: the time column does not increase "
                         f"({time[0]:g} s to {time[-1]:g} s)")
    k = int(np.argmax(np.abs(steps - dt)))
    if abs(steps[k] - dt) > TIME_STEP_RTOL * dt:
        raise InputError(f"{where}: time column is not uniformly sampled: step {steps[k]:g} s "
                         f"at row {first_row + k + 1}, mean step {dt:g} s")
    return TimeStep(float(dt), float(time[0]))


def check_time_step(step: TimeStep, dt_s: float, where: str) -> None:
    """Refuse a time column whose step is not the ``dt_s`` the caller was told."""
    if abs(step.dt_s - dt_s) > TIME_STEP_RTOL * dt_s:
        raise InputError(
            f"{where}: the time column steps {step.dt_s:.6g} s ({1 / step.dt_s:.6g} Hz) but dt "
            f"is {dt_s:.6g} s ({1 / dt_s:.6g} Hz): the record was resampled or dt is wrong; "
            "give the time column's dt, or leave dt out to take it from the time column")


#: File forms a sparse matrix is read from (:func:`read_sparse`).
SPARSE_FORMS = ".mtx (Matrix Market), .npz (scipy.sparse.save_npz), .mat:VARIABLE, .h5:/group (CSR)"


def _sparse_h5(path: Path, name: str | None, what: str):
    import h5py
    import scipy.sparse as sp

    try:
        with h5py.File(path, "r") as f:
            node = f[name or "/"]
            if not isinstance(node, h5py.Group) or not {"data", "indices", "indptr"} <= set(node):
                raise InputError(f"{path}:{name or '/'}: {what}: expected a group with the CSR "
                                 "datasets data, indices, indptr (and a shape attribute)")
            data, indices, indptr = (np.asarray(node[k]) for k in ("data", "indices", "indptr"))
            shape = node.attrs.get("shape")
            if shape is None and "shape" in node:
                shape = np.asarray(node["shape"])
    except (OSError, KeyError) as exc:
        raise InputError(f"{path}: {what}: cannot read {name or '/'} ({exc})") from None
    n = indptr.size - 1
    shape = (n, n) if shape is None else tuple(int(s) for s in shape)
    return sp.csr_matrix((data, indices, indptr), shape=shape)


def read_sparse(spec, *, what: str = "matrix"):
    """A sparse matrix (scipy CSR, float64) from one of :data:`SPARSE_FORMS`.

    ``FILE.mtx`` is Matrix Market (``symmetric`` storage is expanded); ``FILE.npz`` is what
    ``scipy.sparse.save_npz`` writes; ``FILE.mat:VARIABLE`` a MATLAB sparse (or dense)
    variable; ``FILE.h5:/group`` a group with CSR datasets ``data``, ``indices``, ``indptr`` and
    a ``shape`` attribute. A dense array in any form :func:`read_array` reads is taken too.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import scipy.io, scipy.sparse as sp
    >>> from shakerdesign.core.readers import read_sparse
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "K.mtx"
    >>> scipy.io.mmwrite(str(path), sp.diags([2.0, 3.0]).tocsr())
    >>> read_sparse(str(path)).toarray().tolist()
    [[2.0, 0.0], [0.0, 3.0]]
    """
    import scipy.io as sio
    import scipy.sparse as sp

    path, name = split_spec(spec)
    if not path.is_file():
        raise InputError(f"{path}: {what}: no such file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".mtx":
            a = sio.mmread(str(path))
        elif suffix == ".npz" and name is None:
            try:
                a = sp.load_npz(path)
            except (ValueError, KeyError):
                a = read_array(spec, what=what)
        elif suffix == ".mat":
            if not name:
                raise InputError(f"{path}: {what}: name the variable, {path.name}:VARIABLE")
            content = sio.loadmat(str(path))
            if name not in content:
                raise InputError(f"{path}: {what}: no variable {name!r}")
            a = content[name]
        elif suffix in (".h5", ".hdf5"):
            a = _sparse_h5(path, name, what)
        else:
            a = read_array(spec, what=what)
    except (ValueError, OSError) as exc:
        raise InputError(f"{path}: {what}: cannot read it as a sparse matrix ({exc}); "
                         f"expected {SPARSE_FORMS}") from None
    a = sp.csr_matrix(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise InputError(f"{path}: {what}: shape {a.shape} is not square")
    if a.nnz and not np.all(np.isfinite(a.data)):
        raise InputError(f"{path}: {what}: has entries that are not finite")
    return a
