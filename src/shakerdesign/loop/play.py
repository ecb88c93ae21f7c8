"""The virtual test: play a command on a test building and record it the way a DAQ exports it.

The test building (:mod:`.building`) is coupled to the command's exciter and simulated exactly
(first-order hold, as the verifier does). What makes it a test and not a verification:

* the building is not the design model (other matrices, or perturbed ones);
* a voltage command goes through the fitted actuator dynamics (V → HMD acceleration);
* the rig is checked: with a rig profile (the one the command file records, by default) every
  limit it sets is measured on the command's samples and on the test building's response, and a
  play that would trip it is refused before anything is recorded, with the limit, the peak and
  the time; the margins of a play within it are reported. With a plain table of limits the
  exciter's command (HMD acceleration or actuator force) saturates at its limit instead, and a
  stroke beyond the stroke limit trips;
* the sensors add white noise of ``noise`` × each channel's RMS (seeded), and the DAQ records
  the responses ``delay_s`` late relative to the drive it plays.

The record (:class:`~shakerdesign.export.signal.CommandSignal`, channels ``drive`` in the
command's unit, ``<floor>:acceleration`` for every floor in m/s², ``exciter_acceleration`` in
m/s² and ``stroke`` in m; :func:`record_channel` names a plant output's column and reads the
``acceleration:<floor>`` spelling of records written before) is written as CSV and HDF5 (and
RPC-III ``.rsp`` on request) by the command writers, atomically.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import (
    ACCELERATION,
    EXCITER_LIMITS,
    FORCE,
    STROKE,
    RigLimitError,
    RigProfile,
    rig_from_dict,
    violations_line,
)
from shakerdesign.export.signal import CommandSignal
from shakerdesign.model.exciters import make_exciter
from shakerdesign.model.plant import channel_name, parse_output
from shakerdesign.verify.player import OVERSAMPLE, coupled_plant, held_response, played_response

RESPONSE_CHANNELS = ("exciter_acceleration", "stroke")


@dataclass
class PlayResult:
    """One play: the measured record and what happened (``summary``, JSON-able)."""

    record: CommandSignal
    summary: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return dict(self.summary)


def exciter_of(signal: CommandSignal, where: str):
    """The exciter a command file was designed for (its ``metadata["exciter"]``)."""
    spec = signal.metadata.get("exciter")
    if not isinstance(spec, dict):
        raise InputError(f"{where}: the command carries no exciter description "
                         "(metadata 'exciter'); give the job it was designed with")
    return make_exciter(spec, f"{where} metadata exciter")


def exciter_input(signal: CommandSignal, exciter, actuator, where: str) -> np.ndarray:
    """The exciter's own input (N, or m/s² for an HMD) from a command channel."""
    unit = signal.units[0]
    drive = signal.data[0]
    if unit == exciter.command_unit:
        if actuator is not None and unit != "V":
            raise InputError(f"{where}: the command is in {unit!r}, the {exciter.type}'s own "
                             "unit; `actuator` models a voltage command (V) and would not be "
                             "used")
        return drive.copy()
    if unit == "V" and exciter.command_unit == "m/s^2":
        if actuator is None:
            raise InputError(f"{where}: a voltage command needs the actuator model "
                             "(`actuator` actuator.json)")
        return actuator.predict_acceleration(drive, signal.fs)
    raise InputError(f"{where}: command unit {unit!r}; the {exciter.type} takes "
                     f"{exciter.command_unit!r} (or V through an actuator model)")


def recorded_rig(command: CommandSignal, where: str = "command") -> RigProfile | None:
    """The rig profile a command file records (its ``metadata["rig"]``), or None."""
    spec = command.metadata.get("rig")
    if not isinstance(spec, dict):
        return None
    return rig_from_dict({k: v for k, v in spec.items() if k != "source"},
                         f"{where} metadata rig")


