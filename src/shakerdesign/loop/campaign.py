"""The campaign: design → play → iterate on the virtual test, what a lab rehearses first.

:func:`run_campaign` designs the job's command on its model (projected onto the rig's limits
when the job has any), then plays it on the test building, corrects it from the measured
record (:func:`.iterate.iterate_step`) and plays again, until the targets' relative RMS error
is within ``tolerance``, the iteration diverges (the best drive is kept) or ``iterations``
plays are done. Every play's record, every drive and a summary with the per-play errors are
written; because the building is simulated, the summary also reports what a real test cannot
know: the errors against the test building's own response to the load, and, with limits, the
constrained optimum on the test building (the refinement QP run on the test building itself).
"""

from __future__ import annotations

import json
from contextlib import nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.limits import RigProfile
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.export.folders import staged
from shakerdesign.export.signal import CommandSignal
from shakerdesign.loop.drives import (
    conform_drive,
    effective_rig,
    hold_ramps,
    model_errors,
    predicted_peaks,
)
from shakerdesign.loop.iterate import LoopContext, iterate_step, make_context, target_error
from shakerdesign.loop.measured import align_record
from shakerdesign.loop.play import play, write_measured
from shakerdesign.loop.projection import (
    project_to_limits,
    refine_toward,
    rig_limits,
    with_ramps,
)
from shakerdesign.loop.target import learn_from_plays, target_source
from shakerdesign.verify.metrics import error_metrics
from shakerdesign.verify.player import coupled_plant, played_response


def design_on_model(job_path, progress: Progress | None = None):
    """(job, design result) of a job file, designed on its model with no rig.

    The loop designs the command on the model's target whatever ``[design] target_from``
    says (the building's own target needs measured FRFs, which only the loop has) and keeps
    the rig's limits for its own projection, where the stroke limit has a margin for the test
    building's floor motion (:func:`.iterate.stroke_margin`). ``progress`` gets one line
    announcing the design (the design's own steps run silently: a loop's line is a stage).
    """
    from shakerdesign.jobs.job import load_job
    from shakerdesign.pipeline.run import check_design_inputs, design

    path = Path(job_path)
    job = load_job(path)
    check_design_inputs(job.model, job.load, job.targets, job.band_limit_hz, job.weights)
    if progress is not None:  # after the checks: bad input is one line, no progress before it
        progress.note(f"design on the model ({path.name})")
    free = job.replace(rig=None, on_exceed="refuse", refine=None, actuator=None)
    return job, design(**free)


@dataclass(frozen=True)
class CampaignOptions:
    """How a campaign plays and corrects (see :func:`run_campaign` for each)."""

    iterations: int = 6
    noise: float = 0.01
    seed: int = 1
    delay_s: float = 0.0
    gain: float = 0.7
    frf: str = "measured"
    tolerance: float = 0.03
    reference: bool = True
    identify: bool = True
    rig: RigProfile | None = None  # over the job's; None: the job's


@dataclass
class CampaignResult:
    """Per-play history, the drive kept, and the virtual test's own references."""

    plays: list = field(default_factory=list)  # per play: errors, gain, status...
    best_drive: np.ndarray | None = None
    best_play: int = 0
    status: str = ""
    message: str = ""
    references: dict = field(default_factory=dict)
    context: LoopContext | None = None
    aligned: list = field(default_factory=list)

    @property
    def target_rel_rms(self) -> list[float]:
        return [p["target_rel_rms"] for p in self.plays]

    def to_dict(self) -> dict:
        return {"status": self.status, "message": self.message, "best_play": self.best_play,
                "target_rel_rms": self.target_rel_rms, "plays": self.plays,
                "references": self.references}


