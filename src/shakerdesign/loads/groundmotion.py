"""Ground-motion records: readers, processing, and a Kanai–Tajimi / Clough–Penzien generator.

A :class:`GroundMotion` is one ground-acceleration channel in m/s^2 sampled at ``fs`` Hz, with a
``source`` dict saying where it came from (file, unit, scale factor, every processing step, or the
seed and parameters of a synthetic record), so that a design can always be traced back to it.

The thesis (§3.2.6, §3.3.4) drives the tower with El Centro 1940 NS and Hachinohe 1968 NS scaled
to a PGA of 0.05 g, and also uses a Kanai–Tajimi filtered artificial earthquake.

Units are converted once, in the readers, with :func:`shakerdesign.core.units.to_si`
(``"cm/s^2"`` = ``"gal"``, ``"m/s^2"``, ``"g"``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable as _jsonable
from shakerdesign.core.readers import (
    TIME_STEP_RTOL,
    check_time_step,
    is_time_column,
    read_rows,
    read_text,
    time_step,
)
from shakerdesign.core.records import SampledRecord
from shakerdesign.core.units import to_si
from shakerdesign.loads import check_record_length

__all__ = [
    "GroundMotion",
    "kanai_tajimi",
    "kanai_tajimi_psd",
    "jennings_envelope",
    "read_record",
    "read_at2",
    "baseline_correct",
    "band_limit",
    "scale_to_pga",
]


@dataclass(frozen=True)
class GroundMotion(SampledRecord):
    """One ground-acceleration record (a :class:`~shakerdesign.core.records.SampledRecord` of one
    channel, ``"ground acceleration"`` in m/s^2, t0 = 0: the record's clock starts at its
    first sample; a file's own first time stamp is kept in ``source["t0_s"]``).

    Parameters
    ----------
    accel : ndarray, shape (N,)
        Ground acceleration in m/s^2.
    fs : float
        Sampling rate in Hz.
    name : str
        A short label (file stem, or ``"kanai-tajimi"``).
    source : dict
        Provenance: ``file``, ``unit``, ``scale`` (factor applied to the file's numbers to get
        m/s^2), ``processing`` (list of steps, each a dict), and for synthetic records
        ``generator``, ``seed`` and the filter parameters.

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> quake = sd.GroundMotion(accel=np.sin(np.arange(500) / 10.0), fs=100.0, name="sine")
    >>> quake.fs, quake.accel.size
    (100.0, 500)
    """

    accel: np.ndarray
    fs: float
    name: str = "ground motion"
    source: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        accel = np.asarray(self.accel, dtype=float)
        if accel.ndim != 1 or accel.size == 0:
            raise InputError(f"{self.name}: accel must be a non-empty 1-D array, got {accel.shape}")
        if accel.size < 2:
            raise InputError(f"{self.name}: {accel.size} sample; a ground motion needs at least 2 "
                             "(in practice several periods of the building's first mode)")
        if not np.all(np.isfinite(accel)):
            raise InputError(f"{self.name}: accel has non-finite values")
        if not (np.isfinite(self.fs) and self.fs > 0):
            raise InputError(f"{self.name}: fs must be positive and finite, got {self.fs}")
        object.__setattr__(self, "accel", accel)
        object.__setattr__(self, "fs", float(self.fs))
        src = dict(self.source)
        src.setdefault("processing", [])
        src["processing"] = list(src["processing"])
        object.__setattr__(self, "source", src)

    @property
    def samples(self) -> np.ndarray:
        """The acceleration as one channel, shape (1, N), m/s^2."""
        return self.accel[np.newaxis, :]

    @property
    def channels(self) -> list[str]:  # type: ignore[override]
        return ["ground acceleration"]

    @property
    def units(self) -> list[str]:  # type: ignore[override]
        return ["m/s^2"]

    @property
    def t0(self) -> float:  # type: ignore[override]
        return 0.0

    @property
    def provenance(self) -> dict:
        """Where the record came from and how it was processed (``source``)."""
        return self.source

    @property
    def pga(self) -> float:
        """Peak ground acceleration max|a| in m/s^2."""
        return float(np.max(np.abs(self.accel)))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (no arrays)."""
        return {
            "name": self.name,
            "fs_hz": self.fs,
            "dt_s": self.dt,
            "n_samples": int(self.accel.size),
            "duration_s": self.duration_s,
            "pga_m_s2": self.pga,
            "pga_g": self.pga / 9.80665,
            "rms_m_s2": float(np.sqrt(np.mean(self.accel**2))),
            "source": _jsonable(self.source),
        }

    def _with(self, accel: np.ndarray, step: dict[str, Any]) -> GroundMotion:
        src = dict(self.source)
        src["processing"] = [*self.source.get("processing", []), step]
        return replace(self, accel=accel, source=src)


# --------------------------------------------------------------------------------------------
# Kanai–Tajimi / Clough–Penzien artificial record
# --------------------------------------------------------------------------------------------


def kanai_tajimi_psd(
    omega: np.ndarray,
    *,
    S0: float = 1.0,
    omega_g: float = 15.6,
    zeta_g: float = 0.6,
    omega_f: float | None = 1.5,
    zeta_f: float = 0.6,
) -> np.ndarray:
    """Two-sided Kanai–Tajimi (× Clough–Penzien) PSD in (m/s^2)^2/(rad/s).

    .. math::

        S(\\omega) = S_0\\,
        \\frac{\\omega_g^4 + 4\\zeta_g^2\\omega_g^2\\omega^2}
              {(\\omega_g^2-\\omega^2)^2 + 4\\zeta_g^2\\omega_g^2\\omega^2}
        \\cdot
        \\frac{\\omega^4}{(\\omega_f^2-\\omega^2)^2 + 4\\zeta_f^2\\omega_f^2\\omega^2}

    The first factor is Kanai (1957) / Tajimi (1960): white-noise bedrock acceleration filtered
    by one soil layer (frequency ``omega_g``, damping ``zeta_g``). The second is the high-pass
    of Clough & Penzien (1975, *Dynamics of Structures*) that removes the KT spectrum's non-zero
    value at ω = 0, which otherwise gives unbounded ground velocity and displacement.
    ``omega_f=None`` leaves it out. ``S0`` is the two-sided white-noise intensity, defined
    over −∞ < ω < ∞ (variance = ∫ S dω).

    Parameters
    ----------
    omega : array_like
        Circular frequencies, rad/s.
    S0 : float
        Two-sided white-noise intensity, (m/s^2)^2/(rad/s).
    omega_g, zeta_g : float
        Soil frequency (rad/s) and damping ratio of the Kanai–Tajimi filter.
    omega_f, zeta_f : float
        Frequency (rad/s) and damping ratio of the Clough–Penzien high-pass; ``omega_f=None``
        leaves it out.

    Returns
    -------
    ndarray
        S(ω), (m/s^2)^2/(rad/s), the shape of ``omega``.
    """
    w2 = np.asarray(omega, dtype=float) ** 2
    kt = (omega_g**4 + 4 * zeta_g**2 * omega_g**2 * w2) / (
        (omega_g**2 - w2) ** 2 + 4 * zeta_g**2 * omega_g**2 * w2
    )
    if omega_f is not None:
        kt = kt * w2**2 / ((omega_f**2 - w2) ** 2 + 4 * zeta_f**2 * omega_f**2 * w2)
    return S0 * kt


def _kt_cp_frequency_response(omega, omega_g, zeta_g, omega_f, zeta_f):
    """H(jω) of the KT (and CP) filters: |H|^2 S0 is :func:`kanai_tajimi_psd`."""
    s = 1j * np.asarray(omega, dtype=float)
    h = (2 * zeta_g * omega_g * s + omega_g**2) / (s**2 + 2 * zeta_g * omega_g * s + omega_g**2)
    if omega_f is not None:
        h = h * s**2 / (s**2 + 2 * zeta_f * omega_f * s + omega_f**2)
    return h


def jennings_envelope(t: np.ndarray, t_rise: float, t_strong: float, decay: float) -> np.ndarray:
    """Jennings, Housner & Tsai (1968) envelope: (t/t1)^2, then 1 until t2, then exp(−c(t−t2)).

    ``t_rise`` = t1 and ``t_strong`` = t2 in s, ``decay`` = c in 1/s. Zero at t = 0.
    """
    t = np.asarray(t, dtype=float)
    env = np.ones_like(t)
    if t_rise > 0:
        rise = t < t_rise
        env[rise] = (t[rise] / t_rise) ** 2
    else:
        env[t <= 0] = 0.0
    tail = t > t_strong
    env[tail] = np.exp(-decay * (t[tail] - t_strong))
    return env


@dataclass(frozen=True)
class SiteFilter:
    """The filters a Kanai–Tajimi record is shaped by (:func:`kanai_tajimi_psd`).

    Attributes
    ----------
    omega_g, zeta_g : float
        Kanai–Tajimi soil frequency (rad/s) and damping. Defaults 15.6 rad/s and 0.6 are the
        firm-soil values of Tajimi (1960) as commonly quoted.
    omega_f, zeta_f : float
        Clough–Penzien high-pass frequency (rad/s) and damping; ``omega_f=None`` skips it.
        Defaults 1.5 rad/s and 0.6 (about ωg/10, the usual choice).
    """

    omega_g: float = 15.6
    zeta_g: float = 0.6
    omega_f: float | None = 1.5
    zeta_f: float = 0.6


def kanai_tajimi(
    duration_s: float,
    fs: float,
    *,
    pga: float | None = None,
    seed: int = 0,
    site: SiteFilter | None = None,
    envelope: tuple | None = ("jennings",),
    S0: float = 1e-3,
    name: str = "kanai-tajimi",
) -> GroundMotion:
    """Artificial ground acceleration: Gaussian white noise through the KT–CP filter, enveloped.

    Parameters
    ----------
    duration_s, fs : float
        Length in s and sampling rate in Hz; N = round(duration_s·fs) samples.
    pga : float, optional
        Target peak ground acceleration in m/s^2; the record is scaled so max|a| = pga exactly
        (``S0`` then only fixes the shape, not the level).
    seed : int
        Seed of :func:`numpy.random.default_rng`; same seed and parameters ⇒ identical record.
    site : SiteFilter, optional
        The soil (Kanai–Tajimi) and high-pass (Clough–Penzien) filters; default
        :class:`SiteFilter` ``()``, firm soil.
    envelope : tuple or None
        ``("jennings", t_rise, t_strong, decay)`` (s, s, 1/s; see :func:`jennings_envelope`).
        ``("jennings",)`` uses t_rise = 0.1·T, t_strong = 0.5·T and the decay that brings the
        envelope to 0.05 at the end. ``None`` returns the stationary process (for checks).
    S0 : float
        Two-sided white-noise intensity in (m/s^2)^2/(rad/s) (see :func:`kanai_tajimi_psd`).
    name : str
        Label of the record.

    Returns
    -------
    GroundMotion
        In m/s^2 at ``fs``; ``source`` holds the generator, seed, filter and envelope
        parameters and the scale applied.

    Notes
    -----
    The filter is applied exactly in the frequency domain: the rfft of N white Gaussian samples
    of variance 2π·S0/dt (two-sided PSD S0 up to the Nyquist frequency) is multiplied by the
    analytic H(jω_k) of the KT–CP filters and transformed back. The result is a circularly
    stationary sample whose expected periodogram is S0·|H(jω_k)|^2 at every DFT bin, with no
    discretisation error and no start-up transient; the envelope is applied afterwards.

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> quake = sd.kanai_tajimi(10.0, 100.0, pga=0.05 * sd.G0, seed=1)
    >>> quake.accel.size, round(float(np.max(np.abs(quake.accel))) / sd.G0, 6)
    (1000, 0.05)
    """
    if not (np.isfinite(duration_s) and duration_s > 0 and np.isfinite(fs) and fs > 0):
        raise InputError(
            f"kanai_tajimi: duration_s and fs must be positive, got {duration_s}, {fs}"
        )
    check_record_length(duration_s * fs, f"kanai_tajimi: {duration_s:g} s at {fs:g} Hz")
    n = int(round(duration_s * fs))
    if n < 2:
        raise InputError(f"kanai_tajimi: duration_s·fs = {n} samples; need at least 2")
    site = SiteFilter() if site is None else site
    omega_g, zeta_g, omega_f, zeta_f = site.omega_g, site.zeta_g, site.omega_f, site.zeta_f
    for label, val in (("omega_g", omega_g), ("zeta_g", zeta_g), ("S0", S0)):
        if not (np.isfinite(val) and val > 0):
            raise InputError(f"kanai_tajimi: {label} must be positive, got {val}")
    if omega_f is not None and not (omega_f > 0 and zeta_f > 0):
        raise InputError(
            f"kanai_tajimi: omega_f and zeta_f must be positive, got {omega_f}, {zeta_f}"
        )
    dt = 1.0 / fs
    rng = np.random.default_rng(seed)
    white = rng.standard_normal(n) * math.sqrt(2 * math.pi * S0 / dt)
    omega = 2 * math.pi * np.fft.rfftfreq(n, dt)
    h = _kt_cp_frequency_response(omega, omega_g, zeta_g, omega_f, zeta_f)
    accel = np.fft.irfft(np.fft.rfft(white) * h, n)

    t = np.arange(n) * dt
    env_params = None
    bad_envelope = f"kanai_tajimi: envelope must be ('jennings', t1, t2, c), got {envelope}"
    if envelope is not None:
        if not envelope or envelope[0] != "jennings":
            raise InputError(bad_envelope)
        if len(envelope) == 1:
            total = n * dt
            t1, t2 = 0.1 * total, 0.5 * total
            c = -math.log(0.05) / (total - t2)
        elif len(envelope) == 4:
            t1, t2, c = (float(v) for v in envelope[1:])
            if not (0 <= t1 <= t2 and c > 0):
                raise InputError(
                    f"kanai_tajimi: envelope needs 0 <= t_rise <= t_strong and decay > 0, "
                    f"got {envelope}"
                )
        else:
            raise InputError(bad_envelope)
        accel = accel * jennings_envelope(t, t1, t2, c)
        env_params = {"kind": "jennings", "t_rise_s": t1, "t_strong_s": t2, "decay_1_s": c}

    scale = 1.0
    if pga is not None:
        if not (np.isfinite(pga) and pga > 0):
            raise InputError(f"kanai_tajimi: pga must be positive, got {pga}")
        scale = pga / np.max(np.abs(accel))
        accel = accel * scale
    source = {
        "generator": "kanai_tajimi",
        "seed": seed,
        "omega_g_rad_s": omega_g,
        "zeta_g": zeta_g,
        "omega_f_rad_s": omega_f,
        "zeta_f": zeta_f if omega_f is not None else None,
        "S0": S0,
        "envelope": env_params,
        "pga_m_s2": pga,
        "scale": float(scale),
        "unit": "m/s^2",
        "processing": [],
    }
    return GroundMotion(accel=accel, fs=fs, name=name, source=source)


# --------------------------------------------------------------------------------------------
# Readers
# --------------------------------------------------------------------------------------------


def _check_dt(dt, path) -> float:
    if dt is None:
        raise InputError(f"{path}: missing dt; give the sampling interval in s (e.g. dt=0.01)")
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise InputError(f"{path}: dt must be a number in s, got {dt!r}") from None
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"{path}: dt must be positive and finite, got {dt}")
    return dt


