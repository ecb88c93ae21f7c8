"""Job files: a TOML description of one design, and the embedded demo job.

A job names the model, the exciter, the load, the targets, the band-stop bands, the envelope,
limits, an optional actuator model and refinement, and the export formats. Paths are relative to
the job file's folder; ``$SHAKERDESIGN_DATA`` expands to the shared data path. Example jobs live in
``cli/``. Tables and keys (units in the key names)::

    [model]     mass, stiffness, damping (files), mass_unit, stiffness_unit, damping_unit,
                builtin = "tower5" | "benchmark76", rayleigh_zeta (when no damping file)
    [exciter]   type = "lms" | "atmd" | "hmd", floor, mass_kg, freq_hz, damping_ratio
    [load]      type = "ground" | "wind" | "force"; file, unit, dt_s | fs_hz, pga_g | pga_m_s2,
                generator = "kanai-tajimi" | "across-wind", duration_s, seed, fs_hz,
                calibrate_rms_acc_m_s2, calibrate_floor
    [design]    targets = ["5:acceleration"], weights, bandstop = "auto" | "none" | [[w1, w2]],
                band_limit_hz = [lo, hi], envelope_s = [t1, t2], preroll_s, postroll_s
    [limits]    max_force_N, max_stroke_m, max_velocity_m_s, max_accel_m_s2 (checked, reported)
    [actuator]  file = "actuator.json" (HMD: designed acceleration → voltage command)
    [rig]       file = "rig.toml" or the rig keys inline (checked before any command is written),
                scale_to_fit = true to scale the record until the command fits the rig's range
    [refine]    method = "qp", max_force_N, max_stroke_m, max_accel_m_s2, max_rate_N_s, weights
    [export]    formats = ["csv", "h5", "txt", "mat", "rpc3"] (csv and h5 are always written)
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .data_path import expand
from .errors import InputError
from .exciters import make_exciter
from .loads import Load, as_load
from .model import BuildingModel, _split_spec, rayleigh_damping, read_model
from .units import G0

JOB_TABLES = {"model", "exciter", "load", "design", "limits", "actuator", "rig", "refine",
              "export", "name"}


@dataclass
class Job:
    """A parsed job: everything :func:`shakerdesign.pipeline.run_design` needs, in SI."""

    name: str
    model: BuildingModel
    exciter: object
    load: Load
    targets: list[str]
    weights: list[float] | None = None
    bands: object = "auto"
    band_limit_hz: tuple | None = None
    envelope_s: tuple = (0.0, 0.0)
    preroll_s: float | None = None
    postroll_s: float | None = None
    limits: dict = field(default_factory=dict)
    actuator_file: Path | None = None
    rig: dict | None = None
    refine: dict | None = None
    formats: tuple = ("csv", "h5")
    source: dict = field(default_factory=dict)


def load_job(path) -> Job:
    """Read and validate a TOML job file."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: job file not found")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    return job_from_dict(raw, base=path.parent, where=str(path))


def _get(table: dict, key: str, where: str, kind=float, default=None, required=False):
    if key not in table:
        if required:
            raise InputError(f"{where}: missing {key!r}")
        return default
    value = table[key]
    try:
        return kind(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}.{key} = {value!r}: expected {kind.__name__}") from None


def _path(value, base: Path) -> Path:
    p = expand(value)
    return p if p.is_absolute() else (base / p)


def _model(t: dict, base: Path, where: str) -> BuildingModel:
    builtin = t.get("builtin")
    if builtin == "tower5":
        from .tower5 import tower5_model

        model = tower5_model()
    elif builtin == "benchmark76":
        from .benchmark76.model import load_benchmark76

        model = load_benchmark76(_path(t["file"], base) if "file" in t else None)
    elif builtin is not None:
        raise InputError(f"{where}.builtin = {builtin!r}: expected 'tower5' or 'benchmark76'")
    else:
        for key in ("mass", "stiffness"):
            if key not in t:
                raise InputError(f"{where}: missing {key!r} (a matrix file) or 'builtin'")

        def spec(key):
            path, name = _split_spec(str(t[key]))
            return str(_path(path, base)) + (f":{name}" if name else "")

        model = read_model(
            spec("mass"), spec("stiffness"), spec("damping") if "damping" in t else None,
            mass_unit=t.get("mass_unit", "kg"), stiffness_unit=t.get("stiffness_unit", "N/m"),
            damping_unit=t.get("damping_unit"), name=t.get("name", ""),
        )
    if model.C is None:
        zeta = _get(t, "rayleigh_zeta", where, float)
        if zeta is None:
            raise InputError(f"{where}: the model has no damping: give 'damping' or "
                             "'rayleigh_zeta'")
        model = model.with_damping(rayleigh_damping(model, zeta))
    return model


