"""The campaign of several exciters: design → identify → play → iterate on the virtual test.

:func:`run_multi_campaign` designs a multi-exciter job on its model
(:func:`~shakerdesign.pipeline.multi_run.run_multi`, every exciter within its rig, unrefined),
then, with a measured FRF, plays an identification drive first (random-phase multisines per
exciter, :func:`.multi_iterate.identification_drive`), and corrects the drives from every
play (:func:`.multi_iterate.multi_iterate_step`) until every target's relative RMS error is at
most ``tolerance``, the iteration diverges (the best drives are kept) or ``iterations`` plays
(the identification play counted) are done. With the model's FRF it starts from the design's
drives. Every drive is checked against each exciter's rig before it is played (each channel's
samples, then its outputs on the test building: :func:`.multi_play.play_multi`).

Written (into a staging folder swapped in whole): ``drive_K.csv`` / ``.h5`` (the multi-channel
command of play K, a channel per exciter), ``plays/measured_K.csv`` / ``.h5``, the drives kept
as ``command.csv`` / ``command.h5`` and ``summary.json`` (per play: its kind, each target's
rel_rms, every floor's, each exciter's rig margins).
"""

from __future__ import annotations

import json
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.limits import RigLimitError, violations_line
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.export.folders import staged
from shakerdesign.export.rig import Violation
from shakerdesign.export.signal import CommandSignal
from shakerdesign.loop.multi_iterate import (
    IDENTIFICATION,
    MultiIterateOptions,
    MultiLoopContext,
    identification_drives,
    make_multi_context,
    multi_iterate_step,
    multi_play_errors,
    target_rel_rms,
    weighted_error,
)
from shakerdesign.loop.multi_play import MultiPlayOptions, align_multi, check_channels, play_multi


def design_multi_on_model(job_path, progress: Progress | None = None):
    """(job, design result) of a multi-exciter job file (or a design folder's ``job.toml``),
    designed on its model within every exciter's rig."""
    from shakerdesign.jobs.multi import load_multi_job
    from shakerdesign.pipeline.multi_run import run_multi

    path = Path(job_path)
    if path.is_dir():
        path = path / "job.toml"
    job = load_multi_job(path)
    if progress is not None:
        progress.note(f"multi-exciter design on the model ({path.name})")
    return job, run_multi(job)


def multi_drive_signal(ctx: MultiLoopContext, drives: np.ndarray, **loop) -> CommandSignal:
    """Drives on the design's grid as a multi-channel command file of their own: a channel per
    exciter named by its label, the exciters, targets and each channel's rig in the metadata
    (what :func:`.multi_play.play_multi` reads), the peaks the design model predicts for these
    drives, and the loop's bookkeeping (``loop``: play, kind, status)."""
    from shakerdesign.verify.multi_player import played_responses

    d = ctx.design
    played = played_responses(ctx.run.model, ctx.exciters, drives, ctx.fs, [], ctx.labels)
    meta = {"exciters": [dict(ex.to_dict(), label=lb)
                         for lb, ex in zip(ctx.labels, ctx.exciters, strict=True)],
            "targets": list(d.targets), "predicted": played.peaks(),
            "predicted_on": "design model",
            "rigs": {lb: r.to_dict() for lb, r in ctx.rigs.items() if r is not None},
            "loop": dict(loop)}
    return CommandSignal(np.asarray(drives, dtype=float), ctx.fs, list(ctx.labels),
                         [ex.command_unit for ex in ctx.exciters], t0=ctx.t0, metadata=meta)


def conform_multi(signal: CommandSignal, ctx: MultiLoopContext, where: str) -> None:
    """Refuse (RigLimitError, nothing written) drives a channel's rig would not play: the
    DAQ's checks of each channel and its command bound (force, or an HMD's acceleration)."""
    check_channels(signal, ctx.rigs, where)
    broken = []
    for i, (lb, ex) in enumerate(zip(ctx.labels, ctx.exciters, strict=True)):
        rig = ctx.rigs.get(lb)
        bound = None if rig is None else rig.command_limit(ex.command_unit, ex.mass_kg)
        x = np.abs(signal.data[i])
        if bound is not None and x.max() > bound * (1 + 1e-9):
            k = int(np.argmax(x))
            name, unit = ("force", "N") if ex.command_unit == "N" else ("acceleration", "m/s^2")
            broken.append(Violation(name, float(x[k]), bound, float(x[k] - bound), lb, unit,
                                    float(signal.time[k]), k))
    if broken:
        raise RigLimitError(broken, f"not playing {where}: {violations_line(broken)}")


