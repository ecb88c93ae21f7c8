"""What a refinement is asked to respect and how it is solved: small frozen dataclasses.

* The rig's limits themselves are :class:`~shakerdesign.core.limits.RigProfile`.
* :class:`CommandBound`, :class:`OutputBound`, :class:`ZeroEnd` — the bounds of one QP, each a
  named object instead of a tuple.
* :class:`SolverSettings` — OSQP's tolerances and limits.
* :class:`RefineOptions` — everything else that shapes the QP (regularisation, truncation,
  decimation, formulation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shakerdesign.core.errors import InputError


@dataclass(frozen=True)
class CommandBound:
    """``|u[k]| <= max_abs * ramp(k)`` and ``|u[k+1] - u[k]| / dt`` within the rate bound.

    ``ramp(k)`` is 1 except within ``ramp_in_s`` of the first and ``ramp_out_s`` of the last
    sample, where it is the rig's ramp envelope (see :func:`ramp_profile`).
    """

    max_abs: float | None = None
    max_rate: float | None = None
    ramp_in_s: float = 0.0
    ramp_out_s: float = 0.0


@dataclass(frozen=True)
class OutputBound:
    """``|c @ x[k] + d * u[k]| <= limit`` at every sample (e.g. stroke <= S_max).

    With ``c_rate, d_rate`` (the output's time derivative, e.g. the stroke velocity for the
    stroke) and ``between > 0``, the bound also holds at ``between`` equally spaced points
    inside every interval, on the cubic Hermite interpolant of the output through its values
    and derivatives at the two ends: a sampled signal peaks between its samples (a sinusoid of
    period T sampled every h up to 1 - cos(pi h / T) higher: 2 % for the benchmark's 6 s
    stroke on 0.4 s knots), and the Hermite cubic follows it to O((h / T)^4).
    """

    name: str
    c: np.ndarray
    d: float
    limit: float
    c_rate: np.ndarray | None = None
    d_rate: float = 0.0
    between: int = 0


@dataclass(frozen=True)
class ZeroEnd:
    """``c @ x[N-1] + d * u[N-1] = 0``: an output back at zero at the last sample."""

    name: str
    c: np.ndarray
    d: float


#: OSQP settings. Limits are scaled to 1, so eps_abs bounds their violation in units of the
#: limit; the limit loop then checks the full model and tightens where it is over.
OSQP_DEFAULTS = {
    "eps_abs": 1e-5,
    "eps_rel": 1e-5,
    "eps_prim_inf": 1e-7,
    "eps_dual_inf": 1e-7,
    "max_iter": 20000,
    "polishing": True,
    "polish_refine_iter": 5,
    "adaptive_rho": True,
    "scaling": 10,
    "verbose": False,
}


@dataclass(frozen=True)
class SolverSettings:
    """Which solver, and its settings.

    Attributes
    ----------
    solver : {"auto", "OSQP", "CLARABEL"}
        "auto": CLARABEL (interior point), OSQP should it fail; "OSQP": ADMM with warm start
        and factorisation reuse across solves (see :func:`.solver.solve` for when it pays).
    osqp : dict
        Overrides of :data:`OSQP_DEFAULTS` (``polish`` is read as ``polishing``).
    clarabel : dict
        Overrides of :data:`CLARABEL_DEFAULTS`.
    objective_weight : float, optional
        Weight of the squared residual samples in the QP; default 10 for up to 2000 samples,
        1/N above (see :func:`qp_weight`).
    """

    solver: str = "auto"
    osqp: dict = field(default_factory=dict)
    objective_weight: float | None = None
    clarabel: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.solver not in ("auto", "OSQP", "CLARABEL"):
            raise InputError(f"refine solver = {self.solver!r}: expected auto, OSQP or "
                             "CLARABEL")

    def osqp_settings(self) -> dict:
        s = dict(OSQP_DEFAULTS)
        for k, v in self.osqp.items():
            s["polishing" if k == "polish" else k] = v
        return s


#: CLARABEL settings: gaps of 1e-6 (the objective is a squared relative error of order 1e-2,
#: so 1e-6 is far below anything the errors show) and feasibility to 1e-7 of the limits; on
#: tower5 this takes 24 iterations where the default 1e-8 takes 31. No iterative refinement of
#: the KKT solves: it took half of every solve's time, and without it the refined commands of
#: the three benchmark cases have the same e_f and rel_rms to 4 digits and the same peaks (the
#: limit loop checks every answer on the full-rate model anyway).
CLARABEL_DEFAULTS = {"tol_gap_abs": 1e-6, "tol_gap_rel": 1e-6, "tol_feas": 1e-7,
                     "iterative_refinement_enable": False}

#: Up to SMALL_N samples the squared residuals weigh SMALL_QP_WEIGHT (OSQP's polishing, whose
#: regularisation is absolute, then reaches a relative tracking error of 4e-10 on a reachable
#: 300-sample target where 1/N stalls at 2e-5); above, 1/N (on the 11 000-sample benchmark76
#: record weight 10 did not converge in 20 000 iterations while 1/N took 1 725).
SMALL_QP_WEIGHT = 10.0
SMALL_N = 2000


def qp_weight(N: int, settings: SolverSettings) -> float:
    if settings.objective_weight is not None:
        return float(settings.objective_weight)
    return SMALL_QP_WEIGHT if N <= SMALL_N else 1.0 / N


@dataclass(frozen=True)
class RefineOptions:
    """How the QP is built.

    Attributes
    ----------
    reg_u, reg_rate : float
        Regularisation of the scaled command and of its increments (dimensionless, per sample).
    freq_weight : (b, a), optional
        Digital filter (coefficients at the QP's sample time) weighting the tracking error.
    method : {"sparse", "dense"}
        Sparse: modal states as variables, cost per iteration linear in N. Dense: the N x N
        impulse-response matrices through cvxpy, small N only (the reference).
    band_hz : float, "auto" or None
        Band of interest for modal truncation ("auto": from the target's spectrum).
    truncation_tol : float
        Allowed truncation error over the band, relative to each output's peak gain.
    decimate : int or "auto"
        Knot spacing in samples for :func:`~.limits.refine_to_limits` (the QP sees the command
        at the knots, linear in between).
    max_solves : int
        Solves of the limit loop before it gives up.
    solver : SolverSettings
    """

    reg_u: float = 1e-8
    reg_rate: float = 1e-6
    freq_weight: tuple | None = None
    method: str = "sparse"
    band_hz: float | str | None = "auto"
    truncation_tol: float = 1e-3
    decimate: int | str = "auto"
    max_solves: int = 8
    solver: SolverSettings = field(default_factory=SolverSettings)

    def __post_init__(self):
        if self.method not in ("sparse", "dense"):
            raise InputError(f"refine method = {self.method!r}: expected sparse or dense")
        for name in ("reg_u", "reg_rate", "truncation_tol"):
            v = getattr(self, name)
            if not (math.isfinite(float(v)) and float(v) >= 0):
                raise InputError(f"refine {name} = {v!r}: expected a finite value >= 0")
        if isinstance(self.max_solves, bool) or not isinstance(self.max_solves, int) \
                or self.max_solves < 1:
            raise InputError(f"refine max_solves = {self.max_solves!r}: expected a whole "
                             "number >= 1")
        if self.decimate != "auto" and (isinstance(self.decimate, bool)
                                        or not isinstance(self.decimate, int)
                                        or self.decimate < 1):
            raise InputError(f"refine decimate = {self.decimate!r}: expected a whole number "
                             ">= 1 or 'auto'")
