"""The job schema: every table of a job file as a frozen dataclass, validated once at load time.

A job file is TOML with the tables ``[model]``, ``[exciter]``, ``[load]``, ``[design]``,
``[rig]``, ``[refine]``, ``[actuator]`` and ``[export]`` (and a top-level ``name``). Each key is
declared once here, with its kind, unit, default and a one-line description; :func:`parse_job`
turns the parsed TOML into a :class:`JobSpec` or raises
:class:`~shakerdesign.core.errors.InputError`
naming the table, the key and what was expected ("``[load].pga_gg``: unknown key; did you mean
``pga_g``?"). :func:`schema_reference` prints the whole schema (the ``job`` command's help).

Nothing here reads a file or builds a model: that is :mod:`shakerdesign.jobs.job`. Deprecated keys
(``[limits]``, ``[refine].max_*``, ``[rig].scale_to_fit``) are still read and folded into
``[rig]``; each use adds a line to :attr:`JobSpec.notes`.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from shakerdesign.core.errors import InputError

# Kinds of keys: how a TOML value is checked and converted.
#   float, int, str, bool: scalars (an int is accepted for a float; a bool never is a number)
#   pair: two floats; floats / strs: lists; bands: "auto" | "none" | [[w1, w2], ...]
#   table: a free-form table (solver settings); weights: a list of numbers or {floor = weight}
#   int_or_auto: a whole number or "auto"


def key(kind: str, doc: str, default: Any = None, *, unit: str = "", choices: tuple = (),
        check: str = "", deprecated: str = "") -> Any:
    """A declared key: the dataclass field with its kind, unit, description and check.

    Parameters
    ----------
    kind : str
        How a TOML value is checked (see the kinds above).
    doc : str
        One line for the schema reference.
    default
        The value when the key is absent.
    unit, choices, check, deprecated
        The key's unit, its allowed strings, a range check (positive, nonneg, ratio, range),
        and for a deprecated key what replaces it.

    Returns
    -------
    dataclasses.Field
        The field, its description in ``metadata``.
    """
    return field(default=default, metadata={"kind": kind, "doc": doc, "unit": unit,
                                            "choices": choices, "check": check,
                                            "deprecated": deprecated})


@dataclass(frozen=True)
class ModelSpec:
    """``[model]``: the design model, built in or read from matrix files (SI after reading)."""

    builtin: str | None = key("str", "a built-in model", choices=("tower5", "benchmark76"))
    file: str | None = key("str", "benchmark76: the .mat file of the 76-DOF matrices")
    mass: str | None = key("str", "mass matrix file (txt/csv/npy/npz, FILE.mat:VAR, "
                           "FILE.h5:/dataset)")
    stiffness: str | None = key("str", "stiffness matrix file")
    damping: str | None = key("str", "damping matrix file")
    mass_unit: str = key("str", "unit of the mass file", "kg", choices=("kg", "t"))
    stiffness_unit: str = key("str", "unit of the stiffness file", "N/m",
                              choices=("N/m", "kN/m", "MN/m"))
    damping_unit: str | None = key("str", "unit of the damping file (default: the stiffness "
                                   "unit's force unit times s/m)",
                                   choices=("N*s/m", "kN*s/m", "N.s/m", "kN.s/m"))
    rayleigh_zeta: float | None = key("float", "Rayleigh damping ratio at modes 1 and 2 when "
                                      "there is no damping file", check="positive")
    name: str = key("str", "a label for the model", "")


@dataclass(frozen=True)
class ExciterSpec:
    """``[exciter]``: the one exciter and its floor."""

    type: str = key("str", "linear mass shaker, active TMD or hybrid mass damper", "",
                    choices=("lms", "atmd", "hmd"))
    floor: int = key("int", "floor label the exciter stands on", 0)
    mass_kg: float = key("float", "moving mass", 0.0, unit="kg", check="positive")
    freq_hz: float | None = key("float", "ATMD tuning frequency (default 0.16)", unit="Hz",
                                check="positive")
    damping_ratio: float | None = key("float", "ATMD damping ratio (default 0.2)",
                                      check="ratio")


@dataclass(frozen=True)
class LoadSpec:
    """``[load]``: the earthquake or wind the building should respond to."""

    type: str = key("str", "ground acceleration, or floor forces (wind)", "",
                    choices=("ground", "wind", "force"))
    file: str | None = key("str", "record file (ground: one column or time,value columns, or "
                           ".AT2; wind: .mat/.npz/.h5/.csv)")
    unit: str | None = key("str", "unit of the file's numbers (ground: cm/s^2, m/s^2, g; "
                           "wind: N, kN)")
    column: int | None = key("int", "ground: the acceleration column of a multi-column file "
                             "(0-based)", check="nonneg")
    time_column: int | None = key("int", "ground: the time column (checked against dt_s)",
                                  check="nonneg")
    dt_s: float | None = key("float", "sample interval of the file", unit="s",
                             check="positive")
    fs_hz: float | None = key("float", "sample rate (file or generator)", unit="Hz",
                              check="positive")
    pga_g: float | None = key("float", "scale the ground motion to this peak", unit="g",
                              check="positive")
    pga_m_s2: float | None = key("float", "scale the ground motion to this peak",
                                 unit="m/s^2", check="positive")
    scale: float | None = key("float", "multiply the load by this factor (after pga_*)",
                              check="positive")
    baseline_correct: bool = key("bool", "ground: remove a polynomial baseline", False)
    generator: str | None = key("str", "a seeded synthetic record instead of a file",
                                choices=("kanai-tajimi", "across-wind"))
    duration_s: float | None = key("float", "generator: record length", unit="s",
                                   check="positive")
    seed: int = key("int", "generator: random seed", 0, check="nonneg")
    calibrate_rms_acc_m_s2: float | None = key("float", "wind: scale so the uncontrolled RMS "
                                               "acceleration of calibrate_floor is this",
                                               unit="m/s^2", check="positive")
    calibrate_floor: int | None = key("int", "wind: the floor calibrate_rms_acc_m_s2 refers to")


@dataclass(frozen=True)
class DesignSpec:
    """``[design]``: what to reproduce and how the command is shaped (thesis Eqs. 3.3-3.7)."""

    targets: tuple[str, ...] = key("strs", "target outputs FLOOR:QUANTITY (acceleration, "
                                   "velocity, displacement); several: weighted least squares",
                                   ())
    weights: tuple[float, ...] | None = key("floats", "one weight per target",
                                            check="positive")
    bandstop_hz: Any = key("bands", "band-stop notches (Eq. 3.6): auto, none or [[f1, f2], ...] "
                           "(default auto)", unit="Hz")
    bandstop_rad_s: Any = key("bands", "bandstop_hz in rad/s: auto, none or [[w1, w2], ...]",
                              unit="rad/s")
    bandstop: Any = key("bands", "bandstop_rad_s under its former name (rad/s; give one of the "
                        "three keys)", unit="rad/s")
    band_limit_hz: tuple[float, float] | None = key("pair", "band-limit the target to "
                                                    "[low, high] (half-cosine edges)",
                                                    unit="Hz", check="positive")
    envelope_s: tuple[float, float] = key("pair", "ramp-up t1 and ramp-down t2 of the envelope",
                                          (0.0, 0.0), unit="s", check="nonneg")
    envelope_shape: str = key("str", "shape of the envelope ramps", "cosine",
                              choices=("cosine", "linear"))
    preroll_s: float | None = key("float", "pre-roll before t = 0 (default: sized so cutting "
                                  "it changes the target by < 1e-5 RMS)", unit="s",
                                  check="nonneg")
    postroll_s: float | None = key("float", "post-roll after the record (default t2)", unit="s",
                                   check="nonneg")
    preroll_motion_max: float | None = key("float", "largest peak of a target quantity on any "
                                           "floor during the pre-roll, as a fraction of the "
                                           "record's target peak (the pre-roll is reshaped, its "
                                           "ramp-up extended over the non-causal part, then "
                                           "shortened, until it holds, or the job refused)",
                                           check="positive")
    target_from: str = key("str", "the target: the design model's response, or the test "
                           "building's own from measured FRFs", "model",
                           choices=("model", "measured"))
    target_modes: str | None = key("str", "target_from = \"measured\": a modes.json "
                                   "(identify) whose counted modes are the test building's, "
                                   "instead of a modal fit of the plays")

    def bands_rad_s(self):
        """The band-stop notches in rad/s (``"auto"`` or ``"none"`` as given; default auto),
        from whichever of ``bandstop_hz``, ``bandstop_rad_s`` and ``bandstop`` the job gave."""
        if self.bandstop_hz is not None:
            if isinstance(self.bandstop_hz, str):
                return self.bandstop_hz
            return tuple((2 * math.pi * a, 2 * math.pi * b) for a, b in self.bandstop_hz)
        for given in (self.bandstop_rad_s, self.bandstop):
            if given is not None:
                return given
        return "auto"


# Keys of a rig profile (cli/rig-*.toml or inline in [rig]); ``file`` and ``on_exceed`` are the
# job's own.
@dataclass(frozen=True)
class RigSpec:
    """``[rig]``: the one place for the rig's limits (inline keys, ``file = ...``, or both)."""

    file: str | None = key("str", "a rig profile (TOML); inline keys here override its keys")
    on_exceed: str = key("str", "what to do when the designed command breaks a limit: refuse "
                         "(write nothing, exit 2), refine within the limits by QP, or scale the "
                         "record down until it fits", "refuse",
                         choices=("refuse", "refine", "scale"))
    name: str | None = key("str", "a label for the rig")
    fs_hz: float | None = key("float", "sample rate the rig plays", unit="Hz", check="positive")
    channel: str | None = key("str", "name of the command channel")
    unit: str | None = key("str", "unit of the command channel the rig plays (V, N, m/s^2)")
    range: tuple[float, float] | None = key("pair", "command range [lo, hi] in the rig's unit",
                                            check="range")
    max_force_N: float | None = key("float", "actuator force limit", unit="N",
                                    check="positive")
    max_stroke_m: float | None = key("float", "stroke limit either side of centre", unit="m",
                                     check="positive")
    max_velocity_m_s: float | None = key("float", "stroke velocity limit", unit="m/s",
                                         check="positive")
    max_accel_m_s2: float | None = key("float", "moving-mass (absolute) acceleration limit",
                                       unit="m/s^2", check="positive")
    max_rate: float | None = key("float", "command rate limit", unit="command unit/s",
                                 check="positive")
    max_duration_s: float | None = key("float", "longest command the controller takes",
                                       unit="s", check="positive")
    ramp_in_s: float | None = key("float", "required ramp from zero at the start", unit="s",
                                  check="nonneg")
    ramp_out_s: float | None = key("float", "required ramp to zero at the end", unit="s",
                                   check="nonneg")
    zero_tol: float | None = key("float", "how close to zero the first/last samples must be",
                                 unit="command unit", check="positive")
    resample: bool | None = key("bool", "resample to fs_hz instead of refusing another rate")
    margin: float | None = key("float", "fraction of every exciter limit kept in reserve "
                               "(default 0.05)", check="ratio")
    scale_to_fit: bool | None = key("bool", "deprecated: use on_exceed = \"scale\"",
                                    deprecated="on_exceed = \"scale\"")


