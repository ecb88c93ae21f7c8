"""What a design returns: :class:`DesignResult` (summary, save, plot) and the voltage command."""

from __future__ import annotations

import json
import math
import shutil
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign import __version__
from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.progress import Progress
from shakerdesign.drive.inverse import (
    CommandDesign,
)
from shakerdesign.export.folders import check_out_dir, file_sha256, remove_stale, swap_in
from shakerdesign.loads import Load, scaled_load
from shakerdesign.model.building import BuildingModel, _split_spec, modal_analysis
from shakerdesign.model.exciters import Exciter
from shakerdesign.model.plant import (
    QUANTITY_REFERENCE,
    QUANTITY_UNITS,
    DiscretePlant,
    channel_name,
    frames,
    parse_output,
)
from shakerdesign.verify.metrics import FloorErrors, peak_rms


@dataclass(frozen=True)
class VoltageCommand:
    """The HMD's voltage command after actuator compensation (thesis §3.2.5).

    ``roundtrip_rel_rms`` compares the acceleration the fitted actuator plays from ``volts``
    with the designed acceleration (what the band of trust loses included);
    ``inband_rel_rms`` with the designed acceleration's part in that band (the compensation's
    own exactness).
    """

    volts: np.ndarray
    t0_s: float
    actuator_file: str
    actuator_band_hz: tuple[float, float]
    roundtrip_rel_rms: float
    inband_rel_rms: float = float("nan")

    @property
    def peak_V(self) -> float:
        return float(np.max(np.abs(self.volts)))

    @property
    def rms_V(self) -> float:
        return float(np.sqrt(np.mean(self.volts**2)))

    def to_dict(self) -> dict:
        return {"actuator_file": self.actuator_file, "t0_s": self.t0_s, "peak_V": self.peak_V,
                "rms_V": self.rms_V, "roundtrip_rel_rms": self.roundtrip_rel_rms,
                "roundtrip_reference": "the designed acceleration",
                "inband_rel_rms": self.inband_rel_rms,
                "actuator_band_hz": list(self.actuator_band_hz)}


