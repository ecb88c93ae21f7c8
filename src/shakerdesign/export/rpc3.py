"""RPC-III time-history files (``.drv`` drive, ``.rsp`` response): the binary layout.

Layout, as read from files written by other tools (e.g. nCode's ``test1.rsp``):

* A header of ``NUM_HEADER_BLOCKS`` blocks of 512 bytes, each 4 records of 128 bytes: a 32-byte
  ASCII key and a 96-byte ASCII value, both padded with NUL (or spaces). The first three records
  are ``FORMAT`` (``BINARY``: little-endian), ``NUM_HEADER_BLOCKS`` and ``NUM_PARAMS`` (number
  of records used); then ``FILE_TYPE`` (``TIME_HISTORY``), ``TIME_TYPE`` (``DRIVE`` /
  ``RESPONSE``), ``DELTA_T`` (s), ``CHANNELS``, ``PTS_PER_FRAME``, ``PTS_PER_GROUP``,
  ``FRAMES``, ``PARTITIONS``, ``DATA_TYPE`` (``SHORT_INTEGER``) and per channel ``n`` (from 1)
  ``DESC.CHAN_n`` (name), ``UNITS.CHAN_n``, ``SCALE.CHAN_n``, ``LOWER_LIMIT.CHAN_n`` and
  ``UPPER_LIMIT.CHAN_n`` (fractions of full scale, -1 and 1), ``MAP.CHAN_n``.
* Then the data: 16-bit integers, ``value = integer * SCALE.CHAN_n``, in groups. A group holds
  ``PTS_PER_GROUP`` consecutive points of channel 1, then the same points of channel 2, and so
  on. Each channel has ``FRAMES * PTS_PER_FRAME`` points; the last frame is padded with zeros.

What this writer chooses, so that every reader gets the same samples:

* **No padding.** ``PTS_PER_FRAME = PTS_PER_GROUP`` is the largest divisor of the sample count
  ``n`` up to 4096 (a group is one frame, and the frames hold exactly ``n`` points); when ``n``
  has no divisor from 64 up, the file is one frame of ``n`` points. ``SAMPLES`` (and
  ``SD.NUM_POINTS``) say ``n`` too, for readers that honour it.
* **A scale that belongs to the rig, not to the file.** The channel's full scale is the rig's
  command range (``max(|lo|, |hi|)``), else the rig's limit in the channel's unit (acceleration
  for m/s^2, force for N), from ``metadata["rig"]``; without a rig, the peak rounded up to 1, 2
  or 5 x 10^k. Full scale maps to the integer 32752 (the headroom RPC tools keep below 32767):
  ``SCALE = full scale / 32752`` is the value of one count, so the iterations of one test,
  checked against one rig, share the scale.
* ``INT_FULL_SCALE = 32768``: readers that multiply by ``INT_FULL_SCALE / 32768`` (rpc-reader)
  and readers that multiply by ``SCALE`` alone (rpc3-file) then return the same values.
* ``DATE`` (ISO 8601, UTC), ``SD.FS_HZ`` (the exact rate; the reader refuses a ``DELTA_T`` that
  disagrees with it), ``SD.T0_S`` (the time of the first sample: RPC-III has no standard key for
  a start time, so readers of other tools start at 0), ``SD.SHA256`` (of the samples a reader
  gets back, checked on every read) and the metadata JSON (80-character ``SD.METADATA_nnnn``
  chunks). Precision: ``|error| <= SCALE / 2`` per sample.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from shakerdesign import __version__
from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import ACCELERATION, FORCE
from shakerdesign.export.signal import (
    CommandSignal,
    check_samples,
    metadata_from_json,
    metadata_to_json,
    samples_sha256,
)

BLOCK = 512
RECORD = 128
KEY_LEN = 32
VALUE_LEN = 96
#: The largest frame; the smallest one worth having before one frame holds the whole file.
MAX_FRAME, MIN_FRAME = 4096, 64
#: The integer a channel's full scale maps to, and the full scale a reader divides by.
FULL_SCALE_COUNT = 32752
INT_FULL_SCALE = 32768
META_CHUNK = 80

_DTYPES = {"SHORT_INTEGER": "i2", "FLOATING_POINT": "f4"}
_ENDIAN = {"BINARY": "<", "BINARY_IEEE_LITTLE_END": "<", "BINARY_IEEE_BIG_END": ">"}


def _ascii(text: str, what: str, limit: int) -> bytes:
    try:
        raw = text.encode("ascii")
    except UnicodeEncodeError:
        raise InputError(f"RPC-III: {what} {text!r} must be ASCII") from None
    if len(raw) > limit:
        raise InputError(f"RPC-III: {what} {text!r} is longer than {limit} characters")
    return raw


def _record(key: str, value) -> bytes:
    k = _ascii(key, "header key", KEY_LEN)
    v = _ascii(str(value), f"value of {key}", VALUE_LEN)
    return k.ljust(KEY_LEN, b"\0") + v.ljust(VALUE_LEN, b"\0")


def frame_size(n: int) -> int:
    """Points per frame for ``n`` samples: a divisor of ``n``, so no frame is padded."""
    best = max(d for d in range(1, min(n, MAX_FRAME) + 1) if n % d == 0)
    return best if best >= MIN_FRAME or n <= MAX_FRAME else n


def _nice_ceil(x: float) -> float:
    """The smallest 1, 2 or 5 x 10^k not below ``x``."""
    k = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10.0 ** k >= x:
            return float(f"{m * 10.0 ** k:.12g}")
    return x  # pragma: no cover - 10 x 10^k >= x always


def full_scale(signal: CommandSignal, row: int) -> float:
    """The value that maps to ``FULL_SCALE_COUNT``: the rig's range or limit, else a round peak."""
    peak = float(np.abs(signal.data[row]).max())
    rig = signal.metadata.get("rig")
    fs_value = None
    if isinstance(rig, dict):
        if isinstance(rig.get("range"), (list, tuple)) and len(rig["range"]) == 2:
            fs_value = max(abs(float(v)) for v in rig["range"])
        else:
            key = {ACCELERATION.unit: ACCELERATION.key, FORCE.unit: FORCE.key}.get(
                signal.units[row])
            if key is not None and rig.get(key) is not None:
                fs_value = float(rig[key])
    if fs_value is None or not fs_value > 0 or peak > fs_value:
        fs_value = _nice_ceil(peak) if peak > 0 else 1.0
    return fs_value