def drive_signal(ctx: LoopContext, drive: np.ndarray, base: CommandSignal, **meta) -> \
        CommandSignal:
    """A drive on the design's grid as a command file of its own: the design's provenance,
    the peaks predicted for this drive on the model it was projected on (the test building
    the plays identified, else the design model; ``loop.predicted_on`` says which), its target
    errors on the design model (:mod:`.drives`) and the rig it is checked against."""
    u = ctx._exciter_units(drive)
    on_model = predicted_peaks(ctx.run, u)
    loop = {**meta, "predicted_on": "design model"}
    predicted = on_model
    if ctx.projection_run is not None:  # projected on the test building the plays identified
        predicted = predicted_peaks(ctx.projection_run, u)
        loop.update(predicted_on="identified test building", predicted_on_design_model=on_model)
    metadata = {**base.metadata, "predicted": predicted, "errors_target": model_errors(ctx.run, u),
                "refined": bool(ctx.limits),
                "rig": None if ctx.rig is None else ctx.rig.to_dict(), "loop": loop}
    return CommandSignal(drive[None, :], ctx.fs, ["command"], [ctx.drive_unit], t0=ctx.drive_t0,
                         metadata=metadata)


def true_errors(ctx: LoopContext, building, load, drive: np.ndarray) -> dict:
    """Noise-free errors of ``drive`` on the test building against its own load response."""
    from shakerdesign.model.plant import building_plant

    model = getattr(building, "model", building)
    fs = ctx.fs
    run = ctx.run
    names = list(ctx.targets)
    y_own = building_plant(model, load.kind, load.floors).select(names).discretize(
        1.0 / fs).simulate(load.data)
    y = played_response(run.exciter, model, drive, fs, names)[:, ctx.record_slice]
    m_own = error_metrics(y, y_own)
    m_tgt = error_metrics(y, ctx.target.full[[ctx.target.floors.index(n) for n in names]])
    return {"vs_test_building_own_response": {n: float(m_own["rel_rms"][i])
                                              for i, n in enumerate(names)},
            "vs_loop_target_noise_free": {n: float(m_tgt["rel_rms"][i])
                                          for i, n in enumerate(names)}}


def constrained_optimum(ctx: LoopContext, building, progress: Progress | None = None) -> dict:
    """The refinement QP on the test building itself, tracking the loop's reference within the
    limits: the best a drive within the limits can do there (a virtual-test-only reference)."""
    model = getattr(building, "model", building)
    run = replace(ctx.run, model=model,
                  exciter_plant=coupled_plant(ctx.run.exciter, model, ctx.fs))
    u, info = refine_toward(run, ctx.target.reference, ctx.limits, progress)
    plant = run.exciter_plant
    y = plant.simulate(u[None, :])[plant.rows(ctx.targets)][:, ctx.record_slice]
    full = ctx.target.full[[ctx.target.floors.index(n) for n in ctx.targets]]
    rel = error_metrics(y, full)["rel_rms"]
    return {"target_rel_rms": float(np.sqrt(np.sum(ctx.weights * rel**2) / ctx.weights.sum())),
            "stroke_peak_m": float(np.max(np.abs(plant.simulate(u[None, :])[
                plant.rows(["stroke"])[0]]))),
            "command_peak": float(np.max(np.abs(u))), "solver": info.get("status")}