def _pick_columns(rows, path, column, time_column):
    """(column, time_column) to read, detecting a time column when neither is given.

    Detection only when every line has the same number (>= 2) of entries and there are at least
    3 lines: a column that increases in equal steps is the time; the other column of a
    two-column file is then the acceleration. Anything else is read row-major, as archives of
    several values a line are.
    """
    widths = {len(values) for _, values in rows}
    width = widths.pop() if len(widths) == 1 else None
    if column is None and time_column is None:
        if width is None or width < 2 or len(rows) < 3:
            return None, None
        table = np.array([values for _, values in rows])
        times = [c for c in range(width) if is_time_column(table[:, c])]
        if not times:
            return None, None
        time_column = times[0]
    if column is None:
        others = [c for c in range(width or 0) if c != time_column]
        if len(others) != 1:
            raise InputError(
                f"{path}: column {time_column} (0-based) is the time and the file has "
                f"{'lines of different lengths' if width is None else f'{width} columns'}; say "
                f"which column is the acceleration (column = k, 0-based)")
        column = others[0]
    if time_column is not None and time_column == column:
        raise InputError(f"{path}: column {column} cannot be both the time and the acceleration")
    for c, what in ((column, "column"), (time_column, "time_column")):
        if c is not None and (not isinstance(c, (int, np.integer)) or c < 0):
            raise InputError(f"{path}: {what} = {c!r}; expected a column number >= 0 (0-based)")
    return int(column), None if time_column is None else int(time_column)