def _load(t: dict, base: Path, where: str, model: BuildingModel) -> Load:
    kind = t.get("type")
    if kind not in ("ground", "wind", "force"):
        raise InputError(f"{where}.type = {kind!r}: expected 'ground', 'wind' or 'force'")
    if kind == "ground":
        from .loads import groundmotion as gmod

        if "file" in t:
            file = _path(t["file"], base)
            unit = t.get("unit")
            if unit is None:
                raise InputError(f"{where}: missing 'unit' for {file} (cm/s^2, m/s^2 or g)")
            if file.suffix.lower() == ".at2":
                gm = gmod.read_at2(file, unit=unit)
            else:
                dt = _get(t, "dt_s", where, float)
                if dt is None and "fs_hz" in t:
                    dt = 1.0 / _get(t, "fs_hz", where, float)
                if dt is None:
                    raise InputError(f"{where}: missing 'dt_s' (or 'fs_hz') for {file}")
                gm = gmod.read_record(file, dt=dt, unit=unit)
        elif t.get("generator") == "kanai-tajimi":
            gm = gmod.kanai_tajimi(_get(t, "duration_s", where, float, 40.0),
                                   _get(t, "fs_hz", where, float, 100.0),
                                   seed=_get(t, "seed", where, int, 0))
        else:
            raise InputError(f"{where}: give 'file' or generator = 'kanai-tajimi'")
        if t.get("baseline_correct"):
            gm = gmod.baseline_correct(gm)
        pga = _get(t, "pga_m_s2", where, float)
        if pga is None and "pga_g" in t:
            pga = _get(t, "pga_g", where, float) * G0
        if pga is not None:
            if not pga > 0:
                raise InputError(f"{where}: PGA must be > 0")
            gm = gmod.scale_to_pga(gm, pga)
        return as_load(gm)
    from .loads import wind as wmod

    if "file" in t:
        w = wmod.read_wind(_path(t["file"], base), fs=_get(t, "fs_hz", where, float),
                           unit=t.get("unit", "N"))
    elif t.get("generator") == "across-wind":
        w = wmod.synthetic_across_wind(_get(t, "duration_s", where, float, 900.0),
                                       _get(t, "fs_hz", where, float, 10.0),
                                       seed=_get(t, "seed", where, int, 0))
    else:
        raise InputError(f"{where}: give 'file' or generator = 'across-wind'")
    wmod.check_wind_fits(w, model)
    rms = _get(t, "calibrate_rms_acc_m_s2", where, float)
    if rms is not None:
        w = wmod.calibrate_wind(w, model, _get(t, "calibrate_floor", where, int,
                                               model.dofs[-2]), rms)
    return as_load(w)


def _bands(value, where):
    if value is None:
        return "auto"
    if isinstance(value, str):
        return value
    try:
        bands = [[float(a), float(b)] for a, b in value]
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected 'auto', 'none' or [[w1, w2], ...] in rad/s") from None
    for a, b in bands:
        if not 0 <= a < b:
            raise InputError(f"{where}: band [{a}, {b}] rad/s: expected 0 <= w1 < w2")
    return bands


