"""The command a rig plays back: samples, sample rate, named channels, units and provenance.

A :class:`CommandSignal` is what every writer takes and every reader returns, so that a command
file converted from one format to another keeps everything needed to play it back safely: the
sample rate, the unit of each channel (a command in V played as mV is a hazard), the time of the
first sample (``t0``, negative when the command has a pre-roll before t = 0) and the design's
provenance (software version, model file hashes, exciter, load, band-stop bands, envelope,
limits, verification errors and optionally the predicted peaks, see :data:`PREDICTED_KEYS`).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable as _jsonable
from shakerdesign.core.limits import EXCITER_LIMITS
from shakerdesign.core.records import SampledRecord

# Keys of ``metadata["predicted"]``: the design's predicted actuator peaks (SI), which the rig's
# force, stroke and velocity limits are checked against (a command file alone does not carry them).
PREDICTED_KEYS = {lim.header_key: lim.key for lim in EXCITER_LIMITS}


def metadata_to_json(metadata: dict) -> str:
    """Metadata as compact, ASCII-only JSON (the form stored in every file format)."""
    try:
        return json.dumps(_jsonable(metadata), ensure_ascii=True, separators=(",", ":"),
                          allow_nan=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"command metadata: not JSON-serialisable ({exc})") from None


def metadata_from_json(text: str, where: str) -> dict:
    """Parse metadata JSON written by :func:`metadata_to_json`; InputError naming ``where``."""
    if text is None or str(text).strip() == "":
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: metadata is not valid JSON ({exc.msg} at char {exc.pos})") \
            from None
    if not isinstance(value, dict):
        raise InputError(f"{where}: metadata must be a JSON object, got {type(value).__name__}")
    return value


def samples_sha256(data: np.ndarray) -> str:
    """SHA-256 (hex) of samples as float64 little-endian, channels x samples, row by row.

    What every command file records of its samples, computed on the values a reader returns (for
    16-bit RPC-III and 9-digit TXT: the quantised values), so that a read can check them.
    """
    arr = np.ascontiguousarray(np.atleast_2d(np.asarray(data)), dtype="<f8")
    return hashlib.sha256(arr.tobytes()).hexdigest()


def check_samples(where, data: np.ndarray, n_samples, sha256, *, ours: bool = False) -> None:
    """Refuse samples that do not match the count and SHA-256 their file recorded.

    Parameters
    ----------
    where : str or path
        The file, for the message.
    data : ndarray
        The samples read back (channels x samples).
    n_samples, sha256 : optional
        What the file records (None when it records nothing, as files of other tools do: then
        nothing is checked; one without the other is an edited file).
    ours : bool
        The file says shakerdesign wrote it, which always records both.

    Returns
    -------
    None
        InputError naming ``where`` on a mismatch.
    """
    data = np.atleast_2d(np.asarray(data))
    if ours and n_samples is None and sha256 is None:
        raise InputError(f"{where}: a shakerdesign command file without its sample count and "
                         "SHA-256: they were removed, so its samples cannot be trusted; write it "
                         "again from the design")
    if (n_samples is None) != (sha256 is None):  # shakerdesign writes both, other tools neither
        has, lacks = ("sample count", "SHA-256") if sha256 is None else ("SHA-256", "sample count")
        raise InputError(f"{where}: the file records its {has} but not its {lacks}: it was "
                         "edited; write it again from the design")
    if n_samples is not None:
        try:
            expected = int(n_samples)
        except (TypeError, ValueError):
            raise InputError(f"{where}: recorded sample count {n_samples!r} is not an "
                             "integer") from None
        if data.shape[1] != expected:
            raise InputError(f"{where}: {data.shape[1]} samples per channel but the file records "
                             f"{expected}: it is truncated or was edited; write it again from "
                             "the design")
    if sha256 is not None:
        got = samples_sha256(data)
        if got != str(sha256).strip().lower():
            raise InputError(f"{where}: samples do not match the SHA-256 the file records "
                             f"({str(sha256)[:12]}..., samples give {got[:12]}...): the file is "
                             "corrupt or was edited; write it again from the design")


@dataclass
class CommandSignal(SampledRecord):
    """A multi-channel command waveform sampled uniformly (a :class:`SampledRecord`).

    Parameters
    ----------
    data : ndarray, shape (n_channels, n_samples)
        Samples, float64, time along the last axis, in SI or the rig's command unit (e.g. V).
        A 1-D array is taken as one channel.
    fs : float
        Sample rate, Hz.
    channels : list of str
        Channel names, unique, one per row of ``data``.
    units : list of str
        Unit of each channel (``""`` when dimensionless or unknown).
    t0 : float, optional
        Time of the first sample, s (negative when the command has a pre-roll before t = 0).
    metadata : dict, optional
        JSON-serialisable provenance. ``metadata["predicted"]`` may hold the design's predicted
        ``force_peak_N``, ``stroke_peak_m`` and ``velocity_peak_m_s``; ``metadata["rig"]`` the rig
        profile the command was checked against.

    Examples
    --------
    Two seconds of an HMD acceleration command at 100 Hz, starting 0.5 s before the record:

    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> t = np.arange(200) / 100.0
    >>> signal = sd.CommandSignal(0.8 * np.sin(2 * np.pi * t), fs=100.0, channels=["hmd"],
    ...                           units=["m/s^2"], t0=-0.5)
    >>> signal.data.shape, signal.duration_s, float(signal.time[0])
    ((1, 200), 2.0, -0.5)
    >>> round(float(np.max(np.abs(signal.channel("hmd")))), 3), signal.unit("hmd")
    (0.8, 'm/s^2')
    >>> sd.CommandSignal(np.zeros((2, 10)), fs=100.0, channels=["hmd"], units=["m/s^2"])
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: command: 2 data rows but 1 channel names ['hmd']
    """

    data: np.ndarray
    fs: float
    channels: list[str]
    units: list[str]
    t0: float = 0.0
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        data = np.asarray(self.data, dtype=np.float64)
        if data.ndim == 1:
            data = data[np.newaxis, :]
        if data.ndim != 2:
            raise InputError(f"command data: expected shape (n_channels, n_samples), got "
                             f"{data.shape}")
        self.data = data
        try:
            self.fs = float(self.fs)
            self.t0 = float(self.t0)
        except (TypeError, ValueError):
            raise InputError(f"command: fs and t0 must be numbers, got fs={self.fs!r}, "
                             f"t0={self.t0!r}") from None
        if not (math.isfinite(self.fs) and self.fs > 0):
            raise InputError(f"command: sample rate fs must be a positive number of Hz, got "
                             f"{self.fs!r}")
        if not math.isfinite(self.t0):
            raise InputError(f"command: t0 must be a finite time in s, got {self.t0!r}")
        if isinstance(self.channels, str):
            self.channels = [self.channels]
        if isinstance(self.units, str):
            self.units = [self.units]
        self.channels = [str(c) for c in self.channels]
        self.units = [str(u) for u in self.units]
        n_ch = data.shape[0]
        if len(self.channels) != n_ch:
            raise InputError(f"command: {n_ch} data rows but {len(self.channels)} channel names "
                             f"{self.channels}")
        if len(self.units) != n_ch:
            raise InputError(f"command: {n_ch} channels but {len(self.units)} units "
                             f"{self.units}")
        if any(not c for c in self.channels) or len(set(self.channels)) != n_ch:
            raise InputError(f"command: channel names must be non-empty and unique, got "
                             f"{self.channels}")
        if self.metadata is None:
            self.metadata = {}
        if not isinstance(self.metadata, dict):
            raise InputError(f"command: metadata must be a dict, got "
                             f"{type(self.metadata).__name__}")

    @property
    def samples(self) -> np.ndarray:
        """The samples, channels x N (the :class:`SampledRecord` name of ``data``)."""
        return self.data

    @property
    def provenance(self) -> dict:
        """The design's provenance (``metadata``)."""
        return self.metadata

    def channel(self, name: str) -> np.ndarray:
        """Samples of the channel called ``name``; InputError listing the channels otherwise."""
        try:
            return self.data[self.channels.index(name)]
        except ValueError:
            raise InputError(f"command has no channel {name!r}; channels are "
                             f"{', '.join(self.channels)}") from None

    def unit(self, name: str) -> str:
        """Unit of the channel called ``name``."""
        self.channel(name)
        return self.units[self.channels.index(name)]

    def copy(self, **changes) -> CommandSignal:
        """A copy with some fields replaced (the data array and metadata are copied)."""
        fields = {
            "data": self.data.copy(),
            "fs": self.fs,
            "channels": list(self.channels),
            "units": list(self.units),
            "t0": self.t0,
            "metadata": json.loads(metadata_to_json(self.metadata)),
        }
        fields.update(changes)
        return CommandSignal(**fields)

    def to_dict(self) -> dict:
        """Everything but the samples, JSON-able (what a sidecar or a summary records)."""
        return {
            "fs_hz": self.fs,
            "t0_s": self.t0,
            "n_samples": self.n_samples,
            "duration_s": self.duration_s,
            "channels": list(self.channels),
            "units": list(self.units),
            "metadata": _jsonable(self.metadata),
        }