def _command_bound(exciter, limits: dict) -> float | None:
    """The bound on |command| a table of limits sets: the force for N; for an HMD (m/s^2)
    the acceleration and the force over the moving mass, the tighter."""
    accel, force = limits.get(ACCELERATION.key), limits.get(FORCE.key)
    if exciter.command_unit == "m/s^2":
        mass = float(getattr(exciter, "mass_kg", 0.0) or 0.0)
        cands = [accel, force / mass if force and mass > 0 else None]
    else:
        cands = [force]
    given = [float(c) for c in cands if c]
    return min(given) if given else None


def _saturate(u: np.ndarray, exciter, limits: dict) -> tuple[np.ndarray, int]:
    u_max = _command_bound(exciter, limits)
    if u_max is None:
        return u, 0
    return np.clip(u, -u_max, u_max), int(np.sum(np.abs(u) > u_max))


def _check_daq(command: CommandSignal, rig: RigProfile, where: str) -> None:
    """The rig's checks of the command file itself (rate, length, range, ramps); a voltage
    command through an actuator model is in another unit than an acceleration rig's."""
    from shakerdesign.export.rig import check_command

    if rig.unit is not None and command.units[0] != rig.unit:
        return
    broken = check_command(command, rig.without_exciter_limits())
    if broken:
        raise RigLimitError(broken, f"{where}: the rig {rig.name or ''} would refuse the "
                            f"command: {violations_line(broken)}")


def rig_margins(outputs: dict, rig: RigProfile, t0: float, fs: float,
                step: int = 1) -> list[dict]:
    """Each exciter limit of ``rig`` against the played device outputs.

    Parameters
    ----------
    outputs : dict
        Output name (``stroke``, ``stroke_velocity``...) -> its played signal.
    rig : RigProfile
        The limits.
    t0 : float
        Time of the first sample, s.
    fs : float
        Sample rate, Hz.
    step : int
        Points of ``outputs`` per sample interval (the held response between the samples).

    Returns
    -------
    list of dict
        Per limit: its name and unit, the limit, the peak, its time (s) and the share of the
        limit used.
    """
    rows = []
    for lim in rig.exciter_limits():
        y = np.abs(outputs[lim.output])
        k = int(np.argmax(y))
        limit = float(getattr(rig, lim.key))
        rows.append({"name": lim.name, "unit": lim.unit, "limit": limit,
                     "peak": float(y[k]), "time_s": float(t0 + k / (step * fs)),
                     "share": float(y[k] / limit)})
    return rows



def delayed(y: np.ndarray, delay_s: float, fs: float) -> np.ndarray:
    """``y`` recorded ``delay_s`` late (exact fractional delay of the band-limited samples;
    zeros before the first sample), along the last axis."""
    if delay_s == 0:
        return y.copy()
    n = y.shape[-1]
    pad = n + int(np.ceil(abs(delay_s) * fs)) + 1
    nfft = int(2 ** np.ceil(np.log2(pad)))
    omega = 2 * np.pi * np.fft.rfftfreq(nfft, 1.0 / fs)
    Y = np.fft.rfft(y, nfft, axis=-1) * np.exp(-1j * omega * delay_s)
    return np.fft.irfft(Y, nfft, axis=-1)[..., :n]