@dataclass(frozen=True)
class MultiCampaignOptions:
    """How a multi-exciter campaign plays and corrects.

    Attributes
    ----------
    iterations : int
        Most plays, the identification play counted.
    noise, seed, delay_s
        The DAQ (play k uses ``seed + k``; the multisine's phases ``seed``).
    gain, frf
        The correction (:class:`.multi_iterate.MultiIterateOptions`).
    tolerance : float
        Stop once every target's measured rel_rms is at most this.
    rigs : dict, optional
        Label -> RigProfile or None, over the job's; ``{}`` plays without rigs.

    Examples
    --------
    >>> MultiCampaignOptions().iterations
    8
    """

    iterations: int = 8
    noise: float = 0.01
    seed: int = 1
    delay_s: float = 0.0
    gain: float = 0.8
    frf: str = "measured"
    tolerance: float = 0.03
    rigs: dict | None = None


@dataclass
class MultiCampaignResult:
    """Per-play history (each target's rel_rms), the drives kept and why."""

    plays: list = field(default_factory=list)
    best_drive: np.ndarray | None = None
    best_play: int | None = None
    status: str = ""
    message: str = ""
    context: MultiLoopContext | None = None

    @property
    def targets_rel_rms(self) -> list[dict]:
        """Per play, each target's rel_rms (record channel ``FLOOR:acceleration``)."""
        return [p["targets"] for p in self.plays]

    def to_dict(self) -> dict:
        return {"status": self.status, "message": self.message, "best_play": self.best_play,
                "targets_rel_rms": self.targets_rel_rms, "plays": self.plays}


def run_multi_campaign(job_path, building, out=None,
                       options: MultiCampaignOptions = MultiCampaignOptions(), *,
                       force: bool = False, progress: Progress | None = None) -> \
        MultiCampaignResult:
    """Design, identify, then play and correct several exciters on ``building`` (module doc).

    Parameters
    ----------
    job_path : path
        A job with ``[[exciter]]`` (or a multi-exciter design folder with its ``job.toml``).
    building : TestBuilding
        The test building (:func:`.building.load_building`; its ``[[exciter]]`` tables, else
        the job's exciters).
    out : path, optional
        Folder for the drives, the records and summary.json (swapped in complete).
    options : MultiCampaignOptions
    force : bool
        Replace a previous campaign in ``out``.
    progress : Progress, optional
        One line per stage and per play. None: silent.

    Returns
    -------
    MultiCampaignResult

    Examples
    --------
    Two HMDs on the tower (floors 3 and 5), a seeded 8 s earthquake, played on the same tower
    with 2 % higher natural frequencies; the design on the model reaches 0.054 and 0.047
    against the unfiltered load (its band starts at 0.3 Hz), so the tolerance is 0.1 here. The
    campaign runs for about a second, so it is not run as a doctest:

    >>> import sys, tempfile
    >>> from pathlib import Path
    >>> import shakerdesign as sd
    >>> job = '''[model]
    ... builtin = "tower5"
    ... [[exciter]]
    ... type = "hmd"
    ... floor = 3
    ... mass_kg = 1500.0
    ... [[exciter]]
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
    ... targets = ["3:acceleration", "5:acceleration"]
    ... band_limit_hz = [0.3, 8.0]
    ... envelope_s = [1.0, 3.0]
    ... '''
    >>> folder = tempfile.TemporaryDirectory()
    >>> tmp = Path(folder.name)
    >>> _ = (tmp / "job.toml").write_text(job)
    >>> _ = (tmp / "stiffer.toml").write_text(
    ...     '[model]\\nbuiltin = "tower5"\\n[perturb]\\nfrequency_scale = 1.02\\n')
    >>> result = sd.run_multi_campaign(
    ...     tmp / "job.toml", sd.load_building(tmp / "stiffer.toml"),
    ...     options=sd.MultiCampaignOptions(tolerance=0.1),
    ...     progress=sd.Progress(stream=sys.stdout))  # doctest: +SKIP
      multi-exciter design on the model (job.toml)
      plays 0-1 identify the test building: orthogonal random-phase multisines, one per exciter
      play 0 (identification): 3:acceleration rel_rms 2.2456, 5:acceleration rel_rms 2.2927
      play 1 (identification): 3:acceleration rel_rms 2.3012, 5:acceleration rel_rms 2.3808
      play 2 (correction): 3:acceleration rel_rms 0.0602, 5:acceleration rel_rms 0.0518
      every target within 0.1 after 3 plays (play 2: 3:acceleration 0.0602, 5:acceleration 0.0518)
    >>> result.status  # doctest: +SKIP
    'converged'
    >>> folder.cleanup()
    """
    o = options
    if o.iterations < 1:
        raise InputError(f"`iterations` {o.iterations}: expected at least 1 play")
    if not o.tolerance > 0:
        raise InputError(f"`tolerance` {o.tolerance:g}: expected > 0")
    from shakerdesign.loop.iterate import check_update

    check_update(o.frf, o.gain)
    final = None if out is None else Path(out)
    with (nullcontext(None) if final is None else staged(final, force)) as stage:
        return _campaign(job_path, building, stage, o, as_progress(progress))


