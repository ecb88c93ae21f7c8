"""The virtual test: play a command on a test building and record it the way a DAQ exports it.

The test building (:mod:`.building`) is coupled to the command's exciter and simulated exactly
(first-order hold, as the verifier does). What makes it a test and not a verification:

* the building is not the design model (other matrices, or perturbed ones);
* a voltage command goes through the fitted actuator dynamics (V → HMD acceleration);
* the rig saturates: the exciter's command (HMD acceleration or actuator force) is clipped at
  the rig's limit, and a stroke beyond the rig's stroke limit trips its safety device — the play
  is refused, with the time and the peak;
* the sensors add white noise of ``noise`` × each channel's RMS (seeded), and the DAQ records
  the responses ``delay_s`` late relative to the drive it plays.

The record (:class:`~shakerdesign.export.signal.CommandSignal`, channels ``drive`` in the
command's unit, ``acceleration:<floor>`` for every floor in m/s², ``exciter_acceleration`` in
m/s² and ``stroke`` in m) is written as CSV and HDF5 (and RPC-III ``.rsp`` on request) by the
command writers, atomically.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import ACCELERATION, FORCE, STROKE
from shakerdesign.export.signal import CommandSignal
from shakerdesign.model.exciters import make_exciter
from shakerdesign.verify.player import played_response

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
        return drive.copy()
    if unit == "V" and exciter.command_unit == "m/s^2":
        if actuator is None:
            raise InputError(f"{where}: a voltage command needs the actuator model "
                             "(`actuator` actuator.json)")
        return actuator.predict_acceleration(drive, signal.fs)
    raise InputError(f"{where}: command unit {unit!r}; the {exciter.type} takes "
                     f"{exciter.command_unit!r} (or V through an actuator model)")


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
         delay_s: float = 0.0, actuator=None, seed: int = 0, limits: dict | None = None,
         where: str = "command") -> PlayResult:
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
    limits : dict, optional
        By :class:`~shakerdesign.core.limits.RigProfile` field: the acceleration (HMD) or force
        limit (the exciter's command saturates there) and the stroke limit (beyond it the rig
        trips: InputError).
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
    (['drive', 'acceleration:1', 'acceleration:2'], 0.0)
    """
    model = getattr(building, "model", building)
    limits = dict(limits or {})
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
    u_key = (ACCELERATION if exciter.command_unit == "m/s^2" else FORCE).key
    saturated = 0
    if limits.get(u_key):
        u_max = limits[u_key]
        saturated = int(np.sum(np.abs(u) > u_max))
        u = np.clip(u, -u_max, u_max)
    floors = [f"acceleration:{f}" for f in model.dofs]
    resp = played_response(exciter, model, u, fs, [*floors, "device_acceleration", "stroke"])
    stroke = resp[-1]
    k = int(np.argmax(np.abs(stroke)))
    s_max = limits.get(STROKE.key)
    if s_max and abs(stroke[k]) > s_max:
        raise InputError(
            f"{where}: on the test building the stroke reaches {stroke[k]:+.4g} m at "
            f"t = {command.t0 + k / fs:.2f} s, beyond the rig's ±{s_max:g} m: its safety device "
            "would trip; refine the drive with a smaller stroke limit")
    rng = np.random.default_rng(seed)
    rms = np.sqrt(np.mean(resp**2, axis=-1, keepdims=True))
    measured = resp + noise * rms * rng.standard_normal(resp.shape)
    measured = delayed(measured, delay_s, fs)
    channels = ["drive", *floors, *RESPONSE_CHANNELS]
    units = [command.units[0], *(["m/s^2"] * len(floors)), "m/s^2", "m"]
    summary = {
        "noise_fraction_of_rms": float(noise), "delay_s": float(delay_s), "seed": int(seed),
        "fs_hz": fs, "n_samples": command.n_samples, "exciter": exciter.to_dict(),
        "limits": limits, "saturated_samples": saturated,
        "stroke_peak_m": float(abs(stroke[k])),
        "exciter_acceleration_peak_m_s2": float(np.max(np.abs(resp[-2]))),
        "building": building.to_dict() if hasattr(building, "to_dict") else model.to_dict(),
        "drive_file": command.metadata.get("file"),
    }
    meta = {"measured_record": summary, "drive_metadata": {
        k: command.metadata.get(k) for k in ("exciter", "target", "envelope_s", "preroll_s")}}
    record = CommandSignal(np.vstack([command.data[0], measured]), fs, channels, units,
                           t0=command.t0, metadata=meta)
    return PlayResult(record, summary)


def write_measured(record: CommandSignal, out: Path, formats=("csv", "h5"), *,
                   force: bool = False) -> list[Path]:
    """Write a measured record as ``out.csv``, ``out.h5`` (and ``out.rsp``), atomically each.

    ``out`` is a path without suffix (``DIR/measured``); every file is checked before any is
    written (nothing half-written: a failure removes the files of this call).
    """
    from shakerdesign.export.formats import write_command

    suffix = {"csv": ".csv", "h5": ".h5", "rpc3": ".rsp"}
    out = Path(out)
    targets = [out.with_name(out.name + suffix[f]) for f in formats]
    if not force:
        for p in targets:
            if p.exists():
                raise InputError(f"{p}: already exists; pass `force` to overwrite")
    written: list[Path] = []
    try:
        for p in targets:
            written.append(write_command(record, p, force=force))
    except BaseException:
        for p in written:
            p.unlink(missing_ok=True)
        raise
    return written