def job_from_dict(raw: dict, base: Path = Path("."), where: str = "job") -> Job:
    """A :class:`Job` from a parsed TOML dict; errors name ``where`` and the entry."""
    unknown = set(raw) - JOB_TABLES
    if unknown:
        raise InputError(f"{where}: unknown table(s) {', '.join(sorted(unknown))}; expected "
                         f"{', '.join(sorted(JOB_TABLES))}")
    for table in ("model", "exciter", "load", "design"):
        if not isinstance(raw.get(table), dict):
            raise InputError(f"{where}: missing [{table}] table")
    model = _model(raw["model"], base, f"{where} [model]")
    exciter = make_exciter(raw["exciter"], f"{where} [exciter]")
    load = _load(raw["load"], base, f"{where} [load]", model)
    d = raw["design"]
    dw = f"{where} [design]"
    targets = d.get("targets")
    if not targets or not isinstance(targets, list):
        raise InputError(f"{dw}: 'targets' must be a list like [\"5:acceleration\"]")
    envelope_s = d.get("envelope_s", [0.0, 0.0])
    if not (isinstance(envelope_s, list) and len(envelope_s) == 2):
        raise InputError(f"{dw}.envelope_s: expected [t1, t2] in s")
    band_limit = d.get("band_limit_hz")
    if band_limit is not None and not (isinstance(band_limit, list) and len(band_limit) == 2):
        raise InputError(f"{dw}.band_limit_hz: expected [low, high] in Hz")
    actuator = raw.get("actuator", {})
    rig = raw.get("rig")
    if isinstance(rig, dict) and "file" in rig:
        rig = {"file": str(_path(rig["file"], base))}
    return Job(
        name=str(raw.get("name", where)), model=model, exciter=exciter, load=load,
        targets=[str(x) for x in targets], weights=d.get("weights"),
        bands=_bands(d.get("bandstop"), f"{dw}.bandstop"),
        band_limit_hz=tuple(band_limit) if band_limit else None,
        envelope_s=tuple(float(x) for x in envelope_s),
        preroll_s=_get(d, "preroll_s", dw, float), postroll_s=_get(d, "postroll_s", dw, float),
        limits={k: float(v) for k, v in raw.get("limits", {}).items()},
        actuator_file=_path(actuator["file"], base) if "file" in actuator else None,
        rig=rig, refine=raw.get("refine"), formats=_formats(raw.get("export", {}), where),
        source={"job": where},
    )


EXPORT_FORMATS = ("csv", "txt", "h5", "mat", "rpc3")


def _formats(table: dict, where: str) -> tuple:
    """``[export] formats = [...]``: the command files written besides summary.json."""
    formats = table.get("formats", ["csv", "h5"])
    if not isinstance(formats, list) or not formats:
        raise InputError(f"{where} [export].formats: expected a list like [\"csv\", \"h5\"]")
    for fmt in formats:
        if fmt not in EXPORT_FORMATS:
            raise InputError(f"{where} [export].formats: {fmt!r} is not one of "
                             f"{', '.join(EXPORT_FORMATS)}")
    if not {"csv", "h5"} <= set(formats):
        formats = ["csv", "h5", *[f for f in formats if f not in ("csv", "h5")]]
    return tuple(formats)


DEMO_JOB = {
    "name": "demo: tower5 + HMD on the 5th floor, seeded Kanai-Tajimi earthquake",
    "model": {"builtin": "tower5"},
    "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
    "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 40.0, "fs_hz": 100.0,
             "seed": 2026, "pga_g": 0.05},
    # Band-limited to what the tower's instruments and model cover (0.15-8 Hz, §3.2.4); no
    # notches: the zeros of T_yu here are damped (ζ ≈ 2 %), and notching them would remove
    # target content (e_t 0.012 instead of 0.001) for a 1.5x lower command peak.
    "design": {"targets": ["5:acceleration"], "bandstop": "none", "band_limit_hz": [0.15, 8.0],
               "envelope_s": [2.0, 5.0]},
    "limits": {"max_stroke_m": 5.0, "max_accel_m_s2": 30.0},
}


def demo_job() -> Job:
    return job_from_dict(DEMO_JOB, where="demo")


def check_limits(run, limits: dict) -> list[dict]:
    """The job's exciter limits against the run's peaks: one row per limit, with its margin."""
    act = run.actuator_summary()
    keys = {"max_force_N": "force_peak_N", "max_stroke_m": "stroke_peak_m",
            "max_velocity_m_s": "stroke_velocity_peak_m_s",
            "max_accel_m_s2": "device_acceleration_peak_m_s2"}
    rows = []
    for key, value in limits.items():
        if key not in keys:
            raise InputError(f"[limits].{key}: unknown; expected one of {', '.join(keys)}")
        peak = act.get(keys[key], float("nan"))
        rows.append({"limit": key, "allowed": value, "peak": peak,
                     "ok": bool(np.isfinite(peak) and peak <= value),
                     "ratio": peak / value if value else float("inf")})
    return rows


