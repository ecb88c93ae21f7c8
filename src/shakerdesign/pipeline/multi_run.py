"""A multi-exciter job as one call: :func:`run_multi` (the commands, at rest, within every rig).

The design of :func:`~shakerdesign.drive.mimo.design_mimo` (the bin-by-bin weighted
least-squares inverse of the rectangular transfer matrix), every exciter brought back to rest
over the post-roll together (:func:`~shakerdesign.drive.multi_rest.rest_commands`, as the
single-exciter design does for one), the commands played on the design model at once
(:func:`~shakerdesign.verify.multi_player.played_responses`), and every exciter checked
against its own rig: the DAQ's limits (rate, duration, unit, range, rate of change, ramps) on
its channel, the exciter's (force, stroke, velocity, moving-mass acceleration) on its played
outputs. A drive past any rig raises :class:`~shakerdesign.core.limits.RigLimitError` with the
numbers and is never returned. With the job's ``[refine]``, commands past a rig are first
refined within every exciter's rig together
(:func:`~shakerdesign.pipeline.multi_refinement.refine_design`) and then played and checked
the same way. :class:`MultiExciterResult` summarises (``to_dict``), saves (``save``:
summary.json, the multi-channel command files, figures) and plots itself.

Not built for several exciters: the HMD actuator's voltage compensation. (The closed loop of
several exciters is :mod:`shakerdesign.loop.multi_campaign`.)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign import __version__
from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.limits import RigLimitError
from shakerdesign.core.progress import Progress
from shakerdesign.drive.mimo import MimoDesign, design_mimo
from shakerdesign.drive.multi_rest import MultiRest, rest_commands
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.export.folders import check_out_dir, staging_folder, swap_in
from shakerdesign.export.rig import LimitCheck, evaluate_limits
from shakerdesign.export.signal import CommandSignal
from shakerdesign.jobs.multi import MultiJob
from shakerdesign.loads import Load
from shakerdesign.model.building import BuildingModel, modal_analysis
from shakerdesign.model.exciter_array import couple_exciters
from shakerdesign.model.plant import (
    COMMAND_QUANTITIES,
    QUANTITY_REFERENCE,
    QUANTITY_UNITS,
    channel_name,
    frames,
)
from shakerdesign.pipeline.multi_exciter import command_signal, refuse_past_rigs
from shakerdesign.pipeline.multi_refinement import refine_design
from shakerdesign.pipeline.policy import refuse_mismatches
from shakerdesign.verify.multi_player import MultiPlay, played_responses

#: A post-roll this short cannot bring the exciters to rest smoothly: no correction then.
REST_MIN_SAMPLES = 6
#: What is not built for several exciters (the summary says it).
NOT_BUILT = ("HMD actuator voltage compensation of several exciters",)


@dataclass
class MultiExciterResult:
    """What :func:`run_multi` returns: the design at rest, its play and every rig check.

    Attributes
    ----------
    name : str
    model : BuildingModel
    load : Load
    design : MimoDesign
        The commands (rest-corrected) and the predicted response of every floor.
    play : MultiPlay
        The commands time-stepped on the design model: each exciter's outputs.
    rigs : tuple of RigProfile or None
        One per exciter.
    checks : list of LimitCheck
        Every check of every exciter's rig (all passed).
    rest : MultiRest or None
        The post-roll correction (None with a post-roll under 6 samples).
    notes : list of str
    timings : dict
    refinement : dict, optional
        The ``[refine]`` record: solves, each exciter's peaks before and after against its
        bounds, every floor's rel_rms before and after (None: no ``[refine]``).
    """

    name: str
    model: BuildingModel
    load: Load
    design: MimoDesign
    play: MultiPlay
    rigs: tuple
    checks: list
    rest: MultiRest | None = None
    notes: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    refinement: dict | None = None

    def exciter_summary(self) -> dict[str, dict[str, Any]]:
        """Label -> peaks and RMS of the command and of every device output, end state."""
        out: dict[str, dict[str, Any]] = {}
        t = self.design.time
        for i, (label, ex) in enumerate(zip(self.design.labels, self.design.exciters,
                                            strict=True)):
            u = self.design.commands[i]
            row: dict[str, Any] = {
                "type": ex.type, "floor": ex.floor, "mass_kg": ex.mass_kg,
                "command_unit": ex.command_unit,
                "command_quantity": COMMAND_QUANTITIES.get(ex.command_unit, ""),
                "command_peak": float(np.max(np.abs(u))),
                "command_rms": float(np.sqrt(np.mean(u**2))),
                "command_rate_peak_per_s": float(np.max(np.abs(np.diff(u))) * self.design.fs)}
            for key, unit in (("force", "N"), ("stroke", "m"), ("stroke_velocity", "m_s"),
                              ("device_acceleration", "m_s2")):
                x = self.play.device[label][key]
                peak, at = self.play.peak(label, key)  # between the samples too
                row[f"{key}_peak_{unit}"] = peak
                row[f"{key}_rms_{unit}"] = float(np.sqrt(np.mean(x**2)))
                row[f"{key}_peak_time_s"] = float(t[0] + at / self.design.fs)
            row["stroke_end_m"] = float(self.play.device[label]["stroke"][-1])
            row["stroke_velocity_end_m_s"] = float(self.play.device[label]["stroke_velocity"][-1])
            out[label] = row
        return out

    def rig_margin(self) -> dict[str, dict]:
        """Label -> each exciter limit of its rig: the limit, the bound held (limit less the
        margin), the played peak and the share of the limit it uses."""
        out = {}
        for label, rig in zip(self.design.labels, self.rigs, strict=True):
            if rig is None:
                continue
            rows = {}
            for lim in rig.exciter_limits():
                limit = getattr(rig, lim.key)
                peak = self.play.peak(label, lim.output)[0]
                rows[lim.name] = {"limit": limit, "allowed": rig.allowed(lim), "peak": peak,
                                  "unit": lim.unit, "used_of_limit": peak / limit,
                                  "reserve_left": 1.0 - peak / limit}
            out[label] = {"rig": rig.name or rig.source, "margin": rig.margin, "limits": rows}
        return out

    def floor_rows(self) -> list[dict]:
        """Every floor output's rel_rms over the record, with its floor, quantity, frame and
        unit, and whether it is a target."""
        rows = []
        for name, rel in self.design.floor_rel_rms().items():
            quantity, floor = name.split(":")
            rows.append({"floor": int(floor), "quantity": quantity,
                         "channel": channel_name(int(floor), quantity),
                         "frame": QUANTITY_REFERENCE.get(quantity, ""),
                         "unit": QUANTITY_UNITS.get(quantity, ""), "rel_rms": rel,
                         "target": name in self.design.targets})
        return rows

    def to_dict(self) -> dict:
        """Everything ``summary.json`` holds (JSON types once passed through ``jsonable``)."""
        d = self.design
        modes = modal_analysis(self.model)
        band = d.rel_rms_band
        targets = []
        for name, w in zip(d.targets, d.weights, strict=True):
            quantity, floor = name.split(":")
            targets.append({"floor": int(floor), "quantity": quantity,
                            "channel": channel_name(int(floor), quantity),
                            "frame": QUANTITY_REFERENCE.get(quantity, ""),
                            "unit": QUANTITY_UNITS.get(quantity, ""), "weight": w,
                            "rel_rms": d.rel_rms[name], "rel_rms_band": band[name]})
        mimo = d.to_dict()
        return {
            "software": {"name": "shakerdesign", "version": __version__},
            "name": self.name,
            "model": {**self.model.to_dict(),
                      "natural_freq_hz": modes.natural_freq_hz[:10].tolist()},
            "load": self.load.to_dict(),
            "frames": {**frames(), "commands": {lb: COMMAND_QUANTITIES.get(ex.command_unit, "")
                                                for lb, ex in zip(d.labels, d.exciters,
                                                                  strict=True)}},
            "exciters": [{**e, "rig": None if r is None else {**r.to_dict(), "source": r.source},
                          "band": b}
                         for e, r, b in zip(mimo["exciters"], self.rigs,
                                            mimo["exciter_bands"] or [None] * len(d.labels),
                                            strict=True)],
            "targets": targets,
            "errors_reference": "response to the full, unfiltered load over t = 0 ... T",
            "floors": self.floor_rows(),
            **{k: mimo[k] for k in ("fs_hz", "preroll_s", "postroll_s", "command_duration_s",
                                    "noncausal_s", "singular_bins", "condition",
                                    "regularization", "truncated_energy_fraction")},
            "envelope_s": list(d.options.envelope_s),
            "band_limit": d.options.band_limit.to_dict() if d.options.band_limit else None,
            "bandstop_rad_s": [list(map(float, b)) for b in d.options.bands],
            "exciter_peaks": self.exciter_summary(),
            "rig_margin": self.rig_margin(),
            "limit_checks": [c.to_dict() for c in self.checks],
            "rest_correction": None if self.rest is None else self.rest.to_dict(),
            **({} if self.refinement is None else {"refinement": self.refinement}),
            "not_built": list(NOT_BUILT),
            "notes": list(self.notes),
            "timing_s": self.timings,
        }

    summary = to_dict

    def command_signal(self) -> CommandSignal:
        """The drive as one multi-channel command: a channel per exciter named by its label,
        in its unit (:func:`~shakerdesign.pipeline.multi_exciter.command_signal`), with each
        channel's rig in the metadata."""
        signal = command_signal(self.design, self.play)
        rigs = {lb: r.to_dict() for lb, r in zip(self.design.labels, self.rigs, strict=True)
                if r is not None}
        return replace(signal, metadata={**signal.metadata, "rigs": rigs,
                                         "software": {"name": "shakerdesign",
                                                      "version": __version__}})

    def save(self, out_dir, *, force: bool = False, figures: bool = True,
             formats=("csv", "h5"), job_toml: dict | None = None) -> list[Path]:
        """Write this run's outputs into a fresh folder and swap it in as ``out_dir``.

        Parameters
        ----------
        out_dir : path
            The run's folder (created, or replaced as a whole with ``force``).
        force : bool
            Replace an earlier run's folder.
        figures : bool
            Write ``targets.png`` and ``exciters.png``.
        formats : sequence of str
            Command file formats (csv, txt, h5, mat, rpc3), one multi-channel file each.
        job_toml : dict, optional
            The job as TOML tables, written as ``job.toml``.

        Returns
        -------
        list of Path
            The files written (summary.json, the command files, job.toml, the figures).
        """
        from shakerdesign.export.formats import SUFFIXES, write_command

        unknown = [f for f in formats if f not in SUFFIXES]
        if unknown or not formats:
            raise InputError(f"`formats` {list(formats)!r}: expected one or more of "
                             f"{', '.join(SUFFIXES)}")
        out = Path(out_dir)
        check_out_dir(out, force)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = staging_folder(out, force)
        try:
            signal = self.command_signal()
            written = [write_command(signal, tmp / f"command{SUFFIXES[fmt][0]}")
                       for fmt in formats]
            summary = jsonable(self.to_dict(), finite_only=True)
            written.append(write_text_atomic(tmp / "summary.json",
                                             json.dumps(summary, indent=2)))
            if job_toml is not None:
                import tomli_w

                written.append(write_text_atomic(tmp / "job.toml",
                                                 tomli_w.dumps(jsonable(job_toml))))
            if figures:
                written.extend(self.plot(tmp))
            swap_in(tmp, out)
        except BaseException:
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return [out / Path(p).name for p in written]

    def plot(self, out_dir) -> list[Path]:
        """The figures (:func:`shakerdesign.present.multi_figures.render_multi_figures`)."""
        from shakerdesign.present.multi_figures import render_multi_figures

        return render_multi_figures(self, Path(out_dir))


