"""Multi-exciter jobs: ``[[exciter]]`` as an array of tables, one per exciter.

A job whose ``exciter`` is an array of tables drives several exciters at once
(:func:`~shakerdesign.drive.mimo.design_mimo`). Each entry is an exciter as in the single
``[exciter]`` table (``type``, ``floor``, ``mass_kg``, ATMD ``freq_hz``/``damping_ratio``) with
its own ``label`` (its command channel's name), ``rig`` (its rig profile, a TOML file) and where
it may act (``band_limit_hz``, ``bandstop``). ``[model]``, ``[load]`` and ``[export]`` are the
single-exciter job's; ``[design]`` has the keys of :class:`MultiDesignSpec`; ``[refine]`` (the
QP refinement within every exciter's rig) those of :func:`refine_options`. A single
``[exciter]`` table is the single-exciter job of :mod:`shakerdesign.jobs.job`, unchanged.

Errors name the entry: ``[[exciter]] #2: floor 9 is not a floor of the 5-storey model``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import REFINE_LIMIT_KEYS, RigProfile
from shakerdesign.drive.filters import BandLimit
from shakerdesign.drive.mimo import ExciterBand, MimoOptions
from shakerdesign.drive.refine.options import RefineOptions, SolverSettings
from shakerdesign.jobs.job import _spec_path, build_load, build_model, build_rig
from shakerdesign.jobs.schema import (
    EXPORT_FORMATS,
    ExciterSpec,
    ExportSpec,
    LoadSpec,
    ModelSpec,
    RefineSpec,
    RigSpec,
    _convert,
    _suggest,
    key,
    parse_table,
    table_to_dict,
)
from shakerdesign.loads import Load
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.exciter_array import LABEL_RE, exciter_labels
from shakerdesign.model.exciters import EXCITERS, Exciter
from shakerdesign.model.plant import output_name, parse_output


@dataclass(frozen=True)
class ExciterEntrySpec(ExciterSpec):
    """``[[exciter]]``: one exciter of several, its floor, its rig and where it may act."""

    label: str | None = key("str", "its command channel's name (default: type and floor, "
                            "lms50)")
    rig: str | None = key("str", "its rig profile (TOML), checked on this exciter alone")
    band_limit_hz: tuple[float, float] | None = key("pair", "the band this exciter acts in "
                                                    "[low, high] (half-cosine edges)",
                                                    unit="Hz", check="positive")
    bandstop: Any = key("bands", "its own band-stop notches: none or [[w1, w2], ...]", "none",
                        unit="rad/s")


@dataclass(frozen=True)
class MultiDesignSpec:
    """``[design]`` of a multi-exciter job: the targets and the shaping of every command."""

    targets: tuple[str, ...] = key("strs", "target outputs FLOOR:QUANTITY, at least one per "
                                   "exciter (more: weighted least squares)", ())
    weights: tuple[float, ...] | None = key("floats", "one weight per target",
                                            check="positive")
    bandstop: Any = key("bands", "band-stop notches of every command (Eq. 3.6): none or "
                        "[[w1, w2], ...]", "none", unit="rad/s")
    band_limit_hz: tuple[float, float] | None = key("pair", "band-limit the targets to "
                                                    "[low, high] (half-cosine edges)",
                                                    unit="Hz", check="positive")
    envelope_s: tuple[float, float] = key("pair", "ramp-up t1 and ramp-down t2 of every "
                                          "command", (0.0, 0.0), unit="s", check="nonneg")
    envelope_shape: str = key("str", "shape of the envelope ramps", "cosine",
                              choices=("cosine", "linear"))
    preroll_s: float | None = key("float", "pre-roll before t = 0 (default: t1 and the "
                                  "non-causal part)", unit="s", check="nonneg")
    postroll_s: float | None = key("float", "post-roll after the record (default t2)", unit="s",
                                   check="nonneg")
    regularization: float = key("float", "Tikhonov weight relative to each bin's largest "
                                "singular value squared (0: the pseudo-inverse)", 0.0,
                                check="nonneg")


#: Tables a multi-exciter job may hold, and what the others would need.
MULTI_TABLES = ("name", "model", "exciter", "load", "design", "refine", "export")
NOT_FOR_SEVERAL = {
    "rig": "give each [[exciter]] its own `rig` (a rig profile file)",
    "limits": "give each [[exciter]] its own `rig` (a rig profile file)",
    "actuator": "the HMD actuator compensation of several exciters is not built",
}


@dataclass(frozen=True)
class MultiJobSpec:
    """A validated multi-exciter job: the spec of every table and of every exciter entry."""

    name: str
    model: ModelSpec
    exciters: tuple[ExciterEntrySpec, ...]
    load: LoadSpec
    design: MultiDesignSpec
    export: ExportSpec = ExportSpec()
    refine: dict | None = None


@dataclass(frozen=True)
class MultiJob:
    """A multi-exciter job ready to run (:func:`shakerdesign.pipeline.multi_run.run_multi`).

    Attributes
    ----------
    name : str
    model : BuildingModel
    exciters : tuple of Exciter
    labels : tuple of str
        One per exciter: its command channel's name.
    rigs : tuple of RigProfile or None
        One per exciter (None: no limits for it).
    load : Load
    targets : tuple of str
        ``"quantity:floor"`` output names.
    options : MimoOptions
        Weights, bands (common and per exciter), envelope, regularisation, labels.
    formats : tuple of str
        Command file formats written.
    refine : RefineOptions, optional
        ``[refine]``: refine the commands within every exciter's rig (None: check only).
    scenarios : dict, optional
        ``[refine]``'s scenario keys (:data:`SCENARIO_KEYS`, ``modes_file`` absolute): hold
        every rig's limits on that many sampled buildings too (None: the model only).
    spec : MultiJobSpec, optional
    base : Path
        The job file's folder.
    """

    name: str
    model: BuildingModel
    exciters: tuple
    labels: tuple
    rigs: tuple
    load: Load
    targets: tuple
    options: MimoOptions
    formats: tuple = ("csv", "h5")
    refine: RefineOptions | None = None
    spec: MultiJobSpec | None = field(default=None, compare=False)
    base: Path = field(default=Path("."), compare=False)
    scenarios: dict | None = None

    def resolved_toml(self) -> dict | None:
        """The job as TOML tables with every path absolute (what ``job.toml`` records), or
        None for a job built in code."""
        if self.spec is None:
            return None
        s = self.spec
        d: dict[str, Any] = {"name": s.name, "model": table_to_dict(s.model),
                             "exciter": [table_to_dict(e) for e in s.exciters],
                             "load": table_to_dict(s.load), "design": table_to_dict(s.design)}
        if table_to_dict(s.export):
            d["export"] = table_to_dict(s.export)
        if s.refine is not None:
            d["refine"] = dict(s.refine)
        for table, keys in (("model", ("file", "mass", "stiffness", "damping")),
                            ("load", ("file",))):
            for k in keys:
                if k in d[table]:
                    d[table][k] = _spec_path(d[table][k], self.base)
        if "modes_file" in d.get("refine", {}):
            d["refine"]["modes_file"] = _spec_path(d["refine"]["modes_file"], self.base)
        for e in d["exciter"]:
            if "rig" in e:
                e["rig"] = _spec_path(e["rig"], self.base)
        return d


def is_multi_exciter(raw) -> bool:
    """Whether a parsed TOML job has ``[[exciter]]`` (an array of tables).

    Examples
    --------
    >>> is_multi_exciter({"exciter": [{"type": "lms"}]}), is_multi_exciter({"exciter": {}})
    (True, False)
    """
    return isinstance(raw, dict) and isinstance(raw.get("exciter"), list)


def _entry(table, i: int, where: str) -> ExciterEntrySpec:
    place = f"{where} [[exciter]] #{i}"
    if not isinstance(table, dict):
        raise InputError(f"{place}: expected a table of exciter keys")
    declared = {f.name: f for f in fields(ExciterEntrySpec)}
    kwargs = {}
    for k, value in table.items():
        if k not in declared:
            raise InputError(f"{place}: unknown key `{k}`{_suggest(k, declared)}")
        kwargs[k] = _convert(value, dict(declared[k].metadata), f"{place}.{k}")
    for k in ("type", "floor", "mass_kg"):
        if k not in table:
            raise InputError(f"{place}: missing `{k}`")
    if kwargs.get("bandstop") == "auto":
        raise InputError(f"{place}.bandstop = \"auto\": proposed notches are a single-exciter "
                         "design's; give none or [[w1, w2], ...] in rad/s")
    if "label" in kwargs and not LABEL_RE.fullmatch(kwargs["label"]):
        raise InputError(f"{place}.label = {kwargs['label']!r}: expected 1-32 letters, "
                         "digits, '_' or '-', starting with a letter")
    return ExciterEntrySpec(**kwargs)


def parse_multi_job(raw: dict, where: str = "job") -> MultiJobSpec:
    """Validate a parsed TOML job with ``[[exciter]]`` into a :class:`MultiJobSpec`.

    Examples
    --------
    >>> spec = parse_multi_job({"model": {"builtin": "tower5"},
    ...     "exciter": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0},
    ...                 {"type": "hmd", "floor": 5, "mass_kg": 1500.0, "label": "roof"}],
    ...     "load": {"type": "ground", "generator": "kanai-tajimi"},
    ...     "design": {"targets": ["3:acceleration", "5:acceleration"]}})
    >>> [e.floor for e in spec.exciters], spec.exciters[1].label
    ([3, 5], 'roof')
    """
    if not is_multi_exciter(raw):
        raise InputError(f"{where}: expected [[exciter]] tables (several exciters)")
    for k in raw:
        if k in NOT_FOR_SEVERAL:
            raise InputError(f"{where} [{k}]: not in a multi-exciter job: {NOT_FOR_SEVERAL[k]}")
        if k not in MULTI_TABLES:
            raise InputError(f"{where}: unknown table [{k}]{_suggest(k, MULTI_TABLES)}")
    for t in ("model", "load", "design"):
        if t not in raw:
            raise InputError(f"{where}: missing [{t}] table")
    if not raw["exciter"]:
        raise InputError(f"{where}: [[exciter]]: no entries; expected one table per exciter")
    name = raw.get("name", where)
    if not isinstance(name, str):
        raise InputError(f"{where}: name = {name!r}: expected a string")
    entries = tuple(_entry(t, i, where) for i, t in enumerate(raw["exciter"], 1))
    design = parse_table(MultiDesignSpec, raw["design"], "design", where)
    if "targets" not in raw["design"]:
        raise InputError(f"{where} [design]: missing `targets`")
    if design.bandstop == "auto":
        raise InputError(f"{where} [design].bandstop = \"auto\": proposed notches are a "
                         "single-exciter design's; give none or [[w1, w2], ...] in rad/s")
    n_t, n_e = len(design.targets), len(entries)
    if n_t < n_e:
        raise InputError(f"{where} [design].targets: {n_t} target(s) for {n_e} [[exciter]] "
                         "entries; expected at least as many targets as exciters")
    if design.weights is not None and len(design.weights) != n_t:
        raise InputError(f"{where} [design].weights: {len(design.weights)} given for {n_t} "
                         "targets; give one per target")
    export = parse_table(ExportSpec, raw["export"], "export", where) if "export" in raw \
        else ExportSpec()
    refine = None
    if "refine" in raw:
        refine = dict(raw["refine"]) if isinstance(raw["refine"], dict) else raw["refine"]
        refine_options(refine, where)
    return MultiJobSpec(name, parse_table(ModelSpec, raw["model"], "model", where), entries,
                        parse_table(LoadSpec, raw["load"], "load", where), design, export,
                        refine)


#: The scenario-limited refinement's keys: the single-exciter job's (:class:`RefineSpec`).
SCENARIO_KEYS = ("scenarios", "freq_cov", "damping_cov", "modes_file", "seed", "check_scenarios")
#: The keys of a multi-exciter job's ``[refine]`` (its limits are each exciter's rig file's).
MULTI_REFINE_KEYS = ("method", "decimate", "solver", "solver_settings", "max_solves",
                     *SCENARIO_KEYS)


def refine_scenarios(table, base: Path = Path("."), where: str = "job") -> dict | None:
    """The scenario keys of a multi-exciter job's ``[refine]`` (checked as the single-exciter
    job's, ``modes_file`` made absolute against ``base``), or None when it samples no building.

    Examples
    --------
    >>> refine_scenarios({"method": "qp", "scenarios": 30, "seed": 11})
    {'scenarios': 30, 'seed': 11}
    >>> refine_scenarios({"method": "qp"}) is None
    True
    """
    if not isinstance(table, dict):
        return None
    given = {k: table[k] for k in SCENARIO_KEYS if k in table}
    parse_table(RefineSpec, given, "refine", where)
    if not given.get("scenarios"):
        return None
    if "modes_file" in given:
        path = Path(_spec_path(given["modes_file"], base))
        if not path.is_file():
            raise InputError(f"{where} [refine].modes_file = {given['modes_file']!r}: no such "
                             f"file {path}")
        given["modes_file"] = str(path)
    return given


def refine_options(table, where: str = "job") -> RefineOptions:
    """The refinement options of a multi-exciter job's ``[refine]``: ``method = "qp"``,
    ``decimate`` (knot spacing or "auto"), ``solver`` ("auto", "OSQP", "CLARABEL"),
    ``solver_settings`` (OSQP settings and ``objective_weight``), ``max_solves``, and the
    scenario keys (:func:`refine_scenarios`). A limit is refused: each ``[[exciter]]``'s own
    ``rig`` sets its limits.

    Examples
    --------
    >>> refine_options({"method": "qp", "decimate": 2}).decimate
    2
    """
    if not isinstance(table, dict):
        raise InputError(f"{where} [refine]: expected a table of refinement keys")
    for k in table:
        if k in REFINE_LIMIT_KEYS:
            raise InputError(f"{where} [refine].{k}: a limit; in a multi-exciter job each "
                             "[[exciter]]'s own `rig` file sets its limits")
        if k not in MULTI_REFINE_KEYS:
            raise InputError(f"{where} [refine].{k}: unknown key{_suggest(k, MULTI_REFINE_KEYS)}"
                             f"; expected one of {', '.join(MULTI_REFINE_KEYS)}")
    if str(table.get("method", "qp")).lower() != "qp":
        raise InputError(f"{where} [refine].method = {table.get('method')!r}: only 'qp' is "
                         "implemented")
    parse_table(RefineSpec, {k: table[k] for k in SCENARIO_KEYS if k in table}, "refine", where)
    solver = str(table.get("solver", "auto"))
    settings = table.get("solver_settings") or {}
    if not isinstance(settings, dict):
        raise InputError(f"{where} [refine].solver_settings: expected a table")
    settings = dict(settings)
    weight = settings.pop("objective_weight", None)
    extra = {"max_solves": table["max_solves"]} if "max_solves" in table else {}
    try:
        return RefineOptions(decimate=table.get("decimate", "auto"),
                             solver=SolverSettings(solver if solver == "auto" else solver.upper(),
                                                   settings, weight), **extra)
    except InputError as exc:
        raise InputError(f"{where} [refine]: {exc}") from None


def _notches(value) -> tuple:
    return () if isinstance(value, str) else tuple(tuple(b) for b in value)


def _exciter(e: ExciterEntrySpec, model: BuildingModel, place: str) -> Exciter:
    if e.floor not in model.dofs:
        raise InputError(f"{place}: floor {e.floor} is not a floor of the {model.n_dofs}-storey "
                         f"model (floors {model.dofs[0]}..{model.dofs[-1]})")
    total = float(np.trace(model.M))
    if not e.mass_kg < total:
        raise InputError(f"{place}.mass_kg = {e.mass_kg:g}: expected a moving mass below the "
                         f"building's own mass {total:.4g} kg")
    kwargs: dict[str, Any] = {"mass_kg": e.mass_kg, "floor": e.floor}
    if e.type == "atmd":
        kwargs.update({k: getattr(e, k) for k in ("freq_hz", "damping_ratio")
                       if getattr(e, k) is not None})
    elif e.freq_hz is not None or e.damping_ratio is not None:
        raise InputError(f"{place}: freq_hz and damping_ratio are ATMD keys; this exciter is "
                         f"an {e.type.upper()}")
    return EXCITERS[e.type](**kwargs)


def build_multi_job(spec: MultiJobSpec, base: Path = Path("."), where: str = "job") -> MultiJob:
    """Read the model, the load and every exciter's rig a validated spec names."""
    model = build_model(spec.model, base, f"{where} [model]")
    exciters = [_exciter(e, model, f"{where} [[exciter]] #{i}")
                for i, e in enumerate(spec.exciters, 1)]
    auto = exciter_labels(exciters)
    labels = [e.label or a for e, a in zip(spec.exciters, auto, strict=True)]
    for i, lb in enumerate(labels, 1):
        if labels.index(lb) != i - 1:
            raise InputError(f"{where} [[exciter]] #{i}: label {lb!r} is also entry "
                             f"#{labels.index(lb) + 1}'s; give each exciter its own `label`")
    rigs: list[RigProfile | None] = [
        None if e.rig is None else build_rig(RigSpec(file=e.rig), base,
                                             f"{where} [[exciter]] #{i}.rig")
        for i, e in enumerate(spec.exciters, 1)]
    d = spec.design
    targets = []
    for t in d.targets:
        try:
            floor, quantity = parse_output(t)
            model.index(floor)
        except InputError as exc:
            raise InputError(f"{where} [design].targets: {t!r}: {exc}") from None
        targets.append(output_name(floor, quantity))
    if len(set(targets)) != len(targets):
        raise InputError(f"{where} [design].targets {list(d.targets)}: each output may be "
                         "targeted once")
    load = build_load(spec.load, base, f"{where} [load]", model)
    nyq = load.fs / 2
    bands = []
    for i, e in enumerate(spec.exciters, 1):
        for lim, place in ((e.band_limit_hz, f"[[exciter]] #{i}.band_limit_hz"),
                           (d.band_limit_hz, "[design].band_limit_hz")):
            if lim is not None and lim[1] > nyq:
                raise InputError(f"{where} {place} = [{lim[0]:g}, {lim[1]:g}]: the high edge is "
                                 f"above the load's Nyquist frequency {nyq:g} Hz")
        limit = BandLimit.from_hz(*e.band_limit_hz) if e.band_limit_hz else None
        bands.append(ExciterBand(_notches(e.bandstop), limit))
    options = MimoOptions(
        weights=d.weights, bands=_notches(d.bandstop),
        band_limit=BandLimit.from_hz(*d.band_limit_hz) if d.band_limit_hz else None,
        exciter_bands=tuple(bands), envelope_s=d.envelope_s, envelope_shape=d.envelope_shape,
        preroll_s=d.preroll_s, postroll_s=d.postroll_s, regularization=d.regularization,
        labels=tuple(labels))
    formats = tuple(dict.fromkeys(("csv", "h5", *spec.export.formats)))
    refine = None if spec.refine is None else refine_options(spec.refine, where)
    scenarios = None if spec.refine is None else refine_scenarios(spec.refine, base, where)
    if refine is not None and not any(r is not None and r.any for r in rigs):
        raise InputError(f"{where} [refine]: no [[exciter]] has a `rig` with limits; give the "
                         "exciters their rig profiles (or leave out [refine])")
    return MultiJob(spec.name, model, tuple(exciters), tuple(labels), tuple(rigs), load,
                    tuple(targets), options, formats, refine, spec, Path(base), scenarios)


