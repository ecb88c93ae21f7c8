"""The 76-story benchmark case (thesis §3.1) on the same public pieces as any other model.

Model: the benchmark's 76-DOF M, K, C (shared data, never copied), optionally Guyan-reduced onto
23 floors with the wind lumped consistently (Tᵀ f). Load: the seeded synthetic across-wind record
of :mod:`shakerdesign.loads.wind`, calibrated so the uncontrolled 75th floor has an RMS
acceleration of 0.10 m/s² (the benchmark's order), or a user's own record. Exciters: a 500 t LMS,
or a 500 t ATMD tuned to 0.16 Hz with 20 % damping, on the 76th floor.
"""

from __future__ import annotations

from dataclasses import dataclass

from shakerdesign.benchmark76.model import (
    DEFAULT_KEPT_FLOORS,
    guyan_reduce,
    load_benchmark76,
    lump_wind,
)
from shakerdesign.core.errors import InputError
from shakerdesign.loads import as_load
from shakerdesign.loads.wind import WindLoad
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.exciters import ATMD, LMS, Exciter

EXCITER_MASS_KG = 500e3
EXCITER_FLOOR = 76
ATMD_FREQ_HZ = 0.16
ATMD_DAMPING = 0.20
CALIBRATION_RMS_M_S2 = 0.10


@dataclass
class Benchmark76Case:
    model: BuildingModel
    wind: WindLoad
    exciter: Exciter
    reduced: bool


def make_exciter(kind: str):
    if kind == "lms":
        return LMS(EXCITER_MASS_KG, EXCITER_FLOOR)
    if kind == "atmd":
        return ATMD(EXCITER_MASS_KG, EXCITER_FLOOR, ATMD_FREQ_HZ, ATMD_DAMPING)
    raise InputError(f"`exciter` {kind!r}: expected 'lms' or 'atmd'")


def benchmark76_case(matrices=None, *, exciter: str = "lms", duration_s: float = 900.0,
               fs: float = 10.0, seed: int = 0, wind_file=None, reduced: bool = False,
               calibrate_rms: float | None = CALIBRATION_RMS_M_S2) -> Benchmark76Case:
    """Model, wind and exciter of the benchmark (see the module doc).

    Parameters
    ----------
    matrices : path, optional
        The benchmark's .mat file (default: the shared data path).
    exciter : {"lms", "atmd"}
        The 500 t exciter on floor 76.
    duration_s, fs, seed : float, float, int
        The synthetic across-wind record: length (s), rate (Hz), seed.
    wind_file : path, optional
        A per-floor force record instead of the synthetic one.
    reduced : bool
        Guyan-reduce onto the 23 kept floors (wind lumped consistently).
    calibrate_rms : float or None
        Scale the wind so the uncontrolled 75th floor has this RMS acceleration, m/s^2.

    Returns
    -------
    Benchmark76Case

    Examples
    --------
    >>> import shakerdesign as sd
    >>> path = sd.data_file("benchmark76", "76dof_MKC_matrix.mat")
    >>> case = sd.benchmark76_case(path, duration_s=60.0) if path.exists() else None
    >>> case is None or case.model.n_dofs == 76
    True
    """
    from shakerdesign.loads import wind as wmod
    from shakerdesign.loads.wind_record import read_wind

    model = load_benchmark76(matrices)
    if wind_file is not None:
        wind = read_wind(wind_file, fs=None)
        wmod.check_wind_fits(wind, model, where=str(wind_file))
    else:
        wind = wmod.synthetic_across_wind(duration_s, fs, seed=seed)
        if calibrate_rms is not None:
            wind = wmod.calibrate_wind(wind, model, 75, calibrate_rms)
    if reduced:
        model, T = guyan_reduce(model, DEFAULT_KEPT_FLOORS)
        wind = lump_wind(wind, DEFAULT_KEPT_FLOORS, method="consistent", T=T)
    return Benchmark76Case(model, wind, make_exciter(exciter), reduced)


def benchmark76_job(case: Benchmark76Case, target: str = "75:acceleration", *, bands="auto",
             envelope_s=(100.0, 100.0), weights=None, rig=None):
    """The case as a :class:`~shakerdesign.jobs.job.Job`: ``shakerdesign.design(**job)`` runs it.

    Parameters
    ----------
    case : Benchmark76Case
    target : str or sequence of str
        ``"75:acceleration"`` or several, comma-separated.
    bands, envelope_s, weights
        Band-stop bands (rad/s, or "auto"/"none"), envelope ramps (s), target weights.
    rig : RigProfile, optional
        The rig the command must fit.

    Returns
    -------
    Job

    Examples
    --------
    >>> import shakerdesign as sd
    >>> path = sd.data_file("benchmark76", "76dof_MKC_matrix.mat")
    >>> case = sd.benchmark76_case(path, duration_s=60.0) if path.exists() else None
    >>> case is None or list(sd.benchmark76_job(case)["targets"]) == ["75:acceleration"]
    True
    """
    from shakerdesign.jobs.job import Job

    targets = tuple(t.strip() for t in target.split(",")) if isinstance(target, str) \
        else tuple(target)
    if not targets or not all(targets):  # "75:acceleration,": a target left out by a typo
        raise InputError(f"`target` {target!r}: an empty entry; expected FLOOR:QUANTITY "
                         "targets separated by single commas")
    name = (f"benchmark76: {case.exciter.type.upper()} 500 t on floor 76, "
            f"{'reduced 23-DOF' if case.reduced else 'full 76-DOF'} model")
    return Job(name=name, model=case.model, exciter=case.exciter, load=as_load(case.wind),
               targets=targets, weights=weights, bands=bands, envelope_s=tuple(envelope_s),
               rig=rig)


def run_case(case: Benchmark76Case, target: str = "75:acceleration", *, bands="auto",
             envelope_s=(100.0, 100.0), progress=None, weights=None, rig=None, **kwargs):
    """Design the case's command (``shakerdesign.design`` on :func:`benchmark76_job`).

    Parameters
    ----------
    case, target, bands, envelope_s, weights, rig
        As :func:`benchmark76_job`.
    progress : Progress, optional
    **kwargs
        Further keyword arguments of :func:`shakerdesign.design` (refine, on_exceed, ...).

    Returns
    -------
    DesignResult
    """
    from shakerdesign.pipeline.run import design

    job = benchmark76_job(case, target, bands=bands, envelope_s=envelope_s, weights=weights,
                          rig=rig)
    result = design(**{**job, **kwargs}, progress=progress)
    result.context["benchmark76"] = {"reduced": case.reduced,
                                     "kept_floors": case.model.dofs if case.reduced else None}
    return result
