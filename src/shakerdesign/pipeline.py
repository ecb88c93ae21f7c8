"""The whole job: model + exciter + load + targets → command, verification, files.

:func:`run_design` is what ``shakerdesign design``, ``demo`` and ``benchmark76`` call, and what a
notebook calls in the same words. The result, :class:`DesignRun`, knows how to summarise and save
itself (``summary.json``, ``command.csv``, ``command.h5``, figures).
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.fft as sfft

from . import __version__
from ._json import jsonable
from .design.filters import BandLimit
from .design.inverse import (
    BandProposal,
    CommandDesign,
    design_command,
    design_gain,
    pad_target,
    propose_bands,
)
from .errors import InputError
from .exciters import _Exciter
from .loads import Load, as_load
from .model import BuildingModel, _split_spec, modal_analysis
from .plant import DiscretePlant, building_plant, parse_output
from .verify import FloorErrors, peak_rms

DEFAULT_QUANTITIES = ("acceleration", "displacement")


class Progress:
    """One line per step on stderr, with its wall time (``quiet=True`` for none)."""

    def __init__(self, quiet: bool = False, stream=None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.timings: dict[str, float] = {}

    def step(self, name: str):
        progress = self

        class _Step:
            def __enter__(self):
                self.t0 = time.perf_counter()
                if not progress.quiet:
                    print(f"  {name} ...", end="", file=progress.stream, flush=True)

            def __exit__(self, *exc):
                dt = time.perf_counter() - self.t0
                progress.timings[name] = dt
                if not progress.quiet:
                    print(f" {dt:.2f} s", file=progress.stream, flush=True)

        return _Step()


@dataclass
class DesignRun:
    """A designed command with its verification."""

    model: BuildingModel
    exciter: _Exciter
    load: Load
    design: CommandDesign
    exciter_plant: DiscretePlant
    floor_outputs: list[str]
    response_load: np.ndarray  # (q, N) floor outputs under the full load, t = 0 … T
    response_command: np.ndarray  # (q, N) the same under the command
    response_band: np.ndarray | None  # (q, N) band-limited load response, or None
    device: dict  # name → (N_cmd,) exciter outputs over the whole command
    errors: FloorErrors
    errors_band: FloorErrors | None
    timings: dict = field(default_factory=dict)
    refinement: dict | None = None
    extra: dict = field(default_factory=dict)

    @property
    def time_record(self) -> np.ndarray:
        return np.arange(self.design.n_record) / self.design.fs

    def actuator_summary(self) -> dict:
        out = {}
        for key, name, unit in (("force", "force", "N"), ("stroke", "stroke", "m"),
                                ("stroke_velocity", "stroke_velocity", "m_s"),
                                ("device_acceleration", "device_acceleration", "m_s2")):
            if name in self.device:
                peak, rms = peak_rms(self.device[name])
                out[f"{key}_peak_{unit}"] = peak
                out[f"{key}_rms_{unit}"] = rms
        if "effective_force" in self.device:
            peak, rms = peak_rms(self.device["effective_force"])
            out["effective_force_peak_N"], out["effective_force_rms_N"] = peak, rms
        out["stroke_end_m"] = float(self.device["stroke"][-1])
        out["stroke_velocity_end_m_s"] = float(self.device["stroke_velocity"][-1])
        cmd = self.design.command
        out["command_peak"] = float(np.max(np.abs(cmd)))
        out["command_rms"] = float(np.sqrt(np.mean(cmd**2)))
        out["command_unit"] = self.design.command_unit
        out["command_rate_peak_per_s"] = float(np.max(np.abs(np.diff(cmd))) * self.design.fs)
        return out

    def summary(self) -> dict:
        d = self.design
        modes = modal_analysis(self.model)
        out = {
            "software": {"name": "shakerdesign", "version": __version__},
            "model": {**self.model.to_dict(),
                      "natural_freq_hz": modes.natural_freq_hz[:10].tolist()},
            "exciter": self.exciter.to_dict(),
            "load": self.load.to_dict(),
            "target": [{"floor": f, "quantity": q, "weight": w}
                       for (f, q), w in zip((parse_output(t) for t in d.targets), d.weights,
                                            strict=True)],
            "fs_hz": d.fs,
            "bandstop_rad_s": d.bands_rad_s,
            "band_limit": d.band_limit.to_dict() if d.band_limit else None,
            "envelope_s": list(d.envelope_s),
            "preroll_s": d.preroll_s,
            "postroll_s": d.postroll_s,
            "command_duration_s": d.command.size / d.fs,
            "truncated_energy_fraction": d.truncated_energy_fraction,
            "noncausal_s": d.noncausal_s,
            "singular_bins": d.singular_bins,
            "errors_reference": "response to the full, unfiltered load over t = 0 ... T",
            "errors": self.errors.to_list(),
            "actuator": self.actuator_summary(),
            "refined": bool(self.refinement),
            "timing_s": self.timings,
        }
        if d.proposal is not None:
            out["band_proposal"] = d.proposal.to_dict()
        if self.errors_band is not None:
            out["errors_band"] = self.errors_band.to_list()
        if self.refinement:
            out["refinement"] = self.refinement
        out.update({k: v for k, v in self.extra.items() if not k.startswith("_")})
        return out

    def command_signal(self, summary: dict | None = None):
        from .export.signal import CommandSignal

        d = self.design
        summary = self.summary() if summary is None else summary
        act = summary["actuator"]
        meta = {
            "software": summary["software"], "model": summary["model"],
            "exciter": summary["exciter"], "load": summary["load"],
            "target": summary["target"], "bandstop_rad_s": d.bands_rad_s,
            "band_limit": summary["band_limit"], "envelope_s": list(d.envelope_s),
            "preroll_s": d.preroll_s, "refined": summary["refined"],
            "predicted": {"force_peak_N": act.get("force_peak_N"),
                          "stroke_peak_m": act.get("stroke_peak_m"),
                          "velocity_peak_m_s": act.get("stroke_velocity_peak_m_s")},
            "errors_target": [r for r in summary["errors"]
                              if f"{r['quantity']}:{r['floor']}" in d.targets],
        }
        meta["input_files_sha256"] = self.input_hashes()
        return CommandSignal(d.command[None, :], d.fs, ["command"], [d.command_unit],
                             t0=-d.preroll_s, metadata=meta)

    def input_hashes(self) -> dict:
        """SHA-256 of every file the model and the load were read from (provenance)."""
        paths = [self.model.source.get(k) for k in ("mass", "stiffness", "damping", "file")]
        paths.append(self.load.metadata.get("source", {}).get("file"))
        paths.append(self.load.metadata.get("file"))
        out = {}
        for spec in paths:
            if not spec:
                continue
            path = _split_spec(spec)[0]
            if path.is_file():
                out[str(path.resolve())] = file_sha256(path)
        return out

    def voltage_signal(self, base=None):
        """The HMD's voltage command (after actuator compensation), or None; ``base`` is the
        acceleration command's signal, whose provenance it carries."""
        from .export.signal import CommandSignal

        if "_volts" not in self.extra:
            return None
        base = self.command_signal() if base is None else base
        meta = dict(base.metadata, actuator=self.extra["voltage"])
        return CommandSignal(self.extra["_volts"][None, :], self.design.fs, ["command"], ["V"],
                             t0=self.extra["voltage"]["t0_s"], metadata=meta)

    def save(self, out_dir, *, force: bool = False, figures: bool = True, rig=None,
             formats=("csv", "h5")) -> list[Path]:
        """Write summary.json, command.csv, command.h5 (and figures) into ``out_dir``.

        With a rig profile, the command in the rig's unit (the voltage for an HMD with an
        actuator model, else the designed command) is checked first: a violation writes
        nothing and raises :class:`~shakerdesign.export.rig.LimitError`.
        """
        from .export.formats import SUFFIXES, write_command
        from .export.rig import LimitError, check_command

        out = Path(out_dir)
        summary = self.summary()
        signal = self.command_signal(summary)
        volts = self.voltage_signal(signal)
        checked = volts if volts is not None else signal
        if rig is not None:
            if rig.unit and checked.units[0] != rig.unit:
                raise InputError(f"rig {rig.name}: its unit {rig.unit!r} is not the command's "
                                 f"{checked.units[0]!r}")
            violations = check_command(checked, rig)
            if violations:
                raise LimitError(violations, out)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for fmt in formats:
            suffix = SUFFIXES[fmt][0]  # RPC-III: a drive file, .drv
            written.append(write_command(signal, out / f"command{suffix}", force=force))
            if volts is not None:
                written.append(write_command(volts, out / f"command_voltage{suffix}",
                                             force=force))
        summary_path = out / "summary.json"
        if summary_path.exists() and not force:
            raise InputError(f"{summary_path}: already exists; pass --force to overwrite")
        tmp = summary_path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(jsonable(summary, finite_only=True), indent=2))
        tmp.replace(summary_path)
        written.append(summary_path)
        if figures:
            from .figures import design_figures

            written.extend(design_figures(self, out))
        return written


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _resolve_bands(bands, exciter_plant_c, targets, weights, fs, model):
    """(notches, band limit edges, proposal) from ``"auto"``, ``"none"`` or explicit bands."""
    omega1 = float(modal_analysis(model).omega[0])
    if isinstance(bands, str):
        key = bands.strip().lower()
        if key == "auto":
            prop = propose_bands(exciter_plant_c, targets, 0.8 * np.pi * fs, omega_first=omega1,
                                 weights=weights)
            return prop.notches_rad_s, prop.band_limit, prop
        if key in ("none", ""):
            return [], None, None
        raise InputError(f"band-stop {bands!r}: expected 'auto', 'none' or W1-W2[,W1-W2] rad/s")
    return [list(map(float, b)) for b in (bands or [])], None, None


