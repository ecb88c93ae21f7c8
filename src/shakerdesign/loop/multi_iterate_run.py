"""One multi-exciter iteration from files: the job, the drives, the records → the next drives.

What ``shakerdesign iterate`` does for a job with ``[[exciter]]`` (:func:`iterate_multi_files`):
the design on the model, every record aligned with the drives it played (its own drive
channels; the last one's are ``drive``'s), the step of :func:`.multi_iterate.multi_iterate_step`
and the next drives written as a multi-channel command (``command.csv``, ``command.h5``) with
``summary.json``. An identification record (a drive whose header says
``loop.kind = "identification"``, as a campaign's are) feeds the FRF estimate only; with a
measured FRF the records must hold incoherent drives (:mod:`.multi_iterate`).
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
from shakerdesign.export.folders import check_new_run, staged
from shakerdesign.export.signal import CommandSignal
from shakerdesign.loop.multi_campaign import (
    conform_multi,
    design_multi_on_model,
    multi_drive_signal,
)
from shakerdesign.loop.multi_iterate import (
    IDENTIFICATION,
    MultiIterateOptions,
    make_multi_context,
    multi_iterate_step,
)
from shakerdesign.loop.multi_play import align_multi


def _on_grid(drive: CommandSignal, ctx, where: str, identification: bool = False) -> None:
    """Refuse a drive that is not on the job's design grid (an identification drive may be
    longer, up to the loop's DFT grid: its free decay)."""
    if abs(drive.fs - ctx.fs) > 1e-9 * ctx.fs:
        raise InputError(f"{where}: sampled at {drive.fs:g} Hz; the job's design at "
                         f"{ctx.fs:g} Hz")
    longest = ctx.nfft if identification else ctx.n_cmd
    if not ctx.n_cmd <= drive.n_samples <= longest or abs(drive.t0 - ctx.t0) > 0.5 / ctx.fs:
        raise InputError(f"{where}: {drive.n_samples} samples from t0 = {drive.t0:g} s; the "
                         f"job's design has {ctx.n_cmd} from {ctx.t0:g} s: not a drive of this "
                         "job")
    if sorted(drive.channels) != sorted(ctx.labels):
        raise InputError(f"{where}: channels {', '.join(drive.channels)}; the job's exciters "
                         f"are {', '.join(ctx.labels)}")


def _kind(metadata: dict) -> str | None:
    """What the loop made a drive for (its header's ``loop.kind``)."""
    return (metadata.get("loop") or {}).get("kind")


@dataclass(frozen=True)
class MultiIterateRun:
    """One file-based iteration: the step's options, the rigs over the job's (label ->
    RigProfile or None; ``{}``: none) and the drive's name in messages.

    Examples
    --------
    >>> MultiIterateRun().step.frf
    'measured'
    """

    step: MultiIterateOptions = MultiIterateOptions()
    rigs: Any = None
    drive_where: str = "drive"


def iterate_multi_files(job_path, drive: CommandSignal, records, out,
                        options: MultiIterateRun = MultiIterateRun(), *, force: bool = False,
                        progress: Progress | None = None):
    """The next drives from ``records`` (paths, oldest first; the last is the play of
    ``drive``), written into ``out``; returns the
    :class:`~shakerdesign.loop.iterate.IterationResult`.

    Parameters
    ----------
    job_path : path
        The multi-exciter job (or its design folder).
    drive : CommandSignal
        The drives played in the last record, a channel per exciter.
    records : list of path
        The measured records (command-format files), oldest first.
    out : path
        Output folder (empty unless ``force``).
    options : MultiIterateRun
        The step's gain and FRF, the rigs and the drive's name in messages.
    force : bool
        Overwrite ``out``.
    progress : Progress, optional
        One line per record (the delay found).

    Returns
    -------
    IterationResult
    """
    from shakerdesign.export.formats import read_command, write_command

    progress = as_progress(progress)
    rigs, drive_where = options.rigs, options.drive_where
    out = Path(out)
    check_new_run(out, force)
    _, run = design_multi_on_model(job_path)
    own = dict(zip(run.design.labels, run.rigs, strict=True))
    if rigs is not None:
        own = {lb: rigs.get(lb) for lb in own} if rigs else dict.fromkeys(own)
    ctx = make_multi_context(run, own)
    last_kind = _kind(drive.metadata)
    _on_grid(drive, ctx, drive_where, last_kind == IDENTIFICATION)
    plays = []
    for i, path in enumerate(records):
        rec = read_command(path)
        if i == len(records) - 1:
            played, where, kind = drive, drive_where, last_kind
        else:
            missing = [lb for lb in ctx.labels if lb not in rec.channels]
            if missing:
                raise InputError(f"{path}: no drive channel(s) {', '.join(missing)}")
            kind = _kind(rec.metadata.get("drive_metadata") or {})
            n = min(rec.n_samples, ctx.nfft) if kind == IDENTIFICATION else ctx.n_cmd
            played = CommandSignal(
                rec.data[[rec.channels.index(lb) for lb in ctx.labels], :n], rec.fs,
                list(ctx.labels), [rec.unit(lb) for lb in ctx.labels], t0=ctx.t0)
            where = f"{path} (its own drive channels)"
            _on_grid(played, ctx, where, kind == IDENTIFICATION)
        plays.append(align_multi(rec, played, ctx.floors, predict=ctx.predict,
                                 where=str(path), drive_where=where))
        plays[-1].info["drive_kind"] = kind
        progress.note(f"{path}: delay {plays[-1].delay_s * 1e3:.1f} ms")
    step = multi_iterate_step(ctx, plays, options.step)
    step.summary["history"] = [h["targets"] for h in step.history]
    sig = multi_drive_signal(ctx, step.drive, iteration=len(plays), status=step.status,
                             kind="correction")
    conform_multi(sig, ctx, str(out / "command.csv"))
    summary = {"job": str(job_path), "drive": drive_where,
               "measured": [str(p) for p in records], **step.summary,
               "plays_detail": step.history}
    with staged(out, force) as stage:
        write_command(sig, stage / "command.csv")
        write_command(sig, stage / "command.h5")
        write_text_atomic(stage / "summary.json",
                          json.dumps(jsonable(summary, finite_only=True), indent=2))
    return step
