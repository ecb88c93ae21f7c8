"""The whole job as one call: :func:`design` (model, exciter, load, targets -> a rig-true command).

:func:`design` is what ``shakerdesign design``, ``demo`` and ``benchmark76`` run, and what a
notebook calls in the same words (``sd.design(**job)``): the inverse-transfer-function design
(thesis Eqs. 3.3/3.4, 3.21/3.22) with band-stop and envelope (Eqs. 3.5-3.7), its verification
(Eqs. 3.8, 3.9, 3.23), the QP refinement within the rig's limits, the HMD actuator compensation
(§3.2.5) and the rig check. Its :class:`DesignResult` knows how to summarise (``to_dict``), save
(``save``) and plot (``plot``) itself.

A command past any limit of the rig is never returned as a result: with ``on_exceed="refuse"``
(the default) :class:`RigLimitError` says which limit, by how much and when, the largest record
scale at which the unrefined design fits, and the two ways forward; ``"refine"`` refines within
the limits, ``"scale"`` scales the record down until the command fits (recorded as ``scale``).
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.fft as sfft

from . import __version__
from ._json import jsonable
from .drive.filters import BandLimit
from .drive.inverse import (
    CommandDesign,
    design_command,
    design_gain,
    pad_target,
    propose_bands,
)
from .errors import InputError
from .exciters import Exciter
from .loads import Load, as_load, check_record_length
from .model import BuildingModel, _split_spec, modal_analysis
from .plant import DiscretePlant, building_plant, parse_output
from .verify import FloorErrors, peak_rms

# Floor quantities verified and reported on every floor; a quantity a target names is added
# (velocity targets): verification is most of a design's time on a tall model.
DEFAULT_QUANTITIES = ("acceleration", "displacement")


def reported_quantities(targets, quantities=DEFAULT_QUANTITIES) -> tuple[str, ...]:
    """``quantities`` and every quantity ``targets`` name, in that order."""
    extra = [q for q in (parse_output(t)[1] for t in targets) if q not in quantities]
    return tuple(quantities) + tuple(dict.fromkeys(extra))
# Largest model the dense state-space engine takes: its memory grows as (2n)^2 per sample block
# and its frequency responses as n^3 per target; beyond this, reduce the model first.
MAX_DOFS = 400
# A command whose non-causal part had to be cut by more than this fraction of its energy is not
# the design any more (thesis §3.1.3: the pre-roll holds the non-causal part).
MAX_TRUNCATED_ENERGY = 0.01
# A record more than this many times beyond the rig is not refined: within the limits the
# command could reproduce only a thousandth of the target (rel_rms ~ 1), a useless test.
MIN_REFINE_SCALE = 1e-3
# A post-roll this short cannot bring the exciter to rest smoothly: no correction then.
REST_MIN_SAMPLES = 6
# Exciter limits a rig may set, with the design output each is measured on.
EXCITER_LIMITS = {"max_force_N": ("force", "force", "N"),
                  "max_stroke_m": ("stroke", "stroke", "m"),
                  "max_velocity_m_s": ("velocity", "stroke_velocity", "m/s"),
                  "max_accel_m_s2": ("acceleration", "device_acceleration", "m/s^2")}


class Progress:
    """One line per step on stderr, with its wall time (``quiet=True`` for none)."""

    def __init__(self, quiet: bool = False, stream=None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.timings: dict[str, float] = {}

    def note(self, text: str) -> None:
        if not self.quiet:
            print(f"  {text}", file=self.stream, flush=True)

    def step(self, name: str):
        progress = self

        class _Step:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                dt = time.perf_counter() - self.t0
                progress.timings[name] = progress.timings.get(name, 0.0) + dt
                if not progress.quiet and exc[0] is None:
                    # one whole line per step, so lines of parallel work never interleave
                    print(f"  {name}: {dt:.2f} s", file=progress.stream, flush=True)

        return _Step()


class RigLimitError(InputError):
    """The designed command breaks the rig's limits; nothing is written (CLI exit 2)."""

    def __init__(self, violations: list, fit_scale: float | None, message: str):
        self.violations = list(violations)
        self.fit_scale = fit_scale
        super().__init__(message)


@dataclass(frozen=True)
class VoltageCommand:
    """The HMD's voltage command after actuator compensation (thesis §3.2.5)."""

    volts: np.ndarray
    t0_s: float
    actuator_file: str
    actuator_band_hz: tuple[float, float]
    roundtrip_rel_rms: float

    @property
    def peak_V(self) -> float:
        return float(np.max(np.abs(self.volts)))

    @property
    def rms_V(self) -> float:
        return float(np.sqrt(np.mean(self.volts**2)))

    def to_dict(self) -> dict:
        return {"actuator_file": self.actuator_file, "t0_s": self.t0_s, "peak_V": self.peak_V,
                "rms_V": self.rms_V, "roundtrip_rel_rms": self.roundtrip_rel_rms,
                "actuator_band_hz": list(self.actuator_band_hz)}


