"""Refinement of a designed command within the rig's limits (QP, :mod:`.drive.refine`).

Takes a :class:`~shakerdesign.pipeline.DesignResult`, refines its command with the job's limits
(force or HMD acceleration, stroke, rate; command zero at both ends, stroke and stroke velocity
back to zero), re-verifies it with the same simulator, and records in the run the limits, the
solver's status, iterations and times, the errors before and after, and what the obvious
alternatives (clipping and scaling the inverse-TF command to the same limits) achieve.

Full records: the QP is solved on knots every q samples (``decimate``, "auto" from the band of
the reference: q = fs / (2 · 1.25 · f_99), f_99 holding 99 % of its power, q ≤ 4) with the
plant discretised at q·Δt by first-order hold — exact for the command linear between knots,
which is how it is then played. The full-rate model checks every sample; if a limit is exceeded
(between knots, or by the modal truncation), the QP's limits shrink by the overshoot and it is
solved again, until the full model is within 0.05 % of every limit.
"""

from __future__ import annotations

import copy

import numpy as np

from .drive.refine import clip_command, refine_command, scale_command, scale_to_limits
from .errors import InputError, SolverError
from .pipeline import DesignResult, Progress, verify_command
from .plant import parse_output


def _target_errors(run: DesignResult) -> list[dict]:
    out = []
    for name in run.design.targets:
        floor, quantity = parse_output(name)
        out.append(run.errors.get(floor, quantity))
    return out


def _alternative(run: DesignResult, command: np.ndarray, progress) -> dict:
    design = copy.copy(run.design)
    design.command = command
    alt = verify_command(run.model, run.exciter, run.load, design, run.exciter_plant,
                         run.floor_outputs, _load_response(run), progress)
    act = alt.actuator_summary()
    return {"errors_target": _target_errors(alt), "force_peak_N": act["force_peak_N"],
            "stroke_peak_m": act["stroke_peak_m"],
            "command_peak": act["command_peak"]}


def _load_response(run: DesignResult) -> np.ndarray:
    # verify_command only reads the record part (and the post-roll for errors_band).
    return run.load_response_padded


def refine_run(run: DesignResult, spec: dict, progress: Progress | None = None) -> DesignResult:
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
    q = spec.get("decimate", "auto")
    q = choose_decimation(d.reference, d.fs) if q == "auto" else int(q)
    if q < 1:
        raise InputError(f"refinement: decimate = {q}; expected a whole number >= 1 or 'auto'")
    coarse = plant if q == 1 else run.exciter.couple(run.model).discretize(q / d.fs)
    n = d.command.size
    knots = np.arange(0, n, q)
    settings = {"eps_abs": 1e-5, "eps_rel": 1e-5} if q > 1 else {}
    if q > 1:
        # OSQP's ADMM converges on these problems with the per-sample weight 1/N (see
        # refine.SMALL_N: the small-record weight 10 stalls here, on records long or short)
        settings["objective_weight"] = 1.0 / knots.size
    settings.update(spec.get("solver_settings") or {})
    shrink = {"command": 1.0, "stroke": 1.0}
    attempts, result, refined, warm = [], None, None, d.command[knots]
    # The QP sees the command at the knots (FOH at q·dt is exact for the piecewise-linear
    # command between them); the full model then checks every sample, and the QP's limits
    # shrink by the overshoot until the full model is within 0.05 % of each limit.
    for _ in range(8):
        with progress.step(f"QP refinement ({knots.size} knots, 1/{q} of {n} samples, "
                           f"limits x{shrink['command']:.4f} / x{shrink['stroke']:.4f})"):
            result = refine_command(
                coarse.Ad, coarse.Bd, coarse.Cd[rows], coarse.Dd[rows], d.reference[:, knots],
                dt=q / d.fs, weights=weights, u_init=warm,
                u_max=None if u_max is None else u_max * shrink["command"],
                rate_max=spec.get("max_rate_N_s"),
                bounded_outputs=[(nm, coarse.Cd[srow], coarse.Dd[srow], lim * shrink["stroke"])
                                 for nm, _, _, lim in bounded],
                zero_end_outputs=[(nm, coarse.Cd[coarse.outputs.index(nm)],
                                   coarse.Dd[coarse.outputs.index(nm)]) for nm, _, _ in zero_end],
                solver_settings=settings if spec.get("solver", "OSQP") == "OSQP"
                else spec.get("solver_settings"), method=spec.get("method_qp", "auto"),
                solver=spec.get("solver", "OSQP"),
                progress=False if progress.quiet else None,
            )
        u = np.interp(np.arange(n), knots, result.u)
        u[knots[-1]:] = 0.0  # the QP ends at zero on the last knot
        refined_design = copy.copy(d)
        refined_design.command = u
        refined = verify_command(run.model, run.exciter, run.load, refined_design, plant,
                                 run.floor_outputs, _load_response(run), progress)
        ratios = {}
        if u_max is not None:
            ratios["command"] = float(np.max(np.abs(u)) / u_max)
        if s_max is not None:
            ratios["stroke"] = float(np.max(np.abs(refined.device["stroke"])) / s_max)
        over = max(ratios.values())
        attempts.append({"limit_shrink": dict(shrink), "peak_over_limit": ratios,
                         "iterations": result.iterations, "solve_time_s": result.solve_time_s})
        if over <= 1.0:
            break
        for key, ratio in ratios.items():
            if ratio > 1.0:
                shrink[key] = shrink[key] / ratio * (1 - 5e-4)
        warm = result.u
    else:
        raise SolverError(f"refinement: the refined command still exceeds a limit by "
                          f"{100 * (over - 1):.3f} % after {len(attempts)} solves "
                          f"(decimate = {q}); try decimate = 1 or tighter solver eps")
    before = _target_errors(run)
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
        "method": "qp", "limits": limits, **result.to_dict(), "decimate": q,
        "attempts": attempts, "iterations": int(sum(a["iterations"] for a in attempts)),
        "solve_time_s": float(sum(a["solve_time_s"] for a in attempts)),
        "errors_target_before": before, "errors_target_after": _target_errors(refined),
        "alternatives": alternatives,
    }
    refined.timings.update(progress.timings)
    return refined


def choose_decimation(reference: np.ndarray, fs: float, *, energy: float = 0.99,
                      margin: float = 1.25, q_max: int = 4) -> int:
    """Knot spacing (in samples) for the QP: the largest q ≤ ``q_max`` whose Nyquist rate
    fs/(2q) is ``margin`` above the frequency holding ``energy`` of the reference's power."""
    power = np.sum(np.abs(np.fft.rfft(reference, axis=-1)) ** 2, axis=0)
    if power.sum() == 0:
        return 1
    freq = np.fft.rfftfreq(reference.shape[-1], 1.0 / fs)
    band = freq[min(np.searchsorted(np.cumsum(power) / power.sum(), energy), freq.size - 1)]
    if band <= 0:
        return q_max
    return int(np.clip(np.floor(fs / (2 * margin * band)), 1, q_max))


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