def run_campaign(job_path, building, out=None, *, iterations: int = 6, noise: float = 0.01,
                 seed: int = 1, delay_s: float = 0.0, gain: float = 0.7, frf: str = "measured",
                 tolerance: float = 0.03, force: bool = False, reference: bool = True,
                 identify: bool = True, rig=None,
                 progress: Progress | None = None) -> CampaignResult:
    """Design, then play and correct on ``building`` (module doc): the loop's front door.

    Parameters
    ----------
    job_path : path
        The design job (TOML); ``[design] target_from`` and the rig's limits are honoured.
    building : TestBuilding
        The test building (:func:`.building.load_building`).
    out : path, optional
        Folder for the drives, the measured records, summary.json and the figures (written
        into a staging folder beside it and swapped in complete).
    iterations : int
        Most plays (the first plays the design's drive).
    noise : float
        Sensor noise, a fraction of each response channel's RMS.
    seed : int
        Seed of the sensor noise (play k uses seed + k).
    delay_s : float
        The DAQ delay of the recorded responses, s.
    gain : float
        The correction's gain (:func:`.iterate.iterate_step`).
    frf : {"model", "measured", "blend"}
        The correction's FRF estimate (:func:`.iterate.iterate_step`).
    tolerance : float
        Stop once the targets' relative RMS error (measured) is at most this.
    force : bool
        Replace a previous campaign in ``out``.
    reference : bool
        Also compute the virtual test's references (own-response errors, constrained optimum).
    identify : bool
        With limits and a measured FRF, project every drive on the test building identified
        from the plays so far (:func:`.target.identified_run`) rather than on the design model:
        the projection then weighs the drive as the test building does, so the iteration ends
        near the test building's own constrained optimum.
    rig : RigProfile, optional
        The rig every drive is projected on, checked against and played within (a play past
        it is refused); default the job's ``[rig]``. An empty ``RigProfile()`` runs without
        limits.
    progress : Progress, optional
        One line per stage and per play (its target error and the next correction); the
        design, the projections and their QPs inside run silently. None: silent.

    Returns
    -------
    CampaignResult

    Examples
    --------
    A seeded 8 s earthquake designed on the tower and played twice on the same tower with 2 %
    higher natural frequencies; the progress lines go to stdout here (stderr by default):

    >>> import sys, tempfile
    >>> from pathlib import Path
    >>> import shakerdesign as sd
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
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     _ = (Path(tmp) / "job.toml").write_text(job)
    ...     _ = (Path(tmp) / "stiffer.toml").write_text(
    ...         '[model]\\nbuiltin = "tower5"\\n[perturb]\\nfrequency_scale = 1.02\\n')
    ...     stiffer = sd.load_building(Path(tmp) / "stiffer.toml")
    ...     result = sd.run_campaign(Path(tmp) / "job.toml", stiffer, iterations=2,
    ...                              reference=False, progress=sd.Progress(stream=sys.stdout))
      design on the model (job.toml)
      play 0: target rel_rms 0.3421 (gain next 0.7, corrected)
      play 1: target rel_rms 0.1614 (gain next 0.7, corrected)
      2 plays done; best target rel_rms 0.1614 (play 1), tolerance 0.03 not reached
    >>> result.status, result.best_play
    ('stopped', 1)
    """
    options = CampaignOptions(iterations=iterations, noise=noise, seed=seed, delay_s=delay_s,
                              gain=gain, frf=frf, tolerance=tolerance, reference=reference,
                              identify=identify, rig=rig)
    if iterations < 1:
        raise InputError(f"`iterations` {iterations}: expected at least 1 play")
    if not tolerance > 0:
        raise InputError(f"`tolerance` {tolerance:g}: expected > 0")
    job_path = Path(job_path)
    final = None if out is None else Path(out)
    with (nullcontext(None) if final is None else staged(final, force)) as stage:
        return _campaign(job_path, building, stage, options, as_progress(progress))