# Rig-profile keys (what a rig file may hold): RigSpec less the job's own.
RIG_PROFILE_KEYS = tuple(f.name for f in fields(RigSpec)
                         if f.name not in ("file", "on_exceed", "scale_to_fit"))


@dataclass(frozen=True)
class RefineSpec:
    """``[refine]``: QP refinement of the command within the rig's limits (cvxpy; CLARABEL, OSQP
    should it fail)."""

    method: str = key("str", "the refinement", "qp", choices=("qp",))
    weights: Any = key("weights", "weights of the tracked outputs: a list (one per target) or "
                       "{FLOOR = w, \"QUANTITY:FLOOR\" = w} over any floor and quantity")
    decimate: Any = key("int_or_auto", "knot spacing in samples (auto: from the target's "
                        "band)", "auto")
    solver: str = key("str", "the QP solver (auto: CLARABEL, OSQP should it fail)", "auto",
                      choices=("auto", "OSQP", "CLARABEL"))
    solver_settings: dict | None = key("table", "settings passed to the solver")
    scenarios: int | None = key("int", "also hold the limits on this many buildings sampled "
                                "from the identification's uncertainty (0: the model only)",
                                check="nonneg")
    freq_cov: float | None = key("float", "scenarios: COV of every modal frequency (default "
                                 "0.01)", check="ratio")
    damping_cov: float | None = key("float", "scenarios: COV of every damping ratio (default "
                                    "0.2)", check="ratio")
    modes_file: str | None = key("str", "scenarios: modes.json whose bootstrap COVs replace "
                                 "freq_cov and damping_cov")
    seed: int | None = key("int", "scenarios: random seed of the sampled buildings (default 0)",
                           check="nonneg")
    check_scenarios: int | None = key("int", "scenarios: check the result on this many other "
                                      "sampled buildings (seed + 1)", check="nonneg")
    max_force_N: float | None = key("float", "deprecated: [rig].max_force_N", unit="N",
                                    check="positive", deprecated="[rig].max_force_N")
    max_stroke_m: float | None = key("float", "deprecated: [rig].max_stroke_m", unit="m",
                                     check="positive", deprecated="[rig].max_stroke_m")
    max_accel_m_s2: float | None = key("float", "deprecated: [rig].max_accel_m_s2",
                                       unit="m/s^2", check="positive",
                                       deprecated="[rig].max_accel_m_s2")
    max_rate_N_s: float | None = key("float", "deprecated: [rig].max_rate", unit="N/s",
                                     check="positive", deprecated="[rig].max_rate")


