"""What the rig accepts, and the check every command passes before a file is written.

A :class:`RigProfile` lists the limits of one test rig (sample rate, command channel and unit,
command range, rate, length, ramps, and the actuator's force / stroke / velocity limits). It is
read from a TOML file by :func:`load_rig` (top-level keys, or a ``[rig]`` table, so a job file
can embed it) or from a dict by :func:`rig_from_dict`. :func:`check_command` returns the
:class:`Violation` s of a :class:`~shakerdesign.export.signal.CommandSignal`; writers refuse to
write when there is any (:class:`~shakerdesign.core.limits.RigLimitError`).

Ramp criterion (``ramp_in_s`` / ``ramp_out_s``)
-----------------------------------------------
The rig must start and stop at rest, so a command that steps on or off is refused. Precisely,
with ``A`` the peak ``max |x|`` of the checked channel, ``z`` the zero tolerance (``zero_tol``,
default 1e-3 of the larger range bound, or 1e-3 of ``A`` without a range), ``T`` the required
ramp length and ``tau`` the time from the first sample (ramp-in) or to the last sample
(ramp-out) divided by ``T``:

* the first (last) sample satisfies ``|x| <= z``;
* every sample with ``tau < 1`` satisfies ``|x| <= A * w(tau) + z`` with
  ``w(tau) = max(tau, (1 - cos(pi * tau)) / 2)``.

``w`` is the upper hull of the linear and the cosine (Hann) ramp, so a command enveloped by
either shape over at least ``T`` passes (the envelope of the thesis, Fig. 3.2(b), ramps the load
up over t1 and down over t2), while a step, or a ramp shorter than ``T``, fails: a linear ramp
of length T/2 is at half its peak at tau = 1/4, where ``w = 1/4``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import (
    ACCELERATION,
    EXCITER_LIMITS,
    FORCE,
    RigLimitError,
    RigProfile,
    check_range,
    rig_from_dict,
    violations_line,
)
from shakerdesign.core.units import format_number, format_quantity
from shakerdesign.export.replay import peak_between_samples, recorded_plant
from shakerdesign.export.signal import CommandSignal

__all__ = ["CommandSummary", "LimitCheck", "RigLimitError", "RigProfile", "Violation",
           "check_command", "check_range", "conform_command", "evaluate_limits", "exciter_checks",
           "load_rig",
           "peak_between_samples",
           "ramp_envelope", "resample_command", "rig_from_dict", "summarize_command",
           "violations_line"]

# Relative mismatch of sample rates still counted as equal (float formatting of 1/dt in files).
FS_RTOL = 1e-9
# Default zero tolerance of ramp ends, as a fraction of the larger range bound: 10 mV at
# +/-10 V, about 3 LSB of a 16-bit DAC, far below anything an actuator feels as a step.
ZERO_TOL_FRACTION = 1e-3


@dataclass
class LimitCheck:
    """One limit of the rig measured on a command.

    ``value`` is the command's worst value for the limit, ``allowed`` the rig's bound,
    ``excess`` by how much it is exceeded (<= 0 when within the limit; ``-excess`` is the
    margin), ``time_s`` and ``sample`` where the worst sample is (None when not local in time).
    """

    limit: str
    value: float
    allowed: float | list | str | None
    excess: float
    channel: str = ""
    unit: str = ""
    time_s: float | None = None
    sample: int | None = None
    detail: str = ""

    @property
    def passed(self) -> bool:
        return not (self.excess > 0)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["passed"] = self.passed
        return d

    def message(self) -> str:
        """One line: which limit, by how much and where in time (engineering prefixes)."""
        u = f" {self.unit}" if self.unit else ""

        def q(value) -> str:
            return format_quantity(value, self.unit) if self.unit else format_number(value)

        who = self.channel or "command"
        where = ""
        if self.time_s is not None:
            where = f" at t = {self.time_s:.6g} s"
            if self.sample is not None:
                where += f" (sample {self.sample})"
        if self.detail:
            return f"{who}: {self.detail}{where}"
        lim = self.limit
        if lim == "range":
            lo, hi = self.allowed  # type: ignore[misc, str-unpack]
            return f"{who} exceeds range [{lo:g}, {hi:g}]{u} by {q(self.excess)}{where}"
        if lim in ("rate", "duration", "force", "stroke", "velocity", "acceleration"):
            return (f"{who} {lim} {q(self.value)} exceeds the rig's {lim} limit "
                    f"{q(self.allowed)} by {q(self.excess)}{where}")
        return (f"{who} {lim}: {self.value:.6g}{u}, allowed {self.allowed}{u}, excess "
                f"{self.excess:.3g}{u}{where}")


class Violation(LimitCheck):
    """A :class:`LimitCheck` the command fails (``excess > 0``)."""


def load_rig(path) -> RigProfile:
    """Read a rig profile from a TOML file (top-level keys, or a ``[rig]`` table).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import shakerdesign as sd
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = pathlib.Path(folder) / "rig.toml"
    ...     _ = path.write_text('''
    ... name = "hmd-voltage"
    ... fs_hz = 100.0
    ... unit = "V"
    ... range = [-10.0, 10.0]
    ... ramp_in_s = 1.0
    ... ''')
    ...     rig = sd.load_rig(path)
    >>> rig.name, rig.fs_hz, rig.unit, rig.range, rig.ramp_in_s, rig.ramp_out_s
    ('hmd-voltage', 100.0, 'V', (-10.0, 10.0), 1.0, 0.0)
    """
    from shakerdesign.core.readers import read_toml

    path = Path(path)
    doc = read_toml(path, "rig profile")
    if "rig" in doc:
        # limits beside a [rig] table: one of the two would be silently ignored
        stray = [k for k, v in doc.items() if k not in ("rig", "name") and not isinstance(v, dict)]
        if stray:
            raise InputError(f"{path}: `{stray[0]}` at the top level and a [rig] table; give the "
                             "profile's keys in one place")
        return rig_from_dict(doc["rig"], f"{path} [rig]")
    return rig_from_dict(doc, str(path))


def zero_tolerance(rig: RigProfile, peak: float) -> float:
    """What counts as zero at a file's ends: the rig's own ``zero_tol``, else a fraction of its
    range, else of the command's peak."""
    if rig.zero_tol is not None:
        return rig.zero_tol
    if rig.range is not None:
        return ZERO_TOL_FRACTION * max(abs(rig.range[0]), abs(rig.range[1]))
    return ZERO_TOL_FRACTION * peak