def channel_checks(design: MimoDesign, rigs) -> list[LimitCheck]:
    """The DAQ's limits of each exciter's rig (sample rate, duration, unit, range, rate,
    ramps, finite samples) on that exciter's channel alone."""
    checks: list[LimitCheck] = []
    for i, (label, ex, rig) in enumerate(zip(design.labels, design.exciters, rigs,
                                             strict=True)):
        if rig is None:
            continue
        one = CommandSignal(design.commands[i:i + 1], design.fs, [label], [ex.command_unit],
                            t0=-design.result.preroll_s)
        daq = replace(rig.without_exciter_limits(), channel=None)
        checks.extend(replace(c, channel=label) for c in evaluate_limits(one, daq))
    return checks


def _at_rest(design: MimoDesign, model: BuildingModel) -> tuple[MimoDesign, MultiRest | None]:
    """The design with every exciter brought to rest over its post-roll, and the predicted
    floors updated by the correction's response (it starts at zero: superposed exactly)."""
    n_post = int(round(design.result.postroll_s * design.fs))
    if n_post < REST_MIN_SAMPLES:
        return design, None
    plant = couple_exciters(model, design.exciters, design.labels).discretize(1.0 / design.fs)
    rest = rest_commands(plant, design.commands, n_post, design.labels)
    predicted = design.predicted.copy()
    predicted[:, -n_post:] += plant.simulate(rest.correction[:, -n_post:],
                                             outputs=list(design.outputs))
    return replace(design, result=replace(design.result, commands=rest.commands),
                   predicted=predicted), rest