def read_record(
    path,
    *,
    dt: float | None = None,
    unit: str,
    column: int | None = None,
    time_column: int | None = None,
    skip_header: int = 0,
    name: str | None = None,
) -> GroundMotion:
    """Read a ground-acceleration record from a text file.

    Parameters
    ----------
    path : path-like
        Text file. A file whose lines all have the same number of entries, one of which
        increases in equal steps, is read as columns: that one is the time (s) and the other
        (of two) the acceleration. Otherwise, with ``column=None``, every number of every line is
        read, row-major (one value a line, or several a line as in many archives).
    dt : float, optional
        Sampling interval in s. Required without a time column; with one it must agree with its
        step (within 0.1 %: a record resampled to 200 Hz is not read as 100 Hz), and is taken
        from it when left out.
    unit : str
        Unit of the acceleration: ``"cm/s^2"`` (``"gal"``), ``"m/s^2"`` or ``"g"``.
    column : int, optional
        The acceleration's column (0-based); each line is then a row.
    time_column : int, optional
        The time column (0-based, in s); checked to be uniformly sampled.
    skip_header : int
        Lines to skip at the top.
    name : str, optional
        Label; default the file stem.

    Returns
    -------
    GroundMotion
        In m/s^2; ``source`` records the file, unit, scale, columns and dt.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "quake.txt"
    >>> np.savetxt(path, [0.0, 50.0, -100.0, 25.0, 0.0])      # cm/s^2 every 0.01 s
    >>> quake = sd.read_record(path, dt=0.01, unit="cm/s^2")
    >>> quake.fs, [round(float(a), 6) for a in quake.accel]
    (100.0, [0.0, 0.5, -1.0, 0.25, 0.0])
    """
    path = Path(path)
    if dt is not None:
        dt = _check_dt(dt, path)
    scale = to_si("acceleration", unit, str(path))
    rows = read_rows(path, skip_header=skip_header)
    if not rows:
        raise InputError(f"{path}: empty record; expected acceleration values")
    column, time_column = _pick_columns(rows, path, column, time_column)
    t0 = 0.0
    if column is None:
        raw = np.asarray([v for _, values in rows for v in values], dtype=float)
        layout = "row-major"
    else:
        for line_no, values in rows:
            for c in (column, time_column):
                if c is not None and c >= len(values):
                    raise InputError(f"{path}: line {line_no}: no column {c} (0-based) in "
                                     f"{len(values)} entries")
        raw = np.asarray([values[column] for _, values in rows], dtype=float)
        layout = "columns"
        if time_column is not None:
            step = time_step(np.asarray([values[time_column] for _, values in rows]),
                             f"{path}: time column {time_column}", first_row=rows[0][0])
            if dt is not None:
                check_time_step(step, dt, str(path))
            else:
                dt = 1.0 / step.fs_hz
            t0 = step.t0_s
    dt = _check_dt(dt, path)
    source: dict[str, Any] = {
        "file": str(path),
        "format": "text",
        "layout": layout,
        "unit": unit,
        "scale": scale,
        "column": column,
        "time_column": time_column,
        "t0_s": t0,
        "skip_header": skip_header,
        "dt_s": dt,
        "processing": [],
    }
    return GroundMotion(accel=raw * scale, fs=1.0 / dt, name=name or path.stem, source=source)