@dataclass(frozen=True)
class LimitsSpec:
    """``[limits]``: deprecated, folded into ``[rig]``."""

    max_force_N: float | None = key("float", "deprecated: [rig].max_force_N", unit="N",
                                    check="positive", deprecated="[rig].max_force_N")
    max_stroke_m: float | None = key("float", "deprecated: [rig].max_stroke_m", unit="m",
                                     check="positive", deprecated="[rig].max_stroke_m")
    max_velocity_m_s: float | None = key("float", "deprecated: [rig].max_velocity_m_s",
                                         unit="m/s", check="positive",
                                         deprecated="[rig].max_velocity_m_s")
    max_accel_m_s2: float | None = key("float", "deprecated: [rig].max_accel_m_s2",
                                       unit="m/s^2", check="positive",
                                       deprecated="[rig].max_accel_m_s2")


@dataclass(frozen=True)
class ActuatorSpec:
    """``[actuator]``: the HMD actuator model (V -> m/s^2) that turns the command into volts."""

    file: str | None = key("str", "actuator.json written by `shakerdesign fit-actuator`")


EXPORT_FORMATS = ("csv", "txt", "h5", "mat", "rpc3")


@dataclass(frozen=True)
class ExportSpec:
    """``[export]``: the command files written beside summary.json."""

    formats: tuple[str, ...] = key("strs", "formats (csv and h5 are always written)",
                                   ("csv", "h5"), choices=EXPORT_FORMATS)


