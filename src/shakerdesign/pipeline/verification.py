"""Verification of a design: the command simulated on the model, and a command file re-simulated
on the job it was designed for (its errors against the recorded ones)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import scipy.fft as sfft

from shakerdesign.core.errors import InputError
from shakerdesign.core.progress import Progress
from shakerdesign.drive.inverse import (
    CommandDesign,
    design_gain,
    pad_target,
)
from shakerdesign.loads import as_load, scaled_load
from shakerdesign.model.plant import DiscretePlant, building_plant, parse_output
from shakerdesign.pipeline.result import DesignResult
from shakerdesign.verify.metrics import FloorErrors


def verify_file(job, signal, where: str = "command") -> dict:
    """Re-simulate ``job``'s model under a command file's samples; errors against the target.

    The file's ``t0`` places the record's t = 0 (a pre-roll has t0 < 0). A voltage command (unit
    V) is turned back into the HMD acceleration through the job's actuator model. A record scale
    the design played (``scale`` in the file's provenance) is applied to the job's load.

    Parameters
    ----------
    job : Job
        The job the command was designed for.
    signal : CommandSignal
        The command as read from its file (:func:`~shakerdesign.export.formats.read_command`).
    where : str
        The file's name in messages.

    Returns
    -------
    dict
        ``errors`` on every floor, ``passed`` and the ``problems`` found (the target errors
        recorded in the file against those re-simulated, ``max_rel_diff_to_recorded``).

    Examples
    --------
    A command re-simulated on its own job reproduces the errors it records; played at half
    its amplitude, it does not:

    >>> import dataclasses
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> job = sd.Job(name="toy", model=model, exciter=sd.HMD(200.0, 2),
    ...              load=sd.kanai_tajimi(4.0, 50.0, pga=0.05 * sd.G0, seed=1),
    ...              targets=["2:acceleration"], envelope_s=(1.0, 2.0))
    >>> signal = sd.design(**job).command_signal()
    >>> check = sd.verify_file(job, signal)
    >>> check["passed"], check["max_rel_diff_to_recorded"] < 1e-6
    (True, True)
    >>> sd.verify_file(job, signal.copy(data=0.5 * signal.data))["passed"]
    False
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


# Floor quantities verified and reported on every floor; a quantity a target names is added
# (velocity targets): verification is most of a design's time on a tall model.
DEFAULT_QUANTITIES = ("acceleration", "displacement")


def reported_quantities(targets, quantities=DEFAULT_QUANTITIES) -> tuple[str, ...]:
    """``quantities`` and every quantity ``targets`` name, in that order."""
    extra = [q for q in (parse_output(t)[1] for t in targets) if q not in quantities]
    return tuple(quantities) + tuple(dict.fromkeys(extra))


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


def replay_command(run: DesignResult, design: CommandDesign,
                   progress: Progress | None = None) -> DesignResult:
    """``run`` re-verified under another command on a grid that may start earlier and end later
    (``design.preroll_s``, ``design.postroll_s``): the record's load responses are ``run``'s.

    What the HMD plays through a fitted actuator is verified this way: the acceleration the
    actuator model predicts from the voltage, over the voltage's whole length.
    """
    progress = progress or Progress(quiet=True)
    n_rec, n_pre = design.n_record, design.n_preroll
    plant = run.exciter_plant
    with progress.step(f"verification of the played command ({design.command.size} samples)"):
        device_names = list(run.device)
        y_cmd = plant.simulate(design.command[None, :],
                               outputs=list(run.floor_outputs) + device_names)
        resp_cmd = y_cmd[: len(run.floor_outputs), n_pre : n_pre + n_rec]
        refs = [run.response_load] + ([run.response_band] if run.response_band is not None
                                      else [])
        errors, *rest = FloorErrors.compare_each(run.floor_outputs, resp_cmd, refs)
        device = dict(zip(device_names, y_cmd[len(run.floor_outputs):], strict=True))
    return replace(run, design=design, response_command=resp_cmd, device=device,
                   errors=errors, errors_band=rest[0] if rest else None)


def verify_command(model, exciter, load, design: CommandDesign, exciter_d: DiscretePlant,
                   floor_outputs, y_all, progress: Progress) -> DesignResult:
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
                        dict(progress.timings), None)
