"""The virtual test of several exciters: every channel of a command played at once.

A multi-channel command (a channel per exciter, named by its label: ``hmd3``, ``hmd5``) is
played on the test building with every exciter on its floor, coupled in one plant
(:func:`~shakerdesign.verify.multi_player.played_responses`, the exact first-order hold). The
exciters are the test building's own ``[[exciter]]`` tables (:mod:`.building`), else the ones
the command file records; a command whose channels are not those exciters is refused.

Each channel is checked against its own rig before anything is recorded: the DAQ's limits on
the channel's samples (rate, length, unit, range, rate of change, ramps), then the exciter's
limits (force, stroke, velocity, moving-mass acceleration) on its outputs on the test
building; a play past any of them raises :class:`~shakerdesign.core.limits.RigLimitError`
naming the channel, the limit, the peak and its time. The rigs are those the command records
(``metadata["rigs"]``, by label) unless given.

The record (:class:`~shakerdesign.export.signal.CommandSignal`) has the drive channels as the
command names them, in its units; every floor's acceleration as ``FLOOR:acceleration``
(m/s², with sensor noise of ``noise`` × its RMS, recorded ``delay_s`` late); and per exciter
``LABEL:exciter_acceleration`` (m/s²) and ``LABEL:stroke`` (m).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
import scipy.signal as ss

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import RigLimitError, RigProfile, rig_from_dict, violations_line
from shakerdesign.export.signal import CommandSignal
from shakerdesign.loop.measured import DRIVE_MISMATCH_RTOL, AlignedRecord, _lag
from shakerdesign.loop.play import PlayResult, delayed
from shakerdesign.model.exciters import make_exciter
from shakerdesign.model.plant import channel_name
from shakerdesign.verify.multi_player import played_responses

#: The exciter outputs a record holds, by record quantity and coupled-plant output.
RECORDED_DEVICE = (("exciter_acceleration", "device_acceleration", "m/s^2"),
                   ("stroke", "stroke", "m"))


def is_multi_command(signal: CommandSignal) -> bool:
    """Whether ``signal`` drives several exciters (it records them, or has several channels).

    Examples
    --------
    >>> import numpy as np
    >>> is_multi_command(CommandSignal(np.zeros((2, 10)), 10.0, ["a", "b"], ["N", "N"]))
    True
    """
    return signal.n_channels > 1 or isinstance(signal.metadata.get("exciters"), list)


def floor_channel(floor: int) -> str:
    """A record's channel of a floor's acceleration, ``FLOOR:acceleration``."""
    return channel_name(floor, "acceleration")


def device_channel(label: str, quantity: str) -> str:
    """A record's channel of an exciter output, ``LABEL:quantity``."""
    return f"{label}:{quantity}"


def recorded_exciters(signal: CommandSignal, where: str) -> tuple:
    """(label, Exciter) of every exciter a multi-channel command records."""
    entries = signal.metadata.get("exciters")
    if not isinstance(entries, list) or not entries:
        raise InputError(f"{where}: the command records no exciters (metadata 'exciters'); "
                         "give a test building with [[exciter]] tables")
    out = []
    for i, e in enumerate(entries, 1):
        if not isinstance(e, dict) or "label" not in e:
            raise InputError(f"{where}: metadata exciter #{i} has no label")
        out.append((str(e["label"]), make_exciter(e, f"{where} metadata exciter #{i}")))
    return tuple(out)