@dataclass
class DesignResult:
    """A designed command with its verification, rig check, and (optional) refinement.

    Responses are over the record ``t = 0 ... T`` (``time_record``); ``device`` holds the
    exciter's outputs (stroke, stroke_velocity, device_acceleration, force) over the whole
    command, pre- and post-roll included (``design.time``).
    """

    model: BuildingModel
    exciter: Exciter
    load: Load
    design: CommandDesign
    exciter_plant: DiscretePlant
    floor_outputs: list[str]
    response_load: np.ndarray  # (q, N) floor outputs under the full load
    response_command: np.ndarray  # (q, N) the same under the command
    response_band: np.ndarray | None  # (q, N) band-limited load response, or None
    device: dict[str, np.ndarray]
    errors: FloorErrors
    errors_band: FloorErrors | None
    load_response_padded: np.ndarray  # (q, N + post-roll) load response, for re-verification
    timings: dict = field(default_factory=dict)
    refinement: dict | None = None
    name: str = ""
    f1_hz: float = float("nan")
    voltage: VoltageCommand | None = None
    rig: Any = None  # export.rig.RigProfile
    limit_checks: list = field(default_factory=list)
    scale: float = 1.0  # record scale played (1 unless on_exceed = "scale")
    policy: str = "none"  # what was done about the rig: none | refined | scaled
    notes: list[str] = field(default_factory=list)
    context: dict = field(default_factory=dict)  # case-specific facts (benchmark76: reduced)
    refinement_state: Any = None  # drive.refine.LimitRefinement: a frontier step's ``previous``
    unrefined: DesignResult | None = None  # the inverse-TF design a refinement started from

    @property
    def command(self) -> np.ndarray:
        return self.design.command

    @property
    def time_record(self) -> np.ndarray:
        return np.arange(self.design.n_record) / self.design.fs

    def scaled(self, factor: float, why: str = "record scaled") -> DesignResult:
        """The same design for the record times ``factor``: exact, the design being linear in
        the load (every signal scales, every relative error stays)."""
        f = float(factor)
        d = self.design
        design = replace(d, command=d.command * f, target=d.target * f,
                         target_band=d.target_band * f,
                         reference=None if d.reference is None else d.reference * f)
        return replace(
            self, load=scaled_load(self.load, f, why), design=design,
            response_load=self.response_load * f, response_command=self.response_command * f,
            response_band=None if self.response_band is None else self.response_band * f,
            device={k: v * f for k, v in self.device.items()},
            load_response_padded=self.load_response_padded * f, scale=self.scale * f,
            voltage=None, limit_checks=[], refinement=None, policy="none",
            refinement_state=None, unrefined=None,
            notes=list(self.notes), context=dict(self.context), timings=dict(self.timings))

    def target_errors(self) -> list[dict]:
        return [self.errors.get(*parse_output(t)) for t in self.design.targets]

    def actuator_summary(self) -> dict:
        """Peaks and RMS of force, stroke, stroke velocity, device acceleration; end state."""
        out: dict[str, Any] = {}
        for key, unit in (("force", "N"), ("stroke", "m"), ("stroke_velocity", "m_s"),
                          ("device_acceleration", "m_s2"), ("effective_force", "N")):
            if key in self.device:
                peak, rms = peak_rms(self.device[key])
                out[f"{key}_peak_{unit}"] = peak
                out[f"{key}_rms_{unit}"] = rms
                out[f"{key}_peak_time_s"] = float(
                    self.design.time[int(np.argmax(np.abs(self.device[key])))])
        out["stroke_end_m"] = float(self.device["stroke"][-1])
        out["stroke_velocity_end_m_s"] = float(self.device["stroke_velocity"][-1])
        cmd = self.design.command
        out["command_peak"] = float(np.max(np.abs(cmd)))
        out["command_rms"] = float(np.sqrt(np.mean(cmd**2)))
        out["command_unit"] = self.design.command_unit
        out["command_rate_peak_per_s"] = float(np.max(np.abs(np.diff(cmd))) * self.design.fs)
        return out

    def to_dict(self) -> dict:
        """Everything ``summary.json`` holds (JSON types once passed through ``jsonable``)."""
        d = self.design
        modes = modal_analysis(self.model)
        out = {
            "software": {"name": "shakerdesign", "version": __version__},
            "name": self.name,
            "model": {**self.model.to_dict(),
                      "natural_freq_hz": modes.natural_freq_hz[:10].tolist()},
            "exciter": self.exciter.to_dict(),
            "load": {**self.load.to_dict(), "scale_played": self.scale},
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
            "f1_hz": self.f1_hz,
            "errors_reference": "response to the full, unfiltered load over t = 0 ... T",
            "errors": self.errors.to_list(),
            "actuator": self.actuator_summary(),
            "refined": bool(self.refinement),
            "rig": None if self.rig is None else {**self.rig.to_dict(),
                                                  "source": self.rig.source},
            "limit_checks": [c.to_dict() for c in self.limit_checks],
            "rig_policy": self.policy,
            "scale": self.scale,
            "notes": list(self.notes),
            "timing_s": self.timings,
        }
        if d.proposal is not None:
            out["band_proposal"] = d.proposal.to_dict()
        if self.errors_band is not None:
            out["errors_band"] = self.errors_band.to_list()
        if self.refinement:
            out["refinement"] = self.refinement
        if self.voltage is not None:
            out["voltage"] = self.voltage.to_dict()
        out.update(self.context)
        return out

    summary = to_dict

    def command_signal(self, summary: dict | None = None):
        """The designed command as a :class:`~shakerdesign.export.signal.CommandSignal`."""
        from .export.signal import CommandSignal

        d = self.design
        summary = self.to_dict() if summary is None else summary
        act = summary["actuator"]
        meta = {
            "software": summary["software"], "model": summary["model"],
            "exciter": summary["exciter"], "load": summary["load"],
            "target": summary["target"], "bandstop_rad_s": d.bands_rad_s,
            "band_limit": summary["band_limit"], "envelope_s": list(d.envelope_s),
            "preroll_s": d.preroll_s, "refined": summary["refined"], "scale": self.scale,
            "predicted": {"force_peak_N": act.get("force_peak_N"),
                          "stroke_peak_m": act.get("stroke_peak_m"),
                          "velocity_peak_m_s": act.get("stroke_velocity_peak_m_s"),
                          "accel_peak_m_s2": act.get("device_acceleration_peak_m_s2")},
            "errors_target": [r for r in summary["errors"]
                              if f"{r['quantity']}:{r['floor']}" in d.targets],
            "rig": None if self.rig is None else self.rig.to_dict(),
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
        """The HMD's voltage command as a CommandSignal (None without an actuator model)."""
        from .export.signal import CommandSignal

        if self.voltage is None:
            return None
        base = self.command_signal() if base is None else base
        meta = dict(base.metadata, actuator=self.voltage.to_dict())
        return CommandSignal(self.voltage.volts[None, :], self.design.fs, ["command"], ["V"],
                             t0=self.voltage.t0_s, metadata=meta)

    def played_signal(self):
        """The signal the rig plays: the voltage for an HMD with an actuator model, else the
        designed command."""
        signal = self.command_signal()
        volts = self.voltage_signal(signal)
        return volts if volts is not None else signal

    def save(self, out_dir, *, force: bool = False, figures: bool = True,
             formats=("csv", "h5"), job_toml: dict | None = None, report: bool = True,
             pool=None, progress: Progress | None = None) -> list[Path]:
        """Write this run's outputs into ``out_dir``, and only them.

        Parameters
        ----------
        out_dir : path
            The run's folder (created, or replaced as a whole with ``force``).
        force : bool
            Replace an earlier run's folder.
        figures, report : bool
            Write the PNG figures and the one-page ``report.html``.
        formats : sequence of str
            Command file formats (csv, txt, h5, mat, rpc3).
        job_toml : dict, optional
            The job as TOML tables, written as ``job.toml`` (``shakerdesign verify`` reads it).
        pool : FigurePool, optional
            Worker processes that draw the figures while the files are written
            (:mod:`shakerdesign.figure_pool`); default: drawn here, one after the other.
        progress : Progress, optional
            Where the time the files and figures took is reported.

        Returns
        -------
        list of Path
            The files written.

        Everything is written into a fresh sibling folder first and swapped in at the end, so
        the folder never mixes this run's files with an earlier run's, and an interrupted run
        leaves the old folder as it was. An existing folder is replaced only with ``force`` and
        only if it is a run folder (holds a ``summary.json``) or empty.
        """
        from .export.formats import SUFFIXES, write_command

        out = Path(out_dir)
        check_out_dir(out, force)
        summary = self.to_dict()
        signal = self.command_signal(summary)
        volts = self.voltage_signal(signal)
        out.parent.mkdir(parents=True, exist_ok=True)
        remove_stale(out)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
        pending = None
        progress = progress or Progress(quiet=True)
        t_start = time.perf_counter()
        try:
            pending = pool.submit(self, tmp) if figures and pool is not None else None
            written = []
            for fmt in formats:
                suffix = SUFFIXES[fmt][0]  # RPC-III: a drive file, .drv
                written.append(write_command(signal, tmp / f"command{suffix}"))
                if volts is not None:
                    written.append(write_command(volts, tmp / f"command_voltage{suffix}"))
            (tmp / "summary.json").write_text(json.dumps(jsonable(summary, finite_only=True),
                                                         indent=2))
            written.append(tmp / "summary.json")
            if job_toml is not None:
                import tomli_w

                (tmp / "job.toml").write_text(tomli_w.dumps(jsonable(job_toml)))
                written.append(tmp / "job.toml")
            if figures:
                n_before = len(written)
                written.extend(pending.result() if pending is not None else self.plot(tmp))
                where = (f"{pool.workers} worker processes" if pending is not None
                         and pending.parallel else "in-process")
                progress.note(f"files and {len(written) - n_before} figures ({where}): "
                              f"{time.perf_counter() - t_start:.2f} s")
            if report:
                from .report import write_report

                written.append(write_report(summary, [p for p in written
                                                      if p.suffix == ".png"],
                                            tmp / "report.html"))
            swap_in(tmp, out)
        except BaseException:
            if pending is not None:
                pending.settle()  # no worker may still write into the folder removed here
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return [out / p.name for p in written]

    def plot(self, out_dir) -> list[Path]:
        """The design's figures (transfer function, command, target vs achieved, errors and,
        when refined, the refinement), drawn here; see :func:`figures.design_figure_names`."""
        from .figures import render_design_figures

        return render_design_figures(self, Path(out_dir))


def check_out_dir(out: Path, force: bool, marker: str = "summary.json") -> None:
    """Refuse an output folder that is a file, holds another run without ``force``, or holds
    files that are not a run's (they would be lost in the swap); ``marker`` names a run."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if not out.is_dir():
        return
    entries = [p for p in out.iterdir() if not p.name.startswith(".")]
    if not entries:
        return
    if not (out / marker).exists():
        raise InputError(f"--out {out}: holds other files ({entries[0].name}, ...); give a new "
                         "or empty folder")
    if not force:
        raise InputError(f"--out {out}: already holds a run ({marker}); pass --force to "
                         "replace it")


def remove_stale(out: Path) -> None:
    """Remove what a killed earlier run into ``out`` left beside it (our own naming only)."""
    for pattern in (f".{out.name}.*.partial", f".{out.name}.*.old"):
        for stale in out.parent.glob(pattern):
            shutil.rmtree(stale, ignore_errors=True)


def swap_in(tmp: Path, out: Path) -> None:
    """Replace ``out`` by the complete folder ``tmp`` (the previous run, if any, goes)."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.{time.time_ns()}.old")
        out.rename(old)
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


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
    notches = [list(map(float, b)) for b in (bands or [])]
    for w1, w2 in notches:
        if w2 > np.pi * fs:  # the notch's zero (mid-band) would be past what is sampled
            raise InputError(f"bandstop band [{w1:g}, {w2:g}] rad/s: its high edge is above the "
                             f"load's Nyquist frequency {np.pi * fs:.4g} rad/s ({fs / 2:g} Hz); "
                             "give bands in rad/s within it")
    return notches, None, None