def write_rpc3(signal: CommandSignal, path, time_type: str = "DRIVE") -> None:
    """Write ``signal`` as a binary RPC-III time history (16-bit scaled data)."""
    import datetime

    n_ch, n = signal.data.shape
    if n == 0:
        raise InputError("RPC-III: the command has no samples")
    if not np.isfinite(signal.data).all():
        raise InputError("RPC-III: 16-bit data cannot hold NaN or inf samples")
    ppf = frame_size(n)
    frames = n // ppf
    date = datetime.datetime.now(tz=datetime.UTC).strftime("%Y-%m-%dT%H:%M:%S")
    records = [
        ("FORMAT", "BINARY"),
        ("NUM_HEADER_BLOCKS", 0),  # filled in below
        ("NUM_PARAMS", 0),
        ("FILE_TYPE", "TIME_HISTORY"),
        ("TIME_TYPE", time_type),
        ("DELTA_T", f"{1.0 / signal.fs:.16E}"),
        ("CHANNELS", n_ch),
        ("PTS_PER_FRAME", ppf),
        ("PTS_PER_GROUP", ppf),
        ("FRAMES", frames),
        ("SAMPLES", n),
        ("INT_FULL_SCALE", INT_FULL_SCALE),
        ("DATE", date),
        ("PARTITIONS", 1),
        ("PART.CHAN_1", 1),
        ("PART.NCHAN_1", n_ch),
        ("DATA_TYPE", "SHORT_INTEGER"),
        ("BYPASS_FILTER", 0),
        ("HALF_FRAMES", 0),
        ("REPEATS", 0),
        ("OPERATION", f"shakerdesign {__version__}"),
    ]
    ints = np.zeros((n_ch, frames * ppf), dtype="<i2")
    stored = np.empty((n_ch, n))  # what read_rpc3 returns: integer * SCALE, in float64
    for i, (name, unit, x) in enumerate(zip(signal.channels, signal.units, signal.data,
                                            strict=True), start=1):
        # the printed scale is the one a reader multiplies by, so quantise with that one
        scale = float(f"{full_scale(signal, i - 1) / FULL_SCALE_COUNT:.16E}")
        ints[i - 1, :n] = np.clip(np.rint(x / scale), -32767, 32767).astype("<i2")
        stored[i - 1] = ints[i - 1, :n].astype(np.float64)
        stored[i - 1] *= scale
        records += [
            (f"DESC.CHAN_{i}", name),
            (f"UNITS.CHAN_{i}", unit),
            (f"SCALE.CHAN_{i}", f"{scale:.16E}"),
            (f"LOWER_LIMIT.CHAN_{i}", "-1.0"),
            (f"UPPER_LIMIT.CHAN_{i}", "1.0"),
            (f"MAP.CHAN_{i}", i),
        ]
    records += [("SD.NUM_POINTS", n), ("SD.FS_HZ", repr(signal.fs)),
                ("SD.T0_S", repr(signal.t0)), ("SD.SHA256", samples_sha256(stored))]
    meta = metadata_to_json(signal.metadata)
    chunks = [meta[j:j + META_CHUNK] for j in range(0, len(meta), META_CHUNK)] or [""]
    records += [(f"SD.METADATA_{j:04d}", c) for j, c in enumerate(chunks)]
    n_blocks = math.ceil(len(records) / 4)
    records[1] = ("NUM_HEADER_BLOCKS", n_blocks)
    records[2] = ("NUM_PARAMS", len(records))
    header = b"".join(_record(k, v) for k, v in records).ljust(n_blocks * BLOCK, b"\0")
    # one group per frame: frame f holds points f*ppf.. of channel 1, then of channel 2, ...
    body = ints.reshape(n_ch, frames, ppf).transpose(1, 0, 2).tobytes()
    with open(path, "wb") as fh:
        fh.write(header)
        fh.write(body)