def played_exciters(command: CommandSignal, building, where: str = "command") -> tuple:
    """The (label, Exciter) pairs the channels of ``command`` drive, in its channel order: the
    test building's ``[[exciter]]`` tables, else the command's; InputError on a mismatch."""
    own = tuple(getattr(building, "exciters", ()) or ())
    pairs = own or recorded_exciters(command, where)
    labels = [lb for lb, _ in pairs]
    if sorted(labels) != sorted(command.channels):
        whose = f"the test building {getattr(building, 'source', '')}".rstrip() if own \
            else "the command's metadata"
        raise InputError(f"{where}: channels {', '.join(command.channels)}; {whose} has "
                         f"exciters {', '.join(labels)}: expected one channel per exciter, "
                         "named by its label")
    by_label = dict(pairs)
    for name, unit in zip(command.channels, command.units, strict=True):
        ex = by_label[name]
        if unit != ex.command_unit:
            raise InputError(f"{where}: channel {name} in {unit!r}; its {ex.type} on floor "
                             f"{ex.floor} takes {ex.command_unit!r}")
    return tuple((name, by_label[name]) for name in command.channels)


def recorded_rigs(command: CommandSignal, where: str = "command") -> dict:
    """Label -> the RigProfile a multi-channel command records for that channel."""
    spec = command.metadata.get("rigs")
    if not isinstance(spec, dict):
        return {}
    return {lb: rig_from_dict({k: v for k, v in d.items() if k != "source"},
                              f"{where} metadata rig of {lb}")
            for lb, d in spec.items() if isinstance(d, dict)}


def channel_rigs(command: CommandSignal, rigs, where: str) -> dict:
    """Label -> RigProfile or None: one rig for every channel, a mapping by label, or (None)
    the rigs the command records."""
    if rigs is None:
        rigs = recorded_rigs(command, where)
    if isinstance(rigs, RigProfile):
        return dict.fromkeys(command.channels, rigs)
    if not isinstance(rigs, Mapping):
        raise InputError(f"`rigs` {rigs!r}: expected a RigProfile or a mapping by label")
    return {lb: rigs.get(lb) for lb in command.channels}


def check_channels(command: CommandSignal, rigs: dict, where: str) -> None:
    """The DAQ's checks of each channel's samples against its own rig (RigLimitError)."""
    from shakerdesign.export.rig import check_command

    broken = []
    for i, label in enumerate(command.channels):
        rig = rigs.get(label)
        if rig is None:
            continue
        one = CommandSignal(command.data[i:i + 1], command.fs, [label], [command.units[i]],
                            t0=command.t0)
        daq = replace(rig.without_exciter_limits(), channel=None)
        broken += [replace(v, channel=label) for v in check_command(one, daq)]
    if broken:
        raise RigLimitError(broken, f"{where}: the rigs would refuse the command: "
                            f"{violations_line(broken)}")


def device_margins(played, rigs: dict, t0: float, fs: float) -> list[dict]:
    """Each exciter limit of each channel's rig against its played outputs on the building
    (a :class:`~shakerdesign.verify.multi_player.MultiPlay`: between the samples too)."""
    rows = []
    for label, rig in rigs.items():
        if rig is None:
            continue
        for lim in rig.exciter_limits():
            peak, at = played.peak(label, lim.output)
            limit = float(getattr(rig, lim.key))
            rows.append({"channel": label, "name": lim.name, "unit": lim.unit, "limit": limit,
                         "peak": peak, "time_s": float(t0 + at / fs), "share": peak / limit})
    return rows


@dataclass(frozen=True)
class MultiPlayOptions:
    """The DAQ of a play: sensor noise (fraction of each channel's RMS), its seed, the delay
    of the recorded responses (s), and the rigs (None: those the command records; a
    RigProfile for every channel; a mapping by label, ``{}`` for none).

    Examples
    --------
    >>> MultiPlayOptions(noise=0.0).delay_s
    0.0
    """

    noise: float = 0.01
    seed: int = 0
    delay_s: float = 0.0
    rigs: object = None