_AT2_NEW = re.compile(r"NPTS\s*=\s*(\d+)\s*,?\s*DT\s*=\s*([-+0-9.Ee]+)", re.IGNORECASE)
_AT2_OLD = re.compile(r"^\s*(\d+)\s+([-+0-9.Ee]+)\s+NPTS\s*,?\s*DT", re.IGNORECASE)


def read_at2(path, unit: str = "g", *, name: str | None = None,
             dt: float | None = None) -> GroundMotion:
    """Read a PEER NGA ``.AT2`` acceleration file.

    Four header lines; the 4th gives NPTS and DT, as ``"NPTS=  5000, DT=   .0050 SEC"`` (NGA
    West2) or ``"5000    0.0050  NPTS, DT"`` (older); then the values, several a line,
    row-major. Acceleration is in g unless ``unit`` says otherwise. The number of values must
    equal NPTS: a mismatch means the header's dt cannot be trusted either. A ``dt`` (s) given
    besides the header must be the header's DT: two steps for one record contradict.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import shakerdesign as sd
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "quake.AT2"
    >>> _ = path.write_text("PEER NGA STRONG MOTION DATABASE RECORD\\nan example\\n"
    ...                     "ACCELERATION TIME SERIES IN UNITS OF G\\n"
    ...                     "NPTS=    4, DT=   .0100 SEC\\n  0.0  0.1  -0.2  0.0\\n")
    >>> quake = sd.read_at2(path)
    >>> quake.fs, round(float(quake.accel[2]), 5)
    (100.0, -1.96133)
    """
    path = Path(path)
    scale = to_si("acceleration", unit, str(path))
    lines = read_text(path).splitlines()
    if not lines:
        raise InputError(f"{path}: empty file; expected a PEER .AT2 record")
    if len(lines) < 4:
        raise InputError(f"{path}: {len(lines)} lines; a PEER .AT2 file has 4 header lines")
    header = lines[3]
    match = _AT2_NEW.search(header) or _AT2_OLD.search(header)
    if match is None:
        raise InputError(
            f"{path}: line 4: no NPTS and DT; expected "
            f"'NPTS= 5000, DT= .0050 SEC' or '5000 0.0050 NPTS, DT'"
        )
    npts = int(match.group(1))
    try:
        dt_value = float(match.group(2))
    except ValueError:
        raise InputError(f"{path}: line 4: DT {match.group(2)!r} is not a number") from None
    dt_header = _check_dt(dt_value, f"{path}: line 4")
    if dt is not None and abs(_check_dt(dt, path) - dt_header) > TIME_STEP_RTOL * dt_header:
        raise InputError(f"{path}: line 4: the header's DT = {dt_header:g} s and the given "
                         f"`dt` = {dt:g} s contradict; leave `dt` out (the header gives it) or "
                         "correct the file")
    dt = dt_header
    raw = np.asarray([v for _, values in read_rows(path, skip_header=4) for v in values])
    if raw.size == 0:
        raise InputError(f"{path}: no acceleration values after the 4 header lines")
    if raw.size != npts:
        raise InputError(
            f"{path}: header says NPTS={npts} (DT={dt} s, {npts * dt:g} s) but the file has "
            f"{raw.size} values; dt and the record are inconsistent"
        )
    source = {
        "file": str(path),
        "format": "PEER AT2",
        "unit": unit,
        "scale": scale,
        "dt_s": dt,
        "npts": npts,
        "header": [line.strip() for line in lines[:4]],
        "processing": [],
    }
    return GroundMotion(accel=raw * scale, fs=1.0 / dt, name=name or path.stem, source=source)


