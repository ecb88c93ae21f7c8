"""CSV and one-column TXT command files: the samples in a plain table, the rest in a sidecar.

A CSV is one header row (``time_s,NAME [UNIT],...``) and one row per sample, the time printed
to the sample's resolution (:func:`time_decimals`): what a spreadsheet, LabVIEW's *Read
Delimited Spreadsheet* or a controller's CSV import (one header line) takes as it is. The sample
rate, ``t0``, the sample count and SHA-256 and the design's provenance are in the JSON sidecar
``FILE.csv.json`` (``FILE.txt.json`` for TXT). A CSV with a ``# key: value`` comment header (an
older writer's, or a hand-made file's) is read as well; one with neither is another tool's table,
its rate taken from its time column and its samples unchecked.
"""

from __future__ import annotations

import io
import json
import math
import re
import warnings
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.readers import read_text, time_step
from shakerdesign.export.signal import (
    CommandSignal,
    check_samples,
    metadata_from_json,
    metadata_to_json,
    samples_sha256,
)

FORMAT_NAME = "shakerdesign-command"
FORMAT_VERSION = 1
#: Formats whose rate, t0, checksum and provenance are in a JSON sidecar ``FILE.SUFFIX.json``.
SIDECAR_FORMATS = ("csv", "txt")
# Recorded in every file: the sample count per channel and the SHA-256 of the samples.
N_KEY, SHA_KEY = "n_samples", "sha256"


def sidecar_path(path) -> Path:
    """The JSON sidecar of a CSV or one-column TXT file: ``FILE.csv.json``, ``FILE.txt.json``."""
    path = Path(path)
    return path.with_name(path.name + ".json")


# ---------------------------------------------------------------------------------------------
# CSV


def time_decimals(signal: CommandSignal) -> int | None:
    """The fewest decimals that print every sample time of ``signal`` to within 1e-6 of a step.

    At 100 Hz from t0 = -42.5 s that is 2 (``-42.50``, ``-42.49``, ...): the time column a
    spreadsheet or a controller's import shows, exact to the sample. None when no fixed number
    of decimals up to 12 does (a rate above about 2 MHz): the times are then printed in full.
    """
    t = signal.time
    tol = 1e-6 / signal.fs
    for d in range(13):
        if t.size == 0 or float(np.max(np.abs(np.round(t, d) - t))) <= tol:
            return d
    return None


def channel_descriptions(signal: CommandSignal) -> dict[str, str]:
    """What each channel is, for a CSV column's header (``command (moving-mass absolute
    acceleration) [m/s^2]``): ``metadata["channel_quantities"]`` (channel -> words), and for a
    one-channel command ``metadata["command_quantity"]``. Words a CSV cell cannot hold are left
    out."""
    md = signal.metadata
    given = dict(md.get("channel_quantities") or {})
    if signal.n_channels == 1 and isinstance(md.get("command_quantity"), str):
        given.setdefault(signal.channels[0], md["command_quantity"])
    return {c: str(w) for c, w in given.items() if c in signal.channels and isinstance(w, str)
            and w and not any(ch in w for ch in ',[]()"\n')}


def write_csv(signal: CommandSignal, fh) -> str:
    """A plain table: one header row ``time_s,NAME [UNIT],...`` and one row per sample.

    No comment lines, so that a spreadsheet or a controller's CSV import (one header line) takes
    it as it is; the rate, t0, sample count, SHA-256 and provenance go to the sidecar
    ``FILE.csv.json`` (:func:`csv_sidecar`). Samples are printed in the shortest form that
    reads back to the same float64 (``repr``); returns their SHA-256.
    """
    for c in signal.channels:
        if "," in c or "[" in c or "\n" in c:
            raise InputError(f"CSV: channel name {c!r} may not contain ',', '[' or a newline")
    what = channel_descriptions(signal)
    names = [(f"{c} ({what[c]})" if c in what else c) + (f" [{u}]" if u else "")
             for c, u in zip(signal.channels, signal.units, strict=True)]
    fh.write(",".join(["time_s", *names]) + "\n")
    d = time_decimals(signal)
    t = signal.time
    times = [repr(x) for x in t.tolist()] if d is None else \
        np.char.mod(f"%.{d}f", np.round(t, d) + 0.0).tolist()  # + 0.0: no "-0.00"
    for when, row in zip(times, signal.data.T.tolist(), strict=True):
        fh.write(when + "," + ",".join(map(repr, row)) + "\n")
    return samples_sha256(signal.data)


