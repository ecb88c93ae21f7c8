"""Constrained refinement of the command by quadratic programming (cvxpy + OSQP).

The inverse-transfer-function command (Eqs. 3.3/3.4, 3.21/3.22) reproduces the target but ignores
the rig: the thesis's LMS needs 1.40 m of stroke unfiltered (Table 3.2). Refinement finds, among
the commands the rig can play, the one whose predicted response tracks the target best:

    minimise   sum_i w_i ||y_i - r_i||^2 / sum_i w_i ||r_i||^2
               + reg_u ||u/u_s||^2 / N + reg_rate ||diff(u)/u_s||^2 / N
    subject to x[k+1] = Ad x[k] + Bd u[k],  x[0] = 0,  y = C x + D u     (the FOH model)
               |u[k]| <= u_max,  |u[k+1] - u[k]| <= rate_max dt,
               |C_j x[k] + D_j u[k]| <= limit_j        (stroke, ...)
               u[0] = u[N-1] = 0,  C_e x[N-1] + D_e u[N-1] = 0   (stroke back to zero, ...)

with ``u_s`` the command scale (``u_max``). The tracking term is the square of the relative RMS
error of Eq. 3.23's companion "plain relative RMS error" (SPEC §8), so the objective is free of
units. The prediction uses exactly the discrete model the simulator uses (FOH, nonzero ``Dd``).

Formulations (``method``):

``"sparse"``
    States stay variables, in real block-diagonal (modal) coordinates (:mod:`._modal`), so the
    dynamics constraint has ~3 entries per state and step; modes that are static over the band of
    interest are truncated with their DC gain kept as feedthrough. Memory O(N n).
``"windowed"``
    The sparse problem solved on windows of ``window_s`` committed seconds plus ``overlap_s``
    seconds of look-ahead, the state carried from one window to the next (receding horizon).
``"dense"``
    The N x N impulse-response (Markov parameter) matrices; small N only; the reference.
``"auto"``
    ``"sparse"`` unless its estimated memory exceeds ``memory_limit_bytes``, then ``"windowed"``.

The answer is always checked against the full, untruncated discrete model: ``RefineResult.y``
and ``.bounded`` are the full model's response to the refined command.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.signal as ss

from shakerdesign.drive._modal import block_diagonalize, simulate, truncate
from shakerdesign.errors import InputError, SolverError

#: OSQP settings used unless ``solver_settings`` overrides them. Limits are scaled to 1 and
#: eps_abs 1e-4 bounds their violation; eps_rel must be small because the relative test scales
#: with the largest (state) entries: on benchmark76 (11 000 samples) eps_rel 1e-4 ended 0.6 %
#: over the stroke limit in 41 s, eps_rel 1e-6 within 0.01 % in 177 s. Where polishing succeeds
#: (short records) the answer is exact for its active set; tests compare with CLARABEL.
DEFAULT_OSQP_SETTINGS = {
    "eps_abs": 1e-4,
    "eps_rel": 1e-6,
    "eps_prim_inf": 1e-7,
    "eps_dual_inf": 1e-7,
    "max_iter": 20000,
    "polishing": True,
    "polish_refine_iter": 5,
    "adaptive_rho": True,
    "scaling": 10,
    "verbose": False,
}

#: Weight of the squared residual samples inside the QP (the objective of the module docstring
#: times ``weight * N``); ``solver_settings["objective_weight"]`` overrides it. A trade-off
#: measured on both ends: weight 10 (Hessian entries ~10 against unit-scaled constraint rows)
#: lets OSQP's polishing (its delta regularisation is absolute) reach a relative tracking error
#: of 4e-10 on a reachable 300-sample target, where 1/N stalls at 2e-5; but on the 11 000-sample
#: benchmark76 record weight 10 did not converge in 20 000 iterations while 1/N took 1 725.
#: So: 10 up to SMALL_N samples, 1/N above.
SMALL_QP_WEIGHT = 10.0
SMALL_N = 2000


def _qp_weight(N: int, solver_settings) -> float:
    w = (solver_settings or {}).get("objective_weight")
    if w is not None:
        return float(w)
    return SMALL_QP_WEIGHT if N <= SMALL_N else 1.0 / N


_OSQP_STATUS = {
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


@dataclass
class RefineResult:
    """The refined command and what the full discrete model predicts for it.

    Attributes
    ----------
    u : (N,) ndarray
        Refined command, in the command's unit (N, or m/s^2 for an HMD).
    y : (p, N) ndarray
        Tracked outputs predicted by the full (untruncated) discrete model under ``u``.
    bounded : dict
        Name -> (N,) predicted signal of every bounded output (full model).
    status : str
        Solver status ("solved"; anything else raised :class:`SolverError`).
    iterations : int
        Solver iterations (summed over windows).
    solve_time_s, setup_time_s : float
        Solver time and the time spent building the problem (transform, cvxpy, factorisation
        setup), s.
    objective : float
        Tracking + regularisation objective, evaluated on the full model.
    method : str
        "sparse", "windowed" or "dense" (what "auto" chose).
    n_states_used : int
        States in the QP's model (after truncation).
    n_states_full : int
        States of the discrete plant (plus frequency-weight states).
    tracking_error : float
        ``sqrt(sum_i w_i ||y_i - r_i||^2 / sum_i w_i ||r_i||^2)`` on the full model.
    peaks : dict
        Name -> peak |signal| (full model) for "u", "rate" and each bounded output.
    limits : dict
        Name -> limit for the same names (where a limit was given).
    end_values : dict
        Name -> value at the last sample of each zero-end output (full model), and "u_first",
        "u_last".
    truncation_error : float
        ``max_j ||s_j,full - s_j,QP|| / ||s_j,full||`` over tracked and bounded outputs: what
        modal truncation changed in the prediction of the refined command.
    n_windows : int
    band_hz : float or None
        Band of interest used by the truncation (None: no truncation).
    """

    u: np.ndarray
    y: np.ndarray
    bounded: dict
    status: str
    iterations: int
    solve_time_s: float
    setup_time_s: float
    objective: float
    method: str
    n_states_used: int
    n_states_full: int = 0
    tracking_error: float = float("nan")
    peaks: dict = field(default_factory=dict)
    limits: dict = field(default_factory=dict)
    end_values: dict = field(default_factory=dict)
    truncation_error: float = 0.0
    n_windows: int = 1
    band_hz: float | None = None
    solver: str = "OSQP"
    polished: bool = False

    def to_dict(self) -> dict:
        """Scalars only (for summary.json)."""
        d = {
            "status": self.status,
            "solver": self.solver,
            "polished": bool(self.polished),
            "method": self.method,
            "iterations": int(self.iterations),
            "solve_time_s": float(self.solve_time_s),
            "setup_time_s": float(self.setup_time_s),
            "objective": float(self.objective),
            "tracking_error": float(self.tracking_error),
            "n_states_used": int(self.n_states_used),
            "n_states_full": int(self.n_states_full),
            "truncation_error": float(self.truncation_error),
            "n_windows": int(self.n_windows),
            "band_hz": None if self.band_hz is None else float(self.band_hz),
        }
        d.update({f"peak_{k}": float(v) for k, v in self.peaks.items()})
        d.update({f"limit_{k}": float(v) for k, v in self.limits.items()})
        d.update({f"end_{k}": float(v) for k, v in self.end_values.items()})
        return d


# --------------------------------------------------------------------------------------------
# the alternatives refinement is compared with


def clip_command(u, u_max: float) -> np.ndarray:
    """The command clipped to ``|u| <= u_max``.

    Clipping only bounds the command itself. A stroke limit cannot be met by clipping: stroke is
    the double integral of the command through the plant, so clipping the stroke would need a
    different command, which is what :func:`refine_command` computes; clipping the force does
    nothing to the stroke (it usually lowers it a little).
    """
    if not u_max > 0:
        raise InputError(f"clip_command: u_max = {u_max!r}; expected a positive limit")
    return np.clip(np.asarray(u, dtype=float), -u_max, u_max)


def scale_command(u, factor: float) -> np.ndarray:
    """The command multiplied by ``factor`` (the response of a linear plant scales with it)."""
    return float(factor) * np.asarray(u, dtype=float)


def scale_to_limits(u, peaks: dict, limits: dict) -> float:
    """The largest factor <= 1 that brings every predicted peak within its limit.

    Parameters
    ----------
    u : (N,) array_like
        The command (its own peak is used for a limit named "u" absent from ``peaks``).
    peaks : dict
        Name -> predicted peak |signal| under ``u`` (e.g. {"force": ..., "stroke": ...}).
    limits : dict
        Name -> limit; only names present in both are used, plus "u" if given.

    Notes
    -----
    The plant is linear and starts at rest, so every response of ``factor * u`` is ``factor``
    times the response of ``u``: ``factor = min(1, min_j limit_j / peak_j)``.
    """
    peaks = dict(peaks)
    if "u" in limits and "u" not in peaks:
        peaks["u"] = float(np.max(np.abs(np.asarray(u, dtype=float)), initial=0.0))
    factor = 1.0
    for name, lim in limits.items():
        if name not in peaks:
            continue
        if not lim > 0:
            raise InputError(f"scale_to_limits: limit {name!r} = {lim!r}; expected > 0")
        pk = abs(float(peaks[name]))
        if pk > 0:
            factor = min(factor, float(lim) / pk)
    return factor


# --------------------------------------------------------------------------------------------
# input handling


def _as_rows(M, n: int, what: str) -> np.ndarray:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.shape[1] != n:
        raise InputError(f"refine_command: {what} has {M.shape[1]} columns; expected {n} states")
    return M


def _check_inputs(Ad, Bd, Cd_track, Dd_track, y_ref):
    Ad = np.asarray(Ad, dtype=float)
    if Ad.ndim != 2 or Ad.shape[0] != Ad.shape[1]:
        raise InputError(f"refine_command: Ad has shape {Ad.shape}; expected a square matrix")
    n = Ad.shape[0]
    Bd = np.asarray(Bd, dtype=float).reshape(-1)
    if Bd.size != n:
        raise InputError(f"refine_command: Bd has {Bd.size} entries; expected {n} (one input)")
    C = _as_rows(Cd_track, n, "Cd_track")
    p = C.shape[0]
    D = np.asarray(Dd_track, dtype=float).reshape(-1)
    if D.size == 1 and p > 1:
        D = np.full(p, D[0])
    if D.size != p:
        raise InputError(f"refine_command: Dd_track has {D.size} entries; expected {p}")
    r = np.atleast_2d(np.asarray(y_ref, dtype=float))
    if r.shape[0] != p:
        raise InputError(f"refine_command: y_ref has {r.shape[0]} rows; expected {p} outputs")
    if not np.all(np.isfinite(r)):
        raise InputError("refine_command: y_ref contains NaN or inf; expected finite samples")
    if r.shape[1] < 3:
        raise InputError(f"refine_command: y_ref has {r.shape[1]} samples; expected >= 3")
    return Ad, Bd, C, D, r


def _parse_outputs(entries, n, with_limit: bool, what: str):
    names, rows, ds, lims = [], [], [], []
    for i, e in enumerate(entries):
        want = 4 if with_limit else 3
        if len(e) != want:
            spec = "(name, C_row, D_row, limit)" if with_limit else "(name, C_row, D_row)"
            raise InputError(f"refine_command: {what}[{i}] has {len(e)} items; expected {spec}")
        name = str(e[0])
        row = np.asarray(e[1], dtype=float).reshape(-1)
        if row.size != n:
            raise InputError(
                f"refine_command: {what}[{i}] ({name}) C_row has {row.size} entries; expected {n}"
            )
        names.append(name)
        rows.append(row)
        ds.append(float(np.asarray(e[2], dtype=float).reshape(-1)[0]))
        if with_limit:
            lim = float(e[3])
            if not lim > 0:
                raise InputError(
                    f"refine_command: {what}[{i}] ({name}) limit = {e[3]!r}; expected > 0"
                )
            lims.append(lim)
    C = np.array(rows).reshape(len(rows), n)
    return names, C, np.array(ds), np.array(lims)


def _command_scale(Ad, Bd, C, D, r, w) -> float:
    """Typical command size when neither a limit nor a warm start gives one.

    The RMS of the frequency-domain inverse ``R(f) / H(f)`` of the most weighted output, with
    ``|H|`` floored at 1e-3 of its peak (zeros of H would blow it up). Only sets the solver's
    scale (and so what ``reg_u`` means); the result does not depend on it otherwise.
    """
    i = int(np.argmax(w * np.sum(r**2, axis=1)))
    N = r.shape[1]
    impulse = np.zeros(N)
    impulse[0] = 1.0
    h, _, _ = simulate(Ad, Bd, C[i : i + 1], D[i : i + 1], impulse)
    Hf = np.abs(np.fft.rfft(h[0]))
    Hf = np.maximum(Hf, 1e-3 * np.max(Hf))
    U = np.fft.rfft(r[i]) / Hf
    scale = float(np.sqrt(np.mean(np.fft.irfft(U, N) ** 2)))
    return scale if scale > 0 else 1.0


def _auto_band(r: np.ndarray, w: np.ndarray, dt: float, energy: float = 1 - 1e-4) -> float:
    """Upper edge of the band of interest: where the weighted target holds ``energy`` of its power.

    Taken 1.5 times higher (capped at Nyquist) so that the truncation error bound covers the
    target's band with margin.
    """
    spec = np.sum(w[:, None] * np.abs(np.fft.rfft(r, axis=1)) ** 2, axis=0)
    freq = np.fft.rfftfreq(r.shape[1], dt)
    if spec.sum() <= 0:
        return 0.5 / dt
    cum = np.cumsum(spec) / spec.sum()
    f = freq[min(np.searchsorted(cum, energy), freq.size - 1)]
    return float(min(1.5 * f, 0.5 / dt))


# --------------------------------------------------------------------------------------------
# the QP model: scaled, block-diagonal, truncated


@dataclass
class _QPModel:
    A: object  # scipy.sparse (n_r x n_r), scaled block-diagonal
    b: np.ndarray  # (n_r,)
    Cy: np.ndarray  # (p, n_r): scaled weighted tracking rows, error = Cy z + dy v - r
    dy: np.ndarray
    r: np.ndarray  # (p, N) scaled (and frequency-weighted) references
    Cb: np.ndarray  # (nb, n_r) bounded rows divided by their limits
    db: np.ndarray
    Ce: np.ndarray  # (ne, n_r) zero-end rows
    de: np.ndarray
    v_max: float | None  # bound on the scaled command
    dv_max: float | None  # bound on the scaled increments
    reg_u: float
    reg_rate: float
    N_total: int
    weight: float
    n_full: int
    kept_blocks: int
    error_bound: float


def _frequency_weight(Ad, Bd, C, D, r, freq_weight):
    """Series-connect a digital weighting filter W(z) after every tracked output.

    ``W (y - r) = (W P) u - W r``: the weighted problem is the plain problem for the augmented
    plant ``W P`` and the filtered reference (zero initial conditions in both).
    """
    b, a = freq_weight
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    Af, Bf, Cf, Df = ss.tf2ss(b, a)
    nf = Af.shape[0]
    n, p = Ad.shape[0], C.shape[0]
    A_aug = np.zeros((n + p * nf, n + p * nf))
    A_aug[:n, :n] = Ad
    B_aug = np.concatenate([Bd, np.zeros(p * nf)])
    C_w = np.zeros((p, n + p * nf))
    for i in range(p):
        sl = slice(n + i * nf, n + (i + 1) * nf)
        A_aug[sl, sl] = Af
        A_aug[sl, :n] = Bf @ C[i : i + 1]
        B_aug[sl] = Bf[:, 0] * D[i]
        C_w[i, :n] = Df[0, 0] * C[i]
        C_w[i, sl] = Cf[0]
    D_w = Df[0, 0] * D
    r_w = ss.lfilter(b, a, r, axis=1)
    return A_aug, B_aug, C_w, D_w, r_w


# --------------------------------------------------------------------------------------------
# solving one cvxpy problem with OSQP, warm-started


def _osqp_settings(solver_settings):
    s = dict(DEFAULT_OSQP_SETTINGS)
    for k, v in (solver_settings or {}).items():
        if k != "objective_weight":
            s["polishing" if k == "polish" else k] = v
    return s


def _solve(prob, warm: dict, solver: str, solver_settings) -> tuple[str, int, float, float, bool]:
    """Solve ``prob``; returns (status, iterations, setup_time_s, solve_time_s, polished).

    With OSQP the canonical problem is taken from cvxpy and handed to OSQP directly, because
    cvxpy's OSQP interface ignores ``Variable.value`` on a first solve: here the stacked values of
    ``warm`` (Variable -> array) are the primal warm start. No auxiliary variables appear (every
    squared term is a Variable), so the warm start covers the whole canonical vector.
    """
    import cvxpy as cp

    if solver != "OSQP":
        t0 = time.perf_counter()
        try:
            opts = {k: v for k, v in (solver_settings or {}).items() if k != "objective_weight"}
            prob.solve(solver=solver, **opts)
        except cp.error.SolverError as exc:
            raise SolverError(f"refine_command: {solver} failed ({exc})") from exc
        stats = prob.solver_stats
        if prob.status != cp.OPTIMAL:
            raise SolverError(
                f"refine_command: {solver} status {prob.status!r}; expected 'optimal' "
                "(check that the limits leave a feasible command)"
            )
        return "solved", int(stats.num_iters or 0), 0.0, time.perf_counter() - t0, True

    import osqp
    import scipy.sparse as sp

    settings = _osqp_settings(solver_settings)
    t0 = time.perf_counter()
    data, chain, inverse = prob.get_problem_data(cp.OSQP)
    n_var = data["P"].shape[0]
    x0 = np.zeros(n_var)
    offsets = None
    for inv in inverse:
        if hasattr(inv, "var_offsets") and getattr(inv, "x_length", None) == n_var:
            offsets = inv.var_offsets
    if offsets is not None:
        for var, val in warm.items():
            if var.id in offsets and val is not None:
                off = offsets[var.id]
                x0[off : off + var.size] = np.asarray(val, dtype=float).ravel(order="F")

    def csc32(M):
        # cvxpy may hand int64 indices; OSQP's C interface takes int32
        M = sp.csc_matrix(M)
        return sp.csc_matrix(
            (M.data, M.indices.astype(np.int32), M.indptr.astype(np.int32)), shape=M.shape
        )

    P = csc32(sp.triu(data["P"], format="csc"))
    A = csc32(sp.vstack([data["A"], data["F"]], format="csc"))
    upper = np.concatenate([data["b"], data["G"]])
    lower = np.concatenate([data["b"], -np.inf * np.ones(data["G"].shape)])
    solver_obj = osqp.OSQP()
    solver_obj.setup(P, data["q"], A, lower, upper, **settings)
    if offsets is not None:
        solver_obj.warm_start(x=x0)
    t_setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    res = solver_obj.solve(raise_error=False)
    t_solve = time.perf_counter() - t1
    code = int(res.info.status_val)
    status = _OSQP_STATUS.get(code, f"status {code}")
    if code != 1:
        hint = {
            2: "tighten nothing; raise max_iter or loosen eps_abs/eps_rel",
            3: "the limits admit no command: raise u_max/stroke limits or drop the zero-end "
            "conditions",
            4: "the limits look infeasible: raise the limits or max_iter",
            7: f"raise solver_settings max_iter (now {settings['max_iter']}) or loosen eps",
            8: "raise solver_settings time_limit",
        }.get(code, "check the problem data (limits, references) and the solver settings")
        raise SolverError(
            f"refine_command: OSQP stopped with status '{status}' after {res.info.iter} "
            f"iterations; {hint}"
        )
    prob.unpack_results(res, chain, inverse)
    return status, int(res.info.iter), t_setup, t_solve, int(res.info.status_polish) == 1


# --------------------------------------------------------------------------------------------
# formulations


def _sparse_problem(m: _QPModel, start: int, stop: int, z0, v_prev, first, last, warm_v):
    """cvxpy problem for samples [start, stop) of the sparse (modal state-space) formulation."""
    import cvxpy as cp

    L = stop - start
    n = m.b.size
    p = m.Cy.shape[0]
    Z = cp.Variable((n, L))
    v = cp.Variable(L)
    E = cp.Variable((p, L))
    r = m.r[:, start:stop]
    cons = [
        Z[:, 0] == z0,
        Z[:, 1:] == m.A @ Z[:, :-1] + m.b.reshape(-1, 1) @ cp.reshape(v[:-1], (1, L - 1), "F"),
        E == m.Cy @ Z + m.dy.reshape(-1, 1) @ cp.reshape(v, (1, L), "F") - r,
    ]
    # increments include the step from the previous window's last sample
    if v_prev is None:
        dv = cp.Variable(L - 1)
        cons.append(dv == v[1:] - v[:-1])
    else:
        dv = cp.Variable(L)
        cons.append(dv[0] == v[0] - v_prev)
        cons.append(dv[1:] == v[1:] - v[:-1])
    if m.v_max is not None:
        cons += [v <= m.v_max, v >= -m.v_max]
    if m.dv_max is not None:
        cons += [dv <= m.dv_max, dv >= -m.dv_max]
    if m.Cb.shape[0]:
        S = m.Cb @ Z + m.db.reshape(-1, 1) @ cp.reshape(v, (1, L), "F")
        cons += [S <= 1.0, S >= -1.0]
    if first:
        cons.append(v[0] == 0)
    if last:
        cons.append(v[L - 1] == 0)
        if m.Ce.shape[0]:
            cons.append(m.Ce @ Z[:, L - 1] + m.de * v[L - 1] == 0)
    obj = (
        cp.sum_squares(E) * m.weight
        + (m.reg_u * m.weight) * cp.sum_squares(v)
        + (m.reg_rate * m.weight) * cp.sum_squares(dv)
    )
    prob = cp.Problem(cp.Minimize(obj), cons)
    # warm start: the states and residuals the warm command implies
    Yw, Xw, _ = simulate(m.A, m.b, m.Cy, m.dy, warm_v, z0)
    dvw = np.diff(warm_v) if v_prev is None else np.diff(np.concatenate([[v_prev], warm_v]))
    warm = {Z: Xw, v: warm_v, E: Yw - r, dv: dvw}
    return prob, warm, Z, v


def _dense_problem(m_rows, r, v_max, dv_max, reg_u, reg_rate, solver_settings, warm_v):
    """cvxpy problem of the dense formulation: outputs = Toeplitz(Markov parameters) @ v."""
    import cvxpy as cp

    Gy, Gb, Ge = m_rows
    p, N = r.shape
    v = cp.Variable(N)
    E = cp.Variable((p, N))
    dv = cp.Variable(N - 1)
    cons = [dv == v[1:] - v[:-1], v[0] == 0, v[N - 1] == 0]
    for i in range(p):
        cons.append(E[i, :] == Gy[i] @ v - r[i])
    if v_max is not None:
        cons += [v <= v_max, v >= -v_max]
    if dv_max is not None:
        cons += [dv <= dv_max, dv >= -dv_max]
    for G in Gb:
        cons += [G @ v <= 1.0, G @ v >= -1.0]
    for G in Ge:
        cons.append(G[N - 1] @ v == 0)
    obj = _qp_weight(N, solver_settings) * (
        cp.sum_squares(E) + reg_u * cp.sum_squares(v) + reg_rate * cp.sum_squares(dv)
    )
    prob = cp.Problem(cp.Minimize(obj), cons)
    Yw = np.array([G @ warm_v for G in Gy])
    warm = {v: warm_v, E: Yw - r, dv: np.diff(warm_v)}
    return prob, warm, v


def _toeplitz_rows(A, B, C, D, N):
    """Lower-triangular Toeplitz matrices of the Markov parameters of every output row."""
    h = np.empty((C.shape[0], N))
    h[:, 0] = D
    x = B.copy()
    for k in range(1, N):
        h[:, k] = C @ x
        x = A @ x
    return [sla.toeplitz(h[i], np.zeros(N)) for i in range(C.shape[0])]


def _estimate_sparse_bytes(n_r, p, nb, N):
    """Rough peak memory of the sparse solve: cvxpy's canonical matrices plus OSQP's KKT factor.

    The factor of a time-banded KKT system holds about (n_r + p + nb + 2)^2 entries per step;
    measured on the 76-story case, cvxpy's copies add about as much again (factor 4 for safety,
    16 bytes per entry with indices).
    """
    per_step = (n_r + p + nb + 2) ** 2 + 10 * (n_r + p + nb + 2)
    return int(4 * 16 * per_step * N)


# --------------------------------------------------------------------------------------------


def refine_command(
    Ad,
    Bd,
    Cd_track,
    Dd_track,
    y_ref,
    *,
    dt: float,
    weights=None,
    u_init=None,
    u_max: float | None = None,
    rate_max: float | None = None,
    bounded_outputs: Sequence = (),
    zero_end_outputs: Sequence = (),
    reg_u: float = 1e-8,
    reg_rate: float = 1e-8,
    freq_weight=None,
    solver_settings: dict | None = None,
    method: str = "auto",
    window_s: float | None = None,
    overlap_s: float | None = None,
    progress: Callable | bool | None = None,
    band_hz: float | str | None = "auto",
    truncation_tol: float = 1e-3,
    solver: str = "OSQP",
    memory_limit_bytes: float = 1.5e9,
) -> RefineResult:
    """Refine a command by a constrained quadratic program (see the module docstring).

    Parameters
    ----------
    Ad, Bd, Cd_track, Dd_track : array_like
        Discrete plant (FOH, ``scipy.signal.cont2discrete(..., method="foh")``): (n, n), (n, 1),
        (p, n), (p, 1). Input: the single command.
    y_ref : (p, N) array_like
        Targets of the tracked outputs on the command's full time grid (pre-roll included; the
        state is zero at the first sample).
    dt : float
        Sample time, s.
    weights : (p,) array_like, optional
        Weight of each tracked output (default all 1).
    u_init : (N,) array_like, optional
        Warm start, normally the unconstrained inverse-TF command (default zeros).
    u_max : float, optional
        ``|u| <= u_max``. Also sets the command's scale for the solver.
    rate_max : float, optional
        ``|u[k+1] - u[k]| / dt <= rate_max`` (command unit per second).
    bounded_outputs : sequence of (name, C_row, D_row, limit)
        ``|C_row x + D_row u| <= limit`` at every sample (e.g. stroke <= S_max).
    zero_end_outputs : sequence of (name, C_row, D_row)
        Outputs that must be zero at the last sample (e.g. stroke, shaker-mass velocity).
        ``u[0] = u[N-1] = 0`` always holds.
    reg_u, reg_rate : float
        Regularisation of the scaled command and of its increments (see module docstring).
    freq_weight : (b, a), optional
        Digital filter (coefficients at ``dt``) weighting the tracking error in frequency.
    solver_settings : dict, optional
        OSQP settings overriding :data:`DEFAULT_OSQP_SETTINGS` (``polish`` is accepted for
        ``polishing``); for another ``solver`` they are passed to ``cvxpy.Problem.solve``.
    method : {"auto", "sparse", "windowed", "dense"}
    window_s, overlap_s : float, optional
        Committed length and look-ahead of each window (default 200 s and 100 s).
    progress : callable, bool or None
        Called as ``progress(i_window, n_windows, message)``; None prints a line per window to
        stderr when there is more than one window; False is silent.
    band_hz : float, "auto" or None
        Band of interest for modal truncation; "auto" takes it from the target's spectrum
        (:func:`_auto_band`); None keeps every mode.
    truncation_tol : float
        Allowed truncation error over the band, relative to each output's peak gain.
    solver : str
        cvxpy solver name; OSQP unless a reference solution is wanted (tests use CLARABEL).
    memory_limit_bytes : float
        Above this estimated memory "auto" chooses "windowed".

    Returns
    -------
    RefineResult

    Raises
    ------
    InputError
        Inconsistent shapes, non-positive limits, unknown method.
    SolverError
        The solver did not return an optimal solution (infeasible, inaccurate, iteration limit).
    """
    t_start = time.perf_counter()
    Ad, Bd, C, D, r = _check_inputs(Ad, Bd, Cd_track, Dd_track, y_ref)
    n, p, N = Ad.shape[0], C.shape[0], r.shape[1]
    if not dt > 0:
        raise InputError(f"refine_command: dt = {dt!r}; expected a positive sample time in s")
    if method not in ("auto", "sparse", "windowed", "dense"):
        raise InputError(
            f"refine_command: method = {method!r}; expected auto, sparse, windowed or dense"
        )
    w = np.ones(p) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    if w.size != p or np.any(w < 0) or not np.any(w > 0):
        raise InputError(f"refine_command: weights = {weights!r}; expected {p} values >= 0")
    u0 = np.zeros(N) if u_init is None else np.asarray(u_init, dtype=float).reshape(-1)
    if u0.size != N:
        raise InputError(f"refine_command: u_init has {u0.size} samples; expected {N}")
    for name, val in (("u_max", u_max), ("rate_max", rate_max)):
        if val is not None and not val > 0:
            raise InputError(f"refine_command: {name} = {val!r}; expected a positive limit")
    b_names, Cb, Db, b_lims = _parse_outputs(bounded_outputs, n, True, "bounded_outputs")
    e_names, Ce, De, _ = _parse_outputs(zero_end_outputs, n, False, "zero_end_outputs")

    # -- scales: command by its limit, outputs by their limits, tracking by the target RMS --
    if u_max is not None:
        u_s = float(u_max)
    elif np.any(u0 != 0):
        u_s = float(np.max(np.abs(u0)))
    else:
        u_s = _command_scale(Ad, Bd, C, D, r, w)
    v0 = u0 / u_s
    Ct, Dt, rt = C, D, r
    A_use, B_use = Ad, Bd
    if freq_weight is not None:
        A_use, B_use, Ct, Dt, rt = _frequency_weight(Ad, Bd, C, D, r, freq_weight)
        pad = A_use.shape[0] - n
        Cb = np.hstack([Cb, np.zeros((Cb.shape[0], pad))])
        Ce = np.hstack([Ce, np.zeros((Ce.shape[0], pad))])
    n_use = A_use.shape[0]
    ref_energy = float(np.sum(w * np.sum(rt**2, axis=1)))
    if ref_energy <= 0:
        ref_energy = float(np.sum(w)) * N  # zero target: error measured in output units
    rms = np.sqrt(ref_energy / (N * np.sum(w)))
    row_w = np.sqrt(w / np.sum(w)) / rms
    # x[k+1] = A x + (B u_s) v: rows act on the state as is, feedthroughs per unit of v
    B_v = B_use * u_s
    Cy_phys, dy_phys = row_w[:, None] * Ct, row_w * Dt * u_s
    r_s = row_w[:, None] * rt
    lim_scale = 1.0 / b_lims if b_lims.size else np.zeros(0)
    Cb_s, db_s = lim_scale[:, None] * Cb, lim_scale * Db * u_s
    Ce_s, de_s = Ce, De * u_s
    v_max = 1.0 if u_max is not None else None
    dv_max = None if rate_max is None else rate_max * dt / u_s

    if method == "dense":
        result = _refine_dense(
            A_use,
            B_v,
            (Cy_phys, dy_phys),
            (Cb_s, db_s),
            (Ce_s, de_s),
            r_s,
            v_max,
            dv_max,
            reg_u,
            reg_rate,
            v0,
            solver,
            solver_settings,
        )
        v, status, iters, t_setup, t_solve, polished = result
        n_used, n_windows, band, trunc_bound = n_use, 1, None, 0.0
    else:
        # -- modal (block-diagonal) coordinates and truncation --
        form = block_diagonalize(A_use)
        Bm = form.Tinv @ B_v
        rows = np.vstack([Cy_phys, Cb_s, Ce_s])
        drows = np.concatenate([dy_phys, db_s, de_s])
        Cm = rows @ form.T
        band = _auto_band(rt, w, dt) if band_hz == "auto" else band_hz
        tm = truncate(form, Bm, Cm, drows, dt=dt, band_hz=band, tol=truncation_tol)
        # state scaling: each modal state by its RMS response to the warm command
        _, Zw, _ = simulate(tm.A, tm.B, tm.C[:1], tm.D[:1], v0)
        scale = np.sqrt(np.mean(Zw**2, axis=1))
        if not np.all(scale > 0):
            rng = np.random.default_rng(0)
            _, Zn, _ = simulate(tm.A, tm.B, tm.C[:1], tm.D[:1], rng.standard_normal(min(N, 2000)))
            s2 = np.sqrt(np.mean(Zn**2, axis=1))
            scale = np.where(scale > 0, scale, np.where(s2 > 0, s2, 1.0))
        Sinv = 1.0 / scale
        A_s = (tm.A.multiply(Sinv[:, None]).multiply(scale[None, :])).tocsr()
        b_s = Sinv * tm.B
        Cs = tm.C * scale[None, :]
        ny, nb_ = p, Cb_s.shape[0]
        m = _QPModel(
            A=A_s,
            b=b_s,
            Cy=Cs[:ny],
            dy=tm.D[:ny],
            r=r_s,
            Cb=Cs[ny : ny + nb_],
            db=tm.D[ny : ny + nb_],
            Ce=Cs[ny + nb_ :],
            de=tm.D[ny + nb_ :],
            v_max=v_max,
            dv_max=dv_max,
            reg_u=reg_u,
            reg_rate=reg_rate,
            N_total=N,
            weight=_qp_weight(N, solver_settings),
            n_full=n_use,
            kept_blocks=len(tm.kept),
            error_bound=float(np.max(tm.error_bound, initial=0.0)),
        )
        n_used = b_s.size
        trunc_bound = m.error_bound
        chosen = method
        if method == "auto":
            est = _estimate_sparse_bytes(n_used, p, nb_, N)
            chosen = "sparse" if est <= memory_limit_bytes else "windowed"
        if chosen == "sparse":
            windows = [(0, N, N)]
        else:
            W = int(round((200.0 if window_s is None else window_s) / dt))
            O = int(round((100.0 if overlap_s is None else overlap_s) / dt))
            if W < 2 or O < 0:
                raise InputError(
                    f"refine_command: window_s = {window_s!r}, overlap_s = {overlap_s!r}; "
                    "expected a window of at least 2 samples and a non-negative overlap"
                )
            windows = []
            s = 0
            while True:
                if s + W + O >= N:
                    windows.append((s, N, N))
                    break
                windows.append((s, s + W + O, s + W))
                s += W
        method = chosen
        v, status, iters, t_setup, t_solve, polished = _run_windows(
            m, windows, v0, solver, solver_settings, progress
        )
        n_windows = len(windows)

    u = v * u_s
    # -- verification on the full discrete model --
    rows_all = np.vstack([C, Cb[:, :n], Ce[:, :n]])
    d_all = np.concatenate([D, Db, De])
    Y, _, _ = simulate(Ad, Bd, rows_all, d_all, u)
    y = Y[:p]
    bounded = {nm: Y[p + i] for i, nm in enumerate(b_names)}
    ends = {nm: float(Y[p + len(b_names) + i, -1]) for i, nm in enumerate(e_names)}
    ends.update(u_first=float(u[0]), u_last=float(u[-1]))
    err_energy = float(np.sum(w * np.sum((y - r) ** 2, axis=1)))
    true_ref = float(np.sum(w * np.sum(r**2, axis=1))) or float(np.sum(w)) * N
    reg = reg_u * np.sum(v**2) / N + reg_rate * np.sum(np.diff(v) ** 2) / N
    if freq_weight is not None:
        yw = ss.lfilter(*freq_weight, y, axis=1)
        obj_track = float(np.sum(w * np.sum((yw - rt) ** 2, axis=1))) / ref_energy
    else:
        obj_track = err_energy / ref_energy
    peaks = {"u": float(np.max(np.abs(u))), "rate": float(np.max(np.abs(np.diff(u))) / dt)}
    peaks.update({nm: float(np.max(np.abs(s))) for nm, s in bounded.items()})
    limits = {}
    if u_max is not None:
        limits["u"] = float(u_max)
    if rate_max is not None:
        limits["rate"] = float(rate_max)
    limits.update({nm: float(lim) for nm, lim in zip(b_names, b_lims, strict=True)})
    # truncation error: the QP model's prediction vs the full model's, for the same command
    trunc_err = 0.0
    if method != "dense" and n_used < n_use:
        Yq, _, _ = simulate(m.A, m.b, np.vstack([m.Cy, m.Cb]), np.concatenate([m.dy, m.db]), v)
        Yf, _, _ = simulate(
            A_use, B_v, np.vstack([Cy_phys, Cb_s]), np.concatenate([dy_phys, db_s]), v
        )
        num = np.linalg.norm(Yf - Yq, axis=1)
        den = np.linalg.norm(Yf, axis=1)
        trunc_err = float(np.max(num / np.where(den > 0, den, 1.0)))
    return RefineResult(
        u=u,
        y=y,
        bounded=bounded,
        status=status,
        iterations=iters,
        solve_time_s=t_solve,
        setup_time_s=(time.perf_counter() - t_start) - t_solve,
        objective=float(obj_track + reg),
        method=method,
        n_states_used=int(n_used),
        n_states_full=int(n_use),
        tracking_error=float(np.sqrt(err_energy / true_ref)),
        peaks=peaks,
        limits=limits,
        end_values=ends,
        truncation_error=max(trunc_err, 0.0) if trunc_bound is not None else 0.0,
        n_windows=n_windows,
        band_hz=band,
        solver=solver,
        polished=polished,
    )


def _run_windows(m: _QPModel, windows, v0, solver, solver_settings, progress):
    """Solve the windows in turn, carrying the state and the last command sample."""
    N = v0.size
    v = np.zeros(N)
    z = np.zeros(m.b.size)
    v_prev = None
    iters, t_setup, t_solve = 0, 0.0, 0.0
    status = "solved"
    polished = True
    nw = len(windows)
    for i, (start, stop, commit) in enumerate(windows):
        t0 = time.perf_counter()
        prob, warm, Z, vv = _sparse_problem(
            m, start, stop, z, v_prev, first=(i == 0), last=(stop == N), warm_v=v0[start:stop]
        )
        t_build = time.perf_counter() - t0
        status, it, ts, tv, pol = _solve(prob, warm, solver, solver_settings)
        polished = polished and pol
        iters += it
        t_setup += t_build + ts
        t_solve += tv
        vw = np.asarray(vv.value).reshape(-1)
        Zw = np.asarray(Z.value)
        k = commit - start
        v[start:commit] = vw[:k]
        if commit < N:
            # carry the state the committed commands produce (exact for the QP's model)
            z = m.A @ Zw[:, k - 1] + m.b * vw[k - 1]
            v_prev = vw[k - 1]
        msg = (
            f"refine window {i + 1}/{nw}: samples {start}-{commit} of {N}, {it} iterations, "
            f"{tv:.2f} s"
        )
        if callable(progress):
            progress(i + 1, nw, msg)
        elif progress is None and nw > 1:
            print(msg, file=sys.stderr)
    return v, status, iters, t_setup, t_solve, polished


def _refine_dense(
    A, B, track, bnd, end, r_s, v_max, dv_max, reg_u, reg_rate, v0, solver, solver_settings
):
    """The dense (impulse-response) formulation, small N only (p N^2 doubles per output)."""
    t0 = time.perf_counter()
    N = r_s.shape[1]
    rows = np.vstack([track[0], bnd[0], end[0]])
    drows = np.concatenate([track[1], bnd[1], end[1]])
    Gs = _toeplitz_rows(A, B, rows, drows, N)
    p, nb = track[0].shape[0], bnd[0].shape[0]
    prob, warm, v = _dense_problem(
        (Gs[:p], Gs[p : p + nb], Gs[p + nb :]),
        r_s,
        v_max,
        dv_max,
        reg_u,
        reg_rate,
        solver_settings,
        v0,
    )
    t_build = time.perf_counter() - t0
    status, iters, ts, tv, pol = _solve(prob, warm, solver, solver_settings)
    return np.asarray(v.value).reshape(-1), status, iters, t_build + ts, tv, pol
