"""Measured test records: named, scaled, SI channels read from text/CSV or HDF5 files.

A :class:`TestRecord` is a multi-channel time series (channels along the first axis, time along
the last), its sampling rate and the unit of every channel. Volt-to-unit factors are applied here,
at the edge, so that everything downstream works in SI.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.records import SampledRecord
from shakerdesign.model.plant import QUANTITIES, channel_name, parse_output

__all__ = [
    "TestRecord",
    "floor_channel",
    "read_test_data",
    "read_tower5_whitenoise",
    "PRESETS",
    "TOWER5_G",
]

#: A floor channel's older spelling, ``floorN`` (acceleration) or ``floorN_disp``.
_OLD_FLOOR = re.compile(r"floor(\d+)(_disp)?")


def floor_channel(name: str) -> str:
    """A test channel's name as ``FLOOR:QUANTITY`` for a floor's: the one spelling of
    identification outputs, however a DAQ table, a UFF file or an earlier modes.json spelled it
    (``floor3``, ``floor1_disp``, ``acceleration:3``, a UFF's 10-character ``3:accelera``);
    any other channel (``hmd``, ``command``) as it is.

    Examples
    --------
    >>> from shakerdesign.fe_update.testdata import floor_channel
    >>> [floor_channel(n) for n in ("floor3", "floor1_disp", "acceleration:3", "3:accelera")]
    ['3:acceleration', '1:displacement', '3:acceleration', '3:acceleration']
    >>> floor_channel("hmd")
    'hmd'
    """
    text = str(name).strip()
    old = _OLD_FLOOR.fullmatch(text)
    if old:
        return channel_name(int(old[1]), "displacement" if old[2] else "acceleration")
    floor, _, word = text.partition(":")
    if floor.isdigit() and word:
        known = [q for q in QUANTITIES if q.startswith(word)]
        if len(known) == 1 and len(word) >= 3:  # a name cut to a UFF's 10 characters
            return channel_name(int(floor), known[0])
    try:
        return channel_name(*parse_output(text))
    except InputError:
        return text



@dataclass
class TestRecord(SampledRecord):
    """A multi-channel measured record (a :class:`~shakerdesign.core.records.SampledRecord`).

    Attributes
    ----------
    data : ndarray, shape (n_channels, n_samples)
        Channel values in SI units (time along the last axis).
    fs : float
        Sampling rate, Hz.
    channels : list of str
        Channel names, one per row of ``data``.
    units : list of str
        SI unit of each channel (e.g. ``"m/s^2"``, ``"V"``).
    source : dict
        Where the record came from (file, columns, scale factors...), JSON-able.
    """

    __test__ = False  # not a pytest test class despite its name

    data: np.ndarray
    fs: float
    channels: list[str]
    units: list[str]
    source: dict = field(default_factory=dict)

    def __post_init__(self):
        self.data = np.atleast_2d(np.asarray(self.data, dtype=float))
        self.channels = list(self.channels)
        self.units = list(self.units)
        if self.data.shape[0] != len(self.channels) or len(self.units) != len(self.channels):
            raise InputError(
                f"test record: {self.data.shape[0]} data rows, {len(self.channels)} channel "
                f"names and {len(self.units)} units; expected one name and unit per row"
            )
        if not (np.isfinite(self.fs) and self.fs > 0):
            raise InputError(f"test record: sampling rate fs={self.fs!r}; expected > 0 Hz")
        self.fs = float(self.fs)

    @property
    def samples(self) -> np.ndarray:
        return self.data

    @property
    def provenance(self) -> dict:
        return self.source

    @property
    def t0(self) -> float:  # type: ignore[override]
        """A test record starts at t = 0."""
        return 0.0

    def channel(self, name: str) -> np.ndarray:
        """The samples of one channel by name (a view, SI units); a floor's in any spelling
        :func:`floor_channel` reads."""
        try:
            return self.data[self._row(name)]
        except ValueError:
            raise InputError(
                f"test record {self.source.get('path', '')}: no channel {name!r}; "
                f"available: {', '.join(self.channels)}"
            ) from None

    def unit(self, name: str) -> str:
        self.channel(name)
        return self.units[self._row(name)]

    def _row(self, name: str) -> int:
        if name in self.channels:
            return self.channels.index(name)
        return [floor_channel(c) for c in self.channels].index(floor_channel(name))

    def to_dict(self) -> dict:
        """A JSON-able description (not the samples)."""
        return {
            "fs": self.fs,
            "n_samples": self.n_samples,
            "duration_s": self.duration_s,
            "channels": list(self.channels),
            "units": list(self.units),
            "source": dict(self.source),
        }


def _normalise_columns(columns, where: str) -> list[tuple[str, int | str, float, str]]:
    """``columns`` as ``[(name, index_or_dataset, scale, unit), ...]``.

    Accepts a mapping ``name -> (index, scale, unit)`` (scale and unit optional) or a list of
    names (columns 0, 1, ... in order, scale 1, unit "").
    """
    out = []
    if isinstance(columns, Mapping):
        for name, spec in columns.items():
            if isinstance(spec, (int, np.integer, str)):
                spec = (spec,)
            spec = tuple(spec)
            if not 1 <= len(spec) <= 3:
                raise InputError(
                    f"{where}: column spec for {name!r} is {spec!r}; expected (index, scale, unit)"
                )
            index = spec[0]
            scale = float(spec[1]) if len(spec) > 1 else 1.0
            unit = str(spec[2]) if len(spec) > 2 else ""
            out.append((str(name), index, scale, unit))
    elif isinstance(columns, Sequence) and not isinstance(columns, str):
        out = [(str(name), i, 1.0, "") for i, name in enumerate(columns)]
    else:
        raise InputError(f"{where}: columns must be a mapping name -> (index, scale, unit) or a "
                         f"list of names, got {type(columns).__name__}")
    if not out:
        raise InputError(f"{where}: no channels requested")
    names = [c[0] for c in out]
    if len(set(names)) != len(names):
        raise InputError(f"{where}: duplicate channel names in {names}")
    for name, _, scale, _ in out:
        if not np.isfinite(scale):
            raise InputError(f"{where}: scale factor of channel {name!r} is not finite")
    return out


def _split_h5(path: str) -> tuple[Path, str] | None:
    """``FILE.h5:/group`` -> (FILE.h5, /group); None if ``path`` is not an HDF5 spec."""
    text = str(path)
    for ext in (".h5", ".hdf5", ".hdf"):
        low = text.lower()
        pos = low.find(ext + ":")
        if pos >= 0:
            return Path(text[: pos + len(ext)]), text[pos + len(ext) + 1 :] or "/"
        if low.endswith(ext):
            return Path(text), "/"
    return None


def _read_h5(file: Path, group: str, cols, where: str) -> tuple[np.ndarray, dict]:
    import h5py

    if not file.exists():
        raise InputError(f"{where}: file not found")
    try:
        with h5py.File(file, "r") as h5:
            if group not in h5:
                raise InputError(f"{where}: no group or dataset {group!r} in the file")
            node = h5[group]
            rows = []
            attrs = {}
            if isinstance(node, h5py.Dataset):
                # One 2-D dataset: columns are integer indices (samples along the first axis, as
                # in a text file, unless the dataset is stored channel-major).
                arr = np.asarray(node[()], dtype=float)
                if arr.ndim == 1:
                    arr = arr[:, None]
                for name, index, _, _ in cols:
                    if not isinstance(index, (int, np.integer)):
                        raise InputError(
                            f"{where}: channel {name!r}: dataset {group!r} is a 2-D array, "
                            f"expected an integer column index, got {index!r}"
                        )
                    if not 0 <= index < arr.shape[1]:
                        raise InputError(
                            f"{where}: channel {name!r}: column {index} out of range "
                            f"(dataset has {arr.shape[1]} columns)"
                        )
                    rows.append(arr[:, index])
                attrs = dict(node.attrs)
            else:
                # A group of 1-D datasets, one per channel (index = dataset name or position).
                keys = list(node.keys())
                for name, index, _, _ in cols:
                    key = keys[index] if isinstance(index, (int, np.integer)) else str(index)
                    if isinstance(index, (int, np.integer)) and not 0 <= index < len(keys):
                        raise InputError(
                            f"{where}: channel {name!r}: dataset index {index} out of range"
                        )
                    if key not in node:
                        raise InputError(f"{where}: channel {name!r}: no dataset {key!r}")
                    rows.append(np.asarray(node[key][()], dtype=float).ravel())
                attrs = dict(node.attrs)
    except OSError as exc:
        raise InputError(f"{where}: not a readable HDF5 file ({exc})") from None
    lengths = {len(r) for r in rows}
    if len(lengths) != 1:
        raise InputError(f"{where}: channels have different lengths {sorted(lengths)}")
    return np.vstack(rows), attrs


def _read_text(file: Path, cols, delimiter, skip_header: int, where: str) -> np.ndarray:
    if not file.exists():
        raise InputError(f"{where}: file not found")
    if delimiter is None and file.suffix.lower() == ".csv":
        delimiter = ","
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data": below
            table = np.loadtxt(file, delimiter=delimiter, skiprows=skip_header, ndmin=2)
    except ValueError as exc:
        first = str(exc).splitlines()[0]
        raise InputError(f"{where}: not a numeric table ({first})") from None
    except OSError as exc:  # a folder, an unreadable file
        raise InputError(f"{where}: cannot read ({exc.strerror or exc})") from None
    if table.size == 0:
        raise InputError(f"{where}: no data rows (the file is empty or only a header)")
    rows = []
    for name, index, _, _ in cols:
        if not isinstance(index, (int, np.integer)):
            raise InputError(f"{where}: channel {name!r}: expected an integer column index, "
                             f"got {index!r}")
        if not 0 <= index < table.shape[1]:
            raise InputError(f"{where}: channel {name!r}: column {index} (0-based) out of range, "
                             f"the file has {table.shape[1]} columns")
        rows.append(table[:, index])
    return np.vstack(rows)


def read_test_data(
    path,
    *,
    fs: float | None,
    columns,
    delimiter: str | None = None,
    skip_header: int = 0,
) -> TestRecord:
    """Read a multi-channel test record and scale every channel to SI.

    Parameters
    ----------
    path : str or Path
        A whitespace/CSV text table (one row per sample, one column per channel), or an HDF5
        source written ``FILE.h5:/group`` (a group of 1-D datasets, one per channel, or a 2-D
        dataset with samples along its first axis).
    fs : float or None
        Sampling rate, Hz. ``None`` only for HDF5 sources carrying an ``fs`` attribute.
    columns : mapping or list
        ``{name: (index, scale, unit)}``: 0-based column index (or HDF5 dataset name), the factor
        converting the stored value (e.g. volts) to ``unit`` (SI), and that unit. A plain list of
        names takes columns 0, 1, ... unscaled.
    delimiter : str, optional
        Text delimiter; whitespace by default, ``","`` for ``.csv`` files.
    skip_header : int
        Text lines to skip at the top.

    Returns
    -------
    TestRecord

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from shakerdesign.fe_update.testdata import read_test_data
    >>> path = Path(tempfile.mkdtemp()) / "daq.csv"
    >>> _ = path.write_text("t,volts\\n0.0,0.1\\n0.01,0.2\\n")
    >>> rec = read_test_data(path, fs=100.0, skip_header=1, columns={"hmd": (1, 9.8, "m/s^2")})
    >>> rec.channels, rec.channel("hmd").round(3)
    (['hmd'], array([0.98, 1.96]))
    """
    where = str(path)
    cols = _normalise_columns(columns, where)
    h5 = _split_h5(path)
    attrs: dict = {}
    if h5 is not None:
        raw, attrs = _read_h5(h5[0], h5[1], cols, where)
    else:
        raw = _read_text(Path(path), cols, delimiter, skip_header, where)
    if fs is None:
        if "fs" not in attrs:
            raise InputError(f"{where}: no sampling rate given and no 'fs' attribute in the file")
        fs = float(np.asarray(attrs["fs"]).ravel()[0])
    if not np.all(np.isfinite(raw)):
        bad = int(np.argwhere(~np.isfinite(raw))[0, 1])
        raise InputError(f"{where}: non-finite value at sample {bad} (row {bad + 1 + skip_header})")
    scales = np.array([c[2] for c in cols])
    data = raw * scales[:, None]
    return TestRecord(
        data=data,
        fs=float(fs),
        channels=[c[0] for c in cols],
        units=[c[3] for c in cols],
        source={
            "path": where,
            "columns": {c[0]: c[1] if isinstance(c[1], str) else int(c[1]) for c in cols},
            "scale": {c[0]: c[2] for c in cols},
        },
    )


TOWER5_G = 9.8  # the author's value of g in the volt-to-unit factors (SOURCE.md), not G0

# The white-noise file of the five-story tower: 8 columns in volts (SOURCE.md). The floors in
# columns 3-7 are NOT in order: 3 -> floor 5, 4 -> floor 4, 5 -> floor 1, 6 -> floor 2, 7 -> 3.
# Factors are the author's [1, g, -g, 2, 2, 1, 1, 2.25/9] (the -g flips the 5th-floor sensor).
TOWER5_COLUMNS = {
    "command": (0, 1.0, "V"),
    "hmd": (1, TOWER5_G, "m/s^2"),
    "1:acceleration": (4, 2.0, "m/s^2"),
    "2:acceleration": (5, 1.0, "m/s^2"),
    "3:acceleration": (6, 1.0, "m/s^2"),
    "4:acceleration": (3, 2.0, "m/s^2"),
    "5:acceleration": (2, -TOWER5_G, "m/s^2"),
    # Unit uncertain in SOURCE.md; the author's factor 2.25/9 is kept and the unit left open.
    "1:displacement": (7, 2.25 / 9.0, "unknown"),
}
TOWER5_FS = 100.0


def read_tower5_whitenoise(path) -> TestRecord:
    """The five-story tower's white-noise test file (``whitenoise_01.dat`` layout).

    Channels: ``command`` (V), ``hmd`` (HMD absolute acceleration, m/s^2), ``1:acceleration``
    .. ``5:acceleration`` (absolute floor accelerations, m/s^2) and ``1:displacement``
    (author's factor, unit not documented), at 100 Hz.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from shakerdesign.fe_update.testdata import read_tower5_whitenoise
    >>> path = Path(tempfile.mkdtemp()) / "whitenoise.dat"
    >>> _ = path.write_text("0.5 0.1 0 0 0 0 0 0\\n-0.5 -0.1 0 0 0 0 0 0\\n")
    >>> rec = read_tower5_whitenoise(path)
    >>> rec.fs, rec.channels[:3], rec.channel("command")
    (100.0, ['command', 'hmd', '1:acceleration'], array([ 0.5, -0.5]))
    """
    rec = read_test_data(path, fs=TOWER5_FS, columns=TOWER5_COLUMNS)
    rec.source["preset"] = "tower5-whitenoise"
    return rec


PRESETS = {"tower5-whitenoise": read_tower5_whitenoise}