def play(command: CommandSignal, building, exciter=None, *, noise: float = 0.01,
         delay_s: float = 0.0, actuator=None, seed: int = 0,
         limits: dict | RigProfile | None = None, where: str = "command") -> PlayResult:
    """Play ``command`` on ``building`` and return what the DAQ records.

    Parameters
    ----------
    command : CommandSignal
        One channel, in the exciter's unit or in V (with ``actuator``).
    building : TestBuilding or BuildingModel
        The test building.
    exciter : exciter, optional
        Default: the one in the command's metadata.
    noise : float
        Sensor noise, a fraction of each response channel's RMS (0.01 = 1 %).
    delay_s : float
        DAQ delay of the recorded responses behind the drive, s (>= 0).
    actuator : ActuatorModel, optional
        The fitted actuator (V → HMD acceleration) for a voltage command.
    seed : int
        Seed of the sensor noise.
    limits : RigProfile or dict, optional
        A rig profile: every limit it sets is checked on the command and on the test
        building's response, and a play past one is refused (RigLimitError) before anything
        is recorded; ``summary["rig_margins"]`` gives each limit's peak and share. A dict by
        :class:`~shakerdesign.core.limits.RigProfile` field: the command saturates at the
        acceleration (HMD, with the force over the moving mass) or force limit, and a stroke
        beyond the stroke limit trips (InputError). Default: the rig profile the command
        records (none when it records none; ``{}`` plays without limits).
    where : str
        How messages name the command (e.g. its file).

    Returns
    -------
    PlayResult

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.export.signal import CommandSignal
    >>> from shakerdesign.model.exciters import HMD
    >>> from shakerdesign.model.tower5 import tower5_model
    >>> drive = CommandSignal(np.zeros((1, 200)), 100.0, ["command"], ["m/s^2"])
    >>> played = play(drive, tower5_model(), HMD(1500.0, 5), noise=0.0)
    >>> played.record.channels[:3], played.summary["stroke_peak_m"]
    (['drive', '1:acceleration', '2:acceleration'], 0.0)
    """
    model = getattr(building, "model", building)
    if command.n_channels != 1:
        raise InputError(f"{where}: {command.n_channels} channels; a drive has one")
    if not np.all(np.isfinite(command.data)):
        raise InputError(f"{where}: the command has non-finite samples")
    if not (np.isfinite(noise) and noise >= 0):
        raise InputError(f"noise = {noise!r}: expected a fraction >= 0 of each channel's RMS")
    if not (np.isfinite(delay_s) and delay_s >= 0):
        raise InputError(f"delay = {delay_s!r} s: expected >= 0")
    if delay_s >= command.n_samples / command.fs:  # the DAQ would record nothing of the drive
        raise InputError(f"delay = {delay_s:g} s: expected less than the command's "
                         f"{command.n_samples / command.fs:g} s")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed = {seed!r}: expected a whole number >= 0")
    exciter = exciter_of(command, where) if exciter is None else exciter
    fs = command.fs
    u = exciter_input(command, exciter, actuator, where)
    rig = recorded_rig(command, where) if limits is None else limits
    floors = [f"acceleration:{f}" for f in model.dofs]
    device = [lim.output for lim in EXCITER_LIMITS]  # stroke, velocity, acceleration, force
    saturated = 0
    if isinstance(rig, RigProfile):
        _check_daq(command, rig, where)
    else:
        u, saturated = _saturate(u, exciter, dict(rig or {}))
    resp = played_response(exciter, model, u, fs, [*floors, *device])
    outputs = dict(zip(device, resp[len(floors):], strict=True))
    stroke = outputs["stroke"]
    k = int(np.argmax(np.abs(stroke)))
    margins: list[dict] = []
    if isinstance(rig, RigProfile):
        # where the rig plays it: between the samples too (first-order hold)
        fine = coupled_plant(exciter, model, OVERSAMPLE * fs)
        held = dict(zip(device, held_response(fine, u, device, OVERSAMPLE), strict=True))
        margins = rig_margins(held, rig, command.t0, fs, OVERSAMPLE)
        tripped = [m for m in margins if m["peak"] > m["limit"]]
        if tripped:
            raise RigLimitError([], f"{where}: on the test building " + "; ".join(
                f"the {m['name']} reaches {m['peak']:.4g} {m['unit']} at t = {m['time_s']:.2f} s, "
                f"beyond the rig's {m['name']} limit {m['limit']:g} {m['unit']}"
                for m in tripped) + f" ({rig.name or 'rig'}): its safety device would trip; "
                "nothing played")
        limits = rig.exciter_values()
    else:
        limits = dict(rig or {})
        s_max = limits.get(STROKE.key)
        if s_max and abs(stroke[k]) > s_max:
            raise InputError(
                f"{where}: on the test building the stroke reaches {stroke[k]:+.4g} m at "
                f"t = {command.t0 + k / fs:.2f} s, beyond the rig's ±{s_max:g} m: its safety "
                "device would trip; refine the drive with a smaller stroke limit")
    resp = np.vstack([resp[: len(floors)], outputs["device_acceleration"], stroke])
    rng = np.random.default_rng(seed)
    rms = np.sqrt(np.mean(resp**2, axis=-1, keepdims=True))
    measured = resp + noise * rms * rng.standard_normal(resp.shape)
    measured = delayed(measured, delay_s, fs)
    channels = ["drive", *(record_channel(f) for f in floors), *RESPONSE_CHANNELS]
    units = [command.units[0], *(["m/s^2"] * len(floors)), "m/s^2", "m"]
    summary = {
        "noise_fraction_of_rms": float(noise), "delay_s": float(delay_s), "seed": int(seed),
        "fs_hz": fs, "n_samples": command.n_samples, "exciter": exciter.to_dict(),
        "limits": limits, "saturated_samples": saturated,
        "rig": rig.to_dict() if isinstance(rig, RigProfile) else None, "rig_margins": margins,
        "stroke_peak_m": float(abs(stroke[k])),
        "exciter_acceleration_peak_m_s2": float(np.max(np.abs(resp[-2]))),
        "building": building.to_dict() if hasattr(building, "to_dict") else model.to_dict(),
        "drive_file": command.metadata.get("file"),
    }
    # a CSV column says its frame: the fixed-base test building's floor accelerometers read the
    # absolute acceleration (relative to the ground, as no ground moves)
    frame = {**{record_channel(c): "absolute acceleration" for c in floors},
             "exciter_acceleration": "moving-mass absolute acceleration",
             "stroke": "moving mass relative to its floor"}
    meta = {"measured_record": summary, "channel_quantities": frame, "drive_metadata": {
        k: command.metadata.get(k) for k in ("exciter", "target", "envelope_s", "preroll_s")}}
    record = CommandSignal(np.vstack([command.data[0], measured]), fs, channels, units,
                           t0=command.t0, metadata=meta)
    return PlayResult(record, summary)