def scaled_load(load: Load, factor: float, why: str) -> Load:
    """``load`` times ``factor``, with the scale recorded in its metadata."""
    meta = dict(load.metadata)
    meta["scale_applied"] = float(factor) * float(meta.get("scale_applied", 1.0))
    meta["scale_reason"] = why
    if "pga_g" in meta:
        meta["pga_g"] = float(meta["pga_g"]) * factor
        meta["pga_m_s2"] = float(meta["pga_m_s2"]) * factor
    return Load(load.kind, load.data * factor, load.fs, load.floors, load.name, meta)


def _check_inputs(model: BuildingModel, load: Load, targets, band_limit_hz, weights) -> list:
    if model.n_dofs > MAX_DOFS:
        raise InputError(
            f"model {model.name or ''}: {model.n_dofs} DOFs; the design engine takes at most "
            f"{MAX_DOFS} (its memory and time grow with (2n)^2 and n^3): reduce the model "
            "first (Guyan reduction onto the instrumented floors, as benchmark76 --reduced)")
    if load.n_samples < 8:
        raise InputError(f"load {load.name}: {load.n_samples} sample(s); a record needs at "
                         "least 8")
    if not np.any(load.data):
        raise InputError(f"load {load.name}: every sample is zero: there is no response to "
                         "reproduce (check the record's column and unit)")
    nyq = load.fs / 2
    if band_limit_hz is not None and band_limit_hz[1] is not None and band_limit_hz[1] > nyq:
        raise InputError(f"band_limit_hz = [{band_limit_hz[0]:g}, {band_limit_hz[1]:g}] Hz: the "
                         f"high edge is above the load's Nyquist frequency {nyq:g} Hz "
                         f"(fs = {load.fs:g} Hz)")
    if weights is not None and len(weights) != len(targets):
        raise InputError(f"weights: {len(weights)} given for {len(targets)} target(s); give one "
                         "per target")
    notes = []
    freq = modal_analysis(model).natural_freq_hz
    above = freq[freq > 0.8 * nyq]
    if above.size:
        notes.append(f"{above.size} mode(s) of the model ({above[0]:.4g} Hz and up) lie above "
                     f"0.8 x Nyquist ({0.8 * nyq:.4g} Hz at fs = {load.fs:g} Hz): they are not "
                     "reproduced; sample faster if they matter")
    return notes