def run_design(model: BuildingModel, exciter: _Exciter, load, targets, *, weights=None,
               bands="auto", band_limit_hz=None, envelope_s=(0.0, 0.0),
               envelope_shape: str = "cosine", preroll_s=None, postroll_s=None,
               quantities=DEFAULT_QUANTITIES, progress: Progress | None = None) -> DesignRun:
    """Design the command for ``exciter`` to reproduce ``targets`` under ``load``, and verify it.

    Parameters
    ----------
    targets : list of str
        Target outputs, ``"acceleration:75"`` or ``"75:acceleration"``; with several, a weighted
        least-squares design (``weights``).
    bands : "auto" | "none" | list of [w1, w2]
        Band-stop notches in rad/s (Eq. 3.6), or proposed from the zeros of T_yu.
    band_limit_hz : (lo, hi), optional
        Band-limit the target to [lo, hi] Hz (half-cosine edges); replaces an automatic
        high-pass edge. Either end may be None.
    """
    progress = progress or Progress(quiet=True)
    load = as_load(load)
    fs = load.fs
    dt = 1.0 / fs
    names = []
    for t in targets:
        floor, quantity = parse_output(t)
        model.index(floor)
        names.append(f"{quantity}:{floor}")
    if len(set(names)) != len(names):
        raise InputError(f"targets {names}: each output may be targeted once")

    with progress.step("building the models"):
        exciter_c = exciter.couple(model)
        exciter_d = exciter_c.discretize(dt)
        target_c = building_plant(model, load.kind, load.floors)
        floor_outputs = [f"{q}:{f}" for q in quantities for f in model.dofs]
        target_c = target_c.select(floor_outputs)
        target_d = target_c.discretize(dt)

    with progress.step("proposing band-stop bands" if bands == "auto" else "band-stop bands"):
        notches, limit, proposal = _resolve_bands(bands, exciter_c, names, weights, fs, model)
        if band_limit_hz is not None:
            limit = BandLimit.from_hz(*band_limit_hz)

    t2 = float(envelope_s[1])
    n_post = int(round((t2 if postroll_s is None else float(postroll_s)) * fs))
    with progress.step(f"target response ({load.n_samples} samples)"):
        padded = np.concatenate([load.data, np.zeros((load.data.shape[0], n_post))], axis=1)
        y_all = target_d.simulate(padded)
    n_rec = load.n_samples
    rows = [floor_outputs.index(nm) for nm in names]

    with progress.step("inverse-transfer-function design"):
        design = design_command(
            exciter_d, y_all[rows, :n_rec], y_all[rows, n_rec:], targets=names, fs=fs,
            weights=weights, bands=notches, band_limit=limit, envelope_s=envelope_s,
            envelope_shape=envelope_shape, preroll_s=preroll_s, postroll_s=postroll_s,
            command_unit=exciter.command_unit, proposal=proposal,
        )
    return verify_command(model, exciter, load, design, exciter_d, floor_outputs, y_all,
                          progress)