# --------------------------------------------------------------------------------------------
# Processing (each returns a new record with the step appended to source["processing"])
# --------------------------------------------------------------------------------------------


def baseline_correct(
    gm: GroundMotion, order: int = 1, *, fit: str = "acceleration"
) -> GroundMotion:
    """Remove a least-squares polynomial baseline.

    ``fit="acceleration"``: fit a polynomial of degree ``order`` in t to the acceleration and
    subtract it (``order=0`` removes the mean). ``fit="velocity"``: integrate to velocity
    (trapezoid), fit a polynomial of degree ``order + 1`` to it (its constant term absorbs the
    unknown initial velocity) and subtract the polynomial's derivative from the acceleration:
    this removes the drift of the velocity rather than of the acceleration (the classic
    correction of strong-motion records).
    """
    if order < 0:
        raise InputError(f"baseline_correct: order must be >= 0, got {order}")
    t = gm.time
    # Scale time to [0, 1] so the Vandermonde matrix stays well conditioned.
    tau = t / max(t[-1], gm.dt)
    if fit == "acceleration":
        vander = np.vander(tau, order + 1, increasing=True)
        coef, *_ = np.linalg.lstsq(vander, gm.accel, rcond=None)
        accel = gm.accel - vander @ coef
    elif fit == "velocity":
        vel = np.concatenate(([0.0], np.cumsum(0.5 * (gm.accel[1:] + gm.accel[:-1])) * gm.dt))
        powers = np.arange(0, order + 2)
        vander = tau[:, None] ** powers
        coef, *_ = np.linalg.lstsq(vander, vel, rcond=None)
        # d/dt of sum c_k tau^k, with tau = t / T: the constant term drops out.
        dvander = powers[1:] * tau[:, None] ** (powers[1:] - 1) / max(t[-1], gm.dt)
        accel = gm.accel - dvander @ coef[1:]
    else:
        raise InputError(f"baseline_correct: fit must be 'acceleration' or 'velocity', got {fit!r}")
    return gm._with(accel, {"step": "baseline_correct", "order": order, "fit": fit})