TABLES: dict[str, type] = {
    "model": ModelSpec, "exciter": ExciterSpec, "load": LoadSpec, "design": DesignSpec,
    "rig": RigSpec, "refine": RefineSpec, "actuator": ActuatorSpec, "export": ExportSpec,
    "limits": LimitsSpec,
}
REQUIRED_TABLES = ("model", "exciter", "load", "design")


@dataclass(frozen=True)
class JobSpec:
    """A validated job: one frozen spec per table (``None`` where the table is absent)."""

    name: str
    model: ModelSpec
    exciter: ExciterSpec
    load: LoadSpec
    design: DesignSpec
    rig: RigSpec | None = None
    refine: RefineSpec | None = None
    actuator: ActuatorSpec | None = None
    export: ExportSpec = ExportSpec()
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """The job as TOML-ready tables (only keys that differ from their defaults)."""
        out: dict[str, Any] = {"name": self.name}
        for table in TABLES:
            spec = getattr(self, table, None)
            if spec is None:
                continue
            d = table_to_dict(spec)
            if d or table in REQUIRED_TABLES:
                out[table] = d
        return out


def table_to_dict(spec) -> dict:
    """A spec's keys that differ from their defaults, as TOML values (lists, not tuples)."""
    out = {}
    for f in fields(spec):
        value = getattr(spec, f.name)
        if value is None or value == f.default:
            continue
        out[f.name] = _to_toml(value)
    return out