def ramp_envelope(tau: np.ndarray) -> np.ndarray:
    """Ramp bound ``w(tau) = max(tau, (1 - cos(pi tau)) / 2)`` for 0 <= tau < 1, 1 beyond."""
    tau = np.clip(tau, 0.0, 1.0)
    return np.maximum(tau, 0.5 * (1.0 - np.cos(np.pi * tau)))


def _checked_channels(signal: CommandSignal, rig: RigProfile, checks: list) -> list[int]:
    """Rows to check: the rig's channel (a check fails when absent) or every channel."""
    if rig.channel is None:
        return list(range(signal.n_channels))
    if rig.channel not in signal.channels:
        checks.append(LimitCheck("channel", math.nan, rig.channel, math.inf,
                                 detail=f"no channel {rig.channel!r} the rig expects; file has "
                                 f"{', '.join(signal.channels)}"))
        return []
    return [signal.channels.index(rig.channel)]


def _check(lim, value, allowed, channel, t, fs, t0, detail=""):
    sample = None if t is None else int(round((t - t0) * fs))
    return LimitCheck(lim.name, value, allowed, value - allowed, channel, lim.unit, t, sample,
                      detail=detail if value > allowed or math.isnan(value) else "")


def _header_check(lim, allowed, predicted):
    from shakerdesign.core.units import format_quantity
    value = abs(float(predicted[lim.header_key]))
    return LimitCheck(lim.name, value, allowed, value - allowed, "header", lim.unit,
                      detail=f"predicted {lim.name} peak {format_quantity(value, lim.unit)} "
                      f"exceeds the rig's {format_quantity(allowed, lim.unit)} by "
                      f"{format_quantity(value - allowed, lim.unit)} (the header's; no model "
                      "recorded to re-simulate)" if value > allowed else "")


def _unchecked(lim, allowed):
    return LimitCheck(lim.name, math.nan, allowed, -math.inf, "not checked", lim.unit,
                      detail="not checked: the file records no model to re-simulate")


def _predicted(metadata: dict, lim):
    predicted = metadata.get("predicted")
    if not isinstance(predicted, dict) or predicted.get(lim.header_key) is None:
        return None
    try:
        float(predicted[lim.header_key])
    except (TypeError, ValueError):
        raise InputError(f"command metadata predicted.{lim.header_key}: expected a number, got "
                         f"{predicted[lim.header_key]!r}") from None
    return predicted


