"""``[refine]`` of a multi-exciter job: every exciter's command refined within its own rig.

A thin wrapper over :func:`shakerdesign.drive.refine.multi.refine_exciters_to_limits`: the
design's band-limited targets on the command's time axis are the reference, its target
weights the weights, its rest-corrected commands the warm start (returned unchanged when they
already fit every rig). The refined commands' floor responses are predicted on the design's
DFT grid as the design's own (:class:`~shakerdesign.verify.player.DFTResponse`), so every
floor's error before and after compares like with like; the caller then plays them on the
full model and checks each exciter against its rig.

The job's ``[refine]`` table (:mod:`shakerdesign.jobs.multi`) gives the options; the limits
are each exciter's own rig file's. Its ``scenarios`` (with ``freq_cov``, ``damping_cov`` or a
``modes_file``'s COVs, and ``seed``: the single-exciter job's keys,
:func:`~shakerdesign.pipeline.refinement.scenario_models`) hold every exciter's limits on that
many sampled buildings too, and ``check_scenarios`` checks the result on as many others
(seed + 1): per exciter and limit, the share of them within the limit and within it less the
margin (:func:`scenario_check`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shakerdesign.core.progress import Progress
from shakerdesign.drive.mimo import MimoDesign
from shakerdesign.drive.refine import RefineOptions
from shakerdesign.drive.refine.multi import (
    ExciterLimitProblem,
    ExciterRefinement,
    refine_exciters_to_limits,
)
from shakerdesign.model.exciter_array import couple_exciters, device_output
from shakerdesign.pipeline.refinement import (
    SCENARIO_DAMPING_COV,
    SCENARIO_FREQ_COV,
    scenario_models,
)
from shakerdesign.verify.multi_player import played_responses
from shakerdesign.verify.player import DFTResponse


def _coupled(models, design: MimoDesign) -> tuple:
    """Every exciter of ``design`` on each of ``models``, discretised at its sample rate."""
    return tuple(couple_exciters(m, design.exciters, design.labels).discretize(1.0 / design.fs)
                 for m in models)


def scenario_check(design: MimoDesign, models, rigs, model_peaks: dict | None = None) -> dict:
    """Per exciter and limit of its rig, the share of ``models`` (other buildings) on which
    ``design``'s commands stay within the limit and within it less the margin, the worst peak,
    and (given ``model_peaks``, label -> output -> peak on the design model) the share of the
    limit the model uses.

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> from shakerdesign.drive.mimo import design_mimo
    >>> from shakerdesign.core.limits import STROKE
    >>> model = sd.shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    >>> t = np.arange(500) / 50.0
    >>> load = sd.Load("ground", 1e-4 * np.sin(2 * np.pi * t) * np.sin(np.pi * t / 10), 50.0)
    >>> design = design_mimo(model, [sd.LMS(200.0, 1), sd.LMS(200.0, 2)], load,
    ...                      ["acceleration:1", "acceleration:2"])
    >>> others = scenario_models(model, {}, 5, seed=1)
    >>> rig = sd.RigProfile(**{STROKE.key: 3.0})
    >>> check = scenario_check(design, others, [rig, None])
    >>> check["buildings"], sorted(check["exciters"]), check["exciters"]["lms1"]["stroke"][
    ...     "share_within_limit"]
    (5, ['lms1'], 1.0)
    """
    names = [device_output(lim.output, label) for label, rig in zip(design.labels, rigs,
                                                                     strict=True)
             if rig is not None for lim in rig.exciter_limits()]
    # one simulation per building of every limited output: (buildings, outputs) peaks
    table = np.array([np.max(np.abs(p.simulate(design.commands, outputs=names)), axis=1)
                      for p in _coupled(models, design)]).reshape(len(models), len(names))
    out: dict = {}
    for label, rig in zip(design.labels, rigs, strict=True):
        if rig is None:
            continue
        rows = {}
        for lim in rig.exciter_limits():
            peaks = table[:, names.index(device_output(lim.output, label))]
            limit, allowed = float(getattr(rig, lim.key)), float(rig.allowed(lim) or 0.0)
            row = {"limit": limit, "allowed": allowed, "unit": lim.unit,
                   "share_within_limit": float(np.mean(peaks <= limit)) if peaks.size else None,
                   "share_within_allowed": float(np.mean(peaks <= allowed))
                   if peaks.size else None,
                   "worst_peak": float(peaks.max()) if peaks.size else None}
            if model_peaks is not None and lim.output in model_peaks.get(label, {}):
                row["model_peak"] = model_peaks[label][lim.output]
                row["model_used_of_limit"] = model_peaks[label][lim.output] / limit
            rows[lim.name] = row
        out[label] = rows
    return {"buildings": len(models), "exciters": out}


def _model_peaks(design: MimoDesign, model) -> dict:
    """Label -> device output -> its peak on the design model, between the samples too (as
    the summary's rig margins take it)."""
    play = played_responses(model, design.exciters, design.commands, design.fs, [],
                            design.labels)
    return {lb: {q: play.peak(lb, q)[0]
                 for q in ("force", "stroke", "stroke_velocity", "device_acceleration")}
            for lb in design.labels}


def refine_design(design: MimoDesign, model, rigs, options: RefineOptions,
                  progress: Progress | None = None, scenarios: dict | None = None) \
        -> tuple[MimoDesign, dict, ExciterRefinement]:
    """``design``'s commands refined within ``rigs`` (see the module doc).

    Parameters
    ----------
    design : MimoDesign
        The design, its commands at rest (the warm start).
    model : BuildingModel
        The design model.
    rigs : sequence of RigProfile or None
        One per exciter (None: unlimited).
    options : RefineOptions
    progress : Progress, optional
    scenarios : dict, optional
        ``scenarios``, ``freq_cov``, ``damping_cov``, ``modes_file``, ``seed`` and
        ``check_scenarios`` of the job's ``[refine]`` (see the module doc; None: the design
        model only).

    Returns
    -------
    (MimoDesign, dict, ExciterRefinement)
        The design with the refined commands and their predicted floors, the refinement's
        record (``summary.json``'s ``refinement``), and the kernel's result.
    """
    progress = progress or Progress(quiet=True)
    fs = design.fs
    plant = couple_exciters(model, design.exciters, design.labels)
    full = plant.discretize(1.0 / fs)
    log = Progress(quiet=progress.quiet, stream=progress.stream)
    spec = dict(scenarios or {})
    n_scen, seed = int(spec.get("scenarios", 0) or 0), int(spec.get("seed", 0) or 0)
    models = scenario_models(model, spec, n_scen, seed)
    problem = ExciterLimitProblem(plant, fs, design.result.target_grid, design.targets,
                                  design.labels, design.exciters, weights=design.weights,
                                  u_init=design.commands, envelope_s=design.options.envelope_s,
                                  full=full, scenarios=_coupled(models, design))
    with progress.step("QP refinement of every exciter within its rig"):
        er = refine_exciters_to_limits(problem, rigs, options=options,
                                       progress=log)
    refined = design
    if er.refined:
        predicted = DFTResponse(full, list(design.outputs), er.commands.shape[1])(er.commands)
        refined = replace(design, result=replace(design.result, commands=er.commands),
                          predicted=predicted)
    record = {"method": "qp", **er.to_dict(),
              "rel_rms_before": design.rel_rms, "rel_rms_after": refined.rel_rms,
              "rel_rms_band_before": design.rel_rms_band,
              "rel_rms_band_after": refined.rel_rms_band,
              "floors_rel_rms_before": design.floor_rel_rms(),
              "floors_rel_rms_after": refined.floor_rel_rms(),
              "peaks_before": er.peaks_before, "log": log.notes}
    if models:
        n_check = int(spec.get("check_scenarios", 0) or 0)
        peaks = _model_peaks(refined, model)
        with progress.step(f"every exciter checked on {n_check} other sampled buildings"):
            checked = scenario_check(refined, scenario_models(model, spec, n_check, seed + 1),
                                     rigs, peaks) if n_check else None
        record["scenarios"] = {
            "freq_cov": spec.get("freq_cov", SCENARIO_FREQ_COV),
            "damping_cov": spec.get("damping_cov", SCENARIO_DAMPING_COV),
            "modes_file": spec.get("modes_file"), "seed": seed,
            "designed_on": scenario_check(refined, models, rigs, peaks),
            "checked_on": checked, "checked_seed": seed + 1 if n_check else None}
    return refined, record, er
