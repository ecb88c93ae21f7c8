"""Hybrid-test jobs of the thesis's devices: ``[hybrid] device = "DEVICE.toml"`` (a device file
of :mod:`shakerdesign.device.files`) instead of a ``[hybrid.device]`` table.

Tables:

* ``[model]``: ``builtin = "tower5"``, or a shear frame of identical storeys ``storeys``,
  ``mass_kg``, ``k_N_m``, ``c_Ns_m``;
* ``[load]``: ``records`` (names of the thesis records: El Centro, Hachinohe, Mexico City,
  Northridge, Kobe) at ``pga_gal`` or times ``scale``; or ``sine_hz``, ``sine_amplitude_m_s2``,
  ``sine_duration_s``; ``max_s`` cuts the records;
* ``[hybrid]``: ``device``, ``controller`` (MR damper: ``passive:I``, ``co``, ``co:thesis``,
  ``mhf:G``), ``compensation`` (none, itrf, feedforward), ``fs_hz``, ``delay_samples``,
  ``floor`` (the device's floor; the top floor for a floor device, 1 for the damper);
* ``[rig]`` (MR damper, optional): ``file`` = the UTM's rig profile (e.g.
  cli/rig-utm-mr.toml); each case's drift, drift rate and force are checked against it.

:func:`run_device_job` rehearses every case beside the conventional test and the uncontrolled
structure and writes ``summary.json`` and ``cases.csv``. A case beyond the UTM's rig is
flagged with its numbers; a job whose every case is beyond it is refused
(:class:`~shakerdesign.core.limits.RigLimitError`).
"""

from __future__ import annotations

import difflib
import json
import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError

TABLES: dict[str, Any] = {
    "name": None, "model": ("builtin", "storeys", "mass_kg", "k_N_m", "c_Ns_m"),
          "load": ("records", "pga_gal", "scale", "sine_hz", "sine_amplitude_m_s2",
                   "sine_duration_s", "max_s"),
          "hybrid": ("device", "controller", "compensation", "fs_hz", "delay_samples",
                     "floor"),
          "rig": ("file",)}


def is_device_job(raw: dict) -> bool:
    """A hybrid job whose ``[hybrid].device`` names a device file."""
    h = raw.get("hybrid") if isinstance(raw, dict) else None
    return isinstance(h, dict) and isinstance(h.get("device"), str)


@dataclass(frozen=True)
class Structure:
    """M, C, K of the job's structure (kg, N s/m, N/m)."""

    M: Any
    C: Any
    K: Any


@dataclass(frozen=True)
class DeviceJob:
    """A validated device job (see the module doc)."""

    name: str
    model: Structure
    excitations: dict
    device: object
    controllers: tuple
    compensation: str
    fs: float
    delay_samples: int
    floor: int
    rig: Any = None
    where: str = "job"


def _check(raw: dict, where: str) -> None:
    for k, v in raw.items():
        if k not in TABLES:
            close = difflib.get_close_matches(k, list(TABLES), n=1)
            raise InputError(f"{where}: unknown table [{k}]"
                             + (f"; did you mean [{close[0]}]?" if close else ""))
        if TABLES[k] is None:
            continue
        if not isinstance(v, dict):
            raise InputError(f"{where} [{k}]: expected a table")
        for kk in v:
            if kk not in TABLES[k]:
                close = difflib.get_close_matches(kk, TABLES[k], n=1)
                raise InputError(f"{where} [{k}].{kk}: unknown key"
                                 + (f"; did you mean `{close[0]}`?" if close else ""))


