"""The one place the study package calls the design front door.

Robustness studies and sweeps both need "a job (file or dict) in, a verified design out, and
optionally its normal outputs written into a folder". Keeping that call here means a change of
the design API (one validated job schema, a library ``design(...)`` entry point) is one edit.
"""

from __future__ import annotations

from pathlib import Path


def run_design_job(job, *, base: Path | None = None, where: str = "job", out=None,
                   figures: bool = True, force: bool = False, progress=None):
    """Design and verify one job; with ``out``, write the design's normal outputs there.

    Bad input and commands the rig refuses raise :class:`~shakerdesign.core.errors.InputError`
    (nothing is written then: the rig check comes before any file).

    Parameters
    ----------
    job : path or dict
        A job file, or a parsed job dict whose relative paths resolve from ``base``.
    base : path, optional
        Folder of a job dict's relative paths (default: the current folder).
    where : str
        How error messages name a job dict.
    out : path, optional
        Folder for summary.json, the command files, job.toml (a dict job) and figures.
    figures, force : bool
        Write the design's figures; overwrite existing outputs.
    progress : Progress, optional
        Step lines on stderr.

    Returns
    -------
    (Job, DesignResult)
        The parsed job and its verified design.
    """
    from shakerdesign.jobs.job import job_from_dict, job_toml, load_job
    from shakerdesign.pipeline.run import design

    if isinstance(job, dict):
        job = job_from_dict(job, base=Path(".") if base is None else Path(base), where=where)
    else:
        job = load_job(job)
    run = design(**job, progress=progress)
    if out is not None:
        run.save(Path(out), force=force, figures=figures, formats=job.formats,
                 job_toml=job_toml(job), report=figures)
    return job, run