def band_limit_response(y_all: np.ndarray, design: CommandDesign) -> np.ndarray:
    """G·y on the design's padded grid, cut to the record: the band-limited target."""
    nfft = design.info["nfft"]
    n_pre, n_rec = design.info["n_grid_preroll"], design.n_record
    n_post = int(round(design.postroll_s * design.fs))
    pad = pad_target(y_all[:, :n_rec], y_all[:, n_rec:], n_pre, n_post, nfft, design.fs,
                     design.envelope_shape)
    G = design_gain(2 * np.pi * sfft.rfftfreq(nfft, 1.0 / design.fs), design.bands_rad_s,
                    design.band_limit)
    return sfft.irfft(G * sfft.rfft(pad, axis=-1), n=nfft, axis=-1)[:, n_pre : n_pre + n_rec]


def verify_command(model, exciter, load, design: CommandDesign, exciter_d: DiscretePlant,
                   floor_outputs, y_all, progress: Progress, refinement=None) -> DesignRun:
    """Simulate the coupled model under ``design.command`` and compare with the load response."""
    n_rec, n_pre = design.n_record, design.n_preroll
    with progress.step(f"verification ({design.command.size} samples)"):
        y_cmd = exciter_d.simulate(design.command[None, :])
        rows = exciter_d.rows(floor_outputs)
        resp_cmd = y_cmd[rows, n_pre : n_pre + n_rec]
        resp_load = y_all[:, :n_rec]
        errors = FloorErrors.compare(floor_outputs, resp_cmd, resp_load)
        banded = bool(design.bands_rad_s) or design.band_limit is not None
        resp_band = band_limit_response(y_all, design) if banded else None
        errors_band = FloorErrors.compare(floor_outputs, resp_cmd, resp_band) if banded else None
        device = {name: y_cmd[exciter_d.outputs.index(name)]
                  for name in ("stroke", "stroke_velocity", "device_acceleration", "force",
                               "effective_force") if name in exciter_d.outputs}
    return DesignRun(model, exciter, load, design, exciter_d, floor_outputs, resp_load, resp_cmd,
                     resp_band, device, errors, errors_band, dict(progress.timings), refinement,
                     {"_y_all": y_all})


