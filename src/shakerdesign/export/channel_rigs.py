"""A multi-channel command file checked channel by channel, each against its exciter's rig.

A drive of several exciters is one file with a channel per exciter, named by its label
(:func:`~shakerdesign.pipeline.multi_exciter.command_signal`); its metadata records each
exciter (``exciters``), each one's predicted device peaks (``predicted[label]``) and rig
(``rigs[label]``). :func:`channel_limit_checks` measures every channel alone against its own
rig with :func:`~shakerdesign.export.rig.evaluate_limits`: the DAQ's limits (rate, range,
ramps, unit, sample rate, length) on its samples, the exciter's (force, stroke, velocity,
acceleration) on the samples where the command is that quantity, otherwise on the peaks the
file predicts for that exciter.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import EXCITER_LIMITS, RigProfile, rig_from_dict
from shakerdesign.export.rig import evaluate_limits
from shakerdesign.export.signal import CommandSignal


def is_multi_exciter_signal(signal: CommandSignal) -> bool:
    """Whether ``signal`` is a drive of several exciters (its metadata lists ``exciters``).

    Examples
    --------
    >>> import numpy as np
    >>> s = CommandSignal(np.zeros((2, 4)), 10.0, ["a", "b"], ["N", "N"],
    ...                   metadata={"exciters": [{"label": "a"}, {"label": "b"}]})
    >>> is_multi_exciter_signal(s)
    True
    """
    return isinstance(signal.metadata.get("exciters"), list)


def recorded_rigs(signal: CommandSignal) -> dict[str, RigProfile | None]:
    """Channel -> the rig the file records for it (``metadata["rigs"]``; None: none)."""
    rigs = signal.metadata.get("rigs")
    rigs = rigs if isinstance(rigs, dict) else {}
    return {ch: None if not isinstance(rigs.get(ch), dict)
            else rig_from_dict(rigs[ch], f"metadata rigs.{ch}") for ch in signal.channels}


@dataclass(frozen=True)
class ChannelChecks:
    """One channel's rig and every check of it (``checks`` empty when it has no rig)."""

    channel: str
    rig: RigProfile | None
    checks: tuple

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def to_dict(self) -> dict:
        return {"channel": self.channel,
                "rig": None if self.rig is None else self.rig.to_dict(),
                "checks": [c.to_dict() for c in self.checks], "passed": self.passed}


def _one_channel(signal: CommandSignal, row: int) -> CommandSignal:
    """Channel ``row`` alone, with its exciter and its predicted peaks as a one-exciter file's
    metadata (what :func:`~shakerdesign.export.rig.exciter_checks` reads)."""
    label = signal.channels[row]
    md = signal.metadata
    listed = md.get("exciters")
    exciters: list = listed if isinstance(listed, list) else []
    exciter = next((e for e in exciters if isinstance(e, dict) and e.get("label") == label),
                   None)
    meta: dict = {} if exciter is None else {"exciter": exciter}
    predicted = md.get("predicted")
    peaks = predicted.get(label) if isinstance(predicted, dict) else None
    if isinstance(peaks, dict):
        meta["predicted"] = {lim.header_key: peaks[lim.peak_key] for lim in EXCITER_LIMITS
                             if lim.peak_key in peaks}
    return CommandSignal(signal.data[row:row + 1], signal.fs, [label], [signal.units[row]],
                         t0=signal.t0, metadata=meta)


def channel_limit_checks(signal: CommandSignal,
                         rigs: Mapping[str, RigProfile | None]) -> list[ChannelChecks]:
    """Every channel of ``signal`` against its own rig (see the module doc).

    Parameters
    ----------
    signal : CommandSignal
        A command file's signal, one channel per exciter.
    rigs : mapping
        Channel -> its rig profile (None, or absent: not checked). A rig's own ``channel``
        name is not asked for: each is applied to its channel.

    Returns
    -------
    list of ChannelChecks
        One per channel, in the file's order.

    Examples
    --------
    Two LMS force channels, the second past its 1 kN rig:

    >>> import numpy as np
    >>> t = np.arange(200) / 100.0
    >>> env = np.sin(np.pi * t / 2.0)
    >>> s = CommandSignal(np.vstack([500.0 * env, 1500.0 * env]), 100.0, ["lms1", "lms2"],
    ...                   ["N", "N"])
    >>> from shakerdesign.core.limits import FORCE
    >>> rig = RigProfile(**{FORCE.key: 1000.0})
    >>> [(c.channel, c.passed) for c in channel_limit_checks(s, {"lms1": rig, "lms2": rig})]
    [('lms1', True), ('lms2', False)]
    """
    unknown = [ch for ch in rigs if ch not in signal.channels]
    if unknown:
        raise InputError(f"rig for channel {unknown[0]!r}: the file has no such channel "
                         f"(channels: {', '.join(signal.channels)})")
    out = []
    for row, ch in enumerate(signal.channels):
        rig = rigs.get(ch)
        if rig is None:
            out.append(ChannelChecks(ch, None, ()))
            continue
        checks = evaluate_limits(_one_channel(signal, row), replace(rig, channel=None))
        out.append(ChannelChecks(ch, rig, tuple(replace(c, channel=ch) for c in checks)))
    return out