def check_design_inputs(model: BuildingModel, load, targets, band_limit_hz=None,
                        weights=None) -> tuple[list[str], list[str]]:
    """The targets as output names, and notes, after every check a design makes before any
    work (targets on the model's floors and once each, weights, band limit, record length,
    model size): what the CLI calls first, so bad input is one line and no progress.

    Parameters
    ----------
    model : BuildingModel
    load : Load, GroundMotion or WindLoad
    targets : sequence of str
        ``"FLOOR:QUANTITY"``.
    band_limit_hz : (lo, hi), optional
    weights : sequence of float, optional

    Returns
    -------
    (list of str, list of str)
        The targets as ``"quantity:floor"`` output names, and notes for the user.
    """
    load = as_load(load)
    names = []
    for t in targets:
        floor, quantity = parse_output(t)
        model.index(floor)
        names.append(f"{quantity}:{floor}")
    if len(set(names)) != len(names):
        raise InputError(f"targets {names}: each output may be targeted once")
    return names, _check_inputs(model, load, names, band_limit_hz, weights)


def run_design(model: BuildingModel, exciter: Exciter, load, targets, *, weights=None,
               bands="auto", band_limit_hz=None, envelope_s=(0.0, 0.0),
               envelope_shape: str = "cosine", preroll_s=None, postroll_s=None,
               quantities=DEFAULT_QUANTITIES, progress: Progress | None = None) -> DesignResult:
    """The unconstrained inverse-TF design of ``targets`` under ``load``, verified.

    Parameters
    ----------
    model, exciter : BuildingModel, Exciter
        The design model and the exciter coupled to it.
    load : Load, GroundMotion or WindLoad
        The load the target response is computed from.
    targets : list of str
        Target outputs, ``"75:acceleration"``; with several, a weighted least-squares design.
    weights : list of float, optional
        One weight per target.
    bands : "auto" | "none" | list of [w1, w2]
        Band-stop notches in rad/s (Eq. 3.6), or proposed from the zeros of T_yu.
    band_limit_hz : (lo, hi), optional
        Band-limit the target to [lo, hi] Hz (half-cosine edges).
    envelope_s, envelope_shape, preroll_s, postroll_s
        Envelope ramps t1, t2 (s) and their shape; pre- and post-roll (s, default automatic).
    quantities : tuple of str
        Floor quantities verified and reported (with every quantity a target names).
    progress : Progress, optional
        Where step timings go.

    Returns
    -------
    DesignResult
        The command, its predicted responses and its errors on every floor.
    """
    progress = progress or Progress(quiet=True)
    load = as_load(load)
    fs = load.fs
    dt = 1.0 / fs
    names, notes = check_design_inputs(model, load, targets, band_limit_hz, weights)

    with progress.step("building the models"):
        exciter_c = exciter.couple(model)
        _refuse_unstable(exciter_c, f"{model.name or 'the model'} with the {exciter.type.upper()}")
        exciter_d = exciter_c.discretize(dt)
        target_c = building_plant(model, load.kind, load.floors)
        floor_outputs = [f"{q}:{f}" for q in reported_quantities(names, quantities)
                         for f in model.dofs]
        target_c = target_c.select(floor_outputs)
        target_d = target_c.discretize(dt)

    with progress.step("proposing band-stop bands" if bands == "auto" else "band-stop bands"):
        notches, limit, proposal = _resolve_bands(bands, exciter_c, names, weights, fs, model)
        if band_limit_hz is not None:
            limit = BandLimit.from_hz(*band_limit_hz)

    t2 = float(envelope_s[1])
    post_s = t2 if postroll_s is None else float(postroll_s)
    pad_s = post_s + max(float(preroll_s or 0.0), float(envelope_s[0]))  # t1 is in the pre-roll
    check_record_length(load.n_samples + pad_s * fs, f"the record with its pre- and post-roll "
                        f"({load.n_samples} + {pad_s * fs:.4g} samples at {fs:g} Hz)")
    n_post = int(round(post_s * fs))
    with progress.step(f"target response ({load.n_samples} samples)"):
        padded = np.concatenate([load.data, np.zeros((load.data.shape[0], n_post))], axis=1)
        y_all = target_d.simulate(padded)
    n_rec = load.n_samples
    rows = [floor_outputs.index(nm) for nm in names]

    with progress.step("inverse-transfer-function design"):
        design = design_command(
            exciter_d, y_all[rows, :n_rec], y_all[rows, n_rec:], targets=names, fs=fs,
            weights=None if weights is None else list(weights), bands=notches,
            band_limit=limit, envelope_s=envelope_s, envelope_shape=envelope_shape,
            preroll_s=preroll_s, postroll_s=postroll_s, command_unit=exciter.command_unit,
            proposal=proposal,
        )
    n_post_cmd = int(round(design.postroll_s * fs))
    if n_post_cmd >= REST_MIN_SAMPLES:
        from .drive.refine.rest import rest_correction

        with progress.step("exciter back at rest"):
            # the smallest post-roll change that ends stroke and stroke velocity at zero
            # (exact on the discrete model; the record itself is untouched)
            design.command = rest_correction(exciter_d, design.command, n_post_cmd).command
    result = verify_command(model, exciter, load, design, exciter_d, floor_outputs, y_all,
                            progress)
    result.f1_hz = float(modal_analysis(model).natural_freq_hz[0])
    result.notes.extend(notes)
    return result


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
                   floor_outputs, y_all, progress: Progress, refinement=None) -> DesignResult:
    """Simulate the coupled model under ``design.command`` and compare with the load response.

    Parameters
    ----------
    model, exciter, load
        The design model, the exciter and the load of the design.
    design : CommandDesign
        The command (and its pre-roll, bands and band limit).
    exciter_d : DiscretePlant
        The coupled model discretised at the load's rate.
    floor_outputs : list of str
        The floor outputs to compare (``"acceleration:5"``, ...).
    y_all : ndarray
        Their response to the load over the record and the post-roll.
    progress : Progress
    refinement : dict, optional
        The refinement report to attach.

    Returns
    -------
    DesignResult
    """
    n_rec, n_pre = design.n_record, design.n_preroll
    with progress.step(f"verification ({design.command.size} samples)"):
        device_names = [n for n in ("stroke", "stroke_velocity", "device_acceleration", "force",
                                    "effective_force") if n in exciter_d.outputs]
        y_cmd = exciter_d.simulate(design.command[None, :],
                                   outputs=list(floor_outputs) + device_names)
        resp_cmd = y_cmd[: len(floor_outputs), n_pre : n_pre + n_rec]
        resp_load = y_all[:, :n_rec]
        banded = bool(design.bands_rad_s) or design.band_limit is not None
        resp_band = band_limit_response(y_all, design) if banded else None
        # one FFT of the response for both references
        errors, *rest = FloorErrors.compare_each(
            floor_outputs, resp_cmd, [resp_load] + ([resp_band] if resp_band is not None else []))
        errors_band = rest[0] if rest else None
        device: dict[str, np.ndarray] = dict(zip(device_names, y_cmd[len(floor_outputs):],
                                                 strict=True))
    return DesignResult(model, exciter, load, design, exciter_d, floor_outputs, resp_load,
                        resp_cmd, resp_band, device, errors, errors_band, y_all,
                        dict(progress.timings), refinement)


