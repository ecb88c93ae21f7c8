"""Measured records: read what a DAQ exported, check it belongs to the drive, align it.

A record is read by the command readers (CSV with a ``time_s`` column and ``name [unit]``
headers, HDF5 datasets, RPC-III ``.rsp``), or, for a DAQ's own table, by
:func:`~shakerdesign.fe_update.testdata.read_test_data` with a column map
``{channel: (column, scale, unit)}``. Channel names: ``drive`` (the command as played),
``<floor>:acceleration`` (m/s²; ``acceleration:<floor>``, the spelling of records written
before, is read as the same channel), optionally ``exciter_acceleration`` (m/s²) and ``stroke`` (m).

:func:`align_record` refuses a record that cannot be the response to the drive — another sample
rate, fewer samples than the drive, a missing channel, a non-finite sample, or a drive channel
that is not the drive — and returns the responses on the drive's own time grid, with the DAQ's
delay (found by cross-correlation) removed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.signal as ss

from shakerdesign.core.errors import InputError
from shakerdesign.export.signal import CommandSignal
from shakerdesign.loop.play import delayed, record_channel

#: Relative RMS difference between a record's drive channel and the drive file above which the
#: record is not the response to that drive. RPC-III's 16-bit samples differ by <= peak/65504.
DRIVE_MISMATCH_RTOL = 1e-3
#: Longest DAQ delay looked for, s.
MAX_DELAY_S = 2.0


def read_measured(path, columns=None, *, fs: float | None = None,
                  skip_header: int = 0) -> CommandSignal:
    """A measured record from ``path``: a command-format file, or a DAQ table with ``columns``."""
    from shakerdesign.export.formats import read_command

    if columns is None:
        return read_command(path)
    from shakerdesign.fe_update.testdata import read_test_data

    rec = read_test_data(path, fs=fs, columns=columns, skip_header=skip_header)
    return CommandSignal(rec.data, rec.fs, rec.channels, rec.units, 0.0, {"source": rec.source})


def read_column_map(path) -> dict:
    """A DAQ table's column map from TOML: ``fs_hz``, ``skip_header`` and a ``[columns]`` table
    ``name = [column, scale, unit]`` (0-based column; scale to the SI ``unit``), e.g.
    ``"5:acceleration" = [3, 9.8, "m/s^2"]``. Returns the keyword arguments of
    :func:`read_measured`."""
    from shakerdesign.core.readers import read_toml

    raw = read_toml(path, "job file")
    cols = raw.get("columns")
    if not isinstance(cols, dict) or not cols:
        raise InputError(f"{path}: expected a [columns] table name = [column, scale, unit]")
    fs = raw.get("fs_hz")
    if fs is not None and (isinstance(fs, bool) or not isinstance(fs, (int, float)) or fs <= 0):
        raise InputError(f"{path}: fs_hz = {fs!r}; expected a positive number of Hz")
    skip = raw.get("skip_header", 0)
    if not isinstance(skip, int) or isinstance(skip, bool) or skip < 0:
        raise InputError(f"{path}: skip_header = {skip!r}; expected a whole number >= 0")
    return {"columns": {k: tuple(v) if isinstance(v, list) else v for k, v in cols.items()},
            "fs": None if fs is None else float(fs), "skip_header": skip}


@dataclass
class AlignedRecord:
    """One play on the drive's grid: the drive and the delay-corrected responses."""

    drive: np.ndarray  # (n,) the drive as played, its unit
    responses: dict  # name -> (n,) samples on the drive's grid
    delay_s: float
    offset_samples: int  # where the drive starts in the record
    source: str = ""
    info: dict = field(default_factory=dict)

    def stack(self, names) -> np.ndarray:
        return np.vstack([self.responses[n] for n in names])


def _check_channels(record: CommandSignal, needed, where: str) -> None:
    missing = [n for n in needed if n not in record.channels]
    if missing:
        raise InputError(f"{where}: no channel(s) {', '.join(missing)}; the record has "
                         f"{', '.join(record.channels)}; expected drive and "
                         f"{', '.join(n for n in needed if n != 'drive')}")
    for name in needed:
        unit = record.units[record.channels.index(name)]
        want = "m" if name == "stroke" else "m/s^2" if name != "drive" else None
        if want is not None and unit != want:
            raise InputError(f"{where}: channel {name} is in {unit!r}; expected {want!r}")
    bad = ~np.isfinite(record.data)
    if bad.any():
        row, k = (int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{where}: channel {record.channels[row]} sample {k} is "
                         f"{record.data[row, k]} ({int(bad.sum())} non-finite samples); "
                         "expected finite numbers")