def record_channel(name: str) -> str:
    """A record's column for a channel: a floor's as ``FLOOR:QUANTITY`` whichever way it is
    spelled (the plant's row ``acceleration:5``, or a record written with that spelling),
    any other channel (``drive``, ``stroke``, ``exciter_acceleration``) as it is.

    Examples
    --------
    >>> from shakerdesign.loop.play import record_channel
    >>> record_channel("acceleration:5"), record_channel("5:acceleration"), record_channel("stroke")
    ('5:acceleration', '5:acceleration', 'stroke')
    """
    try:
        floor, quantity = parse_output(name)
    except InputError:
        return name
    return channel_name(floor, quantity)


def write_measured(record: CommandSignal, out: Path, formats=("csv", "h5"), *,
                   force: bool = False) -> list[Path]:
    """Write a measured record as ``out.csv``, ``out.h5`` (and ``out.rsp``), atomically each.

    ``out`` is a path without suffix (``DIR/measured``); every file is checked before any is
    written (nothing half-written: a failure removes the files of this call). With ``force``
    the record's files in the formats not written this time go too: one record, never an
    earlier one's other format beside it.
    """
    from shakerdesign.export.formats import sidecar_path, write_command

    suffix = {"csv": ".csv", "h5": ".h5", "rpc3": ".rsp"}
    out = Path(out)
    targets = [out.with_name(out.name + suffix[f]) for f in formats]
    stale = [p for p in (out.with_name(out.name + s) for s in suffix.values())
             if p not in targets and p.exists()]
    if not force:
        for p in targets + stale:
            if p.exists():
                raise InputError(f"{p}: already exists; pass `force` to overwrite")
    written: list[Path] = []
    try:
        for p in targets:
            written.append(write_command(record, p, force=force))
    except BaseException:
        for p in written:
            p.unlink(missing_ok=True)
            if p.suffix == ".csv":
                sidecar_path(p).unlink(missing_ok=True)
        raise
    for p in stale:
        p.unlink(missing_ok=True)
        if p.suffix == ".csv":  # a CSV's sidecar goes with it
            sidecar_path(p).unlink(missing_ok=True)
    return written