def verify_file(job, signal, where: str = "command") -> dict:
    """Re-simulate ``job``'s model under a command file's samples; errors against the target.

    The file's ``t0`` places the record's t = 0 (a pre-roll has t0 < 0). A voltage command (unit
    V) is turned back into the HMD acceleration through the job's actuator model.
    """
    load = as_load(job.load)
    fs = load.fs
    if abs(signal.fs - fs) > 1e-9 * fs:
        raise InputError(f"{where}: sampled at {signal.fs:g} Hz but the job's load at {fs:g} Hz")
    cmd = signal.data[0]
    unit = signal.units[0]
    t0 = signal.t0
    if unit == "V" and job.exciter.command_unit != "V":
        if job.actuator_file is None:
            raise InputError(f"{where}: a voltage command needs the job's [actuator] file")
        from .actuator import load_actuator

        cmd = load_actuator(job.actuator_file).predict_acceleration(cmd, fs)
    elif unit != job.exciter.command_unit:
        raise InputError(f"{where}: command unit {unit!r}; the job's {job.exciter.type} takes "
                         f"{job.exciter.command_unit!r}")
    n_pre = int(round(-t0 * fs))
    n_rec = load.n_samples
    if n_pre < 0 or n_pre + n_rec > cmd.size:
        raise InputError(f"{where}: the command (t0 = {t0:g} s, {cmd.size / fs:g} s) does not "
                         f"cover the job's record (0 ... {n_rec / fs:g} s)")
    dt = 1.0 / fs
    exciter_d = job.exciter.couple(job.model).discretize(dt)
    floor_outputs = [f"{q}:{f}" for q in DEFAULT_QUANTITIES for f in job.model.dofs]
    target_d = building_plant(job.model, load.kind, load.floors).select(floor_outputs)
    y_load = target_d.discretize(dt).simulate(load.data)
    y_cmd = exciter_d.simulate(cmd[None, :])[exciter_d.rows(floor_outputs), n_pre : n_pre + n_rec]
    errors = FloorErrors.compare(floor_outputs, y_cmd, y_load)
    targets = set()
    for t in job.targets:
        floor, quantity = parse_output(t)
        targets.add((floor, quantity))
    rows = [dict(r, target=(r["floor"], r["quantity"]) in targets) for r in errors.rows]
    out = {"file": where, "errors": rows}
    recorded = signal.metadata.get("errors_target")
    if recorded:
        diffs = []
        for rec in recorded:
            now = errors.get(rec["floor"], rec["quantity"])
            for key in ("e_t", "e_f", "rel_rms"):
                if rec.get(key):
                    diffs.append(abs(now[key] - rec[key]) / abs(rec[key]))
        out["recorded_target_errors"] = recorded
        out["max_rel_diff_to_recorded"] = max(diffs) if diffs else 0.0
    return out


__all__ = ["verify_file", "DesignRun", "Progress", "run_design", "verify_command",
           "band_limit_response", "BandProposal"]
