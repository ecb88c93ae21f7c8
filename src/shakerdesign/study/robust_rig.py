"""A robust command that breaks the rig, refined within it (the scenario-limited refinement)
and played again on the robustness study's evaluation samples."""

from __future__ import annotations

import time

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.progress import Progress
from shakerdesign.study._sampling import design_player, played_on_samples


def robust_within_rig(result, nominal_run, refine, scenarios: dict,
                      progress: Progress) -> None:
    """The robust command of ``result``, which breaks its rig, refined within it and played
    again on the evaluation samples (in place).

    The refinement is the pipeline's scenario-limited one (``[refine]``'s keys, with
    ``scenarios``: the limits, less the rig's margin, held on the design model and on that
    many sampled buildings) started from the robust command. Its peaks and errors replace the
    unconstrained command's, whose largest peaks stay in ``robust_info``; when no command
    within the rig is found, the robust command is left as it is (reported outside the rig).

    Parameters
    ----------
    result : RobustnessResult
        The study, with its rig (``result.rig``) and the unconstrained robust command.
    nominal_run : DesignResult
        The design the study played (its grid, model, exciter and load).
    refine : RefineSpec or dict, optional
        The job's ``[refine]`` table (weights, knots, solver).
    scenarios : dict
        ``scenarios``, ``seed`` and the COVs (``freq_cov``, ``damping_cov`` or
        ``modes_file``) of the buildings the limits are held on.
    progress : Progress
        Where the refinement's lines go.

    Returns
    -------
    None
        ``result`` is updated: ``robust_command``, ``robust_errors``, ``peaks["robust"]`` and
        ``robust_info["within_rig"]``.
    """
    import copy
    from dataclasses import asdict, is_dataclass

    from shakerdesign.core.errors import SolverError
    from shakerdesign.core.limits import RigLimitError
    from shakerdesign.pipeline.policy import refine_within
    from shakerdesign.pipeline.verification import verify_command

    info = result.robust_info = dict(result.robust_info or {})
    assert result.robust_command is not None
    t = time.perf_counter()
    design = copy.copy(nominal_run.design)
    design.command = result.robust_command
    unrefined = verify_command(nominal_run.model, nominal_run.exciter, nominal_run.load, design,
                               nominal_run.exciter_plant, nominal_run.floor_outputs,
                               nominal_run.load_response_padded, progress)
    table = asdict(refine) if is_dataclass(refine) and not isinstance(refine, type) \
        else dict(refine or {})
    table = {**{k: v for k, v in table.items() if v is not None}, **scenarios}
    try:
        refined = refine_within(unrefined, result.rig, table, progress)
    except (RigLimitError, SolverError, InputError) as exc:
        info["within_rig"] = {"refined": False, "why": str(exc)}
        return
    command = refined.design.command
    player = design_player(nominal_run)
    errors, peaks = played_on_samples(player, result.samples.models, {"robust": command},
                                      progress)
    info["within_rig"] = {
        "refined": True, **{k: scenarios[k] for k in ("scenarios", "seed")},
        "freq_cov": scenarios.get("freq_cov"), "damping_cov": scenarios.get("damping_cov"),
        "modes_file": scenarios.get("modes_file"),
        "designed_on": (refined.refinement or {}).get("scenarios", {}).get("designed_on"),
        "unconstrained_peaks_max": {k: float(np.max(v))
                                    for k, v in result.peaks["robust"].items()},
        "design_model_peaks": {key: float(np.max(np.abs(refined.device[name])))
                               for key, name in (("force_peak_N", "force"),
                                                 ("stroke_peak_m", "stroke"),
                                                 ("velocity_peak_m_s", "stroke_velocity"))
                               if name in refined.device},
        "seconds": time.perf_counter() - t}
    info["note"] = (f"the robust command (designed on {info.get('n_samples')} samples) refined "
                    f"within the rig's limits on the design model and {scenarios['scenarios']} "
                    "other sampled buildings; its unconstrained peaks in within_rig")
    result.robust_command = command
    result.robust_errors, result.peaks["robust"] = errors["robust"], peaks["robust"]
    if "robust" in result.example:
        j = result.floor_outputs.index(result.example["output"])
        k = int(result.example["sample"])
        result.example["robust"] = player.play(result.samples.models[k], [command])[0].command[j]
    progress.say(f"robust command refined within the rig on {scenarios['scenarios']} sampled "
                 f"buildings ({info['within_rig']['seconds']:.2f} s)")
