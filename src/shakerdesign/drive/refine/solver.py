"""Solving the QP data of :func:`.formulations.sparse_qp`: OSQP (warm, reusable) or CLARABEL.

OSQP keeps its KKT factorisation between solves as long as P and A do not change: a solve whose
only changes are the linear term ``q`` (a new reference: another record scale of a frontier) or
the bounds ``l, u`` (the limit loop tightening a bound) is an ``update`` on the same solver
object, warm-started from the previous primal and dual solution, with no new factorisation.
:class:`WarmStart` carries that object from one solve to the next.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from shakerdesign.core.errors import SolverError
from shakerdesign.drive.refine.formulations import QPData
from shakerdesign.drive.refine.options import CLARABEL_DEFAULTS, SolverSettings

OSQP_STATUS = {
    1: "solved",
    2: "solved inaccurate",
    3: "primal infeasible",
    4: "primal infeasible inaccurate",
    5: "dual infeasible",
    6: "dual infeasible inaccurate",
    7: "maximum iterations reached",
    8: "run time limit reached",
    9: "non-convex",
    10: "interrupted",
    11: "unsolved",
}

_HINTS = {
    2: "raise max_iter or loosen eps_abs/eps_rel",
    3: "the limits admit no command: raise the command or stroke limits, or lengthen the "
       "post-roll so the exciter can come to rest",
    4: "the limits look infeasible: raise the limits or max_iter",
    7: "raise the solver's max_iter or loosen eps_abs/eps_rel",
    8: "raise the solver's time_limit",
}


@dataclass
class WarmStart:
    """A solved QP: its data, solution and (OSQP) the solver object holding the factorisation."""

    data: QPData
    x: np.ndarray
    y: np.ndarray | None
    solver_obj: Any = None

    def same_matrices(self, data: QPData) -> bool:
        return (self.solver_obj is not None and _same(self.data.P, data.P)
                and _same(self.data.A, data.A))


def _same(M1: sp.csc_matrix, M2: sp.csc_matrix) -> bool:
    return (M1.shape == M2.shape and M1.nnz == M2.nnz and np.array_equal(M1.indptr, M2.indptr)
            and np.array_equal(M1.indices, M2.indices) and np.array_equal(M1.data, M2.data))


@dataclass
class SolveInfo:
    status: str
    iterations: int
    setup_time_s: float
    solve_time_s: float
    polished: bool
    reused_factorisation: bool
    solver: str = "OSQP"


def solve(data: QPData, settings: SolverSettings, x0: np.ndarray | None = None,
          warm: WarmStart | None = None) -> tuple[np.ndarray, SolveInfo, WarmStart]:
    """Solve ``data``; ``x0`` is a primal warm start, ``warm`` a previous solve to reuse.

    ``settings.solver == "auto"``: CLARABEL (an interior point method: some 20 iterations
    whatever the conditioning); if it fails numerically, CLARABEL again with its KKT solves
    iteratively refined, then OSQP. Measured on the shipped
    cases, OSQP's ADMM needs thousands of iterations on a lightly damped building (3 300 on the
    benchmark LMS's first solve, 6x CLARABEL's CPU time), and warm starts do not save it: a
    re-solve with a bound tightened at a few knots took 275-1 750 iterations, a frontier step
    to 0.8 x the record did not converge in 20 000. ``"OSQP"`` keeps the warm start and the
    factorisation reuse for problems where they pay (small or well-damped plants).
    ``"CLARABEL"`` / ``"OSQP"`` force one solver.

    Raises :class:`SolverError` with the solver's status and what to try when it does not
    return an optimal solution.
    """
    kind = settings.solver
    if kind == "auto":
        try:
            return _solve_clarabel(data, settings)
        except SolverError:
            pass
        try:  # an ill-conditioned KKT system may need its solves refined (off by default)
            return _solve_clarabel(data, settings, {"iterative_refinement_enable": True})
        except SolverError:
            return _solve_osqp(data, settings, x0, warm)
    if kind == "CLARABEL":
        return _solve_clarabel(data, settings)
    return _solve_osqp(data, settings, x0, warm)


def _solve_osqp(data: QPData, settings: SolverSettings, x0, warm: WarmStart | None):
    import osqp

    same_size = warm is not None and warm.x.size == data.q.size and (
        warm.y is None or warm.y.size == data.l.size)
    osqp_settings = settings.osqp_settings()

    t0 = time.perf_counter()
    reused = warm is not None and warm.same_matrices(data)
    solver_obj: Any
    if reused:
        assert warm is not None
        solver_obj = warm.solver_obj
        solver_obj.update(q=data.q, l=data.l, u=data.u)
        solver_obj.warm_start(x=warm.x if x0 is None else x0, y=warm.y)
    else:
        solver_obj = osqp.OSQP()
        solver_obj.setup(data.P, data.q, data.A, data.l, data.u, **osqp_settings)
        if same_size:
            assert warm is not None
            if warm.y is not None:
                solver_obj.warm_start(x=warm.x, y=warm.y)
            else:
                solver_obj.warm_start(x=warm.x)
        elif x0 is not None:
            solver_obj.warm_start(x=x0)
    t_setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    res = solver_obj.solve(raise_error=False)
    t_solve = time.perf_counter() - t1
    code = int(res.info.status_val)
    status = OSQP_STATUS.get(code, f"status {code}")
    if code != 1:
        hint = _HINTS.get(code, "check the limits, the references and the solver settings")
        raise SolverError(f"refinement: OSQP stopped with status '{status}' after "
                          f"{res.info.iter} iterations; {hint}")
    x = np.asarray(res.x, dtype=float).copy()
    y = np.asarray(res.y, dtype=float).copy()
    info = SolveInfo(status, int(res.info.iter), t_setup, t_solve,
                     int(res.info.status_polish) == 1, reused)
    return x, info, WarmStart(data, x, y, solver_obj)


def _solve_clarabel(data: QPData, settings: SolverSettings, extra: dict | None = None):
    """The same QP by CLARABEL's interior point method (equalities as a zero cone); ``extra``
    overrides the settings last."""
    import clarabel

    t0 = time.perf_counter()
    eq = np.isfinite(data.l) & np.isfinite(data.u) & (data.l == data.u)
    up = ~eq & np.isfinite(data.u)
    dn = ~eq & np.isfinite(data.l)
    A = sp.vstack([data.A[eq], data.A[up], -data.A[dn]], format="csc")
    b = np.concatenate([data.u[eq], data.u[up], -data.l[dn]])
    cones = [clarabel.ZeroConeT(int(eq.sum())), clarabel.NonnegativeConeT(int(up.sum() + dn.sum()))]
    opts = clarabel.DefaultSettings()
    opts.verbose = False
    for key, value in {**CLARABEL_DEFAULTS, **settings.clarabel, **(extra or {})}.items():
        setattr(opts, key, value)
    solver_obj = clarabel.DefaultSolver(sp.csc_matrix(data.P), data.q, A, b, cones, opts)
    t_setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    sol = solver_obj.solve()
    t_solve = time.perf_counter() - t1
    status = str(sol.status)
    # "AlmostSolved" (reduced tolerances, ~1e-5 here) is accepted: the limit loop checks every
    # answer on the full-rate model anyway
    if status not in ("Solved", "AlmostSolved"):
        raise SolverError(f"refinement: CLARABEL status {status!r}; expected Solved (check that "
                          "the limits leave a feasible command)")
    x = np.asarray(sol.x, dtype=float)
    # OSQP's dual of l <= Ax <= u from CLARABEL's: the equality rows' as they are, the upper
    # bounds' minus the lower bounds' (both >= 0), so that P x + q + A'y = 0 holds for both
    z = np.asarray(sol.z, dtype=float)
    ne, nu = int(eq.sum()), int(up.sum())
    y = np.zeros(data.l.size)
    y[eq] = z[:ne]
    y[up] += z[ne : ne + nu]
    y[dn] -= z[ne + nu :]
    info = SolveInfo("solved" if status == "Solved" else "almost solved", int(sol.iterations),
                     t_setup, t_solve, True, False, "CLARABEL")
    return x, info, WarmStart(data, x, y, None)
