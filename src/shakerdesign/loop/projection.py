"""A drive projected onto what the rig can play: the refinement QP on a given start and reference.

The loop's drives come from measured errors, not from the design, so before a drive is played
it is brought within the rig's limits by the refinement QP
(:func:`shakerdesign.pipeline.refinement.refine_run`) run on the design with that drive as its
command and a chosen reference as what the targets should do.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shakerdesign.core.limits import ACCELERATION, FORCE, STROKE
from shakerdesign.core.progress import Progress

#: The rig's limits the loop honours (from the job's ``[rig]``, inline or its ``file``).
LIMIT_KEYS = (STROKE.key, ACCELERATION.key, FORCE.key)
#: The rig's ramps the projection holds besides the limits (the QP's ramp envelope).
RAMP_KEYS = ("ramp_in_s", "ramp_out_s")
_DEVICE_OUTPUTS = ("stroke", "stroke_velocity", "device_acceleration", "force")


def rig_limits(rig) -> dict:
    """The exciter limits of a :class:`~shakerdesign.core.limits.RigProfile` (or None) less
    its margin: SI keys of :data:`LIMIT_KEYS`, empty without a rig."""
    if rig is None:
        return {}
    return {lim.key: float(rig.allowed(lim)) for lim in (STROKE, ACCELERATION, FORCE)
            if getattr(rig, lim.key, None) is not None}


def with_ramps(limits: dict, rig) -> dict:
    """``limits`` and the rig's ramps (:data:`RAMP_KEYS`, when set) for the projection."""
    out = dict(limits)
    for key in RAMP_KEYS:
        if rig is not None and getattr(rig, key, None):
            out[key] = float(getattr(rig, key))
    return out


def refine_toward(run, reference: np.ndarray, limits: dict, progress: Progress | None = None,
                  start=None):
    """The refinement QP on ``run``'s model and plant tracking a reference within limits.

    Parameters
    ----------
    run : DesignResult
        Its model, plant and design grid are used (one with another model works too).
    reference : (p, n_cmd) ndarray
        What the targets should do, on the drive's grid.
    limits : dict
        By :class:`~shakerdesign.core.limits.RigProfile` field: the stroke, the acceleration
        (HMD) or the force limit (:data:`LIMIT_KEYS`).
    progress : Progress, optional
        The QP's progress lines.
    start : (n_cmd,) ndarray, optional
        Warm start (default: the design's command).

    Returns
    -------
    (ndarray, dict)
        The refined command and the refinement's record (status, iterations, limits...).
    """
    from shakerdesign.pipeline.refinement import refine_run

    command = np.asarray(run.design.command if start is None else start, dtype=float)
    plant = run.exciter_plant
    device = plant.simulate(command[None, :])
    begin = replace(run, design=replace(run.design, command=command,
                                        reference=np.asarray(reference, dtype=float)),
                    device={name: device[plant.outputs.index(name)]
                            for name in _DEVICE_OUTPUTS if name in plant.outputs})
    spec = {k: v for k, v in limits.items() if k in (*LIMIT_KEYS, *RAMP_KEYS) and v}
    refined = refine_run(begin, spec, progress)
    return refined.design.command, refined.refinement


def project_to_limits(run, command: np.ndarray, limits: dict,
                      progress: Progress | None = None):
    """The drive within ``limits`` whose model response is closest to that of ``command``.

    The refinement QP tracks the design model's response to ``command`` (not the target) under
    the exciter's limits, command zero at both ends and stroke back to zero: a projection of
    the drive onto what the rig can play, weighted by what the building feels. Returns
    (projected command, the refinement's record).
    """
    plant = run.exciter_plant
    u = np.asarray(command, dtype=float)
    reference = plant.simulate(u[None, :])[plant.rows(run.design.targets)]
    return refine_toward(run, reference, limits, progress, start=u)