def run_multi(job: MultiJob, progress: Progress | None = None) -> MultiExciterResult:
    """Design, bring to rest, play and check the commands of a multi-exciter job.

    Parameters
    ----------
    job : MultiJob
        The model, the exciters with their labels and rigs, the load, the targets and the
        design's options (:func:`~shakerdesign.jobs.multi.load_multi_job`).
    progress : Progress, optional
        Step timings.

    Returns
    -------
    MultiExciterResult
        Every exciter within its rig; otherwise :class:`~shakerdesign.core.limits.RigLimitError`
        naming each excess, when it peaks and the largest record scale at which all fit.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> from shakerdesign.jobs.multi import multi_job_from_dict
    >>> job = multi_job_from_dict({
    ...     "model": {"builtin": "tower5"},
    ...     "exciter": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0},
    ...                 {"type": "hmd", "floor": 5, "mass_kg": 1500.0}],
    ...     "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 10.0,
    ...              "pga_g": 0.01},
    ...     "design": {"targets": ["3:acceleration", "5:acceleration"],
    ...                "band_limit_hz": [0.3, 8.0], "envelope_s": [1.0, 3.0]}})
    >>> result = run_multi(job)
    >>> max(result.design.rel_rms_band.values()) < 0.02
    True
    >>> max(abs(r["stroke_end_m"]) for r in result.exciter_summary().values()) < 1e-9
    True
    """
    progress = progress or Progress(quiet=True)
    for i, (ex, rig) in enumerate(zip(job.exciters, job.rigs, strict=True), 1):
        if rig is not None:
            try:
                refuse_mismatches(ex, job.load, rig)
            except InputError as exc:
                raise InputError(f"[[exciter]] #{i} ({job.labels[i - 1]}): {exc}") from None
    with progress.step(f"multi-exciter design ({len(job.exciters)} exciters, "
                       f"{len(job.targets)} targets)"):
        design = design_mimo(job.model, job.exciters, job.load, job.targets, job.options)
    if not np.all(np.isfinite(design.commands)):
        raise InputError("the designed commands have non-finite samples: the exciters cannot "
                         "reproduce these targets; add band-stop bands or other targets")
    with progress.step("every exciter back at rest"):
        design, rest = _at_rest(design, job.model)
    refinement = None
    if job.refine is not None:
        design, refinement, state = refine_design(design, job.model, job.rigs, job.refine,
                                                  progress, job.scenarios)
        if state.refined:
            rest = None  # the refined commands end at rest by the QP's own end constraints
    with progress.step("commands played on the design model"):
        play = played_responses(job.model, design.exciters, design.commands, design.fs,
                                list(design.outputs), design.labels)
    daq = channel_checks(design, job.rigs)
    failed = [c for c in daq if not c.passed]
    if failed:
        raise RigLimitError(failed)
    checks = daq + refuse_past_rigs(design, play, list(job.rigs))
    notes = [f"{lb}: no rig profile: its limits are not checked"
             for lb, r in zip(design.labels, job.rigs, strict=True) if r is None]
    return MultiExciterResult(job.name, job.model, job.load, design, play, tuple(job.rigs),
                              checks, rest, notes, dict(progress.timings), refinement)

