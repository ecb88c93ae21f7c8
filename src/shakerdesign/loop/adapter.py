"""The loop's one doorway into the design pipeline, the job schema and the refinement.

Everything the closed loop needs from code that is being restructured (the job reader, the
design pipeline, the QP refinement) goes through the functions here, so that rewiring them to
``shakerdesign.design(...)`` is a change in this file only.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import ACCELERATION, FORCE, STROKE, RigProfile

#: The rig's limits the loop honours (from the job's ``[rig]``, inline or its ``file``).
LIMIT_KEYS = tuple(lim.key for lim in (STROKE, ACCELERATION, FORCE))


def read_raw_job(path) -> dict:
    """The job file as a TOML dict (the loop's own keys are read from it)."""
    from shakerdesign.core.readers import read_toml

    return read_toml(path, "job file")


def design_job(path, raw: dict | None = None, progress=None, say=None):
    """(job, design result) of a job file, designed on its model with no rig.

    The loop designs the command on the model's target whatever ``[design] target_from``
    says (the building's own target needs measured FRFs, which only the loop has) and keeps
    the rig's limits for its own projection, where the stroke limit has a margin for the test
    building's floor motion (:func:`.iterate.stroke_margin`).
    """
    from shakerdesign.jobs.job import job_from_dict
    from shakerdesign.pipeline.run import check_design_inputs, design

    path = Path(path)
    raw = read_raw_job(path) if raw is None else raw
    job = job_from_dict(raw, base=path.parent, where=str(path))
    check_design_inputs(job.model, job.load, job.targets, job.band_limit_hz, job.weights)
    if say is not None:  # after the checks: bad input is one line, no progress before it
        say(f"design on the model ({path.name})")
    free = job.replace(rig=None, on_exceed="refuse", refine=None, actuator=None)
    return job, design(**free, progress=progress)


def model_from_table(table: dict, base: Path, where: str):
    """A :class:`~shakerdesign.model.building.BuildingModel` from a job's ``[model]`` table."""
    from shakerdesign.jobs.job import build_model
    from shakerdesign.jobs.schema import ModelSpec, parse_table

    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table like a job's [model]")
    return build_model(parse_table(ModelSpec, table, "model", where), base, where)


def target_from(job) -> str:
    """``[design] target_from`` of a job: "model" (default) or "measured"."""
    spec = getattr(job, "spec", None)
    return "model" if spec is None else str(spec.design.target_from)


def job_limits(job) -> dict:
    """The exciter limits of a job's rig (SI keys of :data:`LIMIT_KEYS`); empty without one."""
    rig = getattr(job, "rig", None)
    return rig_limits(rig)


def rig_limits(rig) -> dict:
    """The exciter limits of a :class:`~shakerdesign.export.rig.RigProfile` (or None)."""
    if rig is None:
        return {}
    return {k: float(getattr(rig, k)) for k in LIMIT_KEYS if getattr(rig, k, None) is not None}


def load_rig_limits(path) -> dict:
    """The exciter limits of a rig profile file."""
    from shakerdesign.export.rig import load_rig

    return rig_limits(load_rig(path))


def check_output(out: Path, force: bool, marker: str = "summary.json") -> None:
    """The project's ``--out`` checks, before any work is done."""
    from shakerdesign.export.folders import check_out_dir

    out = Path(out)
    if not out.parent.is_dir():
        raise InputError(f"--out {out}: folder {out.parent} does not exist")
    check_out_dir(out, force, marker)


def staged_output(out: Path, force: bool, marker: str = "summary.json") -> Path:
    """A fresh staging folder beside ``out`` after the project's ``--out`` checks (a file, a
    folder of other files, or a run without ``force`` is refused); publish it with
    :func:`publish_output`."""
    import time

    from shakerdesign.export.folders import remove_stale

    out = Path(out)
    check_output(out, force, marker)
    remove_stale(out)
    stage = out.with_name(f".{out.name}.{time.time_ns()}.partial")
    stage.mkdir()
    return stage


def publish_output(stage: Path, out: Path) -> None:
    """Swap a complete staging folder in as ``out`` (the previous run, if any, goes)."""
    from shakerdesign.export.folders import swap_in

    swap_in(Path(stage), Path(out))


def project_to_limits(run, command: np.ndarray, limits: dict, progress=None):
    """The drive within ``limits`` whose model response is closest to that of ``command``.

    The refinement QP tracks the design model's response to ``command`` (not the target) under
    the exciter's limits, command zero at both ends and stroke back to zero: a projection of
    the drive onto what the rig can play, weighted by what the building feels. Returns
    (projected command, the refinement's record).
    """
    plant = run.exciter_plant
    u = np.asarray(command, dtype=float)
    reference = plant.simulate(u[None, :])[plant.rows(run.design.targets)]
    return refine_toward(run, reference, limits, progress, start=u)


def refine_toward(run, reference: np.ndarray, limits: dict, progress=None, start=None):
    """The refinement QP on ``run``'s model and plant tracking a reference within limits.

    Parameters
    ----------
    run : DesignResult
        Its model, plant and design grid are used (a copy with another model works too).
    reference : (p, n_cmd) ndarray
        What the targets should do, on the drive's grid.
    limits : dict
        By :class:`~shakerdesign.core.limits.RigProfile` field: the stroke, the HMD's
        acceleration or the force limit.
    progress : Progress, optional
        The QP's progress lines.
    start : (n_cmd,) ndarray, optional
        Warm start (default: the design's command).

    Returns
    -------
    (ndarray, dict)
        The refined command and the refinement's record (status, iterations, limits...).
    """
    from shakerdesign.pipeline.refinement import refine_run

    d = copy.copy(run.design)
    d.command = np.asarray(run.design.command if start is None else start, dtype=float)
    d.reference = np.asarray(reference, dtype=float)
    plant = run.exciter_plant
    begin = copy.copy(run)
    begin.design = d
    device = plant.simulate(d.command[None, :])
    begin.device = {name: device[plant.outputs.index(name)]
                    for name in ("stroke", "stroke_velocity", "device_acceleration", "force")
                    if name in plant.outputs}
    rig = RigProfile(**{k: v for k, v in limits.items() if k in LIMIT_KEYS})
    refined = refine_run(begin, {}, progress, limits=rig)
    return refined.design.command, refined.refinement
