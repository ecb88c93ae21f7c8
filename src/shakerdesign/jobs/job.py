"""Job files: a validated :class:`~shakerdesign.jobs.schema.JobSpec` turned into a design's
objects.

:func:`load_job` reads a TOML job, validates every table once
(:mod:`shakerdesign.jobs.schema`), reads
the model and the load, merges the rig profile, and returns a :class:`Job` — which is a mapping of
the keyword arguments of :func:`shakerdesign.design`, so a job runs as ``sd.design(**job)``.
Paths are relative to the job file's folder; ``$SHAKERDESIGN_DATA`` expands to the shared data
path. The ``job`` command's help prints every table and key.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign.core.data_path import expand
from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import DEFAULT_MARGIN
from shakerdesign.core.units import G0
from shakerdesign.jobs.schema import (
    RIG_PROFILE_KEYS,
    JobSpec,
    LoadSpec,
    ModelSpec,
    RigSpec,
    parse_job,
    parse_table,
    table_to_dict,
)
from shakerdesign.loads import Load, as_load
from shakerdesign.model.building import BuildingModel, _split_spec, rayleigh_damping, read_model
from shakerdesign.model.exciters import EXCITERS, Exciter
from shakerdesign.model.plant import parse_output

# Keyword arguments of shakerdesign.design() a Job supplies (``design(**job)``).
DESIGN_KWARGS = ("model", "exciter", "load", "targets", "weights", "bands", "band_limit_hz",
                 "envelope_s", "envelope_shape", "preroll_s", "postroll_s", "rig", "on_exceed",
                 "refine", "actuator", "name", "preroll_motion_max")


@dataclass(frozen=True)
class Job(Mapping):
    """A job ready to run: ``shakerdesign.design(**job)``; ``spec`` is what the file said.

    Examples
    --------
    A job built in code (no file): a mapping of :func:`shakerdesign.design`'s arguments.

    >>> import dataclasses
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> job = sd.Job(name="toy", model=model, exciter=sd.HMD(200.0, 2),
    ...              load=sd.kanai_tajimi(4.0, 50.0, pga=0.05 * sd.G0, seed=1),
    ...              targets=["2:acceleration"], envelope_s=(1.0, 2.0),
    ...              rig=dataclasses.replace(sd.hmd_rig(), fs_hz=50.0), on_exceed="scale")
    >>> job["targets"], job.load.fs, job.load.n_samples
    (('2:acceleration',), 50.0, 200)
    >>> result = sd.design(**job)
    >>> result.policy, result.actuator_summary()["device_acceleration_peak_m_s2"] <= 3.0
    ('scaled', True)
    """

    name: str
    model: BuildingModel
    exciter: Exciter
    load: Load
    targets: tuple[str, ...]
    weights: tuple[float, ...] | None = None
    bands: Any = "auto"
    band_limit_hz: tuple[float, float] | None = None
    envelope_s: tuple[float, float] = (0.0, 0.0)
    envelope_shape: str = "cosine"
    preroll_s: float | None = None
    postroll_s: float | None = None
    rig: Any = None  # export.rig.RigProfile
    on_exceed: str = "refuse"
    refine: Any = None  # schema.RefineSpec
    actuator: Any = None  # actuator.ActuatorModel
    preroll_motion_max: float | None = None
    formats: tuple[str, ...] = ("csv", "h5")
    spec: JobSpec | None = field(default=None, compare=False)
    base: Path = field(default=Path("."), compare=False)

    def __post_init__(self):
        # a GroundMotion or WindLoad is taken as it is: the design converts it the same way
        object.__setattr__(self, "load", as_load(self.load))
        object.__setattr__(self, "targets", tuple(self.targets))

    def __getitem__(self, name: str):
        if name not in DESIGN_KWARGS:
            raise KeyError(name)
        return getattr(self, name)

    def __iter__(self) -> Iterator[str]:
        return iter(DESIGN_KWARGS)

    def __len__(self) -> int:
        return len(DESIGN_KWARGS)

    def replace(self, **changes) -> Job:
        return replace(self, **changes)

    @property
    def notes(self) -> tuple[str, ...]:
        return self.spec.notes if self.spec is not None else ()

    def resolved_spec(self) -> dict:
        """The job as TOML tables with every path absolute (what ``job.toml`` records)."""
        if self.spec is None:
            raise InputError("job: no spec to write")
        d = self.spec.to_dict()
        for table, keys in (("model", ("file", "mass", "stiffness", "damping")),
                            ("load", ("file",)), ("rig", ("file",)), ("actuator", ("file",)),
                             ("design", ("target_modes",))):
            for k in keys:
                if k in d.get(table, {}):
                    d[table][k] = _spec_path(d[table][k], self.base)
        return d


def job_toml(job: Job) -> dict | None:
    """What ``job.toml`` beside the results records: the job as run (paths absolute, the
    command line's limits and policy folded into ``[rig]`` and ``[refine]``), or None for a job
    built in code."""
    if job.spec is None:
        return None
    d = job.resolved_spec()
    if job.rig is not None:
        rig = {k: v for k, v in job.rig.to_dict().items() if k in RIG_PROFILE_KEYS}
        if "range" in rig:
            rig["range"] = list(rig["range"])
        d["rig"] = rig
        if job.on_exceed != "refuse":
            d["rig"]["on_exceed"] = job.on_exceed
    if job.refine is not None:
        d["refine"] = table_to_dict(job.refine) or {"method": "qp"}
    return d


def load_job(path) -> Job:
    """Read, validate and build the job in a TOML file (InputError naming the file and entry).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import shakerdesign as sd
    >>> text = '''
    ... [model]
    ... builtin = "tower5"
    ... [exciter]
    ... type = "hmd"
    ... floor = 5
    ... mass_kg = 1500.0
    ... [load]
    ... type = "ground"
    ... generator = "kanai-tajimi"
    ... duration_s = 5.0
    ... fs_hz = 50.0
    ... seed = 1
    ... pga_g = 0.05
    ... [design]
    ... targets = ["5:acceleration"]
    ... [rig]
    ... range = [-3.0, 3.0]
    ... '''
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = pathlib.Path(folder) / "job.toml"
    ...     _ = path.write_text(text)
    ...     job = sd.load_job(path)
    >>> job.exciter, job.targets, job.load.n_samples
    (HMD(mass_kg=1500.0, floor=5), ('5:acceleration',), 250)
    >>> job.rig.range, job.rig.margin          # m/s^2; the rig's default 5 % margin
    ((-3.0, 3.0), 0.05)
    >>> bad = text.replace("floor = 5", "floor = 7")
    >>> with tempfile.TemporaryDirectory() as folder:  # doctest: +ELLIPSIS
    ...     path = pathlib.Path(folder) / "job.toml"
    ...     _ = path.write_text(bad)
    ...     sd.load_job(path)
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: ...[exciter].floor = 7: floor 7 is not a DOF...
    """
    from shakerdesign.core.readers import read_toml

    path = Path(path)
    raw = read_toml(path, "job file")
    return job_from_dict(raw, base=path.parent, where=str(path))


def job_from_dict(raw: dict, base: Path = Path("."), where: str = "job") -> Job:
    """A :class:`Job` from a parsed TOML dict; errors name ``where`` and the entry.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> job = sd.job_from_dict({
    ...     "model": {"builtin": "tower5"},
    ...     "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
    ...     "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 5.0,
    ...              "fs_hz": 50.0, "seed": 1, "pga_g": 0.05},
    ...     "design": {"targets": ["5:acceleration"], "envelope_s": [1.0, 2.0]}})
    >>> job.model.n_dofs, job.targets, job.envelope_s, round(job.load.metadata["pga_g"], 6)
    (5, ('5:acceleration',), (1.0, 2.0), 0.05)
    >>> sd.job_from_dict({"model": {"builtin": "tower5"}}, where="my job")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: my job...
    """
    if isinstance(raw, dict) and isinstance(raw.get("exciter"), list):
        raise InputError(f"{where}: [[exciter]] (several exciters) is a multi-exciter job: "
                         "`shakerdesign design` runs it (jobs.multi.load_multi_job)")
    return build_job(parse_job(raw, where), base=Path(base), where=where)


def build_job(spec: JobSpec, base: Path = Path("."), where: str = "job") -> Job:
    """Read the model, the load, the rig and the actuator a validated spec names."""
    model = build_model(spec.model, base, f"{where} [model]")
    exciter = build_exciter(spec, where)
    _check_exciter_on(model, spec, where)
    load = build_load(spec.load, base, f"{where} [load]", model)
    d = spec.design
    rig = build_rig(spec.rig, base, f"{where} [rig]") if spec.rig is not None else None
    actuator = None
    if spec.actuator is not None and spec.actuator.file is not None:
        from shakerdesign.model.actuator import load_actuator

        actuator = load_actuator(_path(spec.actuator.file, base))
    formats = tuple(spec.export.formats)
    if not {"csv", "h5"} <= set(formats):
        formats = ("csv", "h5", *[f for f in formats if f not in ("csv", "h5")])
    return Job(
        name=spec.name, model=model, exciter=exciter, load=load, targets=tuple(d.targets),
        weights=d.weights, bands=d.bands_rad_s(), band_limit_hz=d.band_limit_hz,
        envelope_s=d.envelope_s, envelope_shape=d.envelope_shape, preroll_s=d.preroll_s,
        postroll_s=d.postroll_s, rig=rig,
        on_exceed=spec.rig.on_exceed if spec.rig is not None else "refuse",
        preroll_motion_max=d.preroll_motion_max, refine=_refine_with_paths(spec.refine, base),
        actuator=actuator, formats=formats, spec=spec, base=base,
    )


def _refine_with_paths(refine, base: Path):
    """``[refine]`` with its ``modes_file`` read relative to the job (and checked to exist)."""
    if refine is None or refine.modes_file is None:
        return refine
    path = _path(refine.modes_file, base)
    if not path.is_file():
        raise InputError(f"[refine].modes_file = {refine.modes_file!r}: no such file {path}")
    return replace(refine, modes_file=str(path))


def _path(value: str, base: Path) -> Path:
    p = expand(value)
    return p if p.is_absolute() else (base / p)


def _spec_path(value: str, base: Path) -> str:
    """A path (possibly ``FILE.mat:VAR``) made absolute against ``base``."""
    path, name = _split_spec(str(expand(value)))
    if not path.is_absolute():
        path = base / path
    return str(path.resolve()) + (f":{name}" if name else "")


def build_model(t: ModelSpec, base: Path, where: str) -> BuildingModel:
    """The design model of ``[model]`` (built in, or from matrix files), with damping."""
    _check_model_source(t, where)
    if t.builtin == "tower5":
        from shakerdesign.model.tower5 import tower5_model

        model = tower5_model()
    elif t.builtin == "benchmark76":
        from shakerdesign.benchmark76.model import load_benchmark76

        model = load_benchmark76(_path(t.file, base) if t.file else None)
    else:
        if t.mass is None or t.stiffness is None:
            k = "mass" if t.mass is None else "stiffness"
            raise InputError(f"{where}: missing `{k}` (a matrix file) or `builtin`")
        model = read_model(
            _spec_path(t.mass, base), _spec_path(t.stiffness, base),
            _spec_path(t.damping, base) if t.damping else None, mass_unit=t.mass_unit,
            stiffness_unit=t.stiffness_unit, damping_unit=t.damping_unit, name=t.name,
        )
    if model.C is None:
        if t.rayleigh_zeta is None:
            raise InputError(f"{where}: the model has no damping: give `damping` or "
                             "`rayleigh_zeta`")
        model = model.with_damping(rayleigh_damping(model, t.rayleigh_zeta,
                                                    where=f"{where}.rayleigh_zeta"))
    elif t.rayleigh_zeta is not None:
        raise InputError(f"{where}.rayleigh_zeta: the model already has a damping matrix; "
                         "give one or the other")
    return model


def _check_model_source(t: ModelSpec, where: str) -> None:
    """One source of the matrices: a built-in model ignores matrix files and their units, so
    giving both is a contradiction, not a choice of one."""
    if t.builtin is None:
        if t.file is not None:
            raise InputError(f"{where}.file: the benchmark76 .mat file; give it with "
                             "builtin = \"benchmark76\", or the matrices as `mass`, "
                             "`stiffness` (and `damping`)")
        return
    given = [k for k in ("mass", "stiffness", "damping") if getattr(t, k) is not None]
    given += [k for k in ("mass_unit", "stiffness_unit", "damping_unit")
              if getattr(t, k) != ModelSpec.__dataclass_fields__[k].default]
    if given:
        raise InputError(f"{where}: builtin = {t.builtin!r} and {', '.join(given)} contradict "
                         "(a built-in model has its own matrices); give one or the other")
    if t.file is not None and t.builtin != "benchmark76":
        raise InputError(f"{where}.file: the benchmark76 .mat file; builtin = {t.builtin!r} "
                         "reads none")


def model_from_table(table: dict, base: Path, where: str) -> BuildingModel:
    """A :class:`~shakerdesign.model.building.BuildingModel` from a table in a job's
    ``[model]`` format (e.g. a test-building file's), its paths relative to ``base``.

    Examples
    --------
    >>> model_from_table({"builtin": "tower5"}, Path("."), "building.toml [model]").dofs
    [1, 2, 3, 4, 5]
    """
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table like a job's [model]")
    return build_model(parse_table(ModelSpec, table, "model", where), base, where)


def _check_exciter_on(model: BuildingModel, spec: JobSpec, where: str) -> None:
    """The exciter and the targets stand on floors of the model; the exciter moves less mass
    than the building has."""
    e = spec.exciter
    if e.floor not in model.dofs:
        raise InputError(f"{where} [exciter].floor = {e.floor}: floor {e.floor} is not a DOF of "
                         f"the model (floors {model.dofs[0]}..{model.dofs[-1]})")
    for t in spec.design.targets:
        try:
            model.index(parse_output(t)[0])
        except InputError as exc:
            raise InputError(f"{where} [design].targets: {t!r}: {exc}") from None
    total = float(np.trace(model.M))
    if not e.mass_kg < total:
        raise InputError(f"{where} [exciter].mass_kg = {e.mass_kg:g}: expected a moving mass "
                         f"below the building's own mass {total:.4g} kg (a real exciter's is "
                         "a few per cent of it)")


def build_exciter(spec: JobSpec, where: str) -> Exciter:
    e = spec.exciter
    kwargs: dict[str, Any] = {"mass_kg": e.mass_kg, "floor": e.floor}
    if e.type == "atmd":
        for k in ("freq_hz", "damping_ratio"):
            if getattr(e, k) is not None:
                kwargs[k] = getattr(e, k)
    elif e.freq_hz is not None or e.damping_ratio is not None:
        raise InputError(f"{where} [exciter]: freq_hz and damping_ratio are ATMD keys; this "
                         f"exciter is an {e.type.upper()}")
    return EXCITERS[e.type](**kwargs)


def build_load(t: LoadSpec, base: Path, where: str, model: BuildingModel) -> Load:
    """The load of ``[load]``: a ground-motion or wind record, read or generated, scaled."""
    if t.type == "ground":
        load = as_load(_ground(t, base, where))
    else:
        load = as_load(_wind(t, base, where, model))
    if t.scale is not None:
        from shakerdesign.loads import scaled_load

        load = scaled_load(load, t.scale, "[load].scale")
    return load


def _ground(t: LoadSpec, base: Path, where: str):
    from shakerdesign.loads import groundmotion as gmod

    if t.file is not None:
        if t.generator is not None:
            raise InputError(f"{where}: give `file` or `generator`, not both")
        file = _path(t.file, base)
        if t.unit is None:
            raise InputError(f"{where}: missing `unit` for {file} (cm/s^2, m/s^2 or g)")
        dt = _record_step(t, where)
        if file.suffix.lower() == ".at2":
            gm = gmod.read_at2(file, unit=t.unit, dt=dt)
        else:
            # without dt_s or fs_hz, a time column gives the step (read_record says when none)
            columns = {k: getattr(t, k) for k in ("column", "time_column")
                       if getattr(t, k) is not None}
            gm = gmod.read_record(file, dt=dt, unit=t.unit, **columns)
    elif t.generator == "kanai-tajimi":
        gm = gmod.kanai_tajimi(t.duration_s or 40.0, t.fs_hz or 100.0, seed=t.seed)
    else:
        raise InputError(f"{where}: give `file` or generator = \"kanai-tajimi\"")
    if t.baseline_correct:
        gm = gmod.baseline_correct(gm)
    pga = t.pga_m_s2
    if t.pga_g is not None:
        if pga is not None:
            raise InputError(f"{where}: give `pga_g` or `pga_m_s2`, not both")
        pga = t.pga_g * G0
    if pga is not None:
        gm = gmod.scale_to_pga(gm, pga)
    return gm


def _record_step(t: LoadSpec, where: str) -> float | None:
    """The record's step from ``dt_s`` or ``fs_hz``; both given must say the same rate."""
    if t.dt_s is None:
        return 1.0 / t.fs_hz if t.fs_hz else None
    if t.fs_hz is not None and abs(t.dt_s * t.fs_hz - 1.0) > 1e-9:
        raise InputError(f"{where}: dt_s = {t.dt_s:g} s and fs_hz = {t.fs_hz:g} Hz contradict "
                         f"(1/dt_s = {1.0 / t.dt_s:g} Hz); give one")
    return t.dt_s


def _wind(t: LoadSpec, base: Path, where: str, model: BuildingModel):
    from shakerdesign.loads import wind as wmod
    from shakerdesign.loads.wind_record import read_wind

    for k in ("pga_g", "pga_m_s2", "column", "time_column", "dt_s"):
        if getattr(t, k) is not None:
            raise InputError(f"{where}.{k}: a ground-motion key; this load is {t.type!r}")
    if t.file is not None:
        w = read_wind(_path(t.file, base), fs=t.fs_hz, unit=t.unit or "N")
    elif t.generator == "across-wind":
        w = wmod.synthetic_across_wind(t.duration_s or 900.0, t.fs_hz or 10.0, seed=t.seed)
    else:
        raise InputError(f"{where}: give `file` or generator = \"across-wind\"")
    wmod.check_wind_fits(w, model)
    if t.calibrate_rms_acc_m_s2 is not None:
        floor = t.calibrate_floor if t.calibrate_floor is not None else model.dofs[-2]
        w = wmod.calibrate_wind(w, model, floor, t.calibrate_rms_acc_m_s2)
    return w


def _gives_margin(path: Path) -> bool:
    from shakerdesign.core.readers import read_toml

    doc = read_toml(path, "rig profile")
    return "margin" in (doc["rig"] if isinstance(doc.get("rig"), dict) else doc)


def build_rig(t: RigSpec, base: Path, where: str):
    """The rig profile of ``[rig]``: the file's keys, then the inline keys over them.

    An inline key that changes a file's value is allowed (the job's own rig), never silent:
    the merged profile records both in ``source``.
    """
    from shakerdesign.export.rig import load_rig, rig_from_dict

    inline = {k: v for k, v in table_to_dict(t).items() if k in RIG_PROFILE_KEYS}
    if t.file is None:
        return rig_from_dict({"margin": DEFAULT_MARGIN, **inline}, where)
    path = _path(t.file, base)
    profile = load_rig(path)
    merged = {k: v for k, v in profile.to_dict().items() if k in RIG_PROFILE_KEYS}
    # the profile's dict leaves out a margin of 0: whether the file gave one is in the file
    merged["margin"] = profile.margin if _gives_margin(path) else DEFAULT_MARGIN
    overridden = [f"{k} {merged[k]} -> {v}" for k, v in inline.items()
                  if k in merged and merged[k] != v]
    merged.update(inline)
    rig = rig_from_dict(merged, where)
    note = f"{path}" + (f" with [rig] overrides: {', '.join(overridden)}" if overridden else "")
    return replace(rig, source=note)


def with_limit_overrides(job: Job, **limits: float | None) -> Job:
    """``job`` with limits given on their own (a rig field each, e.g. the stroke limit) over
    its rig (None: keep the rig's)."""
    given = {k: v for k, v in limits.items() if v is not None}
    if not given:
        return job
    from shakerdesign.export.rig import RigProfile

    for k, v in given.items():
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"`{k}` {v:g}: expected a number > 0")
    rig = job.rig if job.rig is not None else RigProfile(name="command line")
    return job.replace(rig=replace(rig, **given))