def device_job_from_dict(raw: dict, base: Path = Path("."), where: str = "job") -> DeviceJob:
    """A validated :class:`DeviceJob` (errors one line, naming ``where`` and the entry)."""
    from shakerdesign.core.data_path import expand
    from shakerdesign.device.files import load_device_file
    from shakerdesign.device.semiactive import parse_semiactive
    from shakerdesign.hybrid.device_studies import RECORD_FILES, record
    from shakerdesign.hybrid.device_tests import COMPENSATIONS

    _check(raw, where)
    m = raw.get("model", {})
    if m.get("builtin") == "tower5":
        from shakerdesign.model.tower5 import tower5_model

        model = tower5_model()
        M, C, K = model.M, model.C, model.K
    elif "builtin" in m:
        raise InputError(f"{where} [model].builtin = {m['builtin']!r}: expected \"tower5\"")
    else:
        from shakerdesign.hybrid.device_studies import shear_frame

        try:
            M, C, K = shear_frame(float(m["mass_kg"]), float(m["c_Ns_m"]), float(m["k_N_m"]),
                                  int(m.get("storeys", 1)))
        except KeyError as exc:
            raise InputError(f"{where} [model]: missing {exc.args[0]} (or builtin)") from None
    h = raw.get("hybrid", {})
    path = expand(h["device"])
    device = load_device_file(path if path.is_absolute() else base / path)
    is_damper = hasattr(device, "alpha_N_m")
    ctrl = h.get("controller", "passive:0" if is_damper else "none")
    ctrls = tuple(ctrl) if isinstance(ctrl, list) else (ctrl,)
    if is_damper:
        for c in ctrls:
            try:
                parse_semiactive(c)
            except InputError as exc:
                raise InputError(f"{where} [hybrid].controller: {exc}") from None
    elif ctrls != ("none",):
        raise InputError(f"{where} [hybrid].controller = {ctrl!r}: a passive floor device "
                         "takes no controller")
    comp = h.get("compensation", "feedforward")
    if comp not in COMPENSATIONS:
        raise InputError(f"{where} [hybrid].compensation = {comp!r}: expected one of "
                         f"{', '.join(COMPENSATIONS)}")
    fs = float(h.get("fs_hz", 200.0))
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(f"{where} [hybrid].fs_hz = {fs:g}: expected a rate > 0 Hz")
    load = raw.get("load", {})
    ex = {}
    if "sine_hz" in load:
        fs_l = 100.0
        t = np.arange(int(float(load.get("sine_duration_s", 20.0)) * fs_l)) / fs_l
        ex[f"sine {load['sine_hz']:g} Hz"] = float(load.get("sine_amplitude_m_s2", 1.0)) * \
            np.sin(2 * math.pi * float(load["sine_hz"]) * t)
    for name in load.get("records", []):
        if name not in RECORD_FILES:
            raise InputError(f"{where} [load].records: {name!r} is not one of "
                             f"{', '.join(RECORD_FILES)}")
        pga = load.get("pga_gal")
        ex[name] = record(name, pga_m_s2=None if pga is None else 0.01 * float(pga),
                          scale=load.get("scale"), max_s=load.get("max_s"))
    if not ex:
        raise InputError(f"{where} [load]: give records or sine_hz")
    floor = int(h.get("floor", 1 if is_damper else M.shape[0]))
    if not 1 <= floor <= M.shape[0]:
        raise InputError(f"{where} [hybrid].floor = {floor}: expected 1..{M.shape[0]}")

    rig = None
    if "rig" in raw:
        if not is_damper:
            raise InputError(f"{where} [rig]: a rig profile is checked on the MR damper's UTM; "
                             "a floor device's table takes none here")
        if "file" not in raw["rig"]:
            raise InputError(f"{where} [rig]: expected file = \"RIG.toml\"")
        from shakerdesign.export.rig import load_rig

        rpath = expand(str(raw["rig"]["file"]))
        rig = load_rig(rpath if rpath.is_absolute() else base / rpath)
    mod = Structure(M, C, K)
    return DeviceJob(str(raw.get("name", where)), mod, ex, device, ctrls, comp, fs,
                     int(h.get("delay_samples", 0)), floor, rig, where)


def run_device_job(job: DeviceJob) -> dict:
    """Every case of the job: the conventional and hybrid tests and the uncontrolled structure."""
    from shakerdesign.hybrid.device_studies import frame_study, mr_study

    if hasattr(job.device, "alpha_N_m"):
        rows = mr_study(job.model, job.excitations, job.controllers, fs=job.fs,
                        compensation=job.compensation, extra_delay_samples=job.delay_samples,
                        rig=job.rig)
        if job.rig is not None:
            _refuse_beyond_rig(job, rows)
    else:
        M, C, K = job.model.M, job.model.C, job.model.K
        if job.floor != M.shape[0]:
            raise InputError("[hybrid].floor: a floor device stands on the top floor")
        rows = frame_study(job.name, (M, C, K), job.device, job.excitations, fs=job.fs,
                           compensation=job.compensation,
                           extra_delay_samples=job.delay_samples)
    return {"name": job.name, "compensation": job.compensation, "fs_hz": job.fs,
            "device": job.device.describe() if hasattr(job.device, "describe") else
            {"type": "bouc-wen"},
            "cases": [{"case": r.case, **r.values, "seconds": r.seconds} for r in rows],
            "flags": [f"{r.case}: {r.values['flag']}" for r in rows if r.values.get("flag")]}


def _refuse_beyond_rig(job: DeviceJob, rows) -> None:
    """Nothing of the job is playable on the UTM: refused with the worst case's numbers."""
    from shakerdesign.core.limits import RigLimitError, violations_line
    from shakerdesign.export.rig import LimitCheck

    if not rows or any(not r.values.get("flag") for r in rows):
        return
    worst = max(rows, key=lambda r: max(c["excess"] / c["allowed"]
                                        for c in r.values["utm"].values()))
    bad = [LimitCheck(**{k: v for k, v in c.items() if k != "passed"})
           for c in worst.values["utm"].values() if not c["passed"]]
    n = len(rows)
    which = "the case" if n == 1 else f"all {n} cases"
    raise RigLimitError(bad, f"{job.where}: {which} beyond the UTM rig {job.rig.name!r} "
                        f"({job.rig.source}); {worst.case}: {violations_line(bad)}; lower the "
                        "ground motion or use a rig with a longer stroke")


def save_summary(summary: dict, out, *, force: bool = False) -> list[Path]:
    """``summary.json`` and ``cases.csv`` into a new run folder ``out``."""
    from shakerdesign.core.jsonio import jsonable
    from shakerdesign.export.folders import check_out_dir, remove_stale, swap_in

    out = Path(out)
    check_out_dir(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(out)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        (tmp / "summary.json").write_text(json.dumps(jsonable(summary, finite_only=True),
                                                     indent=2), encoding="utf-8")
        keys = [k for k, v in summary["cases"][0].items() if not isinstance(v, dict)]
        lines = [",".join(keys)] + [",".join(str(c.get(k, "")) for k in keys)
                                    for c in summary["cases"]]
        (tmp / "cases.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
        swap_in(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [out / "summary.json", out / "cases.csv"]
