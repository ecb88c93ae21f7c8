"""One iteration from files: the job, the drive, the measured records → the next drive's files.

What ``shakerdesign iterate`` does, as a library call (:func:`iterate_files`).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.progress import Progress
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.export.folders import check_new_run, staging_folder, swap_in
from shakerdesign.export.signal import CommandSignal
from shakerdesign.loop.campaign import design_on_model, drive_signal
from shakerdesign.loop.drives import conform_drive, effective_rig, hold_ramps
from shakerdesign.loop.iterate import IterationResult, iterate_step, make_context
from shakerdesign.loop.measured import align_record, read_measured
from shakerdesign.loop.play import recorded_rig
from shakerdesign.loop.projection import rig_limits
from shakerdesign.loop.target import learn_from_plays, target_source


@dataclass(frozen=True)
class IterateOptions:
    """The correction of one iteration and how messages name the drive.

    Attributes
    ----------
    gain, frf
        As :func:`.iterate.iterate_step`.
    drive_where : str
        The drive's name in messages (e.g. its file).
    rig : RigProfile, optional
        The rig the next drive is projected on and checked against; default the job's
        ``[rig]``, else the one the drive records. An empty ``RigProfile()``: no limits.

    Examples
    --------
    >>> IterateOptions(gain=0.5).frf
    'measured'
    """

    gain: float = 0.7
    frf: str = "measured"
    drive_where: str = "drive"
    rig: Any = None


def _check_grid(drive: CommandSignal, run, where: str) -> None:
    d = run.design
    if abs(drive.fs - d.fs) > 1e-9 * d.fs:
        raise InputError(f"{where}: sampled at {drive.fs:g} Hz; the job's design at {d.fs:g} Hz")
    if drive.n_samples != d.command.size or abs(drive.t0 + d.preroll_s) > 0.5 / d.fs:
        raise InputError(f"{where}: {drive.n_samples} samples from t0 = {drive.t0:g} s; the job's "
                         f"design has {d.command.size} from {-d.preroll_s:g} s: not a drive of "
                         "this job")


def iterate_files(job_path, drive: CommandSignal, records, out,
                  options: IterateOptions | None = None, *, force: bool = False, log=None,
                  progress=None) -> IterationResult:
    """The next drive from ``records`` ([(path, column map or None), ...], oldest first; the
    last is the play of ``drive``), written into ``out`` (command.csv/.h5, summary.json,
    figures); a column map is :func:`.measured.read_column_map`'s keyword arguments.

    Parameters
    ----------
    job_path : path
        The design job; its ``[design] target_from`` and rig limits are honoured.
    drive : CommandSignal
        The drive played in the last record, on the job's design grid.
    records : list of (path, dict or None)
        The measured records, oldest first, with their column map (None: command format).
    out : path
        Output folder (must be empty unless ``force``).
    options : IterateOptions, optional
        The correction's gain and FRF, and the drive's name in messages.
    force : bool
        Overwrite existing files.
    log : callable, optional
        ``log(message)`` for progress lines.
    progress : Progress, optional
        Progress of the design and the projection.

    Returns
    -------
    IterationResult
    """
    options = IterateOptions() if options is None else options
    gain, frf, drive_where = options.gain, options.frf, options.drive_where
    say = log or (lambda msg: None)
    job_path = Path(job_path)
    out = Path(out)
    check_new_run(out, force)
    job, run = design_on_model(job_path, progress)
    source = target_source(job)
    rig = options.rig
    if rig is None:
        rig = job.rig or recorded_rig(drive, drive_where)
    rig = effective_rig(rig)
    limits = rig_limits(rig)
    _check_grid(drive, run, drive_where)
    actuator = None
    if drive.units[0] == "V":
        if job.actuator is None:
            raise InputError(f"{drive_where}: a voltage drive needs the job's [actuator] file")
        actuator = job.actuator
    ctx = make_context(run, limits=limits, drive_unit=drive.units[0], actuator=actuator,
                       rig=rig)
    plays = []
    for i, (path, columns) in enumerate(records):
        rec = read_measured(path, **(columns or {}))
        last = i == len(records) - 1
        if last:
            played, dwhere = drive, drive_where
        else:
            if "drive" not in rec.channels:
                raise InputError(f"{path}: no drive channel; the record has "
                                 f"{', '.join(rec.channels)}")
            n = run.design.command.size
            played = CommandSignal(rec.channel("drive")[:n], rec.fs, ["command"],
                                   [rec.unit("drive")], t0=drive.t0)
            dwhere = f"{path} (its own drive channel)"
            _check_grid(played, run, dwhere)
        plays.append(align_record(rec, played, ctx.target.floors,
                                  predict=ctx.predict, where=str(path),
                                  drive_where=dwhere))
        say(f"{path}: delay {plays[-1].delay_s * 1e3:.1f} ms")
    learn_from_plays(ctx, plays, job, source=source, frf=frf,
                     progress=Progress(quiet=log is None))  # its note: log's line
    step = iterate_step(ctx, plays, gain=gain, frf=frf, progress=progress)
    step.summary["history"] = [h["target_rel_rms"] for h in step.history]
    summary = {"job": str(job_path), "drive": drive_where,
               "measured": [str(p) for p, _ in records], "limits": limits,
               "target_source": source, **step.summary,
               "plays_detail": step.history}
    if source == "measured":
        summary["target_info"] = ctx.target.info
    from shakerdesign.export.formats import write_command
    from shakerdesign.loop.figures import loop_figures

    next_drive = hold_ramps(step.drive, ctx.fs, rig)
    sig = drive_signal(ctx, next_drive, drive, iteration=len(plays), status=step.status)
    conform_drive(sig, rig, run.exciter, str(out / "command.csv"))
    summary["rig"] = None if rig is None else rig.to_dict()
    summary["predicted"] = sig.metadata["predicted"]
    # everything is written into a staging folder beside ``out``, then swapped in: a failure
    # leaves ``out`` as it was
    stage = staging_folder(out, force)
    try:
        write_command(sig, stage / "command.csv")
        write_command(sig, stage / "command.h5")
        write_text_atomic(stage / "summary.json",
                          json.dumps(jsonable(summary, finite_only=True), indent=2))
        loop_figures(ctx, plays, step.history, int(step.summary["best_play"]), stage)
        swap_in(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    step.summary["written"] = sorted(str(p) for p in out.iterdir())
    return step