def exciter_checks(signal, row: int, rig) -> list:
    """The force / stroke / velocity / acceleration checks of channel ``row`` of ``signal``.

    Re-simulated on the recorded model (between samples, :func:`peak_between_samples`) when the
    file records one and the channel is the exciter's command; the samples themselves for the
    acceleration of an HMD command (unit m/s^2) and the force of a force command (unit N);
    otherwise the header's predicted peak, or a "not checked" line.
    """
    limits = [lim for lim in EXCITER_LIMITS if rig.allowed(lim) is not None]
    if not limits:
        return []
    x = signal.data[row]
    unit = signal.units[row]
    if not np.isfinite(x).all():
        return []  # the finite check already fails
    t0, fs = signal.t0, signal.fs
    recorded = recorded_plant(signal.metadata)
    if recorded is not None and recorded[0].command_unit != unit:
        recorded = None  # a voltage file: the actuator's model stands between volts and mass
    peaks = {}
    if recorded is not None:
        exciter, model = recorded
        peaks = peak_between_samples(exciter, model, x, fs, [lim.output for lim in limits])
    checks = []
    for lim in limits:
        allowed = rig.allowed(lim)
        if lim.output in peaks:
            value, t = peaks[lim.output]
            checks.append(_check(lim, value, allowed, "re-simulated", t0 + t, fs, t0))
            continue
        direct = ((lim is ACCELERATION and unit == "m/s^2")
                  or (lim is FORCE and unit == "N"))
        if lim is FORCE and unit == "m/s^2":
            spec = signal.metadata.get("exciter")
            mass = spec.get("mass_kg") if isinstance(spec, dict) else None
            if isinstance(mass, (int, float)) and not isinstance(mass, bool):
                k = int(np.argmax(np.abs(x)))
                checks.append(_check(lim, float(abs(mass * x[k])), allowed, "samples",
                                     t0 + k / fs, fs, t0))
                continue
        if direct and x.size:
            k = int(np.argmax(np.abs(x)))
            checks.append(_check(lim, float(abs(x[k])), allowed, "samples", t0 + k / fs, fs,
                                 t0))
            continue
        predicted = _predicted(signal.metadata, lim)
        checks.append(_unchecked(lim, allowed) if predicted is None
                      else _header_check(lim, allowed, predicted))
    return checks


