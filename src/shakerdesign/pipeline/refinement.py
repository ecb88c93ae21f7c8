"""Refinement of a designed run within the rig's limits: a thin wrapper over
:func:`shakerdesign.drive.refine.refine_to_limits`.

Takes a :class:`~shakerdesign.pipeline.DesignResult` and a job's ``[refine]`` table, refines the
command (or returns the unrefined one at once when it already fits), re-verifies it with the
same simulator, and records in the run the limits, the solver's status, iterations, times and
peak memory, the errors before and after on every tracked output (targets weighted over floors
and quantities), and what the obvious alternatives (clipping and scaling the inverse-TF command
to the same limits) achieve.

``[refine]`` keys: ``method = "qp"``; the exciter, rate and ramp limits of a rig
(:func:`~shakerdesign.core.limits.limits_from_table`; the rig's own override them);
``weights`` ("FLOOR:WEIGHT,..." for the design's quantity, "QUANTITY:FLOOR:WEIGHT,..." or
"FLOOR:QUANTITY:WEIGHT,..." for any output, or a table output -> weight); ``decimate``;
``solver`` ("auto": CLARABEL, OSQP should it fail; or "OSQP", "CLARABEL"), ``solver_settings``
(OSQP settings, and ``objective_weight``), ``method_qp`` ("sparse" or "dense");
``scenarios`` (how many buildings sampled from the identification's uncertainty the limits are
also held on: the modal COVs ``freq_cov``, ``damping_cov``, or a ``modes_file``'s, with ``seed``)
and ``check_scenarios`` (how many other sampled buildings the result is checked on).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import scipy.fft as sfft

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import (
    REFINE_LIMIT_KEYS,
    RigProfile,
    limits_from_table,
    refinement_record,
)
from shakerdesign.core.progress import Progress
from shakerdesign.drive.inverse import design_gain, pad_target
from shakerdesign.drive.refine import (
    LimitProblem,
    RefineOptions,
    SolverSettings,
    clip_command,
    refine_to_limits,
    scale_command,
    scale_to_limits,
)
from shakerdesign.model.plant import building_plant, parse_output
from shakerdesign.pipeline.result import DesignResult
from shakerdesign.pipeline.verification import verify_command
from shakerdesign.verify.metrics import FloorErrors

QUANTITIES = ("acceleration", "relative_acceleration", "velocity", "displacement")
SPEC_KEYS = {"method", "weights", "decimate", "solver", "solver_settings", "method_qp",
             "scenarios", "freq_cov", "damping_cov", "seed", "modes_file", "check_scenarios"}
#: Modal COVs of the scenario buildings unless given (the robustness study's defaults).
SCENARIO_FREQ_COV, SCENARIO_DAMPING_COV = 0.01, 0.2


def scenario_models(model, spec: dict, n: int, seed: int) -> list:
    """``n`` buildings sampled around ``model`` with the COVs of ``spec`` (``freq_cov``,
    ``damping_cov``, or a ``modes_file``'s), from ``seed``."""
    from shakerdesign.model.building import modal_analysis
    from shakerdesign.model.uncertainty import modal_uncertainty, sample_buildings

    if n <= 0:
        return []
    cov = modal_uncertainty(modal_analysis(model).omega.size,
                            spec.get("freq_cov", SCENARIO_FREQ_COV),
                            spec.get("damping_cov", SCENARIO_DAMPING_COV),
                            modes_file=spec.get("modes_file"))
    return sample_buildings(model, cov, n, np.random.default_rng(seed)).models


def scenario_check(run: DesignResult, models, rig: RigProfile) -> dict:
    """The share of ``models`` (other buildings) on which ``run``'s command stays within each
    exciter limit of ``rig`` (and within it less its margin), with the worst peak."""
    limits = rig.exciter_limits()
    plants = [run.exciter.couple(m).discretize(1.0 / run.design.fs) for m in models]
    names = [lim.output for lim in limits if lim.output in run.exciter_plant.outputs]
    peaks = np.array([[np.max(np.abs(y)) for y in p.simulate(run.design.command[None, :],
                                                           outputs=names)] for p in plants]) \
        if plants and names else np.zeros((0, len(names)))
    out = {}
    for lim in limits:
        if lim.output not in names:
            continue
        col = peaks[:, names.index(lim.output)]
        limit, allowed = float(getattr(rig, lim.key)), float(rig.allowed(lim) or 0.0)
        out[lim.name] = {"limit": limit, "allowed": allowed, "unit": lim.unit,
                         "share_within_limit": float(np.mean(col <= limit)) if col.size else None,
                         "share_within_allowed": float(np.mean(col <= allowed))
                         if col.size else None,
                         "worst_peak": float(col.max()) if col.size else None}
    return {"buildings": len(models), "limits": out}



def _verify(run: DesignResult, command: np.ndarray, progress) -> DesignResult:
    """The one call into the pipeline: ``run`` re-verified under another command."""
    design = copy.copy(run.design)
    design.command = command
    return verify_command(run.model, run.exciter, run.load, design, run.exciter_plant,
                          run.floor_outputs, run.load_response_padded, progress)


def parse_weights(text, targets: list[str], dofs) -> dict[str, float]:
    """Output name -> weight from ``[refine].weights`` (see the module doc).

    A plain ``FLOOR:WEIGHT`` weighs the design's target quantity on that floor (the first
    target's quantity for a floor the design does not target); outputs not named keep weight
    1 if they are design targets. Floors the model does not have, unknown quantities and
    negative weights are refused.
    """
    default_q = parse_output(targets[0])[1]
    target_q = {parse_output(t)[0]: parse_output(t)[1] for t in targets}
    items: list[tuple[str, Any]] = []
    if isinstance(text, dict):
        items = [(str(k), v) for k, v in text.items()]
    else:
        for part in str(text).split(","):
            part = part.strip()
            if not part:
                continue
            key, _, w = part.rpartition(":")
            if not key:
                raise InputError(f"refine weights {text!r}: entry {part!r}; expected "
                                 "FLOOR:WEIGHT or QUANTITY:FLOOR:WEIGHT")
            items.append((key, w))
    out = {t: 1.0 for t in targets}
    for key, w in items:
        bits = key.split(":")
        try:
            if len(bits) == 1:
                floor = int(bits[0])
                quantity = target_q.get(floor, default_q)
            else:
                floor, quantity = parse_output(key)
        except (ValueError, InputError):
            raise InputError(f"refine weights: {key!r}; expected FLOOR or QUANTITY:FLOOR with "
                             f"QUANTITY one of {', '.join(QUANTITIES)}") from None
        if quantity not in QUANTITIES:
            raise InputError(f"refine weights: {key!r}: quantity {quantity!r}; expected one of "
                             f"{', '.join(QUANTITIES)}")
        if floor not in list(dofs):
            raise InputError(f"refine weights: floor {floor} does not exist; the model's floors "
                             f"are {min(dofs)} ... {max(dofs)}")
        try:
            weight = float(w)
        except (TypeError, ValueError):
            raise InputError(f"refine weights: {key!r} = {w!r}; expected a number >= 0") from None
        if not (np.isfinite(weight) and weight >= 0):
            raise InputError(f"refine weights: {key!r} = {w!r}; expected a number >= 0")
        out[f"{quantity}:{floor}"] = weight
    if not any(v > 0 for v in out.values()):
        raise InputError(f"refine weights {text!r}: every weight is 0; expected one > 0")
    return out


def _load_responses(run: DesignResult, names: list[str]) -> np.ndarray:
    """Load responses (record + post-roll) of ``names``: from the run where it has them,
    else simulated on the bare building under the same load."""
    y_all = run.load_response_padded
    have = [n for n in names if n in run.floor_outputs]
    need = [n for n in names if n not in run.floor_outputs]
    out = np.zeros((len(names), y_all.shape[1]))
    for n in have:
        out[names.index(n)] = y_all[run.floor_outputs.index(n)]
    if need:
        load = run.load
        target = building_plant(run.model, load.kind, load.floors).select(need)
        n_post = y_all.shape[1] - load.n_samples
        padded = np.concatenate([load.data, np.zeros((load.data.shape[0], n_post))], axis=1)
        y = target.discretize(1.0 / run.design.fs).simulate(padded)
        for i, n in enumerate(need):
            out[names.index(n)] = y[i]
    return out


def _reference(run: DesignResult, names: list[str], y_load: np.ndarray) -> np.ndarray:
    """Band-limited targets of ``names`` on the command's grid (pre-roll to post-roll), the
    same construction as the design's own reference."""
    d = run.design
    rows = [d.targets.index(n) for n in names if n in d.targets]
    if len(rows) == len(names) and d.reference is not None:
        return d.reference[rows]
    nfft, n_trial = d.info["nfft"], d.info["n_grid_preroll"]
    n_rec, n_post = d.n_record, int(round(d.postroll_s * d.fs))
    pad = pad_target(y_load[:, :n_rec], y_load[:, n_rec:], n_trial, n_post, nfft, d.fs,
                     d.envelope_shape)
    G = design_gain(2 * np.pi * sfft.rfftfreq(nfft, 1.0 / d.fs), d.bands_rad_s, d.band_limit)
    banded = sfft.irfft(G * sfft.rfft(pad, axis=-1), n=nfft, axis=-1)
    start = n_trial - d.n_preroll
    return banded[:, start : start + d.command.size]


def _errors(run: DesignResult, names: list[str], y_load: np.ndarray) -> list[dict]:
    """Errors (Eqs. 3.8, 3.9, 3.23, relative RMS) of ``names`` under the run's command."""
    if all(n in run.floor_outputs for n in names):
        return [dict(run.errors.get(*parse_output(n))) for n in names]
    d = run.design
    sub = run.exciter_plant
    y_cmd = sub.simulate(d.command[None, :])[sub.rows(names), d.n_preroll:d.n_preroll
                                              + d.n_record]
    return FloorErrors.compare(names, y_cmd, y_load[:, : d.n_record]).to_list()


def _alternative(run: DesignResult, command: np.ndarray, names: list[str],
                 y_load: np.ndarray) -> dict:
    """Target errors and peaks of another command (one simulation of the coupled model)."""
    d, plant = run.design, run.exciter_plant
    y = plant.simulate(command[None, :])
    y_t = y[plant.rows(names), d.n_preroll : d.n_preroll + d.n_record]
    peak = {nm: float(np.max(np.abs(y[plant.outputs.index(nm)]))) for nm in ("force", "stroke")}
    return {"errors_target": FloorErrors.compare(names, y_t, y_load[:, : d.n_record]).to_list(),
            "force_peak_N": peak["force"], "stroke_peak_m": peak["stroke"],
            "command_peak": float(np.max(np.abs(command)))}


def options_from_spec(spec: dict) -> RefineOptions:
    solver = str(spec.get("solver", "auto"))
    solver = solver if solver == "auto" else solver.upper()
    settings = dict(spec.get("solver_settings") or {})
    weight = settings.pop("objective_weight", None)
    return RefineOptions(method=str(spec.get("method_qp", "sparse")),
                         decimate=spec.get("decimate", "auto"),
                         solver=SolverSettings(solver, settings, weight))


def refine_run(run: DesignResult, spec: dict, progress: Progress | None = None, *,
               limits: RigProfile | None = None) -> DesignResult:
    """Refine ``run``'s command within the limits in ``spec`` and ``limits`` (the rig's, over
    the table's; see the module doc)."""
    progress = progress or Progress(quiet=True)
    table_limits, options = limits_from_table(spec)
    unknown = sorted(set(options) - SPEC_KEYS)
    if unknown:
        raise InputError(f"[refine].{unknown[0]}: unknown key; expected one of "
                         f"{', '.join(sorted(SPEC_KEYS | REFINE_LIMIT_KEYS))}")
    method = str(spec.get("method", "qp")).lower()
    if method != "qp":
        raise InputError(f"[refine].method = {spec.get('method')!r}: only 'qp' is implemented")
    d = run.design
    limits = table_limits.over(limits)
    weights = parse_weights(spec["weights"], d.targets, run.model.dofs) if spec.get("weights") \
        else dict(zip(d.targets, d.weights, strict=True))
    names = list(weights)
    y_load = _load_responses(run, names)
    reference = _reference(run, names, y_load)
    before = _errors(run, names, y_load)

    plant = run.exciter.couple(run.model)
    n_scen, seed = int(spec.get("scenarios", 0) or 0), int(spec.get("seed", 0) or 0)
    models = scenario_models(run.model, spec, n_scen, seed)
    # the QP's own lines, printed through the caller's stream and kept as the refinement's log
    log = Progress(quiet=progress.quiet, stream=progress.stream)
    with progress.step("QP refinement"):
        problem = LimitProblem(plant, d.fs, reference, names,
                               command_unit=run.exciter.command_unit,
                               device_mass_kg=run.exciter.mass_kg,
                               weights=[weights[n] for n in names], u_init=d.command,
                               envelope_s=d.envelope_s, full=run.exciter_plant,
                               exciter_floor=run.exciter.floor,
                               scenarios=tuple(run.exciter.couple(m).discretize(1.0 / d.fs)
                                               for m in models))
        lr = refine_to_limits(problem, limits, options=options_from_spec(spec), progress=log)
    refined = _verify(run, lr.command, progress) if (lr.refined or lr.rest is not None) \
        else copy.copy(run)
    u_max = lr.limits.get("command")
    s_max = lr.limits.get("stroke")
    alternatives = {}
    if lr.refined:
        peaks = {"command": float(np.max(np.abs(d.command))),
                 "stroke": float(np.max(np.abs(run.device["stroke"]))),
                 "stroke_velocity": float(np.max(np.abs(run.device["stroke_velocity"])))}
        lims = {k: v for k, v in lr.limits.items() if k in peaks}
        factor = scale_to_limits(d.command, peaks, lims)
        with progress.step("clipped and scaled alternatives"):
            cands = {"scaled": scale_command(d.command, factor)}
            if u_max is not None:
                cands["clipped"] = clip_command(d.command, u_max)
            for name, cmd in cands.items():
                alternatives[name] = _alternative(run, cmd, names, y_load)
            alternatives["scaled"]["factor"] = factor
    report = {
        "method": "qp", "refined": lr.refined,
        "limits": refinement_record(u_max, s_max, lr.limits.get("stroke_velocity"),
                                    lr.limits.get("rate"), d.command_unit),
        "weights": weights,
        **(lr.result.to_dict() if lr.result is not None else {"status": "not needed"}),
        **{k: v for k, v in lr.to_dict().items() if k not in ("qp", "limits")},
        "errors_target_before": before, "errors_target_after": _errors(refined, names, y_load),
        "alternatives": alternatives, "log": log.notes,
    }
    if models:
        n_check = int(spec.get("check_scenarios", 0) or 0)
        report["scenarios"] = {
            "freq_cov": spec.get("freq_cov", SCENARIO_FREQ_COV),
            "damping_cov": spec.get("damping_cov", SCENARIO_DAMPING_COV),
            "modes_file": spec.get("modes_file"), "seed": seed,
            "designed_on": scenario_check(refined, models, limits),
            "checked_on": scenario_check(refined, scenario_models(
                run.model, spec, n_check, seed + 1), limits) if n_check else None,
            "checked_seed": seed + 1 if n_check else None}
    refined.refinement = report
    refined.refinement_state = lr  # the LimitRefinement (a frontier's ``previous``)
    refined.unrefined = run  # what the refinement figure compares with
    refined.timings = dict(run.timings)
    refined.timings.update(progress.timings)
    return refined
