"""Command files: CSV, one-column TXT, HDF5, MATLAB .mat and RPC-III, written atomically.

:func:`write_command` and :func:`read_command` pick the format from ``fmt`` or the file suffix:

========  ==========================  ================================================
fmt       suffixes                    precision of a round trip
========  ==========================  ================================================
``csv``   .csv                        exact (samples printed with ``%.17g``)
``txt``   .txt (+ ``FILE.txt.json``)  ``%.9g``: relative error <= 5e-9 per sample
``h5``    .h5 .hdf5 .hdf              exact (float64 datasets)
``mat``   .mat                        exact (float64 matrix)
``rpc3``  .drv .rsp .rpc .rpc3        16-bit: error <= SCALE/2 = peak/65504 per sample
========  ==========================  ================================================

Every file records its sample count and the SHA-256 of its samples (:func:`~.signal.samples_sha256`
of the values its reader returns); every read checks them, so a truncated or corrupted file is
refused rather than played. Files of other tools, which record neither, are read unchecked.

A write goes to a temporary file in the target folder which is then renamed onto the target
(:mod:`.atomic`), so a file either appears complete or not at all; it never replaces an existing
file unless ``force=True``. With a ``rig``, the command is checked first
(:func:`~.rig.check_command`) and a :class:`~shakerdesign.core.limits.RigLimitError` is raised
before any file is created.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import warnings
from pathlib import Path

import numpy as np

from shakerdesign import __version__
from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import RigLimitError
from shakerdesign.core.readers import load_mat, read_text, time_step
from shakerdesign.export.atomic import publish, temp_beside
from shakerdesign.export.folders import in_staging_folder
from shakerdesign.export.rig import RigProfile, Violation, conform_command
from shakerdesign.export.signal import (
    CommandSignal,
    check_samples,
    metadata_from_json,
    metadata_to_json,
    samples_sha256,
)

FORMAT_NAME = "shakerdesign-command"
FORMAT_VERSION = 1

SUFFIXES = {
    "csv": (".csv",),
    "txt": (".txt",),
    "h5": (".h5", ".hdf5", ".hdf"),
    "mat": (".mat",),
    "rpc3": (".drv", ".rsp", ".rpc", ".rpc3"),
}
_ALIASES = {"hdf5": "h5", "ascii": "txt", "rpc": "rpc3", "drv": "rpc3", "rsp": "rpc3"}
# Recorded in every file: the sample count per channel and the SHA-256 of the samples.
N_KEY, SHA_KEY = "n_samples", "sha256"


def format_of(path, fmt: str | None = None) -> str:
    """The format name for ``path`` (``fmt`` if given, else from the suffix)."""
    path = Path(path)
    if path.is_dir():  # before the suffix: a folder has none, and "unknown suffix" misleads
        raise InputError(f"{path}: is a folder; expected a command file")
    suffix = path.suffix.lower()
    if fmt is not None:
        name = _ALIASES.get(fmt.lower(), fmt.lower())
        if name not in SUFFIXES:
            raise InputError(f"unknown command format {fmt!r}; expected one of "
                             f"{', '.join(SUFFIXES)}")
        for other, sfx in SUFFIXES.items():
            if other != name and suffix in sfx:
                raise InputError(f"{path}: suffix {suffix} is a {other} file but the format is "
                                 f"{name}; use a {'/'.join(SUFFIXES[name])} name")
        return name
    for name, sfx in SUFFIXES.items():
        if suffix in sfx:
            return name
    known = ", ".join(s for sfx in SUFFIXES.values() for s in sfx)
    raise InputError(f"{path}: unknown command file suffix {suffix or '(none)'!r}; expected "
                     f"one of {known}")


def sidecar_path(path) -> Path:
    """The JSON sidecar of a one-column TXT file: ``FILE.txt.json``."""
    path = Path(path)
    return path.with_name(path.name + ".json")


# ---------------------------------------------------------------------------------------------
# CSV


def _write_csv(signal: CommandSignal, fh) -> None:
    fh.write(f"# format: {FORMAT_NAME}\n")
    fh.write(f"# version: {FORMAT_VERSION}\n")
    fh.write(f"# fs_hz: {signal.fs!r}\n")
    fh.write(f"# t0_s: {signal.t0!r}\n")
    fh.write(f"# {N_KEY}: {signal.n_samples}\n")
    fh.write(f"# {SHA_KEY}: {samples_sha256(signal.data)}\n")  # %.17g reads back exactly
    fh.write(f"# metadata: {metadata_to_json(signal.metadata)}\n")
    for c in signal.channels:
        if "," in c or "[" in c or "\n" in c:
            raise InputError(f"CSV: channel name {c!r} may not contain ',', '[' or a newline")
    names = [f"{c} [{u}]" if u else c for c, u in zip(signal.channels, signal.units, strict=True)]
    fh.write(",".join(["time_s", *names]) + "\n")
    table = np.vstack([signal.time, signal.data]).T
    np.savetxt(fh, table, fmt="%.17g", delimiter=",")


_HEAD = re.compile(r"^\s*(?P<name>[^\[]*?)\s*(\[(?P<unit>[^\]]*)\])?\s*$")
_TIME_NAMES = {"time", "time_s", "t", "t_s", "time [s]", "time (s)", "time(s)", "seconds", "s"}


def _split_header(line: str):
    names, units = [], []
    for cell in line.split(","):
        m = _HEAD.match(cell.strip().strip('"'))
        if m is None:  # the pattern matches any cell; kept for the type checker
            raise InputError(f"header cell {cell!r} is not NAME [UNIT]")
        names.append(m.group("name").strip())
        units.append((m.group("unit") or "").strip())
    return names, units


def _is_numeric_row(line: str) -> bool:
    try:
        [float(c) for c in line.split(",")]
    except ValueError:
        return False
    return True


def _read_csv(path: Path) -> CommandSignal:
    text = read_text(path)
    lines = text.splitlines()
    info: dict[str, str] = {}
    header = None
    body_start = None
    last_comment = None
    for i, line in enumerate(lines):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            body = s[1:].strip()
            m = re.match(r"^([A-Za-z_][\w.]*)\s*:\s?(.*)$", body)
            if m and "," not in m.group(1):
                info[m.group(1)] = m.group(2)
            else:
                last_comment = body
            continue
        if _is_numeric_row(s):
            body_start = i
        else:
            header = s
            body_start = i + 1
        break
    if body_start is None:
        raise InputError(f"{path}: no data rows")
    if header is None and last_comment and "," in last_comment:
        header = last_comment  # numpy.savetxt(header=...) writes the header as a comment
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data": below
            table = np.loadtxt(io.StringIO("\n".join(lines[body_start:])), delimiter=",",
                               comments="#", ndmin=2, dtype=np.float64)
    except ValueError as exc:
        raise InputError(f"{path}: data rows are not numbers ({exc})") from None
    if table.size == 0:
        raise InputError(f"{path}: no data rows (only the header)")
    if table.shape[1] < 2:
        raise InputError(f"{path}: expected a time column and at least one channel, got "
                         f"{table.shape[1]} column(s)")
    n_cols = table.shape[1]
    if header is not None:
        names, units = _split_header(header)
        if len(names) != n_cols:
            raise InputError(f"{path}: header has {len(names)} columns but rows have {n_cols}")
        if names[0].lower() not in _TIME_NAMES and f"{names[0]} [{units[0]}]".lower() \
                not in _TIME_NAMES:
            raise InputError(f"{path}: first column {names[0]!r} should be the time in s "
                             f"(time_s)")
        names, units = names[1:], units[1:]
    else:
        names = [f"ch{i}" for i in range(1, n_cols)]
        units = [""] * (n_cols - 1)
    time = table[:, 0]
    if "fs_hz" in info:
        try:
            fs = float(info["fs_hz"])
        except ValueError:
            raise InputError(f"{path}: '# fs_hz:' is not a number: {info['fs_hz']!r}") from None
        if not (math.isfinite(fs) and fs > 0):
            raise InputError(f"{path}: '# fs_hz: {info['fs_hz']}': expected a sample rate > 0 Hz")
    else:
        fs = time_step(time, str(path)).fs_hz
    try:
        t0 = float(info["t0_s"]) if "t0_s" in info else float(time[0])
    except ValueError:
        raise InputError(f"{path}: '# t0_s:' is not a number: {info['t0_s']!r}") from None
    if not math.isfinite(t0):
        raise InputError(f"{path}: '# t0_s: {info['t0_s']}': expected a finite time in s")
    expected = t0 + np.arange(time.size) / fs
    worst = int(np.argmax(np.abs(time - expected))) if time.size else 0
    # 0.1 % of a step, as for a time column without fs_hz: catches an edited fs or t0 comment
    if time.size and abs(time[worst] - expected[worst]) > 1e-3 / fs + 1e-12 * abs(expected[worst]):
        raise InputError(f"{path}: time column disagrees with fs_hz {fs:g} Hz / t0_s {t0:g} s "
                         f"at data row {worst + 1} ({time[worst]:g} s, expected "
                         f"{expected[worst]:g} s)")
    metadata = metadata_from_json(info.get("metadata", ""), str(path))
    data = table[:, 1:].T.copy()
    check_samples(path, data, info.get(N_KEY), info.get(SHA_KEY),
                  ours=info.get("format") == FORMAT_NAME)
    return CommandSignal(data, fs, names, units, t0, metadata)


# ---------------------------------------------------------------------------------------------
# TXT: one column of numbers, with a JSON sidecar


def _write_txt(signal: CommandSignal, fh) -> str:
    """Write the samples to 9 digits; return the SHA-256 of the values a reader gets back."""
    if signal.n_channels != 1:
        raise InputError(f"TXT holds one channel; this command has {signal.n_channels} "
                         f"({', '.join(signal.channels)}); use csv, h5, mat or rpc3")
    text = np.char.mod("%.9g", signal.data[0])
    fh.write("\n".join(text.tolist()) + "\n")
    return samples_sha256(text.astype(np.float64))


def _txt_sidecar(signal: CommandSignal, sha256: str) -> str:
    return json.dumps({
        "format": FORMAT_NAME, "version": FORMAT_VERSION, "fs_hz": signal.fs,
        "channel": signal.channels[0], "unit": signal.units[0], "t0_s": signal.t0,
        N_KEY: signal.n_samples, SHA_KEY: sha256,
        "metadata": json.loads(metadata_to_json(signal.metadata)),
    }, indent=1) + "\n"


def _read_txt(path: Path, fs: float | None) -> CommandSignal:
    side = sidecar_path(path)
    info = {}
    if side.exists():
        try:
            info = json.loads(side.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(f"{side}: cannot read the sidecar ({exc})") from None
        if not isinstance(info, dict):
            raise InputError(f"{side}: expected a JSON object")
    if fs is None and "fs_hz" not in info:
        raise InputError(f"{path}: a one-column TXT has no sample rate; give `fs` or "
                         f"provide the sidecar {side.name}")
    if fs is not None and "fs_hz" in info and abs(float(info["fs_hz"]) - fs) > 1e-9 * fs:
        raise InputError(f"{path}: fs {fs:g} Hz given but the sidecar says "
                         f"{info['fs_hz']:g} Hz")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data": below
            x = np.loadtxt(path, dtype=np.float64, ndmin=1, comments="#")
    except ValueError as exc:
        raise InputError(f"{path}: expected one number per line ({exc})") from None
    if x.size == 0:
        raise InputError(f"{path}: no samples (expected one number per line)")
    if x.ndim != 1:
        raise InputError(f"{path}: expected one column, got {x.shape[1]}")
    if N_KEY in info and int(info[N_KEY]) != x.size:
        raise InputError(f"{path}: {x.size} samples but the sidecar {side.name} says "
                         f"{info[N_KEY]}: the file is truncated or was edited")
    check_samples(path, x, info.get(N_KEY), info.get(SHA_KEY),
                  ours=info.get("format") == FORMAT_NAME)
    md = info.get("metadata") or {}
    if not isinstance(md, dict):
        raise InputError(f"{side}: metadata must be a JSON object")
    return CommandSignal(x, fs if fs is not None else info["fs_hz"],
                         [info.get("channel", "command")], [info.get("unit", "")],
                         info.get("t0_s", 0.0), md)


# ---------------------------------------------------------------------------------------------
# HDF5


def _write_h5(signal: CommandSignal, path: Path) -> None:
    import h5py

    with h5py.File(path, "w") as f:
        f.attrs["format"] = FORMAT_NAME
        f.attrs["version"] = FORMAT_VERSION
        f.attrs["software"] = f"shakerdesign {__version__}"
        f.attrs["metadata"] = metadata_to_json(signal.metadata)
        f.attrs["channels"] = json.dumps(signal.channels)
        f.attrs[N_KEY] = signal.n_samples
        f.attrs[SHA_KEY] = samples_sha256(signal.data)
        g = f.create_group("command")
        for name, unit, x in zip(signal.channels, signal.units, signal.data, strict=True):
            if "/" in name or name in (".", ".."):
                raise InputError(f"HDF5: channel name {name!r} cannot be a dataset name")
            d = g.create_dataset(name, data=x)
            d.attrs["unit"] = unit
            d.attrs["fs_hz"] = signal.fs
            d.attrs["t0_s"] = signal.t0


def _attr(obj, key, default=None):
    v = obj.attrs.get(key, default)
    if isinstance(v, bytes):
        return v.decode("utf-8")
    if isinstance(v, np.ndarray) and v.size == 1:
        return v.item()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _read_h5(path: Path) -> CommandSignal:
    import h5py

    with h5py.File(path, "r") as f:
        if "command" not in f or not isinstance(f["command"], h5py.Group):
            raise InputError(f"{path}: no /command group of channel datasets")
        g = f["command"]
        names = [k for k, v in g.items() if isinstance(v, h5py.Dataset)]
        order = _attr(f, "channels")
        if order:
            listed = json.loads(order)
            if sorted(listed) != sorted(names):
                raise InputError(f"{path}: root attribute channels {listed} does not match the "
                                 f"datasets {names}")
            names = listed
        if not names:
            raise InputError(f"{path}: /command has no datasets")
        rows, units, fss, t0s = [], [], [], []
        for name in names:
            d = g[name]
            x = np.asarray(d[()], dtype=np.float64)
            if x.ndim != 1:
                raise InputError(f"{path}: /command/{name} must be 1-D, got shape {x.shape}")
            rows.append(x)
            units.append(str(_attr(d, "unit", "")))
            if "fs_hz" not in d.attrs:
                raise InputError(f"{path}: /command/{name} has no fs_hz attribute")
            fss.append(float(_attr(d, "fs_hz")))
            t0s.append(float(_attr(d, "t0_s", 0.0)))
        if len({x.size for x in rows}) != 1:
            raise InputError(f"{path}: channels of /command have different lengths "
                             f"{[x.size for x in rows]}")
        if len(set(fss)) != 1 or len(set(t0s)) != 1:
            raise InputError(f"{path}: channels of /command have different fs_hz or t0_s")
        metadata = metadata_from_json(_attr(f, "metadata", ""), str(path))
        data = np.vstack(rows)
        check_samples(path, data, _attr(f, N_KEY), _attr(f, SHA_KEY),
                      ours=_attr(f, "format") == FORMAT_NAME)
    return CommandSignal(data, fss[0], names, units, t0s[0], metadata)


# ---------------------------------------------------------------------------------------------
# MATLAB .mat


def _write_mat(signal: CommandSignal, path: Path) -> None:
    from scipy.io import savemat

    savemat(path, {
        "command": signal.data,
        "fs": signal.fs,
        "t0": signal.t0,
        "channels": np.array(signal.channels, dtype=object),
        "units": np.array(signal.units, dtype=object),
        "metadata_json": metadata_to_json(signal.metadata),
        "format": FORMAT_NAME,
        N_KEY: signal.n_samples,
        SHA_KEY: samples_sha256(signal.data),
    }, appendmat=False, do_compression=True, oned_as="row")


def _mat_strings(value, n: int, default: str) -> list[str]:
    if value is None:
        return [default] if n == 1 else [f"{default}{i}" for i in range(1, n + 1)]
    arr = np.asarray(value)
    if arr.dtype.kind in "US":
        if arr.ndim == 0:
            return [str(arr)]
        return [str(s).rstrip() for s in arr.ravel()]
    out = []
    for item in arr.ravel():
        item = np.asarray(item)
        out.append(str(item.ravel()[0]) if item.size else "")
    return out


def _read_mat(path: Path) -> CommandSignal:
    m = load_mat(path)
    if "command" not in m:
        raise InputError(f"{path}: no variable 'command' (n_channels x n_samples)")
    if "fs" not in m:
        raise InputError(f"{path}: no variable 'fs' (sample rate, Hz)")
    data = np.asarray(m["command"], dtype=np.float64)
    if data.ndim != 2:
        raise InputError(f"{path}: 'command' must be a matrix, got shape {data.shape}")
    channels = _mat_strings(m.get("channels"), 0, "") if "channels" in m else None
    if channels is not None and len(channels) != data.shape[0] \
            and len(channels) == data.shape[1]:
        data = data.T
    elif channels is None and data.shape[0] > data.shape[1]:
        data = data.T  # a MATLAB column vector / n x channels matrix: samples outnumber channels
    n = data.shape[0]
    if channels is None:
        channels = _mat_strings(None, n, "command" if n == 1 else "ch")
    units = _mat_strings(m.get("units"), n, "") if "units" in m else [""] * n
    fs = float(np.asarray(m["fs"]).ravel()[0])
    t0 = float(np.asarray(m["t0"]).ravel()[0]) if "t0" in m else 0.0
    md_text = _mat_strings(m.get("metadata_json"), 1, "")[0] if "metadata_json" in m else ""
    n_rec = int(np.asarray(m[N_KEY]).ravel()[0]) if N_KEY in m else None
    sha = _mat_strings(m.get(SHA_KEY), 1, "")[0] if SHA_KEY in m else None
    ours = "format" in m and _mat_strings(m.get("format"), 1, "")[0] == FORMAT_NAME
    check_samples(path, data, n_rec, sha, ours=ours)
    return CommandSignal(data, fs, channels, units, t0, metadata_from_json(md_text, str(path)))


# ---------------------------------------------------------------------------------------------
# dispatch, atomic writes


def _write_one(fmt: str, signal: CommandSignal, tmp: Path, target: Path) -> str | None:
    """Write ``signal`` to ``tmp``; for TXT return the samples' SHA-256 for the sidecar."""
    if fmt == "csv":
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            _write_csv(signal, fh)
    elif fmt == "txt":
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            return _write_txt(signal, fh)
    elif fmt == "h5":
        _write_h5(signal, tmp)
    elif fmt == "mat":
        _write_mat(signal, tmp)
    elif fmt == "rpc3":
        from shakerdesign.export.rpc3 import write_rpc3

        write_rpc3(signal, tmp, time_type="RESPONSE" if target.suffix.lower() == ".rsp"
                   else "DRIVE")
    return None