def play_multi(command: CommandSignal, building, options: MultiPlayOptions = MultiPlayOptions(), *,
               where: str = "command") -> PlayResult:
    """Play every channel of ``command`` at once on ``building`` (module doc).

    Parameters
    ----------
    command : CommandSignal
        A channel per exciter, named by its label, in its command unit.
    building : TestBuilding or BuildingModel
        The test building (its ``[[exciter]]`` tables, else the command's exciters).
    options : MultiPlayOptions
        Noise, seed, delay and rigs.
    where : str
        How messages name the command.

    Returns
    -------
    PlayResult
        The record and a summary (per-channel peaks and rig margins).

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.model.tower5 import tower5_model
    >>> meta = {"exciters": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0, "label": "hmd3"},
    ...                      {"type": "hmd", "floor": 5, "mass_kg": 1500.0, "label": "hmd5"}]}
    >>> drive = CommandSignal(np.zeros((2, 100)), 100.0, ["hmd3", "hmd5"], ["m/s^2"] * 2,
    ...                       metadata=meta)
    >>> played = play_multi(drive, tower5_model(), MultiPlayOptions(noise=0.0))
    >>> played.record.channels[:4]
    ['hmd3', 'hmd5', '1:acceleration', '2:acceleration']
    """
    o = options
    model = getattr(building, "model", building)
    if not np.all(np.isfinite(command.data)):
        raise InputError(f"{where}: the command has non-finite samples")
    if not (np.isfinite(o.noise) and o.noise >= 0):
        raise InputError(f"`noise` {o.noise!r}: expected a fraction >= 0 of each channel's RMS")
    if not (np.isfinite(o.delay_s) and 0 <= o.delay_s < command.n_samples / command.fs):
        raise InputError(f"`delay_s` {o.delay_s!r}: expected >= 0 and shorter than the "
                         "command")
    pairs = played_exciters(command, building, where)
    labels = [lb for lb, _ in pairs]
    rigs = channel_rigs(command, o.rigs, where)
    check_channels(command, rigs, where)
    floors = [f"acceleration:{f}" for f in model.dofs]
    fs = command.fs
    played = played_responses(model, [ex for _, ex in pairs], command.data, fs, floors, labels)
    margins = device_margins(played, rigs, command.t0, fs)
    tripped = [m for m in margins if m["peak"] > m["limit"]]
    if tripped:
        raise RigLimitError([], f"{where}: on the test building " + "; ".join(
            f"{m['channel']}'s {m['name']} reaches {m['peak']:.4g} {m['unit']} at t = "
            f"{m['time_s']:.2f} s, beyond its rig's limit {m['limit']:g} {m['unit']}"
            for m in tripped) + ": its safety device would trip; nothing played")
    resp = np.vstack([played.response, *[played.device[lb][out] for lb in labels
                                        for _, out, _ in RECORDED_DEVICE]])
    rng = np.random.default_rng(o.seed)
    rms = np.sqrt(np.mean(resp**2, axis=-1, keepdims=True))
    measured = delayed(resp + o.noise * rms * rng.standard_normal(resp.shape), o.delay_s, fs)
    dev_names = [device_channel(lb, q) for lb in labels for q, _, _ in RECORDED_DEVICE]
    channels = [*labels, *(floor_channel(f) for f in model.dofs), *dev_names]
    units = [*command.units, *(["m/s^2"] * len(floors)),
             *[u for _ in labels for _, _, u in RECORDED_DEVICE]]
    summary = {
        "noise_fraction_of_rms": float(o.noise), "delay_s": float(o.delay_s),
        "seed": int(o.seed), "fs_hz": fs, "n_samples": command.n_samples,
        "exciters": [dict(ex.to_dict(), label=lb) for lb, ex in pairs],
        "rigs": {lb: None if r is None else r.to_dict() for lb, r in rigs.items()},
        "rig_margins": margins, "peaks": played.peaks(),
        "building": building.to_dict() if hasattr(building, "to_dict") else model.to_dict(),
        "drive_file": command.metadata.get("file")}
    meta = {"measured_record": summary, "drive_metadata": {
        k: command.metadata.get(k) for k in ("exciters", "targets", "loop")}}
    record = CommandSignal(np.vstack([command.data, measured]), fs, channels, units,
                           t0=command.t0, metadata=meta)
    return PlayResult(record, summary)