def multi_job_from_dict(raw: dict, base: Path = Path("."), where: str = "job") -> MultiJob:
    """A :class:`MultiJob` from a parsed TOML dict; errors name ``where`` and the entry."""
    return build_multi_job(parse_multi_job(raw, where), Path(base), where)


def load_multi_job(path) -> MultiJob:
    """Read, validate and build the multi-exciter job in a TOML file."""
    from shakerdesign.core.readers import read_toml

    path = Path(path)
    return multi_job_from_dict(read_toml(path, "job file"), path.parent, str(path))


def multi_schema_reference() -> str:
    """The keys of ``[[exciter]]`` and of a multi-exciter job's ``[design]``."""
    lines = ["A job with several exciters has one [[exciter]] table per exciter:", ""]
    for name, cls in (("[[exciter]]", ExciterEntrySpec), ("[design]", MultiDesignSpec)):
        lines.append(f"{name}  {(cls.__doc__ or ':').split(':', 1)[1].strip()}")
        for f in fields(cls):
            meta = f.metadata
            unit = f" [{meta['unit']}]" if meta["unit"] else ""
            choices = f" ({' | '.join(meta['choices'])})" if meta["choices"] else ""
            lines.append(f"  {f.name}{unit}: {meta['doc']}{choices}")
        lines.append("")
    lines.append(f"[refine]  the QP refinement within every exciter's rig: "
                 f"{', '.join(MULTI_REFINE_KEYS)} (the limits are each exciter's rig file's; "
                 "scenarios holds them on that many buildings sampled with freq_cov and "
                 "damping_cov too, check_scenarios checks as many others)")
    lines.append("")
    lines.append(f"[model], [load] and [export] (formats: {', '.join(EXPORT_FORMATS)}) are the "
                 "single-exciter job's.")
    return "\n".join(lines)
