"""Command files: CSV, one-column TXT, HDF5, MATLAB .mat and RPC-III, written atomically.

:func:`write_command` and :func:`read_command` pick the format from ``fmt`` or the file suffix:

========  ==========================  ================================================
fmt       suffixes                    precision of a round trip
========  ==========================  ================================================
``csv``   .csv (+ ``FILE.csv.json``)  exact (samples printed in their shortest exact form)
``txt``   .txt (+ ``FILE.txt.json``)  ``%.9g``: relative error <= 5e-9 per sample
``h5``    .h5 .hdf5 .hdf              exact (float64 datasets)
``mat``   .mat                        exact (float64 N x 1 columns)
``rpc3``  .drv .rsp .rpc .rpc3        16-bit: error <= SCALE/2 = peak/65504 per sample
========  ==========================  ================================================

HDF5: ``/command/<channel>`` datasets (attributes ``unit``, ``fs_hz``, ``t0_s``) against the
dimension scale ``/time_s``. MAT: one N x 1 column per channel named for it and its unit
(:func:`mat_variable_names`, e.g. ``hmd_m_s2``) beside ``time_s``, with ``fs_hz``, ``t0_s``,
``channels``, ``units`` and ``variables`` saying what each column is (a file with the
``command`` matrix of channels x samples is read too). CSV and TXT: :mod:`.text`.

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
import json
import math
import re
from pathlib import Path

import numpy as np

from shakerdesign import __version__
from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import RigLimitError
from shakerdesign.core.readers import load_mat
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
from shakerdesign.export.text import (
    FORMAT_NAME,
    FORMAT_VERSION,
    N_KEY,
    SHA_KEY,
    SIDECAR_FORMATS,
    csv_sidecar,
    read_csv,
    read_txt,
    sidecar_path,
    txt_sidecar,
    write_csv,
    write_txt,
)

SUFFIXES = {
    "csv": (".csv",),
    "txt": (".txt",),
    "h5": (".h5", ".hdf5", ".hdf"),
    "mat": (".mat",),
    "rpc3": (".drv", ".rsp", ".rpc", ".rpc3"),
}
_ALIASES = {"hdf5": "h5", "ascii": "txt", "rpc": "rpc3", "drv": "rpc3", "rsp": "rpc3"}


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
        f.attrs["fs_hz"] = signal.fs
        f.attrs["t0_s"] = signal.t0
        # the time vector as an HDF5 dimension scale: HDFView, MATLAB's h5read, pandas and
        # xarray show each channel against it
        time = f.create_dataset("time_s", data=signal.time)
        time.attrs["unit"] = "s"
        time.make_scale("time_s")
        g = f.create_group("command")
        for name, unit, x in zip(signal.channels, signal.units, signal.data, strict=True):
            if "/" in name or name in (".", ".."):
                raise InputError(f"HDF5: channel name {name!r} cannot be a dataset name")
            d = g.create_dataset(name, data=x)
            d.attrs["unit"] = unit
            d.attrs["fs_hz"] = signal.fs
            d.attrs["t0_s"] = signal.t0
            d.dims[0].attach_scale(time)


def _check_time(path: Path, name: str, time: np.ndarray, fs: float, t0: float, n: int) -> None:
    """Refuse a file's time vector that is not ``t0 + k / fs`` for its ``n`` samples."""
    time = time.ravel()
    if time.size != n:
        raise InputError(f"{path}: {name} has {time.size} times for {n} samples: the file was "
                         "edited; write it again from the design")
    bad = ~(np.abs(time - (t0 + np.arange(n) / fs)) <= 1e-3 / fs + 1e-12 * np.abs(time))
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(f"{path}: {name}[{k}] = {time[k]:g} s but fs_hz {fs:g} Hz and t0_s "
                         f"{t0:g} s put sample {k} at {t0 + k / fs:g} s: the file was edited "
                         "or is corrupt")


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
        if isinstance(f.get("time_s"), h5py.Dataset):
            _check_time(path, "/time_s", np.asarray(f["time_s"][()], dtype=np.float64),
                        fss[0], t0s[0], data.shape[1])
        check_samples(path, data, _attr(f, N_KEY), _attr(f, SHA_KEY),
                      ours=_attr(f, "format") == FORMAT_NAME)
    return CommandSignal(data, fss[0], names, units, t0s[0], metadata)


# ---------------------------------------------------------------------------------------------
# MATLAB .mat


_MAT_NAME = re.compile(r"[^A-Za-z0-9_]+")


def mat_variable_names(signal: CommandSignal) -> list[str]:
    """A MATLAB variable name per channel: the channel and its unit, ``hmd`` in ``m/s^2`` ->
    ``hmd_m_s2``, ``5:acceleration`` -> ``floor5_acceleration_m_s2`` (letters, digits and
    ``_``, a letter first, at most 63 characters, unique)."""
    out: list[str] = []
    for channel, unit in zip(signal.channels, signal.units, strict=True):
        text = f"{channel}_{unit.replace('^', '')}" if unit else channel
        name = _MAT_NAME.sub("_", text).strip("_") or "channel"
        if not name[0].isalpha():
            name = ("floor" if name[0].isdigit() else "ch_") + name
        name, base, k = name[:63], name[:60], 2
        while name in out or name in _MAT_RESERVED:
            name, k = f"{base}_{k}", k + 1
        out.append(name)
    return out


#: Variables of a .mat command file besides the channels' (a channel never takes these names).
_MAT_RESERVED = frozenset({"time_s", "fs_hz", "t0_s", "channels", "units", "variables",
                           "metadata_json", "format", "version", "software", N_KEY, SHA_KEY})