def design(model: BuildingModel, exciter: Exciter, load, targets, *, weights=None,
           bands="auto", band_limit_hz=None, envelope_s=(0.0, 0.0),
           envelope_shape: str = "cosine", preroll_s=None, postroll_s=None, rig=None,
           on_exceed: str = "refuse", refine=None, actuator=None, name: str = "",
           progress: Progress | None = None) -> DesignResult:
    """Design, verify, refine, compensate and check the command of one exciter.

    Parameters
    ----------
    model : BuildingModel
        The design model (M, C, K in SI).
    exciter : Exciter
        ``LMS``, ``ATMD`` or ``HMD`` on one floor of ``model``.
    load : Load, GroundMotion or WindLoad
        The earthquake or wind the building should respond to.
    targets : sequence of str
        Target outputs ``"FLOOR:QUANTITY"``; several: weighted least squares (``weights``).
    weights : sequence of float, optional
        One weight per target.
    bands, band_limit_hz, envelope_s, envelope_shape, preroll_s, postroll_s
        The shaping of the command (thesis Eqs. 3.5-3.7); see :func:`run_design`.
    rig : RigProfile, optional
        The rig's limits (exciter force, stroke, velocity, acceleration; DAQ range, rate,
        ramps, rate). Every returned command is within them.
    on_exceed : {"refuse", "refine", "scale"}
        What to do when the unrefined command breaks a limit of ``rig``.
    refine : RefineSpec or dict, optional
        Refine by QP within the rig's limits even when the unrefined command fits (its weights,
        knots and solver settings).
    actuator : ActuatorModel, optional
        The HMD actuator model: the rig then plays (and is checked on) the voltage command.
    name : str
        A label for the run.
    progress : Progress, optional
        Step timings (and progress lines on stderr unless quiet).

    Returns
    -------
    DesignResult
        The command within the rig, its verification on every floor, the limit checks, and the
        refinement report or the record scale actually played.
    """
    progress = progress or Progress(quiet=True)
    result = run_design(model, exciter, as_load(load), list(targets), weights=weights,
                        bands=bands, band_limit_hz=band_limit_hz, envelope_s=envelope_s,
                        envelope_shape=envelope_shape, preroll_s=preroll_s,
                        postroll_s=postroll_s, progress=progress)
    result = within_rig(result, rig, on_exceed=on_exceed, refine=refine, actuator=actuator,
                        progress=progress)
    result.name = name
    result.timings = dict(progress.timings)
    return result