def evaluate_limits(signal: CommandSignal, rig: RigProfile) -> list[LimitCheck]:
    """Measure ``signal`` against every limit ``rig`` sets (passing ones too, with margins).

    Finite samples are always required; the other limits only when the profile sets them.
    Force, stroke, velocity and acceleration are measured on the samples, re-simulated on the
    model the file records and between samples (:func:`exciter_checks`).

    Examples
    --------
    A 1 Hz command under a 5 s half-sine envelope, against a rig of +/-1.2 m/s^2 with 1 s
    ramps: every check passes, each with its margin (``-excess``):

    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> t = np.arange(500) / 100.0
    >>> signal = sd.CommandSignal(np.sin(np.pi * t / 5.0) * np.sin(2 * np.pi * t), fs=100.0,
    ...                           channels=["hmd"], units=["m/s^2"])
    >>> rig = sd.RigProfile(fs_hz=100.0, unit="m/s^2", range=(-1.2, 1.2), ramp_in_s=1.0,
    ...                     ramp_out_s=1.0)
    >>> [(check.limit, check.passed) for check in sd.evaluate_limits(signal, rig)]
    [('fs', True), ('finite', True), ('range', True), ('ramp_in', True), ('ramp_out', True)]
    >>> [round(-check.excess, 3) for check in sd.evaluate_limits(signal, rig)
    ...  if check.limit == "range"]                            # m/s^2 left
    [0.212]
    """
    checks: list[LimitCheck] = []
    t = signal.time
    n = signal.n_samples
    fs = signal.fs
    if rig.fs_hz is not None:
        mismatch = abs(fs - rig.fs_hz)
        checks.append(LimitCheck(
            "fs", fs, rig.fs_hz, mismatch if mismatch > FS_RTOL * rig.fs_hz else -0.0,
            unit="Hz", channel="command",
            detail=(f"sample rate {fs:g} Hz but the rig plays {rig.fs_hz:g} Hz (set "
                    f"resample = true in the rig or pass `fs` {rig.fs_hz:g})"
                    if mismatch > FS_RTOL * rig.fs_hz else "")))
    if rig.max_duration_s is not None:
        excess = signal.duration_s - rig.max_duration_s
        k = min(n - 1, int(math.ceil(rig.max_duration_s * fs))) if excess > 0 else None
        checks.append(LimitCheck("duration", signal.duration_s, rig.max_duration_s, excess,
                                 unit="s", channel="command",
                                 time_s=None if k is None else float(t[k]), sample=k))
    for row in _checked_channels(signal, rig, checks):
        checks.extend(exciter_checks(signal, row, rig))
        name, unit, x = signal.channels[row], signal.units[row], signal.data[row]
        if rig.unit is not None and unit != rig.unit:
            checks.append(LimitCheck("unit", math.nan, rig.unit, math.inf, channel=name,
                                     detail=f"unit {unit!r} but the rig expects "
                                     f"{rig.unit!r}"))
        bad = ~np.isfinite(x)
        if bad.any():
            k = int(np.argmax(bad))
            checks.append(LimitCheck("finite", float(x[k]), "finite", math.inf, name, unit,
                                     float(t[k]), k,
                                     detail=f"{int(bad.sum())} non-finite sample(s), first "
                                     f"{x[k]}"))
            continue  # the other measures are meaningless with NaN/inf
        checks.append(LimitCheck("finite", 0.0, "finite", -0.0, name, unit))
        if n == 0:
            continue
        if rig.range is not None:
            lo, hi = rig.range
            over = np.maximum(x - hi, lo - x)
            k = int(np.argmax(over))
            checks.append(LimitCheck("range", float(x[k]), [lo, hi], float(over[k]), name,
                                     unit, float(t[k]), k))
        if rig.max_rate is not None and n > 1:
            rate = np.abs(np.diff(x)) * fs
            k = int(np.argmax(rate))
            checks.append(LimitCheck("rate", float(rate[k]), rig.max_rate,
                                     float(rate[k] - rig.max_rate), name,
                                     f"{unit}/s" if unit else "", float(t[k + 1]), k + 1))
        peak = float(np.abs(x).max())
        z = zero_tolerance(rig, peak)
        for limit, length, idx in (("ramp_in", rig.ramp_in_s, np.arange(n)),
                                   ("ramp_out", rig.ramp_out_s, np.arange(n)[::-1])):
            if length <= 0:
                continue
            # idx[j] is the sample j intervals from the start (ramp_in) or the end (ramp_out)
            tau = np.arange(n) / fs / length
            bound = peak * ramp_envelope(tau) + z
            bound[0] = z  # the end sample itself must be (close to) zero
            over = np.abs(x[idx]) - bound
            # the worst sample within the ramp (tau < 1); beyond it the bound is just the peak
            j = int(np.argmax(over[: max(1, int(np.count_nonzero(tau < 1)))]))
            k = int(idx[j])
            side = "start" if limit == "ramp_in" else "end"
            detail = ""
            if over[j] > 0:
                detail = (f"{limit}: |command| {abs(x[k]):.4g} {unit} exceeds the {length:g} s "
                          f"ramp bound {bound[j]:.4g} {unit} by {over[j]:.3g} {unit} "
                          f"{j / fs:.4g} s from the {side} (no zero-{side} ramp)")
            checks.append(LimitCheck(limit, float(abs(x[k])), float(bound[j]), float(over[j]),
                                     name, unit, float(t[k]), k, detail=detail))
    return checks


def check_command(signal: CommandSignal, rig: RigProfile) -> list[Violation]:
    """The limits of ``rig`` that ``signal`` breaks (empty when it may be played).

    Limits: ``finite`` (always), ``fs``, ``duration``, ``channel``, ``unit``, ``range``,
    ``rate``, ``ramp_in``, ``ramp_out``, and ``force``/``stroke``/``velocity``/``acceleration``
    measured on the samples (:func:`exciter_checks`).

    Examples
    --------
    A sine with an offset steps on and off and goes past the rig's range:

    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> t = np.arange(500) / 100.0
    >>> signal = sd.CommandSignal(np.sin(2 * np.pi * t) + 0.5, fs=100.0, channels=["hmd"],
    ...                           units=["m/s^2"])
    >>> rig = sd.RigProfile(fs_hz=100.0, range=(-1.2, 1.2), ramp_in_s=1.0, ramp_out_s=1.0)
    >>> broken = sd.check_command(signal, rig)
    >>> [v.limit for v in broken]
    ['range', 'ramp_in', 'ramp_out']
    >>> print(broken[0].message())
    hmd exceeds range [-1.2, 1.2] m/s^2 by 0.3 m/s^2 at t = 0.25 s (sample 25)
    """
    return [Violation(**c.__dict__) for c in evaluate_limits(signal, rig) if not c.passed]