def _to_toml(value):
    if isinstance(value, tuple):
        return [_to_toml(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _to_toml(v) for k, v in value.items()}
    return value


def _suggest(name: str, valid) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return f"; did you mean `{close[0]}`?" if close else f"; expected one of {', '.join(valid)}"


def _number(value, where: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where} = {value!r}: expected {what}")
    return float(value)


def _check(value: float, check: str, where: str, unit: str) -> None:
    u = f" {unit}" if unit else ""
    if not math.isfinite(value):
        raise InputError(f"{where} = {value}: expected a finite number{u}")
    if check == "positive" and not value > 0:
        raise InputError(f"{where} = {value:g}: expected a number > 0{u}")
    if check == "nonneg" and not value >= 0:
        raise InputError(f"{where} = {value:g}: expected a number >= 0{u}")
    if check == "ratio" and not 0 <= value < 1:
        raise InputError(f"{where} = {value:g}: expected 0 <= ratio < 1")


def _convert(value, meta: dict, where: str):
    kind, check, unit, choices = meta["kind"], meta["check"], meta["unit"], meta["choices"]
    u = f" in {unit}" if unit else ""
    if kind == "float":
        x = _number(value, where, f"a number{u}")
        _check(x, check, where, unit)
        return x
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{where} = {value!r}: expected a whole number")
        _check(float(value), check, where, unit)
        return int(value)
    if kind == "str":
        if not isinstance(value, str):
            raise InputError(f"{where} = {value!r}: expected a string")
        if choices and value not in choices:
            low = value.lower()
            match = [c for c in choices if c.lower() == low]
            if match:
                return match[0]
            raise InputError(f"{where} = {value!r}: expected one of "
                             f"{', '.join(repr(c) for c in choices)}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise InputError(f"{where} = {value!r}: expected true or false")
        return value
    if kind == "pair":
        if not isinstance(value, list) or len(value) != 2:
            raise InputError(f"{where} = {value!r}: expected [a, b], two numbers{u}")
        a, b = (_number(v, where, f"[a, b], two numbers{u}") for v in value)
        if check == "range":
            if not (math.isfinite(a) and math.isfinite(b) and a < b):
                raise InputError(f"{where} = [{a:g}, {b:g}]: expected finite lo < hi")
        else:
            _check(a, check, where, unit)
            _check(b, check, where, unit)
            if where.endswith("band_limit_hz") and not a < b:
                raise InputError(f"{where} = [{a:g}, {b:g}]: expected low < high{u}")
        return (a, b)
    if kind == "floats":
        if not isinstance(value, list) or not value:
            raise InputError(f"{where} = {value!r}: expected a list of numbers")
        out = tuple(_number(v, where, "a list of numbers") for v in value)
        for x in out:
            _check(x, check, where, unit)
        return out
    if kind == "strs":
        if not isinstance(value, list) or not value or not all(isinstance(v, str)
                                                             for v in value):
            raise InputError(f"{where} = {value!r}: expected a list of strings")
        for v in value:
            if choices and v not in choices:
                raise InputError(f"{where}: {v!r} is not one of {', '.join(choices)}")
        return tuple(value)
    if kind == "bands":
        pair = "[[f1, f2], ...] in Hz" if unit == "Hz" else "[[w1, w2], ...] in rad/s"
        if isinstance(value, str):
            if value.strip().lower() not in ("auto", "none"):
                raise InputError(f"{where} = {value!r}: expected 'auto', 'none' or {pair}")
            return value.strip().lower()
        if not isinstance(value, list):
            raise InputError(f"{where} = {value!r}: expected 'auto', 'none' or {pair}")
        return tuple(parse_band(b, where, unit or "rad/s") for b in value)
    if kind == "weights":
        if isinstance(value, dict):
            by_output: dict[str, float] = {}
            for k, v in value.items():
                parts = str(k).split(":")
                if not (parts[-1].lstrip("-").isdigit() or parts[0].lstrip("-").isdigit()):
                    raise InputError(f"{where}: key {k!r}: expected FLOOR or QUANTITY:FLOOR")
                by_output[str(k)] = _number(v, f"{where}.{k}", "a weight >= 0")
                _check(by_output[str(k)], "nonneg", f"{where}.{k}", "")
            return by_output
        return _convert(value, {**meta, "kind": "floats", "check": "positive"}, where)
    if kind == "int_or_auto":
        if value == "auto":
            return value
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"{where} = {value!r}: expected 'auto' or a whole number >= 1")
        return value
    if kind == "table":
        if not isinstance(value, dict):
            raise InputError(f"{where} = {value!r}: expected a table")
        return dict(value)
    raise AssertionError(kind)


def parse_band(value, where: str, unit: str = "rad/s") -> tuple[float, float]:
    """One band ``[w1, w2]`` in rad/s (or ``[f1, f2]`` in Hz, ``unit="Hz"``) with
    0 <= w1 < w2 (the one band parser of every input); returned in the unit given."""
    w = "f" if unit == "Hz" else "w"
    if isinstance(value, str):
        parts = value.split("-")
        try:
            value = [float(p) for p in parts]
        except ValueError:
            raise InputError(f"{where}: band {value!r}: expected {w.upper()}1-{w.upper()}2 in "
                             f"{unit}") from None
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise InputError(f"{where}: band {value!r}: expected [{w}1, {w}2] in {unit}")
    a, b = (_number(v, where, f"[{w}1, {w}2] in {unit}") for v in value)
    if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b):
        raise InputError(f"{where}: band [{a:g}, {b:g}] {unit}: expected 0 <= {w}1 < {w}2")
    return (a, b)