def dump_toml(d: dict) -> str:
    """A small TOML writer for job dicts (tables of strings, numbers, booleans and lists)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} to TOML")

    lines = [f"{k} = {value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"\n[{k}]")
            lines.extend(f"{kk} = {value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


def run_job(job: Job, progress=None):
    """Design, verify, refine (if asked), compensate the actuator (HMD) and check limits."""
    from .model import modal_analysis
    from .pipeline import run_design

    run = run_design(job.model, job.exciter, job.load, job.targets, weights=job.weights,
                     bands=job.bands, band_limit_hz=job.band_limit_hz, envelope_s=job.envelope_s,
                     preroll_s=job.preroll_s, postroll_s=job.postroll_s, progress=progress)
    run.extra["f1_hz"] = float(modal_analysis(job.model).natural_freq_hz[0])
    if job.refine:
        from .refine_run import refine_run

        run = refine_run(run, job.refine, progress=progress)
    if job.limits:
        run.extra["limits_check"] = check_limits(run, job.limits)
    if job.actuator_file is not None:
        from .actuator import load_actuator

        act = load_actuator(job.actuator_file)
        n_settle = int(np.ceil(act.settle_s * run.design.fs))
        accel = np.concatenate([np.zeros(n_settle), run.design.command, np.zeros(n_settle)])
        volts = act.command_voltage(accel, run.design.fs)
        back = act.predict_acceleration(volts, run.design.fs)
        band = act.band_limited(accel, run.design.fs)
        rel = float(np.sqrt(np.mean((back - band) ** 2) / np.mean(band**2)))
        run.extra["voltage"] = {
            "actuator_file": str(job.actuator_file), "t0_s": -run.design.preroll_s
            - n_settle / run.design.fs, "peak_V": float(np.max(np.abs(volts))),
            "rms_V": float(np.sqrt(np.mean(volts**2))),
            "roundtrip_rel_rms": rel, "actuator_band_hz": list(act.band_hz),
        }
        run.extra["_volts"] = volts
    return _fit_to_rig_range(job, run, progress)


def _fit_to_rig_range(job: Job, run, progress):
    """Say whether the command fits the rig's range; with ``[rig] scale_to_fit = true`` scale
    the load (and so the whole test) down until it does — the user's call, never silent."""
    rig = dict(job.rig or {})
    if "file" in rig:
        from .export.rig import load_rig

        rig_range = load_rig(rig["file"]).range
    else:
        rig_range = rig.get("range")
    if rig_range is None:
        return run
    lo, hi = (float(v) for v in rig_range)
    cmd = run.extra["_volts"] if "_volts" in run.extra else run.design.command
    peak_hi, peak_lo = float(np.max(cmd)), float(np.min(cmd))
    factor = min(1.0, hi / peak_hi if peak_hi > 0 else np.inf,
                 lo / peak_lo if peak_lo < 0 else np.inf)
    run.extra["rig_range_fit"] = {"range": [lo, hi], "command_max": peak_hi,
                                  "command_min": peak_lo, "scale_to_fit": factor}
    if factor < 1.0 and rig.get("scale_to_fit"):
        scaled = Job(**{**job.__dict__, "rig": {k: v for k, v in rig.items()
                                               if k != "scale_to_fit"}})
        scaled.load = Load(job.load.kind, job.load.data * factor * 0.999, job.load.fs,
                           job.load.floors, job.load.name,
                           {**job.load.metadata, "scaled_to_fit_rig_range": factor * 0.999})
        run = run_job(scaled, progress)
        run.extra["rig_range_fit"]["applied_scale"] = factor * 0.999
    elif factor < 1.0:
        raise InputError(
            f"the command peaks at {peak_hi:.4g} / {peak_lo:.4g} but the rig's range is "
            f"[{lo:g}, {hi:g}]: it exceeds it by {max(peak_hi - hi, lo - peak_lo):.4g}; scale the "
            f"load down by {factor:.4f} (e.g. a smaller pga) or set [rig] scale_to_fit = true")
    return run