def _write_mat(signal: CommandSignal, path: Path) -> None:
    """One N x 1 column per channel, named by :func:`mat_variable_names`, beside ``time_s``
    (N x 1), the scalars ``fs_hz`` and ``t0_s``, and the strings and cell arrays that say what
    each column is: ``channels``, ``units``, ``variables`` (the column of each channel)."""
    from scipy.io import savemat

    variables = mat_variable_names(signal)
    columns = {v: x[:, None] for v, x in zip(variables, signal.data, strict=True)}
    savemat(path, {
        "time_s": signal.time[:, None],
        **columns,
        "fs_hz": signal.fs,
        "t0_s": signal.t0,
        "channels": np.array(signal.channels, dtype=object),
        "units": np.array(signal.units, dtype=object),
        "variables": np.array(variables, dtype=object),
        "metadata_json": metadata_to_json(signal.metadata),
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "software": f"shakerdesign {__version__}",
        N_KEY: signal.n_samples,
        SHA_KEY: samples_sha256(signal.data),
    }, appendmat=False, do_compression=True, oned_as="column")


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


def _read_mat_columns(path: Path, m: dict) -> CommandSignal:
    """A file of :func:`_write_mat`: the channels' N x 1 columns, named in ``variables``."""
    variables = _mat_strings(m["variables"], 0, "")
    missing = [v for v in variables if v not in m]
    if missing:
        raise InputError(f"{path}: no variable {missing[0]!r} (listed in 'variables')")
    for key in ("fs_hz", "channels"):
        if key not in m:
            raise InputError(f"{path}: no variable {key!r}")
    cols = [np.asarray(m[v], dtype=np.float64).ravel() for v in variables]
    if len({c.size for c in cols}) > 1:
        raise InputError(f"{path}: the columns {variables} have different lengths "
                         f"{[c.size for c in cols]}")
    data = np.vstack(cols) if cols else np.zeros((0, 0))
    channels = _mat_strings(m["channels"], 0, "")
    units = _mat_strings(m["units"], 0, "") if "units" in m else [""] * len(channels)
    fs = float(np.asarray(m["fs_hz"]).ravel()[0])
    t0 = float(np.asarray(m["t0_s"]).ravel()[0]) if "t0_s" in m else 0.0
    md_text = _mat_strings(m.get("metadata_json"), 1, "")[0] if "metadata_json" in m else ""
    n_rec = int(np.asarray(m[N_KEY]).ravel()[0]) if N_KEY in m else None
    sha = _mat_strings(m.get(SHA_KEY), 1, "")[0] if SHA_KEY in m else None
    ours = "format" in m and _mat_strings(m.get("format"), 1, "")[0] == FORMAT_NAME
    check_samples(path, data, n_rec, sha, ours=ours)
    if "time_s" in m:
        _check_time(path, "time_s", np.asarray(m["time_s"], dtype=np.float64), fs, t0,
                    data.shape[1])
    return CommandSignal(data, fs, channels, units, t0, metadata_from_json(md_text, str(path)))


def _read_mat(path: Path) -> CommandSignal:
    m = load_mat(path)
    if "variables" in m:
        return _read_mat_columns(path, m)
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
    """Write ``signal`` to ``tmp``; for CSV and TXT return the samples' SHA-256 for the
    sidecar."""
    if fmt == "csv":
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            return write_csv(signal, fh)
    elif fmt == "txt":
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            return write_txt(signal, fh)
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
    targets = [path] + ([sidecar_path(path)] if fmt in SIDECAR_FORMATS else [])
    if not force:
        for p in targets:
            if p.exists():
                raise InputError(f"{p}: already exists; pass `force` to overwrite")
    with contextlib.ExitStack() as stack:
        tmps = [stack.enter_context(temp_beside(p)) for p in targets]
        try:
            sha = _write_one(fmt, signal, tmps[0], path)
            if fmt in SIDECAR_FORMATS:
                side = txt_sidecar if fmt == "txt" else csv_sidecar
                tmps[1].write_text(side(signal, str(sha)), encoding="utf-8")
        except OSError as exc:
            raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
        # the sidecar first: a TXT whose sidecar is missing cannot be played at the right fs,
        # a CSV without it is read as another tool's (its rig profile unknown)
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


#: The fastest rate a command file may say it is played at: far above any shaker controller's
#: DAC (kHz); a header that says more is corrupt (a DELTA_T of 1e-300 s).
MAX_COMMAND_FS_HZ = 1e6


def _playable(path: Path, signal: CommandSignal) -> CommandSignal:
    """``signal`` if a rig could play it: at least one sample, at a rate a controller has."""
    if signal.n_samples == 0:
        raise InputError(f"{path}: the command has no samples")
    if signal.fs > MAX_COMMAND_FS_HZ:
        raise InputError(f"{path}: sample rate {signal.fs:.4g} Hz (dt {1.0 / signal.fs:.4g} s); "
                         f"a command file plays at most {MAX_COMMAND_FS_HZ:g} Hz: corrupt "
                         "header?")
    return signal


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
            return _playable(path, read_txt(path, fs))
        if fmt == "csv":
            signal = read_csv(path)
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
        return _playable(path, signal)
    except InputError as exc:
        text = str(exc)
        if str(path) not in text:
            raise InputError(f"{path}: {text}") from None
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of a third-party reader is a bad file
        raise InputError(f"{path}: cannot read as {fmt} ({type(exc).__name__}: {exc})") \
            from None
