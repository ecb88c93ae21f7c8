"""One iteration from files: the job, the drive, the measured records → the next drive's files.

What ``shakerdesign iterate`` does, as a library call (:func:`iterate_files`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.export.folders import check_new_run, staged, written_entries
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
                  options: IterateOptions | None = None, *, force: bool = False,
                  progress: Progress | None = None) -> IterationResult:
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
    progress : Progress, optional
        One line per record read (the delay found) and per note of the target's estimate;
        the design and the projection inside run silently. None: silent.

    Returns
    -------
    IterationResult

    Examples
    --------
    A seeded 8 s earthquake designed on the tower, played on the same tower with 2 % higher
    natural frequencies, and the next drive computed from that record (the call writes three
    figures, seconds of plotting, so it is not run here):

    >>> import tempfile
    >>> from pathlib import Path
    >>> import shakerdesign as sd
    >>> from shakerdesign.loop.play import write_measured
    >>> job = '''[model]
    ... builtin = "tower5"
    ... [exciter]
    ... type = "hmd"
    ... floor = 5
    ... mass_kg = 1500.0
    ... [load]
    ... type = "ground"
    ... generator = "kanai-tajimi"
    ... duration_s = 8.0
    ... fs_hz = 50.0
    ... pga_g = 0.01
    ... seed = 1
    ... [design]
    ... targets = ["5:acceleration"]
    ... band_limit_hz = [0.15, 8.0]
    ... envelope_s = [2.0, 5.0]
    ... '''
    >>> folder = tempfile.TemporaryDirectory()
    >>> tmp = Path(folder.name)
    >>> _ = (tmp / "job.toml").write_text(job)
    >>> _ = (tmp / "stiffer.toml").write_text(
    ...     '[model]\\nbuiltin = "tower5"\\n[perturb]\\nfrequency_scale = 1.02\\n')
    >>> drive = sd.design(**sd.load_job(tmp / "job.toml")).command_signal()
    >>> played = sd.play(drive, sd.load_building(tmp / "stiffer.toml"), noise=0.01, seed=1)
    >>> measured = write_measured(played.record, tmp / "measured_0", formats=("csv",))
    >>> step = iterate_files(tmp / "job.toml", drive, [(measured[0], None)],
    ...                      tmp / "next")  # doctest: +SKIP
    >>> step.status, [round(e, 2) for e in step.summary["history"]]  # doctest: +SKIP
    ('corrected', [0.34])
    >>> folder.cleanup()
    """
    options = IterateOptions() if options is None else options
    gain, frf, drive_where = options.gain, options.frf, options.drive_where
    progress = as_progress(progress)
    job_path = Path(job_path)
    out = Path(out)
    check_new_run(out, force)
    job, run = design_on_model(job_path)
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
        progress.note(f"{path}: delay {plays[-1].delay_s * 1e3:.1f} ms")
    learn_from_plays(ctx, plays, job, source=source, frf=frf, progress=progress)
    step = iterate_step(ctx, plays, gain=gain, frf=frf)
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
    with staged(out, force) as stage:
        write_command(sig, stage / "command.csv")
        write_command(sig, stage / "command.h5")
        write_text_atomic(stage / "summary.json",
                          json.dumps(jsonable(summary, finite_only=True), indent=2))
        loop_figures(ctx, plays, step.history, int(step.summary["best_play"]), stage)
    step.summary["written"] = sorted(str(out / n) for n in written_entries(out) or [])
    return step