def _parse_records(raw: bytes) -> list[tuple[str, bytes]]:
    out = []
    for j in range(0, len(raw) - RECORD + 1, RECORD):
        key = raw[j:j + KEY_LEN].split(b"\0", 1)[0].strip()
        value = raw[j + KEY_LEN:j + RECORD].split(b"\0", 1)[0]
        out.append((key.decode("ascii", "replace"), value))
    return out


def read_rpc3_header(path) -> dict[str, str]:
    """The header keys and values of an RPC-III file, in file order."""
    path = Path(path)
    with open(path, "rb") as fh:
        first = fh.read(BLOCK)
        if len(first) < BLOCK:
            raise InputError(f"{path}: too short for an RPC-III header ({len(first)} bytes)")
        head = dict(_parse_records(first)[:3])
        if "FORMAT" not in head or "NUM_HEADER_BLOCKS" not in head:
            raise InputError(f"{path}: not an RPC-III file (no FORMAT / NUM_HEADER_BLOCKS in "
                             f"the first header block)")
        try:
            n_blocks = int(head["NUM_HEADER_BLOCKS"].strip())
            n_params = int(head.get("NUM_PARAMS", b"0").strip() or 0)
        except ValueError:
            raise InputError(f"{path}: corrupt RPC-III header: NUM_HEADER_BLOCKS / NUM_PARAMS "
                             f"are not integers") from None
        if not 1 <= n_blocks <= 10000 or n_params > 4 * n_blocks:
            raise InputError(f"{path}: corrupt RPC-III header: {n_params} params in "
                             f"{n_blocks} blocks")
        rest = fh.read(BLOCK * (n_blocks - 1))
    raw = first + rest
    if len(raw) < BLOCK * n_blocks:
        raise InputError(f"{path}: truncated RPC-III header ({len(raw)} of "
                         f"{BLOCK * n_blocks} bytes)")
    recs = _parse_records(raw)
    if n_params:
        recs = recs[:n_params]
    header = {}
    for key, value in recs:
        if key:
            # metadata chunks may end in a space that belongs to the JSON: keep it
            text = value.decode("latin-1")
            header[key] = text if key.startswith("SD.METADATA_") else text.strip()
    header["NUM_HEADER_BLOCKS"] = str(n_blocks)
    return header