def write_command(signal: CommandSignal, path, fmt: str | None = None, *, force: bool = False,
                  rig: RigProfile | None = None) -> Path:
    """Write ``signal`` to ``path`` atomically, after checking it against ``rig``.

    Parameters
    ----------
    signal : CommandSignal
    path : path-like
        Target file; for ``txt`` the sidecar ``FILE.txt.json`` is written too.
    fmt : {'csv', 'txt', 'h5', 'mat', 'rpc3'}, optional
        Format; default from the suffix.
    force : bool
        Overwrite an existing file (else InputError naming it).
    rig : RigProfile, optional
        Limits to check first. With ``rig.resample`` the command is resampled to ``rig.fs_hz``
        before the check and the resampled command is written. ``metadata["rig"]`` records the
        profile. Samples must be finite even without a rig.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    RigLimitError
        The command breaks a limit; no file (not even a temporary one) was created.
    InputError
        Bad path, format or signal, or an existing file without ``force``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> signal = sd.CommandSignal(np.sin(np.linspace(0, np.pi, 101))[None, :], fs=100.0,
    ...                           channels=["hmd"], units=["m/s^2"])
    >>> path = sd.write_command(signal, pathlib.Path(tempfile.mkdtemp()) / "command.h5")
    >>> back = sd.read_command(path)
    >>> back.fs, back.data.shape, back.units
    (100.0, (1, 101), ['m/s^2'])
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder; expected a command file name (e.g. "
                         f"{path / 'command.csv'})")
    fmt = format_of(path, fmt)
    if signal.n_samples == 0:
        raise InputError(f"not writing {path}: the command has no samples")
    if rig is not None:
        signal, violations = conform_command(signal, rig)
        if violations:
            raise RigLimitError(violations, path=path)
        signal = signal.copy()
        signal.metadata["rig"] = rig.to_dict()
    else:
        bad = ~np.isfinite(signal.data)
        if bad.any():
            row, k = (int(i) for i in np.argwhere(bad)[0])
            raise RigLimitError([Violation(
                "finite", float(signal.data[row, k]), "finite", math.inf, signal.channels[row],
                signal.units[row], float(signal.time[k]), k,
                detail=f"{int(bad.sum())} non-finite sample(s), first {signal.data[row, k]}")],
                path=path)
    if not path.parent.is_dir():
        raise InputError(f"{path}: folder {path.parent} does not exist")
    targets = [path] + ([sidecar_path(path)] if fmt == "txt" else [])
    if not force:
        for p in targets:
            if p.exists():
                raise InputError(f"{p}: already exists; pass `force` to overwrite")
    with contextlib.ExitStack() as stack:
        tmps = [stack.enter_context(temp_beside(p)) for p in targets]
        try:
            sha = _write_one(fmt, signal, tmps[0], path)
            if fmt == "txt":
                tmps[1].write_text(_txt_sidecar(signal, str(sha)), encoding="utf-8")
        except OSError as exc:
            raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
        # the sidecar first: a TXT whose sidecar is missing cannot be played at the right fs
        published = []
        try:
            for tmp, target in reversed(list(zip(tmps, targets, strict=True))):
                publish(tmp, target, force)
                published.append(target)
        except BaseException:
            if not force:  # undo a half-published pair (a file appeared meanwhile)
                for target in published:
                    target.unlink(missing_ok=True)
            raise
    return path


def read_command(path, fmt: str | None = None, fs: float | None = None) -> CommandSignal:
    """Read a command file of any supported format.

    Parameters
    ----------
    path : path-like
    fmt : str, optional
        Format; default from the suffix (see :data:`SUFFIXES`).
    fs : float, optional
        Sample rate for a one-column TXT without sidecar (checked against it otherwise, and
        against the rate the other formats carry).

    Raises
    ------
    InputError
        Missing, unreadable or corrupt file, unknown suffix; one line naming the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> signal = sd.CommandSignal(np.zeros((1, 50)), fs=100.0, channels=["lms"], units=["N"])
    >>> path = sd.write_command(signal, pathlib.Path(tempfile.mkdtemp()) / "command.csv")
    >>> sd.read_command(path).channels
    ['lms']
    """
    path = Path(path)
    fmt = format_of(path, fmt)
    if not path.exists():
        raise InputError(f"{path}: file not found")
    if not path.is_file():
        raise InputError(f"{path}: not a file")
    if in_staging_folder(path):
        raise InputError(f"{path}: in the staging folder of a run that has not completed (it "
                         "is still being written or was killed); not a result: run it again")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: empty file (0 bytes); expected a {fmt} command file")
    try:
        if fmt == "txt":
            return _read_txt(path, fs)
        if fmt == "csv":
            signal = _read_csv(path)
        elif fmt == "h5":
            signal = _read_h5(path)
        elif fmt == "mat":
            signal = _read_mat(path)
        else:
            from shakerdesign.export.rpc3 import read_rpc3

            signal = read_rpc3(path)
        if fs is not None and abs(float(fs) - signal.fs) > 1e-9 * signal.fs:
            raise InputError(f"{path}: fs {float(fs):g} Hz given but the file plays at "
                             f"{signal.fs:g} Hz (only a one-column TXT without its sidecar "
                             "needs it)")
        return signal
    except InputError as exc:
        text = str(exc)
        if str(path) not in text:
            raise InputError(f"{path}: {text}") from None
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of a third-party reader is a bad file
        raise InputError(f"{path}: cannot read as {fmt} ({type(exc).__name__}: {exc})") \
            from None