def within_rig(result: DesignResult, rig, *, on_exceed: str = "refuse", refine=None,
               actuator=None, progress: Progress | None = None) -> DesignResult:
    """The unrefined design ``result`` made rig-true: refined, compensated, checked, and
    refined or scaled when it breaks a limit (``on_exceed``), or :class:`RigLimitError`.

    Parameters
    ----------
    result : DesignResult
        An unconstrained design (:func:`run_design`, or its :meth:`DesignResult.scaled`).
    rig : RigProfile or None
        The rig's limits.
    on_exceed : {"refuse", "refine", "scale"}
        What to do when the command breaks a limit.
    refine : RefineSpec or dict, optional
        Refine by QP within the limits whether or not the unrefined command fits.
    actuator : ActuatorModel, optional
        The HMD actuator model (the voltage command is then what the DAQ limits check).
    progress : Progress, optional

    Returns
    -------
    DesignResult
        Within every limit of ``rig``.
    """
    if on_exceed not in ("refuse", "refine", "scale"):
        raise InputError(f"on_exceed = {on_exceed!r}: expected 'refuse', 'refine' or 'scale'")
    if actuator is not None and result.exciter.command_unit != "m/s^2":
        raise InputError(f"[actuator]: the actuator model turns an HMD acceleration command "
                         f"(m/s^2) into volts; this {result.exciter.type.upper()} takes "
                         f"{result.exciter.command_unit!r}: remove [actuator] or use an HMD")
    progress = progress or Progress(quiet=True)
    _refuse_absurd(result)
    result = _finish(result, rig, refine, actuator, progress)
    violations = [c for c in result.limit_checks if not c.passed]
    if violations and on_exceed == "refine" and result.refinement is None:
        factor = fit_scale(result.limit_checks)
        _refuse_a_test_of_nothing(violations, factor, (
            "a command refined within the limits would reproduce nothing of the target; lower "
            "the record's scale (pga_g, [load].scale) or check the exciter (mass, floor)"))
        progress.note(f"the command breaks {len(violations)} rig limit(s): refining within them")
        result = _finish(result, rig, refine or {}, actuator, progress)
        violations = [c for c in result.limit_checks if not c.passed]
    elif violations and on_exceed == "scale" and result.refinement is None:
        factor = fit_scale(result.limit_checks)
        _refuse_a_test_of_nothing(violations, factor, (
            "scaled to fit it would be a test of nothing; lower the record's scale (pga_g, "
            "[load].scale), refine (on_exceed = \"refine\") or check the exciter (mass, floor) "
            "and the rig's limits"))
        if factor is not None and factor > 0:
            factor *= 0.999
            progress.note(f"the command breaks the rig: scaling the record by {factor:.4g}")
            result = _finish(result.scaled(factor, "on_exceed = scale"), rig, None, actuator,
                             progress)
            result.policy = "scaled"
            violations = [c for c in result.limit_checks if not c.passed]
    if violations:
        raise RigLimitError(violations, fit_scale(result.limit_checks)
                            if result.refinement is None else None,
                            limit_message(violations, result, on_exceed))
    return result


def _refuse_unstable(plant, what: str) -> None:
    """A plant with a growing mode gives an exploding command or response: refuse it."""
    poles = plant.poles()
    scale = max(1.0, float(np.max(np.abs(poles))))
    worst = poles[int(np.argmax(poles.real))]
    if worst.real > 1e-9 * scale:
        raise InputError(f"{what} is unstable: a pole at {worst.real:.4g} {worst.imag:+.4g}j "
                         "rad/s has a positive real part (negative damping?); check the model's "
                         "damping and stiffness")