#: The most samples per channel a resampled command may have (80 MB of float64).
MAX_COMMAND_SAMPLES = 10_000_000


def resample_command(signal: CommandSignal, fs: float, max_denominator: int = 10000) \
        -> CommandSignal:
    """Resample to ``fs`` with a polyphase anti-aliasing filter (scipy.signal.resample_poly).

    The filter is a Kaiser-windowed (beta = 10) sinc. The ratio ``fs / signal.fs`` is
    approximated by a fraction ``up / down`` with ``down <= max_denominator``; InputError when
    that is off by more than 1e-9 (the result would play at a wrong rate). ``t0`` is kept;
    ``metadata["resampled_from_fs_hz"]`` records the old rate.
    """
    from scipy.signal import resample_poly

    fs = float(fs)
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(f"resample: target fs must be a positive number of Hz, got {fs!r}")
    if abs(fs - signal.fs) <= FS_RTOL * fs:
        return signal.copy(fs=fs)
    n_out = signal.n_samples * fs / signal.fs
    if n_out > MAX_COMMAND_SAMPLES:  # refused, not attempted until memory runs out
        raise InputError(f"resample: {signal.fs:g} Hz -> {fs:g} Hz gives {n_out:.3g} samples; a "
                         f"command file holds at most {MAX_COMMAND_SAMPLES:.0e}")
    ratio = Fraction(fs / signal.fs).limit_denominator(max_denominator)
    if abs(float(ratio) * signal.fs - fs) > 1e-9 * fs:
        raise InputError(f"resample: {signal.fs:g} Hz -> {fs:g} Hz is not a ratio of integers "
                         f"with denominator <= {max_denominator}")
    # Kaiser beta 10 rather than scipy's default 5: passband gain error < 1e-5 instead of ~2e-3
    # at a tenth of Nyquist (the amplitude of the command is what matters), at the price of a
    # wider transition band near the lower Nyquist frequency.
    data = resample_poly(signal.data, ratio.numerator, ratio.denominator, axis=-1,
                         window=("kaiser", 10.0))
    out = signal.copy(data=data, fs=fs)
    out.metadata["resampled_from_fs_hz"] = signal.fs
    return out


def conform_command(signal: CommandSignal, rig: RigProfile) \
        -> tuple[CommandSignal, list[Violation]]:
    """Resample to the rig's rate when its profile says ``resample = true``, then check.

    Returns the (possibly resampled) signal and its violations.
    """
    if (rig.resample and rig.fs_hz is not None
            and abs(signal.fs - rig.fs_hz) > FS_RTOL * rig.fs_hz):
        signal = resample_command(signal, rig.fs_hz)
    return signal, check_command(signal, rig)


@dataclass
class CommandSummary:
    """What ``shakerdesign inspect`` reports: shape, rate, per-channel statistics, margins."""

    channels: list
    units: list
    fs_hz: float
    t0_s: float
    n_samples: int
    duration_s: float
    stats: list  # list of ChannelSummary
    rig: dict | None = None
    margins: list = field(default_factory=list)  # list of LimitCheck
    metadata: dict = field(default_factory=dict)

    @property
    def violations(self) -> list:
        return [m for m in self.margins if not m.passed]

    def to_dict(self) -> dict:
        return {
            "channels": list(self.channels), "units": list(self.units), "fs_hz": self.fs_hz,
            "t0_s": self.t0_s, "n_samples": self.n_samples, "duration_s": self.duration_s,
            "stats": [s.to_dict() for s in self.stats], "rig": self.rig,
            "margins": [m.to_dict() for m in self.margins],
            "n_violations": len(self.violations), "metadata": self.metadata,
        }


def summarize_command(signal: CommandSignal, rig: RigProfile | None = None) -> CommandSummary:
    """Statistics of every channel and, with a rig, the margin to each of its limits.

    Without ``rig`` the profile recorded in ``signal.metadata["rig"]`` (if any) is used.
    """
    from shakerdesign.export.signal import summarize_channels

    if rig is None and isinstance(signal.metadata.get("rig"), dict):
        rig = rig_from_dict(signal.metadata["rig"], "metadata rig")
    return CommandSummary(
        channels=list(signal.channels), units=list(signal.units), fs_hz=signal.fs,
        t0_s=signal.t0, n_samples=signal.n_samples, duration_s=signal.duration_s,
        stats=summarize_channels(signal), rig=None if rig is None else rig.to_dict(),
        margins=[] if rig is None else evaluate_limits(signal, rig), metadata=signal.metadata)