@dataclass
class DesignResult:
    """A designed command with its verification, rig check, and (optional) refinement.

    Responses are over the record ``t = 0 ... T`` (``time_record``); ``device`` holds the
    exciter's outputs (stroke, stroke_velocity, device_acceleration, force) over the whole
    command, pre- and post-roll included (``design.time``).

    Examples
    --------
    A design of 4 s of record at 50 Hz: its command starts 5 s before the record (the
    pre-roll) and ends 2 s after it; saved, it is a command file and a ``summary.json``:

    >>> import dataclasses, pathlib, tempfile
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> quake = sd.kanai_tajimi(4.0, 50.0, pga=0.05 * sd.G0, seed=1)
    >>> result = sd.run_design(model, sd.HMD(200.0, 2), quake, ["2:acceleration"],
    ...                        envelope_s=(1.0, 2.0))
    >>> result.time_record.size, result.command.size, result.command_signal().t0
    (200, 550, -5.0)
    >>> [(row["floor"], row["quantity"]) for row in result.to_dict()["errors"]][:2]
    [(1, 'acceleration'), (2, 'acceleration')]
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     written = result.save(pathlib.Path(folder) / "run", figures=False, report=False,
    ...                           formats=("csv",))
    ...     sorted(path.name for path in written)
    ['command.csv', 'summary.json']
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
        if not (math.isfinite(f) and f > 0):
            raise InputError(f"`factor` {factor!r}: expected a record scale > 0 (a design for a "
                             "record scaled by zero or a negative factor is no test)")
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

    def preroll_headline(self) -> dict | None:
        """The pre-roll's motion in the verdict's terms (the detail: :meth:`preroll_motion`):
        the largest |response| of the first target's quantity over every floor (``floor_peak``,
        at ``floor``, and as a ``share`` of the target's peak over the record) and the
        stroke's; None without a pre-roll."""
        d = self.design
        n_pre = d.n_preroll
        if n_pre <= 0:
            return None
        floor, quantity = parse_output(d.targets[0])
        names = [n for n in self.floor_outputs if parse_output(n)[1] == quantity]
        y = np.atleast_2d(self.exciter_plant.simulate(d.command[None, :n_pre], outputs=names))
        peaks = np.max(np.abs(y), axis=1)
        k = int(np.argmax(peaks))
        record_peak = float(np.max(np.abs(self.response_load[
            self.floor_outputs.index(d.targets[0])])))
        out = {"quantity": quantity, "frame": QUANTITY_REFERENCE.get(quantity, ""),
               "floor": parse_output(names[k])[0], "floor_peak": float(peaks[k]),
               "unit": QUANTITY_UNITS.get(quantity, ""), "record_target_peak": record_peak,
               "share": float(peaks[k]) / record_peak if record_peak else 0.0}
        if "stroke" in self.device:
            out["stroke_peak_m"] = float(np.max(np.abs(self.device["stroke"][:n_pre])))
            out["stroke_peak_record_m"] = float(np.max(np.abs(self.device["stroke"][n_pre:])))
        return out

    def rig_margin(self) -> dict | None:
        """The reserve kept on each exciter limit: the rig's limit, the bound held (the limit
        less ``rig.margin``), the predicted peak over the whole command and the share of the
        limit it uses."""
        if self.rig is None or not self.rig.exciter_limits():
            return None
        rows = {}
        for lim in self.rig.exciter_limits():
            if lim.output not in self.device:
                continue
            limit, peak = getattr(self.rig, lim.key), float(np.max(np.abs(self.device[lim.output])))
            rows[lim.name] = {"limit": limit, "allowed": self.rig.allowed(lim), "peak": peak,
                              "unit": lim.unit, "used_of_limit": peak / limit,
                              "reserve_left": 1.0 - peak / limit}
        return {"margin": self.rig.margin, "limits": rows}

    def preroll_motion(self) -> dict:
        """Peaks during the pre-roll (t < 0) beside the record's: every floor's target
        quantities, the exciter's outputs, and the largest pre-roll peak of a target quantity
        as a fraction of the record's target peak (what ``preroll_motion_max`` bounds)."""
        d = self.design
        n_pre = d.n_preroll
        quantities = list(dict.fromkeys(parse_output(t)[1] for t in d.targets))
        names = [nm for nm in self.floor_outputs if nm.split(":")[0] in quantities]
        record_peak = max(float(np.max(np.abs(self.response_load[self.floor_outputs.index(
            f"{q}:{f}")]))) for f, q in (parse_output(t) for t in d.targets))
        pre = self.exciter_plant.simulate(d.command[None, :n_pre], outputs=names) \
            if n_pre > 0 else np.zeros((len(names), 0))
        floors: list[dict[str, Any]] = []
        for i, nm in enumerate(names):
            q, f = nm.split(":")
            rec = self.response_command[self.floor_outputs.index(nm)]
            floors.append({"floor": int(f), "quantity": q,
                           "preroll_peak": float(np.max(np.abs(pre[i]), initial=0.0)),
                           "record_peak": float(np.max(np.abs(rec)))})
        exciter = {}
        for key, x in self.device.items():
            exciter[key] = {"preroll_peak": float(np.max(np.abs(x[:n_pre]), initial=0.0)),
                            "record_peak": float(np.max(np.abs(x[n_pre:n_pre + d.n_record])))}
        worst = max((float(r["preroll_peak"]) for r in floors), default=0.0)
        return {"preroll_s": d.preroll_s, "target_record_peak": record_peak,
                "preroll_peak_fraction": worst / record_peak if record_peak > 0 else 0.0,
                "bound": self.context.get("preroll_motion_max"),
                "floors": floors, "exciter": exciter}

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
            "frames": frames(d.command_unit),
            "target": [{"floor": f, "quantity": q, "channel": channel_name(f, q),
                        "frame": QUANTITY_REFERENCE.get(q, ""), "weight": w}
                       for (f, q), w in zip((parse_output(t) for t in d.targets), d.weights,
                                            strict=True)],
            "fs_hz": d.fs,
            "bandstop_hz": [[lo / (2 * np.pi), hi / (2 * np.pi)] for lo, hi in d.bands_rad_s],
            "bandstop_rad_s": d.bands_rad_s,
            "band_limit": d.band_limit.to_dict() if d.band_limit else None,
            "envelope_s": list(d.envelope_s),
            "preroll_s": d.preroll_s,
            "preroll_motion": self.preroll_headline(),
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
        margin = self.rig_margin()
        if margin is not None:
            out["rig_margin"] = margin
        out["preroll"] = self.preroll_motion()
        out.update({k: v for k, v in self.context.items() if k != "preroll_motion_max"})
        return out

    summary = to_dict

    def command_signal(self, summary: dict | None = None):
        """The designed command as a :class:`~shakerdesign.export.signal.CommandSignal`."""
        from shakerdesign.export.replay import plant_record
        from shakerdesign.export.signal import CommandSignal

        d = self.design
        summary = self.to_dict() if summary is None else summary
        act = summary["actuator"]
        meta = {
            "software": summary["software"], "model": summary["model"],
            "exciter": summary["exciter"], "load": summary["load"],
            "target": summary["target"], "bandstop_hz": summary["bandstop_hz"],
            "bandstop_rad_s": d.bands_rad_s,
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
        meta["plant"] = plant_record(self.model)  # the file can be re-simulated (rig checks)
        meta["input_files_sha256"] = self.input_hashes()
        meta["command_quantity"] = frames(d.command_unit)["command"]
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
        from shakerdesign.export.signal import CommandSignal

        if self.voltage is None:
            return None
        base = self.command_signal() if base is None else base
        meta = dict(base.metadata, actuator=self.voltage.to_dict(),
                    command_quantity=frames("V")["command"])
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
            (:mod:`shakerdesign.present.pool`); default: drawn here, one after the other.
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
        from shakerdesign.export.formats import SUFFIXES, write_command

        out = Path(out_dir)
        formats = tuple(formats)
        unknown = [f for f in formats if f not in SUFFIXES]
        if unknown or not formats:
            raise InputError(f"`formats` {list(formats)!r}: expected one or more of "
                             f"{', '.join(SUFFIXES)}")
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
                from shakerdesign.present.report import write_report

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
        from shakerdesign.present.figures import render_design_figures

        return render_design_figures(self, Path(out_dir))