def _campaign(job_path, building, out, options: CampaignOptions,
              progress: Progress) -> CampaignResult:
    o = options
    iterations, noise, seed, delay_s = o.iterations, o.noise, o.seed, o.delay_s
    gain, frf, tolerance, reference, identify = o.gain, o.frf, o.tolerance, o.reference, o.identify
    force = False  # ``out`` is a fresh staging folder
    job, run = design_on_model(job_path, progress)
    source = target_source(job)
    rig = effective_rig(job.rig if o.rig is None else o.rig)
    limits = rig_limits(rig)
    if job.exciter.command_unit == "m/s^2" and job.actuator is not None:
        progress.note("note: the loop plays the HMD acceleration drive (the actuator is "
                      "compensated afterwards)")
    ctx = make_context(run, limits=limits, rig=rig)
    base = run.command_signal()
    drive = run.design.command.copy()
    if limits:
        progress.note(f"projecting the design's drive onto the limits {limits}")
        from shakerdesign.loop.iterate import stroke_margin

        drive, _ = project_to_limits(run, hold_ramps(drive, ctx.fs, rig),
                                     with_ramps(stroke_margin(ctx, None, limits), rig))
    result = CampaignResult(context=ctx)
    if out is not None:
        (out / "plays").mkdir(parents=True, exist_ok=True)
    written = []
    plays = []
    for k in range(iterations):
        drive = hold_ramps(drive, ctx.fs, rig)
        sig = drive_signal(ctx, drive, base, play=k)
        conform_drive(sig, rig, job.exciter, f"drive_{k}")
        pr = play(sig, building, job.exciter, noise=noise, delay_s=delay_s, seed=seed + k,
                  limits={} if rig is None else rig, where=f"drive {k}")
        if out is not None:
            from shakerdesign.export.formats import write_command

            written.append(write_command(sig, out / f"drive_{k}.csv", force=force))
            written += write_measured(pr.record, out / "plays" / f"measured_{k}", force=force)
        al = align_record(pr.record, sig, [*ctx.target.floors],
                          predict=ctx.predict, where=f"play {k}")
        plays.append(al)
        learn_from_plays(ctx, plays, job, source=source, frf=frf, identify=identify,
                         progress=progress)
        step = iterate_step(ctx, plays, gain=gain, frf=frf)
        hist = step.history[-1]
        row = {"play": k, "target_rel_rms": hist["target_rel_rms"], "errors": hist["errors"],
               "delay_s": al.delay_s, "stroke_peak_m": pr.summary["stroke_peak_m"],
               "exciter_acceleration_peak_m_s2": pr.summary["exciter_acceleration_peak_m_s2"],
               "saturated_samples": pr.summary["saturated_samples"],
               "gain_next": step.summary.get("gain"), "status_next": step.status,
               "coherence_mean_in_band": step.summary.get("coherence_mean_in_band"),
               "target_source": ctx.target.source}
        if reference:
            row.update(true_errors(ctx, building, job.load, drive))
        result.plays.append(row)
        progress.note(f"play {k}: target rel_rms {hist['target_rel_rms']:.4g} (gain next "
                      f"{step.summary.get('gain'):.3g}, {step.status})")
        result.best_play = step.summary["best_play"]
        if hist["target_rel_rms"] <= tolerance:
            result.status, result.message = "converged", (
                f"target rel_rms {hist['target_rel_rms']:.4g} <= tolerance {tolerance:g} after "
                f"{k + 1} plays")
            result.best_play = k
            break
        if step.status in ("diverged", "stalled"):
            result.status, result.message = step.status, step.summary["message"]
            break
        drive = step.drive
    else:
        result.status = "stopped"
        result.message = (f"{iterations} plays done; best target rel_rms "
                          f"{min(result.target_rel_rms):.4g} (play {result.best_play}), "
                          f"tolerance {tolerance:g} not reached")
    result.aligned = plays
    result.best_drive = plays[result.best_play].drive
    if reference and limits:
        progress.note("constrained optimum on the test building (reference)")
        result.references["constrained_optimum"] = constrained_optimum(ctx, building)
    result.references["limits"] = limits
    result.references["tolerance"] = tolerance
    result.references["target_source"] = source
    progress.note(result.message)
    if out is not None:
        from shakerdesign.export.formats import write_command

        best = drive_signal(ctx, result.best_drive, base, play=result.best_play, kept="best")
        written.append(write_command(best, out / "command.csv", force=force))
        written.append(write_command(best, out / "command.h5", force=force))
        summary = {"job": str(job_path), "building": building.to_dict()
                   if hasattr(building, "to_dict") else None,
                   "noise_fraction_of_rms": noise, "seed": seed, "delay_s": delay_s,
                   "gain": gain, "frf": frf, "tolerance": tolerance, **result.to_dict()}
        write_text_atomic(out / "summary.json",
                          json.dumps(jsonable(summary, finite_only=True), indent=2))
        from shakerdesign.loop.figures import campaign_figures

        written += campaign_figures(result, out)
    return result


__all__ = ["CampaignResult", "run_campaign", "drive_signal", "true_errors",
           "constrained_optimum", "target_error", "design_on_model", "CampaignOptions"]