def csv_sidecar(signal: CommandSignal, sha256: str) -> str:
    return json.dumps({
        "format": FORMAT_NAME, "version": FORMAT_VERSION, "fs_hz": signal.fs,
        "t0_s": signal.t0, "time_column": "time_s", "channels": list(signal.channels),
        "units": list(signal.units), N_KEY: signal.n_samples, SHA_KEY: sha256,
        "metadata": json.loads(metadata_to_json(signal.metadata)),
    }, indent=1) + "\n"


def _our_csv_sidecar(path: Path) -> dict:
    """The sidecar ``FILE.csv.json`` shakerdesign wrote beside ``path`` ({} when there is none,
    or it is another tool's JSON)."""
    side = sidecar_path(path)
    if not side.is_file():
        return {}
    try:
        info = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{side}: cannot read the sidecar of {path.name} ({exc})") from None
    if not isinstance(info, dict) or info.get("format") != FORMAT_NAME:
        return {}
    return info


_HEAD = re.compile(r"^\s*(?P<name>[^\[]*?)\s*(\[(?P<unit>[^\]]*)\])?\s*$")
_DESCRIPTION = re.compile(r"\s+\([^()]*\)$")
_TIME_NAMES = {"time", "time_s", "t", "t_s", "time [s]", "time (s)", "time(s)", "seconds", "s"}


def _split_header(line: str):
    names, units = [], []
    for cell in line.split(","):
        m = _HEAD.match(cell.strip().strip('"'))
        if m is None:  # the pattern matches any cell; kept for the type checker
            raise InputError(f"header cell {cell!r} is not NAME [UNIT]")
        # the writer's "NAME (what it is) [UNIT]": the description is not part of the name
        names.append(_DESCRIPTION.sub("", m.group("name").strip()))
        units.append((m.group("unit") or "").strip())
    return names, units


def _is_numeric_row(line: str) -> bool:
    try:
        [float(c) for c in line.split(",")]
    except ValueError:
        return False
    return True


def _scan(lines: list[str]):
    """The ``# key: value`` comments, the header row (None without one), the first data row."""
    info: dict[str, str] = {}
    header = last_comment = None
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
        if not _is_numeric_row(s):
            return info, s, i + 1
        if last_comment and "," in last_comment:
            header = last_comment  # numpy.savetxt(header=...) writes the header as a comment
        return info, header, i
    return info, header, None


def _sidecar_channels(path: Path, side: dict, names: list[str], units: list[str]):
    """The sidecar's channels and units, after checking the header row shows them (a cell is
    ``NAME [UNIT]`` or ``NAME (what it is) [UNIT]``)."""
    where = sidecar_path(path)
    channels, sunits = side.get("channels"), side.get("units")
    if not (isinstance(channels, list) and isinstance(sunits, list)
            and len(channels) == len(sunits) == len(names)):
        raise InputError(f"{where}: lists {channels!r} as channels but {path.name} has "
                         f"{len(names)} data columns: one of the two was edited")
    for k, (name, unit, c, u) in enumerate(zip(names, units, channels, sunits, strict=True)):
        if unit != u or not (name == c or (name.startswith(f"{c} (") and name.endswith(")"))):
            raise InputError(f"{path}: column {k + 2} is {name!r} [{unit}] but the sidecar "
                             f"{where.name} says {c!r} [{u}]: one of the two was edited")
    return [str(c) for c in channels], [str(u) for u in sunits]