def band_limit(
    gm: GroundMotion, f_lo: float | None, f_hi: float | None, order: int = 4
) -> GroundMotion:
    """Zero-phase Butterworth band-pass (``sosfiltfilt``) between ``f_lo`` and ``f_hi`` Hz.

    ``f_lo=None`` gives a low-pass, ``f_hi=None`` a high-pass. Being applied forward and
    backward, the magnitude response is the Butterworth one squared (effective order 2·order)
    and the phase is zero.
    """
    nyq = gm.fs / 2
    if f_lo is None and f_hi is None:
        raise InputError("band_limit: give f_lo, f_hi or both (Hz)")
    if f_lo is not None and not (0 < f_lo < nyq):
        raise InputError(f"band_limit: f_lo must be in (0, {nyq:g}) Hz, got {f_lo}")
    if f_hi is not None and not (0 < f_hi < nyq):
        raise InputError(f"band_limit: f_hi must be in (0, {nyq:g}) Hz (below Nyquist), got {f_hi}")
    if f_lo is not None and f_hi is not None and not f_lo < f_hi:
        raise InputError(f"band_limit: need f_lo < f_hi, got {f_lo} and {f_hi}")
    if f_lo is None:
        sos = signal.butter(order, f_hi, btype="lowpass", fs=gm.fs, output="sos")
    elif f_hi is None:
        sos = signal.butter(order, f_lo, btype="highpass", fs=gm.fs, output="sos")
    else:
        sos = signal.butter(order, [f_lo, f_hi], btype="bandpass", fs=gm.fs, output="sos")
    pad = 3 * (2 * len(sos) + 1)  # what sosfiltfilt pads either end with (its default)
    if gm.accel.size <= pad:
        raise InputError(f"band_limit: the record has {gm.accel.size} sample(s); the zero-phase "
                         f"filter needs more than {pad}")
    accel = signal.sosfiltfilt(sos, gm.accel)
    step = {"step": "band_limit", "f_lo_hz": f_lo, "f_hi_hz": f_hi, "order": order,
            "filter": "butterworth sosfiltfilt (zero phase)"}
    return gm._with(accel, step)


def scale_to_pga(gm: GroundMotion, pga: float) -> GroundMotion:
    """Scale the record so its peak |a| equals ``pga`` (m/s^2).

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> quake = sd.scale_to_pga(sd.kanai_tajimi(10.0, 100.0, seed=1), 1.0)
    >>> round(float(np.max(np.abs(quake.accel))), 12)
    1.0
    """
    if not (np.isfinite(pga) and pga > 0):
        raise InputError(f"scale_to_pga: pga must be positive (m/s^2), got {pga}")
    current = gm.pga
    if current == 0:
        raise InputError(f"scale_to_pga: record {gm.name!r} is all zeros; cannot scale")
    factor = pga / current
    step = {"step": "scale_to_pga", "pga_m_s2": pga, "factor": factor}
    return gm._with(gm.accel * factor, step)