def _refuse_a_test_of_nothing(violations, factor: float | None, why: str) -> None:
    """RigLimitError when the unrefined design fits only below MIN_REFINE_SCALE of the record:
    refined or scaled, what would be played reproduces nothing of the target."""
    if factor is not None and factor < MIN_REFINE_SCALE:
        raise RigLimitError(violations, factor, (
            f"the record is {1 / factor:.3g} times what the rig can play (the unrefined design "
            f"fits at {factor:.3g} x its scale): {why}"))


def _refuse_absurd(result: DesignResult) -> None:
    """A command nobody would play, whatever the limits: non-finite or mostly cut off."""
    cmd = result.design.command
    if not np.all(np.isfinite(cmd)):
        raise InputError("the designed command has non-finite samples: the exciter cannot "
                         "reproduce this target (a zero of T_yu on the axis?); add band-stop "
                         "bands (bandstop = \"auto\") or another target")
    frac = result.design.truncated_energy_fraction
    if frac > MAX_TRUNCATED_ENERGY:
        raise InputError(f"the command's non-causal part was cut by {100 * frac:.2g} % of its "
                         f"energy (> {100 * MAX_TRUNCATED_ENERGY:g} %): give a longer pre-roll "
                         "(preroll_s) or post-roll (postroll_s, envelope t2), or notch the zeros "
                         "of T_yu (bandstop = \"auto\")")
    for name, x in result.device.items():
        if not np.all(np.isfinite(x)):
            raise InputError(f"the predicted {name} is not finite: the coupled model is "
                             "unstable; check the model's damping and stiffness")


def _finish(result: DesignResult, rig, refine, actuator, progress: Progress) -> DesignResult:
    """Refine (if asked), end at rest, compensate the actuator, check the rig."""
    if refine is not None:
        result = refine_within(result, rig, refine, progress)
    if actuator is not None:
        result.voltage = compensate(result, actuator)
    result.rig = rig
    result.limit_checks = rig_checks(result, rig) if rig is not None else []
    if result.refinement and result.refinement.get("refined"):
        result.policy = "refined"
    return result


def refine_within(result: DesignResult, rig, refine, progress: Progress) -> DesignResult:
    """The QP refinement of ``result``'s command within ``rig``'s exciter limits."""
    from .refine_run import refine_run

    spec = _refine_spec(result, rig, refine)
    refined = refine_run(result, spec, progress=progress)
    for k in ("name", "f1_hz", "notes", "context", "scale"):
        setattr(refined, k, getattr(result, k))
    return refined


def _refine_spec(result: DesignResult, rig, refine) -> dict:
    from dataclasses import asdict, is_dataclass

    spec = (asdict(refine) if is_dataclass(refine) and not isinstance(refine, type)
            else dict(refine or {}))
    spec = {k: v for k, v in spec.items() if v is not None}
    spec.setdefault("method", "qp")
    if isinstance(spec.get("weights"), (list, tuple)):  # one weight per target
        spec["weights"] = dict(zip(result.design.targets, spec["weights"], strict=True))
    if rig is None or all(getattr(rig, k) is None for k in EXCITER_LIMITS):
        raise InputError("refinement: the rig sets no exciter limit (max_force_N, "
                         "max_stroke_m, max_accel_m_s2): give them in [rig] or by "
                         "--max-force / --max-stroke")
    is_hmd = result.exciter.command_unit == "m/s^2"
    for k in ("max_force_N", "max_stroke_m", "max_accel_m_s2", "max_velocity_m_s"):
        if getattr(rig, k) is not None:
            spec[k] = getattr(rig, k)
    if rig.max_rate is not None:
        spec["max_rate"] = rig.max_rate
    for k in ("ramp_in_s", "ramp_out_s"):
        if getattr(rig, k):
            spec[k] = getattr(rig, k)
    if is_hmd and rig.max_force_N is not None:
        a = rig.max_force_N / result.exciter.mass_kg
        spec["max_accel_m_s2"] = min(a, spec.get("max_accel_m_s2", a))
    return spec


def compensate(result: DesignResult, actuator) -> VoltageCommand:
    """The voltage command that makes the HMD's actuator (V -> m/s^2) play the design."""
    fs = result.design.fs
    n_settle = int(np.ceil(actuator.settle_s * fs))
    accel = np.concatenate([np.zeros(n_settle), result.design.command, np.zeros(n_settle)])
    volts = actuator.command_voltage(accel, fs)
    back = actuator.predict_acceleration(volts, fs)
    band = actuator.band_limited(accel, fs)
    rel = float(np.sqrt(np.mean((back - band) ** 2) / np.mean(band**2)))
    return VoltageCommand(volts, -result.design.preroll_s - n_settle / fs,
                          str(actuator.frf.get("file", "")),
                          tuple(actuator.band_hz), rel)


def rig_checks(result: DesignResult, rig) -> list:
    """Every limit of ``rig`` measured on ``result``: the exciter's (force, stroke, velocity,
    acceleration, on the predicted device outputs with the time of each peak) and the DAQ's
    (range, rate, ramps, rate of samples, length) on the signal the rig plays."""
    from .export.rig import LimitCheck, evaluate_limits

    checks = []
    t = result.design.time
    for key, (limit, output, unit) in EXCITER_LIMITS.items():
        allowed = getattr(rig, key)
        if allowed is None or output not in result.device:
            continue
        x = np.abs(result.device[output])
        k = int(np.argmax(x))
        checks.append(LimitCheck(limit, float(x[k]), allowed, float(x[k] - allowed),
                                 "predicted", unit, float(t[k]), k))
    daq = replace(rig, **{k: None for k in EXCITER_LIMITS})
    checks.extend(evaluate_limits(result.played_signal(), daq))
    return checks