def parse_bands_text(text: str, where: str = "`bandstop`", unit: str = "rad/s"):
    """``auto``, ``none`` or ``W1-W2[,W1-W2]`` (rad/s; ``F1-F2`` in Hz with ``unit="Hz"``)
    from a command line, in the unit given."""
    key_ = text.strip().lower()
    if key_ in ("auto", "none"):
        return key_
    return tuple(parse_band(part, f"{where} {text!r}", unit) for part in text.split(","))


def parse_table(cls, table, name: str, where: str = "job"):
    """A frozen ``cls`` from a TOML table; InputError naming ``where [name].key``."""
    if not isinstance(table, dict):
        raise InputError(f"{where}: [{name}] must be a table, got {type(table).__name__}")
    declared = {f.name: f for f in fields(cls)}
    kwargs = {}
    for k, value in table.items():
        place = f"{where} [{name}].{k}"
        if k not in declared:
            raise InputError(f"{place}: unknown key{_suggest(k, declared)}")
        kwargs[k] = _convert(value, dict(declared[k].metadata), place)
    return cls(**kwargs)


def parse_job(raw: dict, where: str = "job") -> JobSpec:
    """Validate a parsed TOML job into a :class:`JobSpec` (see the module doc)."""
    if not isinstance(raw, dict):
        raise InputError(f"{where}: expected TOML tables")
    valid = ("name", *TABLES)
    for k in raw:
        if k not in valid:
            raise InputError(f"{where}: unknown table [{k}]{_suggest(k, valid)}")
    for t in REQUIRED_TABLES:
        if t not in raw:
            raise InputError(f"{where}: missing [{t}] table")
    name = raw.get("name", where)
    if not isinstance(name, str):
        raise InputError(f"{where}: name = {name!r}: expected a string")
    specs = {t: parse_table(TABLES[t], raw[t], t, where) for t in TABLES if t in raw}
    notes: list[str] = []
    _require(raw, ("type", "floor", "mass_kg"), "exciter", where)
    _require(raw, ("type",), "load", where)
    _require(raw, ("targets",), "design", where)
    given = [k for k in ("bandstop_hz", "bandstop_rad_s", "bandstop") if k in raw["design"]]
    if len(given) > 1:
        raise InputError(f"{where} [design]: {' and '.join(given)} both give the band-stop "
                         "notches; keep one (bandstop_hz, in Hz)")
    _refuse_unused_load_keys(raw["load"], where)
    design = specs["design"]
    if design.weights is not None and len(design.weights) != len(design.targets):
        raise InputError(f"{where} [design].weights: {len(design.weights)} given for "
                         f"{len(design.targets)} target(s); give one per target")
    _refuse_repeated_targets(design.targets, where)
    rig = _fold_limits(specs, where, notes)
    return JobSpec(name=name, model=specs["model"], exciter=specs["exciter"],
                   load=specs["load"], design=specs["design"], rig=rig,
                   refine=specs.get("refine"), actuator=specs.get("actuator"),
                   export=specs.get("export", ExportSpec()), notes=tuple(notes))


#: [load] keys that mean something only for one source (a record file or a generator) or one
#: load type: given for another, they would be silently ignored (a seed on a recorded quake, a
#: record length or a step on a file or a generator that sets its own).
_FILE_ONLY = ("unit", "column", "time_column", "dt_s")
_GENERATOR_ONLY = ("duration_s", "seed")
_GROUND_ONLY = ("baseline_correct",)
_WIND_ONLY = ("calibrate_rms_acc_m_s2", "calibrate_floor")


