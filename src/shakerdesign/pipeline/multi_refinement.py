"""``[refine]`` of a multi-exciter job: every exciter's command refined within its own rig.

A thin wrapper over :func:`shakerdesign.drive.refine.multi.refine_exciters_to_limits`: the
design's band-limited targets on the command's time axis are the reference, its target
weights the weights, its rest-corrected commands the warm start (returned unchanged when they
already fit every rig). The refined commands' floor responses are predicted on the design's
DFT grid as the design's own (:class:`~shakerdesign.verify.player.DFTResponse`), so every
floor's error before and after compares like with like; the caller then plays them on the
full model and checks each exciter against its rig.

The job's ``[refine]`` table (:mod:`shakerdesign.jobs.multi`) gives the options; the limits
are each exciter's own rig file's.
"""

from __future__ import annotations

from dataclasses import replace

from shakerdesign.core.progress import Progress
from shakerdesign.drive.mimo import MimoDesign
from shakerdesign.drive.refine import RefineOptions
from shakerdesign.drive.refine.multi import (
    ExciterLimitProblem,
    ExciterRefinement,
    refine_exciters_to_limits,
)
from shakerdesign.model.exciter_array import couple_exciters
from shakerdesign.verify.player import DFTResponse


def refine_design(design: MimoDesign, model, rigs, options: RefineOptions,
                  progress: Progress | None = None) -> tuple[MimoDesign, dict, ExciterRefinement]:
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
    problem = ExciterLimitProblem(plant, fs, design.result.target_grid, design.targets,
                                  design.labels, design.exciters, weights=design.weights,
                                  u_init=design.commands, envelope_s=design.options.envelope_s,
                                  full=full)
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
    return refined, record, er