# Limits whose measure scales with the record (so the largest fitting scale is allowed/value).
_LINEAR_LIMITS = ("force", "stroke", "velocity", "acceleration", "range", "rate")


def fit_scale(checks) -> float | None:
    """The largest record scale at which every linear limit holds (None if none applies)."""
    scales = []
    for c in checks:
        if c.limit not in _LINEAR_LIMITS:
            continue
        if c.limit == "range":
            lo, hi = c.allowed
            value = c.value
            bound = hi if value > 0 else lo
            if value == 0:
                continue
            scales.append(abs(bound) / abs(value) if bound * value > 0 else 0.0)
        elif c.value > 0:
            scales.append(float(c.allowed) / c.value)
    return min(scales) if scales else None


def limit_message(violations, result: DesignResult, policy: str) -> str:
    """One line: every broken limit with its amount and time, the fitting scale, the way out."""
    parts = [v.message() for v in violations]
    factor = fit_scale(result.limit_checks)
    head = "the designed command breaks the rig" + (
        f" {result.rig.name}" if result.rig is not None and result.rig.name else "")
    if result.refinement is not None:
        return (f"{head} even after QP refinement: {'; '.join(parts)}; the limits cannot be "
                "met at this record scale: lower the record's scale (pga_g, or [load].scale)")
    fit = "" if factor is None else (
        f"; the unrefined design fits at {factor:.4g} x this record's scale")
    return (f"{head}: {'; '.join(parts)}{fit}; nothing written. Ways forward: refine within the "
            "limits (--refine qp, or [rig] on_exceed = \"refine\") or scale the record to fit "
            "(--scale-to-fit, or [rig] on_exceed = \"scale\")")


def verify_file(job, signal, where: str = "command") -> dict:
    """Re-simulate ``job``'s model under a command file's samples; errors against the target.

    The file's ``t0`` places the record's t = 0 (a pre-roll has t0 < 0). A voltage command (unit
    V) is turned back into the HMD acceleration through the job's actuator model. A record scale
    the design played (``scale`` in the file's provenance) is applied to the job's load.
    """
    load = as_load(job.load)
    scale = signal.metadata.get("scale", 1.0)
    if not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale <= 0:
        raise InputError(f"{where}: provenance scale = {scale!r}; expected a number > 0")
    if scale != 1.0:
        load = scaled_load(load, float(scale), "the scale the command file was designed at")
    fs = load.fs
    if abs(signal.fs - fs) > 1e-9 * fs:
        raise InputError(f"{where}: sampled at {signal.fs:g} Hz but the job's load at {fs:g} Hz")
    cmd = signal.data[0]
    unit = signal.units[0]
    t0 = signal.t0
    if unit == "V" and job.exciter.command_unit != "V":
        if job.actuator is None:
            raise InputError(f"{where}: a voltage command needs the job's [actuator] file")
        cmd = job.actuator.predict_acceleration(cmd, fs)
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
    floor_outputs = [f"{q}:{f}" for q in reported_quantities(job.targets)
                     for f in job.model.dofs]
    target_d = building_plant(job.model, load.kind, load.floors).select(floor_outputs)
    y_load = target_d.discretize(dt).simulate(load.data)
    y_cmd = exciter_d.simulate(cmd[None, :])[exciter_d.rows(floor_outputs), n_pre : n_pre + n_rec]
    errors = FloorErrors.compare(floor_outputs, y_cmd, y_load)
    targets = {parse_output(t) for t in job.targets}
    rows = [dict(r, target=(r["floor"], r["quantity"]) in targets) for r in errors.rows]
    out: dict[str, Any] = {"file": where, "errors": rows, "scale": scale}
    recorded = signal.metadata.get("errors_target")
    problems = []
    recorded_targets = {(int(r["floor"]), r["quantity"]) for r in (recorded or [])}
    if recorded and recorded_targets != targets:
        problems.append(f"the file was designed for {sorted(recorded_targets)}, the job targets "
                        f"{sorted(targets)}")
    max_diff = 0.0
    for rec in recorded or []:
        now = errors.get(int(rec["floor"]), rec["quantity"])
        for key in ("e_t", "e_f", "rel_rms"):
            if rec.get(key) is not None:
                diff = abs(now[key] - rec[key]) / max(abs(rec[key]), 1e-12)
                max_diff = max(max_diff, diff)
    if recorded:
        out["recorded_target_errors"] = recorded
        out["max_rel_diff_to_recorded"] = max_diff
        if max_diff > VERIFY_RTOL:
            problems.append(f"the re-simulated target errors differ from those recorded in the "
                            f"file by {max_diff:.3g} (relative; round-off is < {VERIFY_RTOL:g}): "
                            "the job does not describe the design of this file")
    else:
        problems.append("the file records no target errors to compare with (not written by "
                        "shakerdesign design?)")
    out["passed"] = not problems
    out["problems"] = problems
    return out


# Re-simulating a command read back from a file reproduces the recorded errors to round-off of
# the file's number format (CSV keeps 17 significant digits, HDF5 doubles); 1e-6 relative is far
# above that and far below any difference of model, load or target.
VERIFY_RTOL = 1e-6


__all__ = ["DesignResult", "Progress", "RigLimitError", "VoltageCommand", "design", "within_rig",
           "run_design", "verify_command", "verify_file", "band_limit_response", "scaled_load"]