def _lag(measured: np.ndarray, predicted: np.ndarray, fs: float) -> float:
    """Delay of ``measured`` behind ``predicted``, s: the cross-correlation's peak, refined to a
    fraction of a sample by a parabola through its three highest points."""
    max_lag = min(int(MAX_DELAY_S * fs), measured.size - 1)
    xc = ss.correlate(measured, predicted, mode="full", method="fft")
    zero = predicted.size - 1
    window = xc[zero : zero + max_lag + 1]
    k = int(np.argmax(window))
    frac = 0.0
    if 0 < k < window.size - 1:
        a, b, c = window[k - 1], window[k], window[k + 1]
        den = a - 2 * b + c
        frac = 0.5 * (a - c) / den if den != 0 else 0.0
    return (k + frac) / fs


def align_record(record: CommandSignal, drive: CommandSignal, outputs, *, predict=None,
                 where: str = "measured record", drive_where: str = "drive") -> AlignedRecord:
    """Check ``record`` against ``drive`` and put ``outputs`` on the drive's grid.

    Parameters
    ----------
    record : CommandSignal
        The measured record (:func:`read_measured`).
    drive : CommandSignal
        The drive that was played.
    outputs : list of str
        Channels needed, e.g. ``["1:acceleration", ..., "5:acceleration"]`` (or the plant's
        ``acceleration:1`` ...: :func:`~.play.record_channel` finds either in the record;
        :attr:`AlignedRecord.responses` is keyed by the names given here).
    predict : callable, optional
        ``predict(drive_samples, channel) -> (n,)`` for the delay search (below).
    where, drive_where : str
        Names of the record and the drive in error messages.

    Returns
    -------
    AlignedRecord

    ``predict(drive_samples, channel) -> (n,)``: the model's prediction of a record channel under
    the drive; the record's ``exciter_acceleration`` (model-independent for an HMD, nearly so for
    an LMS) is cross-correlated with it to find the DAQ delay. Without an exciter channel the
    delay is taken as 0 and ``info["delay_probe"]`` is None: a floor's response would do, but
    the model's error shifts its correlation peak (62 ms found for a 20 ms delay on tower5).

    Raises
    ------
    InputError
        Another sample rate, fewer samples than the drive, a missing channel or unit, a
        non-finite sample, or a drive channel that is not the drive.
    """
    if abs(record.fs - drive.fs) > 1e-9 * drive.fs:
        raise InputError(f"{where}: sampled at {record.fs:g} Hz but {drive_where} at "
                         f"{drive.fs:g} Hz; expected the same rate")
    columns = [record_channel(c) for c in record.channels]
    if columns != list(record.channels):
        record = record.copy(channels=columns)
    needed = ["drive", *(record_channel(o) for o in outputs)]
    _check_channels(record, needed, where)
    n = drive.n_samples
    if record.n_samples < n:
        raise InputError(f"{where}: {record.n_samples} samples, fewer than the "
                         f"{n} of {drive_where}; expected the whole play")
    played = record.channel("drive")
    u = drive.data[0]
    if record.unit("drive") != drive.units[0]:
        raise InputError(f"{where}: drive channel in {record.unit('drive')!r} but "
                         f"{drive_where} in {drive.units[0]!r}")
    xc = ss.correlate(played, u, mode="valid", method="fft")
    offset = int(np.argmax(xc))
    seg = played[offset : offset + n]
    scale = np.sqrt(np.mean(u**2)) or 1.0
    mismatch = float(np.sqrt(np.mean((seg - u) ** 2)) / scale)
    if mismatch > DRIVE_MISMATCH_RTOL:
        raise InputError(f"{where}: its drive channel differs from {drive_where} by "
                         f"{mismatch:.3g} relative RMS (tolerance {DRIVE_MISMATCH_RTOL:g}): it "
                         "records another drive; give the drive that was played")
    probe = "exciter_acceleration" if "exciter_acceleration" in record.channels else None
    optional = [c for c in ("exciter_acceleration", "stroke") if c in record.channels]
    names = list(dict.fromkeys([*outputs, *optional]))
    raw = np.vstack([record.channel(record_channel(nm))[offset : offset + n] for nm in names])
    delay = 0.0
    if predict is not None and probe is not None:
        delay = _lag(raw[names.index(probe)], predict(u, probe), drive.fs)
    aligned = delayed(raw, -delay, drive.fs) if delay else raw
    return AlignedRecord(u.copy(), dict(zip(names, aligned, strict=True)), float(delay), offset,
                         where, {"drive_mismatch_rel_rms": mismatch, "delay_probe": probe})