def read_rpc3(path) -> CommandSignal:
    """Read an RPC-III time history (SHORT_INTEGER scaled, or FLOATING_POINT) of any tool.

    Foreign files (without the ``SD.*`` keys of this writer) get their whole header in
    ``metadata["rpc3_header"]``; all their ``FRAMES * PTS_PER_FRAME`` points are returned.
    """
    path = Path(path)
    h = read_rpc3_header(path)

    def need(key, kind=int):
        if key not in h:
            raise InputError(f"{path}: corrupt RPC-III header: no {key}")
        try:
            return kind(h[key])
        except ValueError:
            raise InputError(f"{path}: corrupt RPC-III header: {key} = {h[key]!r} is not "
                             f"{'an integer' if kind is int else 'a number'}") from None

    fmt = h["FORMAT"].upper()
    if fmt not in _ENDIAN:
        raise InputError(f"{path}: RPC-III FORMAT {h['FORMAT']!r} not supported (expected "
                         f"{', '.join(_ENDIAN)})")
    if h.get("FILE_TYPE", "TIME_HISTORY").upper() != "TIME_HISTORY":
        raise InputError(f"{path}: RPC-III FILE_TYPE {h['FILE_TYPE']!r}; only TIME_HISTORY "
                         f"files hold a command")
    dtype_name = h.get("DATA_TYPE", "SHORT_INTEGER").upper()
    if dtype_name not in _DTYPES:
        raise InputError(f"{path}: RPC-III DATA_TYPE {dtype_name!r} not supported")
    dtype = np.dtype(_ENDIAN[fmt] + _DTYPES[dtype_name])
    n_ch = need("CHANNELS")
    ppf = need("PTS_PER_FRAME")
    ppg = int(h.get("PTS_PER_GROUP", ppf))
    frames = need("FRAMES")
    dt = need("DELTA_T", float)
    n_blocks = int(h["NUM_HEADER_BLOCKS"])
    if n_ch < 1 or ppf < 1 or ppg < 1 or frames < 0 or not dt > 0:
        raise InputError(f"{path}: corrupt RPC-III header: CHANNELS {n_ch}, PTS_PER_FRAME "
                         f"{ppf}, PTS_PER_GROUP {ppg}, FRAMES {frames}, DELTA_T {dt}")
    total = frames * ppf
    n_groups = math.ceil(total / ppg) if total else 0
    raw = path.read_bytes()[BLOCK * n_blocks:]
    size = dtype.itemsize
    full = n_groups * ppg * n_ch * size
    exact = total * n_ch * size
    if len(raw) >= full:
        per_group = [ppg] * n_groups  # last group padded to a whole group
    elif len(raw) >= exact:
        per_group = [min(ppg, total - g * ppg) for g in range(n_groups)]
    else:
        raise InputError(f"{path}: truncated RPC-III data: {len(raw)} bytes, header needs "
                         f"{exact}")
    data = np.empty((n_ch, sum(per_group)), dtype=np.float64)
    pos, col = 0, 0
    for pts in per_group:
        block = np.frombuffer(raw, dtype=dtype, count=pts * n_ch, offset=pos)
        data[:, col:col + pts] = block.reshape(n_ch, pts)
        pos += pts * n_ch * size
        col += pts
    data = data[:, :total]
    names, units = [], []
    for i in range(1, n_ch + 1):
        names.append(h.get(f"DESC.CHAN_{i}") or f"ch{i}")
        units.append(h.get(f"UNITS.CHAN_{i}", ""))
        if dtype_name == "SHORT_INTEGER":
            try:
                scale = float(h.get(f"SCALE.CHAN_{i}", "1"))
            except ValueError:
                raise InputError(f"{path}: corrupt RPC-III header: SCALE.CHAN_{i} = "
                                 f"{h[f'SCALE.CHAN_{i}']!r}") from None
            data[i - 1] *= scale
    n = total
    if "SD.NUM_POINTS" in h:
        n = need("SD.NUM_POINTS")
        if not 0 <= n <= total:
            raise InputError(f"{path}: SD.NUM_POINTS {n} exceeds FRAMES * PTS_PER_FRAME "
                             f"{total}")
    elif "SAMPLES" in h:
        n = need("SAMPLES")
        if not 0 <= n <= total:
            raise InputError(f"{path}: SAMPLES {n} exceeds FRAMES * PTS_PER_FRAME {total}")
    fs = float(f"{1.0 / dt:.9g}")
    if "SD.FS_HZ" in h:
        fs = need("SD.FS_HZ", float)
        if not abs(fs * dt - 1.0) <= 1e-9:  # a player reading DELTA_T plays at 1/DELTA_T
            raise InputError(f"{path}: DELTA_T {dt:g} s disagrees with the rate the file "
                             f"records, SD.FS_HZ {fs:g} Hz (DELTA_T {1.0 / fs:g} s)")
    t0 = float(h.get("SD.T0_S", 0.0))
    chunks = sorted(k for k in h if k.startswith("SD.METADATA_"))
    if chunks:
        metadata = metadata_from_json("".join(h[k] for k in chunks), str(path))
    else:
        metadata = {"rpc3_header": {k: v for k, v in h.items()}}
    check_samples(path, data[:, :n], h.get("SD.NUM_POINTS"), h.get("SD.SHA256"),
                  ours=any(k.startswith("SD.") for k in h))
    return CommandSignal(data[:, :n], fs, names, units, t0, metadata)