def align_multi(record: CommandSignal, drive: CommandSignal, outputs, *, predict=None,
                where: str = "measured record", drive_where: str = "drive") -> AlignedRecord:
    """Check a multi-channel play's ``record`` against ``drive`` and put ``outputs`` (record
    channel names) on the drive's grid, the DAQ delay removed.

    The drive channels must be the drive's (relative RMS within
    :data:`~shakerdesign.loop.measured.DRIVE_MISMATCH_RTOL`); the delay is the lag of the first
    exciter's ``LABEL:exciter_acceleration`` behind ``predict(drive (n_e, n), channel)`` (0
    without one).

    Parameters
    ----------
    record : CommandSignal
        The measured record (:func:`play_multi`, or read from its files).
    drive : CommandSignal
        The drives that were played, a channel per exciter.
    outputs : list of str
        Record channels needed on the drive's grid (``"5:acceleration"``...).
    predict : callable, optional
        ``predict(drive (n_e, n), channel) -> (n,)``: the model's exciter acceleration.
    where, drive_where : str
        Names of the record and the drive in messages.

    Returns
    -------
    AlignedRecord
        ``drive`` (n_e, n), the responses (and every exciter's stroke and acceleration) by
        record channel name, the delay, and ``info["drive_kind"]`` from the drive's header.
    """
    if abs(record.fs - drive.fs) > 1e-9 * drive.fs:
        raise InputError(f"{where}: sampled at {record.fs:g} Hz but {drive_where} at "
                         f"{drive.fs:g} Hz; expected the same rate")
    missing = [c for c in [*drive.channels, *outputs] if c not in record.channels]
    if missing:
        raise InputError(f"{where}: no channel(s) {', '.join(missing)}; the record has "
                         f"{', '.join(record.channels)}")
    if not np.all(np.isfinite(record.data)):
        raise InputError(f"{where}: non-finite samples; expected finite numbers")
    n = drive.n_samples
    if record.n_samples < n:
        raise InputError(f"{where}: {record.n_samples} samples, fewer than the {n} of "
                         f"{drive_where}; expected the whole play")
    u = drive.data
    played = np.vstack([record.channel(c) for c in drive.channels])
    xc = sum(ss.correlate(p, d, mode="valid", method="fft") for p, d in zip(played, u,
                                                                           strict=True))
    offset = int(np.argmax(xc))
    seg = played[:, offset:offset + n]
    scale = np.sqrt(np.mean(u**2, axis=-1))
    scale[scale == 0] = 1.0
    mismatch = float(np.max(np.sqrt(np.mean((seg - u) ** 2, axis=-1)) / scale))
    if mismatch > DRIVE_MISMATCH_RTOL:
        raise InputError(f"{where}: its drive channels differ from {drive_where} by "
                         f"{mismatch:.3g} relative RMS (tolerance {DRIVE_MISMATCH_RTOL:g}): it "
                         "records another drive; give the drive that was played")
    probe = device_channel(drive.channels[0], "exciter_acceleration")
    names = list(dict.fromkeys([*outputs, *(c for c in record.channels
                                            if c.endswith((":exciter_acceleration", ":stroke"))
                                            and c.split(":")[0] in drive.channels)]))
    raw = np.vstack([record.channel(c)[offset:offset + n] for c in names])
    delay = 0.0
    if predict is not None and probe in names:
        delay = _lag(raw[names.index(probe)], predict(u, probe), drive.fs)
    aligned = delayed(raw, -delay, drive.fs) if delay else raw
    return AlignedRecord(u.copy(), dict(zip(names, aligned, strict=True)), float(delay), offset,
                         where, {"drive_mismatch_rel_rms": mismatch,
                                 "delay_probe": probe if probe in names else None,
                                 "drive_kind": ((record.metadata.get("drive_metadata") or {})
                                                .get("loop") or {}).get("kind")})