def _campaign(job_path, building, out, o: MultiCampaignOptions,
              progress: Progress) -> MultiCampaignResult:
    from shakerdesign.export.formats import write_command
    from shakerdesign.loop.play import write_measured

    job, run = design_multi_on_model(job_path, progress)
    rigs = dict(zip(run.design.labels, run.rigs, strict=True))
    if o.rigs is not None:
        rigs = {lb: o.rigs.get(lb) for lb in rigs} if o.rigs else dict.fromkeys(rigs)
    ctx = make_multi_context(run, rigs)
    step_options = MultiIterateOptions(o.gain, o.frf)
    identify = o.frf != "model"
    queue = identification_drives(ctx, o.seed) if identify else []
    if identify:
        if o.iterations <= len(queue):
            raise InputError(f"`iterations` {o.iterations}: the first {len(queue)} plays "
                             "identify the test building; expected more")
        progress.note(f"plays 0-{len(queue) - 1} identify the test building: orthogonal "
                      "random-phase multisines, one per exciter")
        drive, kind = queue.pop(0), IDENTIFICATION
    else:
        drive, kind = run.design.commands.copy(), "design"
    result = MultiCampaignResult(context=ctx)
    if out is not None:
        (out / "plays").mkdir(parents=True, exist_ok=True)
    plays = []
    for k in range(o.iterations):
        sig = multi_drive_signal(ctx, drive, play=k, kind=kind)
        conform_multi(sig, ctx, f"drive {k}")
        pr = play_multi(sig, building, MultiPlayOptions(o.noise, o.seed + k, o.delay_s, ctx.rigs),
                        where=f"drive {k}")
        if out is not None:
            write_command(sig, out / f"drive_{k}.csv")
            write_command(sig, out / f"drive_{k}.h5")
            write_measured(pr.record, out / "plays" / f"measured_{k}")
        plays.append(align_multi(pr.record, sig, ctx.floors, predict=ctx.predict,
                                 where=f"play {k}"))
        if queue:  # more identification plays to come: the FRF is not yet determined
            rows = multi_play_errors(ctx, plays[-1].responses)
            per = target_rel_rms(rows, ctx)
            hist: dict[str, Any] = {"targets": per, "target_rel_rms": weighted_error(per, ctx),
                    "errors": rows, "delay_s": plays[-1].delay_s}
            step = None
        else:
            step = multi_iterate_step(ctx, plays, step_options)
            hist = step.history[-1]
        row = {"play": k, "kind": kind, "targets": hist["targets"],
               "target_rel_rms": hist["target_rel_rms"],
               "floors_rel_rms": {r["channel"]: r["rel_rms"] for r in hist["errors"]},
               "rig_margins": pr.summary["rig_margins"], "delay_s": hist["delay_s"],
               "next": None if step is None else {
                   k2: step.summary.get(k2) for k2 in
                   ("status", "gain", "coherence_mean_in_band", "sxx_condition_median_in_band",
                    "start")}}
        result.plays.append(row)
        worst = max(hist["targets"].values())
        progress.note(f"play {k} ({kind}): " + ", ".join(
            f"{t} rel_rms {v:.4f}" for t, v in hist["targets"].items()))
        if step is None:
            drive = queue.pop(0)
            continue
        result.best_play = step.summary["best_play"]
        if kind != IDENTIFICATION and worst <= o.tolerance:
            result.status = "converged"
            result.best_play = k
            result.message = (f"every target within {o.tolerance:g} after {k + 1} plays "
                              f"(play {k}: " + ", ".join(f"{t} {v:.4f}" for t, v in
                                                          hist["targets"].items()) + ")")
            break
        if step.status == "diverged":
            result.status = "diverged"
            result.message = step.summary["message"]
            break
        drive, kind = step.drive, "correction"
    else:
        result.status = "stopped"
        best = "" if result.best_play is None else \
            f"; best play {result.best_play} ({result.plays[result.best_play]['targets']})"
        result.message = f"{o.iterations} plays done, tolerance {o.tolerance:g} not reached{best}"
    if result.best_play is not None:
        result.best_drive = plays[result.best_play].drive.copy()
    progress.note(result.message)
    if out is not None and result.best_drive is not None:
        kept = multi_drive_signal(ctx, result.best_drive, play=result.best_play, kind="kept",
                                  status=result.status)
        write_command(kept, out / "command.csv")
        write_command(kept, out / "command.h5")
    if out is not None:
        summary = {"job": str(job_path), "building": getattr(building, "source", ""),
                   "exciters": [lb for lb in ctx.labels], "targets": ctx.targets,
                   "frf": o.frf, "gain": o.gain, "tolerance": o.tolerance,
                   "noise_fraction_of_rms": o.noise, "delay_s": o.delay_s,
                   "identification": (f"plays 0-{len(ctx.labels) - 1}: orthogonal random-phase "
                                      "multisines (phases independent per exciter and bin, "
                                      "turned by the DFT matrix from play to play)")
                   if identify else None,
                   "refinement": "none (the unrefined multi-exciter design, within its rigs)",
                   **result.to_dict()}
        write_text_atomic(out / "summary.json",
                          json.dumps(jsonable(summary, finite_only=True), indent=2))
    return result