def _refuse_unused_load_keys(load: dict, where: str) -> None:
    """InputError for a ``[load]`` key the load it describes does not use."""
    source = "file" if "file" in load else "generator" if "generator" in load else None
    ground = load.get("type") == "ground"
    unused = {"file": _GENERATOR_ONLY, "generator": _FILE_ONLY, None: ()}[source]
    for k in unused:
        if k in load:
            hint = " (the step of a generator is 1 / fs_hz)" if k == "dt_s" else ""
            raise InputError(f"{where} [load].{k}: applies to a "
                             f"{'generator' if source == 'file' else 'record file'}; this "
                             f"load is {'read from `file`' if source == 'file' else 'generated'}"
                             f"{hint}: remove it")
    for k in _WIND_ONLY if ground else _GROUND_ONLY:
        if k in load:
            raise InputError(f"{where} [load].{k}: applies to a "
                             f"{'wind' if ground else 'ground-motion'} load; this load is "
                             f"{load.get('type')!r}: remove it")
    if "calibrate_floor" in load and "calibrate_rms_acc_m_s2" not in load:
        raise InputError(f"{where} [load].calibrate_floor: names the floor of "
                         "`calibrate_rms_acc_m_s2`, which is not given")


def _refuse_repeated_targets(targets, where: str) -> None:
    """InputError for one output named twice (``5:acceleration`` and ``acceleration:5``);
    a malformed target is left to the model check, which names what is expected."""
    from shakerdesign.model.plant import parse_output

    seen: dict = {}
    for t in targets:
        try:
            out = parse_output(t)
        except InputError:
            continue
        if out in seen:
            raise InputError(f"{where} [design].targets: {seen[out]!r} and {t!r} are one "
                             "output; each output may be targeted once")
        seen[out] = t


def _require(raw: dict, keys, name, where) -> None:
    # present in the file, whatever its value (floor = 0 is a wrong floor, not a missing one)
    for k in keys:
        if k not in raw[name]:
            raise InputError(f"{where} [{name}]: missing `{k}`")


def _fold_limits(specs: dict, where: str, notes: list) -> RigSpec | None:
    """[limits] and [refine].max_* into [rig] (deprecated spellings, each with a note)."""
    rig = specs.get("rig")
    moved: dict[str, Any] = {}
    limits = specs.get("limits")
    if limits is not None:
        for k, v in table_to_dict(limits).items():
            moved[k] = v
        notes.append(f"{where} [limits] is deprecated: its keys are read as [rig] limits")
    refine = specs.get("refine")
    if refine is not None:
        for old, new in (("max_force_N", "max_force_N"), ("max_stroke_m", "max_stroke_m"),
                         ("max_accel_m_s2", "max_accel_m_s2"), ("max_rate_N_s", "max_rate")):
            v = getattr(refine, old)
            if v is not None:
                moved[new] = v
                notes.append(f"{where} [refine].{old} is deprecated: read as [rig].{new}")
        specs["refine"] = replace(refine, max_force_N=None, max_stroke_m=None,
                                  max_accel_m_s2=None, max_rate_N_s=None)
    if rig is not None and rig.scale_to_fit is not None:
        notes.append(f"{where} [rig].scale_to_fit is deprecated: use on_exceed = \"scale\"")
        rig = replace(rig, scale_to_fit=None,
                      on_exceed="scale" if rig.scale_to_fit else rig.on_exceed)
    if not moved:
        return rig
    rig = rig or RigSpec()
    for k, v in moved.items():
        mine = getattr(rig, k)
        if mine is not None and mine != v:
            raise InputError(f"{where}: [rig].{k} = {mine:g} and the deprecated {k} = {v:g} "
                             "disagree; keep one")
    return replace(rig, **moved)


def schema_reference() -> str:
    """Every table and key of a job file with its kind, unit, default and meaning."""
    lines = ["Job files are TOML. Tables and keys (units in brackets, defaults after '='):", ""]
    for name, cls in TABLES.items():
        lines.append(f"[{name}]  {(cls.__doc__ or ':').split(':', 1)[1].strip()}")
        for f in fields(cls):
            meta = f.metadata
            if meta["deprecated"]:
                continue
            unit = f" [{meta['unit']}]" if meta["unit"] else ""
            default = "" if f.default in (None, "", (), 0, 0.0) else f" = {_show(f.default)}"
            choices = f" ({' | '.join(meta['choices'])})" if meta["choices"] else ""
            lines.append(f"  {f.name}{unit}{default}: {meta['doc']}{choices}")
        lines.append("")
    lines.append("Paths are relative to the job file's folder; ${SHAKERDESIGN_DATA} expands to "
                 "the shared data path.")
    return "\n".join(lines)


def _show(value) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value).lower() if isinstance(value, bool) else f"{value:g}"