@dataclass
class ChannelSummary:
    """Peak, RMS and extremes of one channel (units of the channel)."""

    name: str
    unit: str
    peak: float
    rms: float
    min: float
    max: float
    start: float
    end: float
    max_rate: float  # max |dx/dt| over consecutive samples, unit/s
    peak_time_s: float
    n_nonfinite: int

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def summarize_channels(signal: CommandSignal) -> list[ChannelSummary]:
    """Per-channel peak (max |x|), RMS, min, max, first/last value and max rate.

    Non-finite samples are counted and left out of the statistics, so that a file with a NaN can
    still be inspected.
    """
    out = []
    t = signal.time
    for name, unit, x in zip(signal.channels, signal.units, signal.data, strict=True):
        finite = np.isfinite(x)
        xf = np.where(finite, x, 0.0)
        if x.size == 0:
            out.append(ChannelSummary(name, unit, math.nan, math.nan, math.nan, math.nan, math.nan,
                                      math.nan, math.nan, math.nan, 0))
            continue
        k = int(np.argmax(np.abs(xf)))
        rate = np.abs(np.diff(xf)) * signal.fs if x.size > 1 else np.zeros(1)
        out.append(ChannelSummary(
            name=name, unit=unit, peak=float(np.abs(xf).max()),
            rms=float(np.sqrt(np.mean(xf[finite] ** 2))) if finite.any() else math.nan,
            min=float(xf[finite].min()) if finite.any() else math.nan,
            max=float(xf[finite].max()) if finite.any() else math.nan,
            start=float(x[0]), end=float(x[-1]), max_rate=float(rate.max()),
            peak_time_s=float(t[k]), n_nonfinite=int((~finite).sum()),
        ))
    return out