DEMO_JOB: dict = {
    "name": "demo: tower5 + 1.5 t HMD on the 5th floor, seeded Kanai-Tajimi earthquake 0.05 g",
    "model": {"builtin": "tower5"},
    "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
    "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 40.0, "fs_hz": 100.0,
             "seed": 2026, "pga_g": 0.05},
    # Band-limited to what the tower's instruments and model cover (0.15-8 Hz, thesis §3.2.4);
    # no notches: the zeros of T_yu are damped (about 2 %), and notching them would remove target
    # content for a lower peak.
    "design": {"targets": ["5:acceleration"], "bandstop_hz": "none", "band_limit_hz": [0.15, 8.0],
               "envelope_s": [2.0, 5.0]},
    # The real HMD's limits (cli/rig-tower5-hmd.toml, embedded): the unconstrained design asks
    # for metres of stroke, so the demo refines within them.
    "rig": {"on_exceed": "refine"},
}


def demo_job() -> Job:
    """The embedded default: no external files (the tower and its HMD profile ship inside).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> job = sd.demo_job()                    # sd.design(**job) is `shakerdesign demo`
    >>> job.exciter, job.targets, job.load.n_samples / job.load.fs
    (HMD(mass_kg=1500.0, floor=5), ('5:acceleration',), 40.0)
    >>> job.rig.name, [limit.name for limit in job.rig.exciter_limits()], job.on_exceed
    ('tower5-hmd', ['stroke', 'acceleration'], 'refine')
    """
    from shakerdesign.model.tower5 import hmd_rig

    profile = {k: v for k, v in hmd_rig().to_dict().items() if k in RIG_PROFILE_KEYS}
    raw = {**DEMO_JOB, "rig": {**DEMO_JOB["rig"], **profile}}
    return job_from_dict(raw, where="demo")
