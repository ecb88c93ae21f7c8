"""Constrained refinement of the command by quadratic programming (OSQP).

* :mod:`.options` — the bounds of one QP
  (:class:`CommandBound`, :class:`OutputBound`, :class:`ZeroEnd`), :class:`SolverSettings`,
  :class:`RefineOptions`.
* :mod:`.problem` — one QP: :func:`refine_command` of a :class:`QPProblem` ->
  :class:`RefineResult`.
* :mod:`.formulations` — the sparse modal state-space QP (linear in the record length) and the
  dense impulse-response reference.
* :mod:`.solver` — OSQP with warm start and factorisation reuse; CLARABEL as the reference.
* :mod:`.limits` — :func:`refine_to_limits` of a :class:`LimitProblem`: a designed command
  within the rig's limits on the full-rate model (decimated knots, the limit loop).
* :mod:`.rest` — :func:`rest_correction`: the inverse-TF command's post-roll corrected so the
  exciter ends at rest.
* :mod:`.alternatives` — clipping and scaling, what refinement is compared with.
"""

from shakerdesign.drive.refine.alternatives import clip_command, scale_command, scale_to_limits
from shakerdesign.drive.refine.limits import (
    LimitProblem,
    LimitRefinement,
    band_above,
    choose_decimation,
    refine_to_limits,
)
from shakerdesign.drive.refine.options import (
    CommandBound,
    OutputBound,
    RefineOptions,
    SolverSettings,
    ZeroEnd,
)
from shakerdesign.drive.refine.problem import QPProblem, RefineResult, refine_command
from shakerdesign.drive.refine.rest import RestCorrection, rest_correction

__all__ = [
    "CommandBound",
    "LimitProblem",
    "LimitRefinement",
    "OutputBound",
    "QPProblem",
    "RefineOptions",
    "RefineResult",
    "RestCorrection",
    "SolverSettings",
    "ZeroEnd",
    "band_above",
    "choose_decimation",
    "clip_command",
    "refine_command",
    "refine_to_limits",
    "rest_correction",
    "scale_command",
    "scale_to_limits",
]
