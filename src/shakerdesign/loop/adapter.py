"""The loop's one doorway into the design pipeline, the job schema and the refinement.

Everything the closed loop needs from code that is being restructured (the job reader, the
design pipeline, the QP refinement) goes through the functions here, so that rewiring them to
``shakerdesign.design(...)`` is a change in this file only.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np

from ..errors import InputError

#: Limit keys the loop honours, read from a job's ``[rig]`` (or its ``file``), ``[refine]`` and
#: ``[limits]`` tables, in that order of precedence.
LIMIT_KEYS = ("max_stroke_m", "max_accel_m_s2", "max_force_N")


def read_raw_job(path) -> dict:
    """The job file as a TOML dict (the loop's own keys are read from it)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: job file not found")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None


def design_job(path, raw: dict | None = None, progress=None):
    """(job, design run) of a job file with the loop's own keys removed from its dict.

    ``[design] target_from`` is the loop's key (the pipeline designs on the model's target
    either way); ``[rig]`` limits are applied by the loop's projection, not by the design.
    """
    from ..jobs import job_from_dict, run_job

    path = Path(path)
    raw = read_raw_job(path) if raw is None else raw
    clean = copy.deepcopy(raw)
    clean.get("design", {}).pop("target_from", None)
    if isinstance(clean.get("rig"), dict):
        for key in LIMIT_KEYS:
            clean["rig"].pop(key, None)
    job = job_from_dict(clean, base=path.parent, where=str(path))
    return job, run_job(job, progress)


def design_on(model, job, progress=None):
    """The same job designed on another model (the test building's own design, a reference)."""
    from ..jobs import Job, run_job

    other = Job(**{**job.__dict__, "model": model})
    return run_job(other, progress)


def model_from_table(table: dict, base: Path, where: str):
    """A :class:`~shakerdesign.model.BuildingModel` from a table in a job's ``[model]`` format."""
    from ..jobs import _model

    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table like a job's [model]")
    return _model(table, base, where)


def target_from(raw: dict, where: str) -> str:
    """``[design] target_from``: "model" (default) or "measured"."""
    value = raw.get("design", {}).get("target_from", "model")
    if value not in ("model", "measured"):
        raise InputError(f"{where} [design].target_from = {value!r}: expected 'model' or "
                         "'measured'")
    return str(value)


def job_limits(raw: dict, base: Path, where: str) -> dict:
    """The exciter limits of a job (SI keys of :data:`LIMIT_KEYS`); empty when it has none."""
    out: dict = {}
    tables = []
    rig = raw.get("rig")
    if isinstance(rig, dict):
        if "file" in rig:
            from ..data_path import expand

            file = expand(rig["file"])
            file = file if file.is_absolute() else base / file
            doc = read_raw_job(file)
            tables.append((doc.get("rig", doc), f"{file}"))
        tables.append((rig, f"{where} [rig]"))
    for name in ("refine", "limits"):
        if isinstance(raw.get(name), dict):
            tables.append((raw[name], f"{where} [{name}]"))
    for table, place in tables:
        for key in LIMIT_KEYS:
            if key in table and key not in out:
                value = table[key]
                if isinstance(value, bool) or not isinstance(value, (int, float)) \
                        or not np.isfinite(value) or value <= 0:
                    raise InputError(f"{place}.{key} = {value!r}: expected a positive number")
                out[key] = float(value)
    return out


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
    run : DesignRun
        Its model, plant and design grid are used (a copy with another model works too).
    reference : (p, n_cmd) ndarray
        What the targets should do, on the drive's grid.
    limits : dict
        ``max_stroke_m``, ``max_accel_m_s2`` (HMD) or ``max_force_N``.
    progress : Progress, optional
        The QP's progress lines.
    start : (n_cmd,) ndarray, optional
        Warm start (default: the design's command).

    Returns
    -------
    (ndarray, dict)
        The refined command and the refinement's record (status, iterations, limits...).
    """
    from ..refine_run import refine_run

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
    spec = {k: v for k, v in limits.items() if k in LIMIT_KEYS}
    refined = refine_run(begin, spec, progress)
    return refined.design.command, refined.refinement