def _number(info: dict, key: str, label: str, path: Path) -> float:
    try:
        return float(info[key])
    except ValueError:
        raise InputError(f"{path}: {label} is not a number: {info[key]!r}") from None


def read_csv(path: Path) -> CommandSignal:
    lines = read_text(path).splitlines()
    info, header, body_start = _scan(lines)
    if body_start is None:
        raise InputError(f"{path}: no data rows")
    # a file written with its sidecar has no comment header; one with a header (an older
    # writer's) has no sidecar: either gives the rate, t0, count, SHA-256 and provenance
    side = _our_csv_sidecar(path)
    if side:
        label = f"{sidecar_path(path).name} {{}}".format
        metadata = side.get("metadata") or {}
        if not isinstance(metadata, dict):
            raise InputError(f"{sidecar_path(path)}: metadata must be a JSON object")
        info = {k: str(side[k]) for k in ("format", "fs_hz", "t0_s", N_KEY, SHA_KEY) if k in side}
    else:
        label = "'# {}:'".format
        metadata = metadata_from_json(info.get("metadata", ""), str(path))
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
    if side:
        names, units = _sidecar_channels(path, side, names, units)
    time = table[:, 0]
    if "fs_hz" in info:
        fs = _number(info, "fs_hz", label("fs_hz"), path)
        if not (math.isfinite(fs) and fs > 0):
            raise InputError(f"{path}: {label('fs_hz')} {info['fs_hz']}: expected a sample rate "
                             "> 0 Hz")
    else:
        fs = time_step(time, str(path)).fs_hz
    t0 = _number(info, "t0_s", label("t0_s"), path) if "t0_s" in info else float(time[0])
    if not math.isfinite(t0):
        raise InputError(f"{path}: {label('t0_s')} {info['t0_s']}: expected a finite time in s")
    expected = t0 + np.arange(time.size) / fs
    worst = int(np.argmax(np.abs(time - expected))) if time.size else 0
    # 0.1 % of a step, as for a time column without fs_hz: catches an edited fs or t0
    if time.size and not abs(time[worst] - expected[worst]) <= 1e-3 / fs \
            + 1e-12 * abs(expected[worst]):  # "not <=": a NaN time is refused too
        raise InputError(f"{path}: time column disagrees with fs_hz {fs:g} Hz / t0_s {t0:g} s "
                         f"at data row {worst + 1} ({time[worst]:g} s, expected "
                         f"{expected[worst]:g} s)")
    data = table[:, 1:].T.copy()
    check_samples(path, data, info.get(N_KEY), info.get(SHA_KEY),
                  ours=info.get("format") == FORMAT_NAME)
    return CommandSignal(data, fs, names, units, t0, metadata)


# ---------------------------------------------------------------------------------------------
# TXT: one column of numbers, with a JSON sidecar


def write_txt(signal: CommandSignal, fh) -> str:
    """Write the samples to 9 digits; return the SHA-256 of the values a reader gets back."""
    if signal.n_channels != 1:
        raise InputError(f"TXT holds one channel; this command has {signal.n_channels} "
                         f"({', '.join(signal.channels)}); use csv, h5, mat or rpc3")
    text = np.char.mod("%.9g", signal.data[0])
    fh.write("\n".join(text.tolist()) + "\n")
    return samples_sha256(text.astype(np.float64))


def txt_sidecar(signal: CommandSignal, sha256: str) -> str:
    return json.dumps({
        "format": FORMAT_NAME, "version": FORMAT_VERSION, "fs_hz": signal.fs,
        "channel": signal.channels[0], "unit": signal.units[0], "t0_s": signal.t0,
        N_KEY: signal.n_samples, SHA_KEY: sha256,
        "metadata": json.loads(metadata_to_json(signal.metadata)),
    }, indent=1) + "\n"


def read_txt(path: Path, fs: float | None) -> CommandSignal:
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
