"""Every exciter of a multi-exciter drive within its own rig, or a refusal with the numbers.

Each exciter has its own rig profile (stroke, velocity, moving-mass acceleration, force); its
predicted device outputs (the time-stepped play of all commands,
:func:`~shakerdesign.verify.multi_player.played_responses`) are checked against it. The drive
is linear in the record, so the largest record scale at which every exciter fits is the
smallest allowed/peak ratio. A drive past a rig is refused, never returned; a job's
``[refine]`` refines it within every rig together first
(:mod:`shakerdesign.drive.refine.multi`).

:func:`command_signal` is the drive as one multi-channel command (a channel per exciter, named
by its label), which every command-file writer of :mod:`shakerdesign.export.formats` takes.
"""

from __future__ import annotations

from collections.abc import Sequence

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import RigLimitError, RigProfile, violations_line
from shakerdesign.drive.mimo import MimoDesign
from shakerdesign.export.rig import LimitCheck, Violation
from shakerdesign.export.signal import CommandSignal
from shakerdesign.verify.multi_player import MultiPlay


def exciter_rig_checks(design: MimoDesign, play: MultiPlay,
                       rigs: Sequence[RigProfile | None]) -> list[LimitCheck]:
    """One check per exciter and limit its rig sets: the peak of the played output against
    the rig's bound (its limit less its margin), with when the peak is.

    Parameters
    ----------
    design : MimoDesign
    play : MultiPlay
        The commands played (on the design model, or a test building).
    rigs : sequence of RigProfile or None
        One per exciter, in the design's order (None: no limits for that exciter).

    Returns
    -------
    list of LimitCheck
        Failed checks are :class:`~shakerdesign.export.rig.Violation`.
    """
    if len(rigs) != len(design.labels):
        raise InputError(f"`rigs`: {len(rigs)} given for {len(design.labels)} exciters; give "
                         "one per exciter (None for an unlimited one)")
    checks: list[LimitCheck] = []
    for label, rig in zip(design.labels, rigs, strict=True):
        if rig is None:
            continue
        for lim in rig.exciter_limits():
            allowed = rig.allowed(lim)
            peak, at = play.peak(label, lim.output)  # between the samples too
            excess = peak - float(allowed)  # type: ignore[arg-type]
            kind = Violation if excess > 0 else LimitCheck
            checks.append(kind(lim.name, peak, allowed, excess, channel=label, unit=lim.unit,
                               time_s=at / design.fs - design.result.preroll_s,
                               sample=int(round(at))))
    return checks


def refuse_past_rigs(design: MimoDesign, play: MultiPlay,
                     rigs: Sequence[RigProfile | None]) -> list[LimitCheck]:
    """The checks of :func:`exciter_rig_checks` when every one passes; otherwise
    :class:`~shakerdesign.core.limits.RigLimitError` naming each exciter's excess and the
    largest record scale at which all fit (``fit_scale``).

    Examples
    --------
    The tower's HMD rig (stroke 0.4 m, acceleration 3 m/s^2) on the second of two exciters:

    >>> import shakerdesign as sd
    >>> from shakerdesign.drive.mimo import MimoOptions, design_mimo
    >>> from shakerdesign.model.tower5 import hmd_rig
    >>> from shakerdesign.verify.multi_player import played_responses
    >>> model = sd.shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    >>> exciters = [sd.LMS(200.0, 1), sd.HMD(500.0, 2)]
    >>> options = MimoOptions(band_limit=sd.BandLimit.from_hz(0.5, 30.0), envelope_s=(0.5, 1.0))
    >>> d = design_mimo(model, exciters, sd.kanai_tajimi(3.0, 100.0, pga=1.0, seed=2),
    ...                 ["1:acceleration", "2:acceleration"], options)
    >>> play = played_responses(model, exciters, d.commands, d.fs, list(d.outputs))
    >>> try:
    ...     refuse_past_rigs(d, play, [None, hmd_rig()])
    ... except sd.RigLimitError as err:
    ...     print(sorted({v.channel for v in err.violations}), err.fit_scale < 1)
    ['hmd2'] True
    """
    checks = exciter_rig_checks(design, play, rigs)
    failed = [c for c in checks if not c.passed]
    if failed:
        scale = min(float(c.allowed) / c.value for c in failed)  # type: ignore[arg-type]
        raise RigLimitError(
            failed, f"{violations_line(failed)}; the largest record scale at which every "
            f"exciter fits is {scale:.4g}: scale the record down, relax the limits, or refine "
            "the commands within every rig ([refine] method = \"qp\")", fit_scale=scale)
    return checks


def command_signal(design: MimoDesign, play: MultiPlay | None = None) -> CommandSignal:
    """The commands as one :class:`~shakerdesign.export.signal.CommandSignal`: a channel per
    exciter named by its label (``lms50``), in its command unit, t0 = −pre-roll; the metadata
    holds the exciters, the targets, their rel_rms and (given ``play``) each exciter's
    predicted peaks.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> from shakerdesign.drive.mimo import MimoOptions, design_mimo
    >>> model = sd.shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    >>> d = design_mimo(model, [sd.LMS(200.0, 1), sd.HMD(500.0, 2)],
    ...                 sd.kanai_tajimi(3.0, 100.0, pga=1.0, seed=2),
    ...                 ["1:acceleration", "2:acceleration"],
    ...                 MimoOptions(band_limit=sd.BandLimit.from_hz(0.5, 30.0)))
    >>> signal = command_signal(d)
    >>> signal.channels, signal.units
    (['lms1', 'hmd2'], ['N', 'm/s^2'])
    """
    meta = {"exciters": design.to_dict()["exciters"], "targets": list(design.targets),
            "rel_rms": design.rel_rms}
    if play is not None:
        meta["predicted"] = play.peaks()
    return CommandSignal(design.commands, design.fs, list(design.labels),
                         [ex.command_unit for ex in design.exciters],
                         t0=-design.result.preroll_s, metadata=meta)
