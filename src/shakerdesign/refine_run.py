"""Refinement of a designed command within the rig's limits (QP, :mod:`.design.refine`).

Takes a :class:`~shakerdesign.pipeline.DesignRun`, refines its command with the job's limits
(force or HMD acceleration, stroke, rate; command zero at both ends, stroke and stroke velocity
back to zero), re-verifies it with the same simulator, and records in the run the limits, the
solver's status, iterations and times, the errors before and after, and what the obvious
alternatives (clipping and scaling the inverse-TF command to the same limits) achieve.
"""

from __future__ import annotations

import copy

import numpy as np

from .design.refine import clip_command, refine_command, scale_command, scale_to_limits
from .errors import InputError
from .pipeline import DesignRun, Progress, verify_command
from .plant import parse_output


def _target_errors(run: DesignRun) -> list[dict]:
    out = []
    for name in run.design.targets:
        floor, quantity = parse_output(name)
        out.append(run.errors.get(floor, quantity))
    return out


def _alternative(run: DesignRun, command: np.ndarray, progress) -> dict:
    design = copy.copy(run.design)
    design.command = command
    alt = verify_command(run.model, run.exciter, run.load, design, run.exciter_plant,
                         run.floor_outputs, _load_response(run), progress)
    act = alt.actuator_summary()
    return {"errors_target": _target_errors(alt), "force_peak_N": act["force_peak_N"],
            "stroke_peak_m": act["stroke_peak_m"],
            "command_peak": act["command_peak"]}


def _load_response(run: DesignRun) -> np.ndarray:
    # verify_command only reads the record part (and the post-roll for errors_band).
    return run.extra["_y_all"]


def refine_run(run: DesignRun, spec: dict, progress: Progress | None = None) -> DesignRun:
    """Refine ``run``'s command by QP with the limits in ``spec`` (see module doc)."""
    progress = progress or Progress(quiet=True)
    d = run.design
    plant = run.exciter_plant
    is_hmd = run.exciter.command_unit == "m/s^2"
    u_max = spec.get("max_accel_m_s2") if is_hmd else spec.get("max_force_N")
    if is_hmd and u_max is None and spec.get("max_force_N") is not None:
        u_max = spec["max_force_N"] / run.exciter.mass_kg
    s_max = spec.get("max_stroke_m")
    if u_max is None and s_max is None:
        raise InputError("refinement: give at least a force (or HMD acceleration) or a stroke "
                         "limit (--max-force / --max-stroke)")
    rows = plant.rows(d.targets)
    weights = d.weights
    if spec.get("weights"):
        weights = _parse_weights(spec["weights"], d.targets)
    srow = plant.rows(["stroke"])[0]
    vrow = plant.rows(["stroke_velocity"])[0]
    bounded = [] if s_max is None else [("stroke", plant.Cd[srow], plant.Dd[srow], s_max)]
    zero_end = [("stroke", plant.Cd[srow], plant.Dd[srow]),
                ("stroke_velocity", plant.Cd[vrow], plant.Dd[vrow])]
    with progress.step(f"QP refinement ({d.command.size} samples)"):
        result = refine_command(
            plant.Ad, plant.Bd, plant.Cd[rows], plant.Dd[rows], d.reference, dt=1.0 / d.fs,
            weights=weights, u_init=d.command, u_max=u_max, rate_max=spec.get("max_rate_N_s"),
            bounded_outputs=bounded, zero_end_outputs=zero_end,
            solver_settings=spec.get("solver_settings"), method=spec.get("method_qp", "auto"),
            progress=False if progress.quiet else None,
        )
    before = _target_errors(run)
    refined_design = copy.copy(d)
    refined_design.command = result.u
    refined = verify_command(run.model, run.exciter, run.load, refined_design, plant,
                             run.floor_outputs, _load_response(run), progress)
    limits = {"max_command": u_max, "max_stroke_m": s_max,
              "max_rate_per_s": spec.get("max_rate_N_s")}
    peaks = {"command": float(np.max(np.abs(d.command))),
             "stroke": float(np.max(np.abs(run.device["stroke"])))}
    lims = {k: v for k, v in (("command", u_max), ("stroke", s_max)) if v is not None}
    factor = scale_to_limits(d.command, {k: peaks[k] for k in lims}, lims)
    alternatives = {}
    with progress.step("clipped and scaled alternatives"):
        if u_max is not None:
            alternatives["clipped"] = _alternative(run, clip_command(d.command, u_max), progress)
        alternatives["scaled"] = dict(_alternative(run, scale_command(d.command, factor),
                                                   progress), factor=factor)
    refined.refinement = {
        "method": "qp", "limits": limits, **result.to_dict(),
        "errors_target_before": before, "errors_target_after": _target_errors(refined),
        "alternatives": alternatives,
    }
    refined.extra = dict(run.extra)
    refined.timings.update(progress.timings)
    return refined


def _parse_weights(text, targets) -> list[float]:
    if isinstance(text, dict):
        items = list(text.items())
    else:
        items = []
        for part in str(text).split(","):
            try:
                fl, w = part.split(":")
                items.append((int(fl), float(w)))
            except ValueError:
                raise InputError(f"--weights {text!r}: expected FLOOR:WEIGHT,...") from None
    weights = []
    for name in targets:
        floor, _ = parse_output(name)
        match = [float(w) for f, w in items if int(f) == floor]
        weights.append(match[0] if match else 1.0)
    return weights
