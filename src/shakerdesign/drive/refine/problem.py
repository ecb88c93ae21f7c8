"""One refinement QP: inputs checked, everything scaled, the model in truncated modal form.

The inverse-transfer-function command (Eqs. 3.3/3.4, 3.21/3.22) reproduces the target but
ignores the rig. Refinement finds, among the commands the rig can play, the one whose predicted
response tracks the target best:

    minimise   sum_i w_i ||y_i - r_i||^2 / sum_i w_i ||r_i||^2
               + reg_u ||u/u_s||^2 / N + reg_rate ||diff(u)/u_s||^2 / N
    subject to x[k+1] = Ad x[k] + Bd u[k],  x[0] = 0,  y = C x + D u      (the FOH model)
               |u[k]| <= u_max ramp(k),  |u[k+1] - u[k]| <= rate_max dt,
               |C_j x[k] + D_j u[k]| <= limit_j                       (stroke, ...)
               u[0] = u[N-1] = 0,  C_e x[N-1] + D_e u[N-1] = 0        (at rest at the end)

``u_s`` is the command scale (``u_max``); the tracking term is the square of the plain relative
RMS error that accompanies Eq. 3.23, so the objective is free of units. ``ramp(k)`` is the rig's
ramp envelope near both ends (a gentle start and stop). The QP runs on the real block-diagonal
form of the plant (:mod:`.._modal`) with the modes that are static over the target's band
replaced by their DC gain; the answer is always checked on the full, untruncated model:
:attr:`RefineResult.y` and ``.bounded`` are the full model's response to the refined command.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
import scipy.signal as ss

from shakerdesign.core.errors import InputError, SolverError
from shakerdesign.core.shared_work import shared
from shakerdesign.drive._truncation import block_diagonalize, simulate, truncate
from shakerdesign.drive.refine.formulations import (
    QPBounds,
    QPCost,
    dense_problem,
    sparse_qp,
    toeplitz_rows,
)
from shakerdesign.drive.refine.options import (
    CommandBound,
    OutputBound,
    RefineOptions,
    ZeroEnd,
    qp_weight,
)
from shakerdesign.drive.refine.solver import WarmStart, solve


@dataclass
class RefineResult:
    """The refined command and what the full discrete model predicts for it.

    Attributes
    ----------
    u : (N,) ndarray
        Refined command, in the command's unit (N, or m/s^2 for an HMD).
    y : (p, N) ndarray
        Tracked outputs predicted by the full (untruncated) model under ``u``.
    bounded : dict
        Name -> (N,) predicted signal of every bounded output (full model).
    status : str
        Solver status ("solved"; anything else raised :class:`SolverError`).
    iterations : int
    solve_time_s, setup_time_s : float
        Solver time; time spent building the problem (modal form, matrices, factorisation).
    objective : float
        Tracking + regularisation objective, evaluated on the full model.
    method : str
        "sparse" or "dense".
    n_states_used, n_states_full : int
        States in the QP's model (after truncation) and in the full plant.
    tracking_error : float
        ``sqrt(sum_i w_i ||y_i - r_i||^2 / sum_i w_i ||r_i||^2)`` on the full model.
    peaks, limits : dict
        Name -> peak |signal| (full model) and its limit, for "u", "rate" and each bound.
    end_values : dict
        Name -> last sample of each zero-end output (full model), and "u_first", "u_last".
    truncation_error : float
        ``max_j ||s_j,full - s_j,QP|| / ||s_j,full||``: what truncation changed in the
        prediction of the refined command.
    band_hz : float or None
        Band of interest used by the truncation.
    reused_factorisation : bool
        True if OSQP reused the previous solve's factorisation (only q, l, u changed).
    prepared : PreparedQP
        The scaled, truncated model: pass it (and ``warm``) to the next solve.
    warm : WarmStart or None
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
    band_hz: float | None = None
    solver: str = "OSQP"
    polished: bool = False
    reused_factorisation: bool = False
    prepared: PreparedQP | None = field(default=None, repr=False)
    warm: WarmStart | None = field(default=None, repr=False)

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
            "band_hz": None if self.band_hz is None else float(self.band_hz),
            "reused_factorisation": bool(self.reused_factorisation),
        }
        d.update({f"peak_{k}": float(v) for k, v in self.peaks.items()})
        d.update({f"limit_{k}": float(v) for k, v in self.limits.items()})
        d.update({f"end_{k}": float(v) for k, v in self.end_values.items()})
        return d


@dataclass(frozen=True)
class QPProblem:
    """One refinement QP: the discrete plant, what it tracks and the bounds it holds.

    Attributes
    ----------
    Ad, Bd, Cd_track, Dd_track : array_like
        Discrete plant (FOH): (n, n), (n, 1), (p, n), (p, 1); one input, the command.
    y_ref : (p, N) array_like
        Targets of the tracked outputs on the command's time grid (pre-roll included; the
        plant is at rest at the first sample).
    dt : float
        Sample time, s.
    weights : (p,) array_like, optional
        Weight of each tracked output (default all 1).
    u_init : (N,) array_like, optional
        Warm start, normally the inverse-TF command (default zeros).
    command : CommandBound, optional
        Bounds on the command itself (amplitude with ramps, rate); default none.
    bounded : sequence of OutputBound
        ``|c x + d u| <= limit`` at every sample (stroke, stroke velocity, ...).
    zero_end : sequence of ZeroEnd
        Outputs that must be zero at the last sample; ``u[0] = u[N-1] = 0`` always holds.
    """

    Ad: Any
    Bd: Any
    Cd_track: Any
    Dd_track: Any
    y_ref: Any
    dt: float
    weights: Any = None
    u_init: Any = None
    command: CommandBound | None = None
    bounded: Sequence[OutputBound] = ()
    zero_end: Sequence[ZeroEnd] = ()


@dataclass(frozen=True)
class _Checked:
    """A :class:`QPProblem` with its inputs checked and turned into arrays."""

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    D: np.ndarray
    r: np.ndarray
    w: np.ndarray
    u0: np.ndarray
    dt: float
    command: CommandBound
    b_names: list
    Cb: np.ndarray
    Db: np.ndarray
    b_lims: np.ndarray
    Cbr: np.ndarray
    Dbr: np.ndarray
    between: list
    e_names: list
    Ce: np.ndarray
    De: np.ndarray


def _check(problem: QPProblem) -> _Checked:
    """The problem's arrays, or InputError naming the entry that is wrong."""
    command = CommandBound() if problem.command is None else problem.command
    Ad, Bd, C, D, r = _check_plant(problem.Ad, problem.Bd, problem.Cd_track, problem.Dd_track,
                                   problem.y_ref)
    dt, weights, bounded = problem.dt, problem.weights, problem.bounded
    n, p, N = Ad.shape[0], C.shape[0], r.shape[1]
    if not dt > 0:
        raise InputError(f"refine_command: dt = {dt!r}; expected a positive sample time in s")
    w = np.ones(p) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    if w.size != p or np.any(w < 0) or not np.any(w > 0):
        raise InputError(f"refine_command: weights = {weights!r}; expected {p} values >= 0")
    u_init = problem.u_init
    u0 = np.zeros(N) if u_init is None else np.asarray(u_init, dtype=float).reshape(-1)
    if u0.size != N:
        raise InputError(f"refine_command: u_init has {u0.size} samples; expected {N}")
    for name, val in ((f.name, getattr(command, f.name)) for f in fields(CommandBound)
                      if f.type == "float | None"):
        if val is not None and not val > 0:
            raise InputError(f"refine_command: command {name} = {val!r}; expected > 0")
    b_names, Cb, Db = _rows(bounded, n, OutputBound, "bounded")
    e_names, Ce, De = _rows(problem.zero_end, n, ZeroEnd, "zero_end")
    b_lims = np.array([float(b.limit) for b in bounded])
    Cbr = np.array([np.zeros(n) if b.c_rate is None else np.asarray(b.c_rate, dtype=float)
                    .reshape(-1) for b in bounded]).reshape(-1, n)
    Dbr = np.array([float(b.d_rate) for b in bounded])
    between = [int(b.between) if b.c_rate is not None else 0 for b in bounded]
    return _Checked(Ad, Bd, C, D, r, w, u0, float(dt), command, b_names, Cb, Db, b_lims, Cbr,
                    Dbr, between, e_names, Ce, De)


# --------------------------------------------------------------------------------------------
# input handling


def _check_plant(Ad, Bd, Cd_track, Dd_track, y_ref):
    Ad = np.asarray(Ad, dtype=float)
    if Ad.ndim != 2 or Ad.shape[0] != Ad.shape[1]:
        raise InputError(f"refine_command: Ad has shape {Ad.shape}; expected a square matrix")
    n = Ad.shape[0]
    Bd = np.asarray(Bd, dtype=float).reshape(-1)
    if Bd.size != n:
        raise InputError(f"refine_command: Bd has {Bd.size} entries; expected {n} (one input)")
    C = np.atleast_2d(np.asarray(Cd_track, dtype=float))
    if C.shape[1] != n:
        raise InputError(f"refine_command: Cd_track has {C.shape[1]} columns; expected {n}")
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


def _rows(entries: Sequence[Any], n: int, kind: Any, what: str):
    for i, e in enumerate(entries):
        if not isinstance(e, kind):
            raise InputError(f"refine_command: {what}[{i}] is a {type(e).__name__}; expected "
                             f"{kind.__name__}")
        if np.asarray(e.c).size != n:
            raise InputError(f"refine_command: {what}[{i}] ({e.name}) c has "
                             f"{np.asarray(e.c).size} entries; expected {n}")
        if isinstance(e, OutputBound) and not e.limit > 0:
            raise InputError(f"refine_command: {what}[{i}] ({e.name}) limit = {e.limit!r}; "
                             "expected > 0")
    C = np.array([np.asarray(e.c, dtype=float).reshape(-1) for e in entries]).reshape(-1, n)
    d = np.array([float(e.d) for e in entries])
    return [e.name for e in entries], C, d


def _command_scale(Ad, Bd, C, D, r, w) -> float:
    """Typical command size when neither a limit nor a warm start gives one.

    The RMS of the frequency-domain inverse ``R(f) / H(f)`` of the most weighted output, with
    ``|H|`` floored at 1e-3 of its peak (zeros of H would blow it up). It only sets the
    solver's scale (and so what ``reg_u`` means).
    """
    i = int(np.argmax(w * np.sum(r**2, axis=1)))
    N = r.shape[1]
    impulse = np.zeros(N)
    impulse[0] = 1.0
    h, _, _ = simulate(Ad, Bd, C[i : i + 1], D[i : i + 1], impulse)
    Hf = np.abs(np.fft.rfft(h[0]))
    Hf = np.maximum(Hf, 1e-3 * np.max(Hf))
    scale = float(np.sqrt(np.mean(np.fft.irfft(np.fft.rfft(r[i]) / Hf, N) ** 2)))
    return scale if scale > 0 else 1.0


def auto_band(r: np.ndarray, w: np.ndarray, dt: float, energy: float = 1 - 1e-4) -> float:
    """Upper edge of the band of interest: where the weighted target holds ``energy`` of its
    power, taken 1.5 times higher (capped at Nyquist) so the truncation bound covers it."""
    spec = np.sum(w[:, None] * np.abs(np.fft.rfft(r, axis=1)) ** 2, axis=0)
    freq = np.fft.rfftfreq(r.shape[1], dt)
    if spec.sum() <= 0:
        return 0.5 / dt
    cum = np.cumsum(spec) / spec.sum()
    f = float(freq[min(int(np.searchsorted(cum, energy)), freq.size - 1)])
    return float(min(1.5 * f, 0.5 / dt))


def ramp_profile(N: int, dt: float, ramp_in_s: float, ramp_out_s: float) -> np.ndarray:
    """The rig's ramp envelope ``max(tau, (1 - cos(pi tau)) / 2)`` from both ends (1 inside).

    ``tau`` is the time from the first sample (or to the last) over the ramp length; the first
    and last samples are 0 (the command starts and ends at zero).
    """
    k = np.arange(N, dtype=float)
    w = np.ones(N)
    for length, tau in ((ramp_in_s, k * dt), (ramp_out_s, (N - 1 - k) * dt)):
        if length and length > 0:
            t = np.clip(tau / length, 0.0, 1.0)
            w = np.minimum(w, np.maximum(t, 0.5 * (1.0 - np.cos(np.pi * t))))
    w[0] = w[-1] = 0.0
    return w


def frequency_weighted(Ad, Bd, C, D, freq_weight):
    """Series-connect a digital weighting filter W(z) after every tracked output.

    ``W (y - r) = (W P) u - W r``: the weighted problem is the plain problem for the augmented
    plant ``W P`` and the filtered reference (zero initial conditions in both).

    Parameters
    ----------
    Ad, Bd, C, D : arrays
        The discrete plant of the tracked outputs.
    freq_weight : (b, a)
        The digital weighting filter's numerator and denominator.

    Returns
    -------
    (A, B, C, D)
        The augmented plant ``W P`` (the filter's states after the plant's).
    """
    b, a = (np.atleast_1d(np.asarray(x, dtype=float)) for x in freq_weight)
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
    return A_aug, B_aug, C_w, Df[0, 0] * D


# --------------------------------------------------------------------------------------------
# the prepared (scaled, block-diagonal, truncated) model


@dataclass
class PreparedQP:
    """Everything about one QP that does not change between solves of the limit loop or of a
    frontier: scales, the truncated modal model, the full model it is checked on."""

    u_s: float
    row_w: np.ndarray  # tracking rows' weights (1 / reference RMS)
    ref_energy: float
    A: Any  # scipy.sparse (n_r, n_r): scaled block-diagonal (sparse) or full A (dense)
    b: np.ndarray
    Cy: np.ndarray
    dy: np.ndarray
    Cb: np.ndarray
    db: np.ndarray
    Cbr: np.ndarray  # derivative rows of the bounded outputs (zeros where none)
    dbr: np.ndarray
    Ce: np.ndarray
    de: np.ndarray
    band_hz: float | None
    error_bound: float
    n_full: int
    method: str
    freq_weight: tuple | None
    full: tuple  # (A_use, B_v, rows (track+bounded, scaled), d) for the truncation check
    signature: tuple = ()  # what it was built for: sizes, limits, weights (reuse check)

    def reference(self, r: np.ndarray) -> np.ndarray:
        """The scaled (and frequency-weighted) reference rows of the QP."""
        if self.freq_weight is not None:
            r = ss.lfilter(*self.freq_weight, r, axis=1)
        return self.row_w[:, None] * r


def prepare(q: _Checked, u_s: float, options: RefineOptions):
    """Scale, block-diagonalise and truncate (see :class:`PreparedQP`).

    Parameters
    ----------
    q : checked QPProblem
        The full discrete plant with the tracked rows, references and weights, the bounded
        rows (their limits and derivative rows), the zero-end rows, the sample time and the
        warm command (its modal state RMS scales the states).
    u_s : float
        Command scale.
    options : RefineOptions

    Returns
    -------
    PreparedQP
    """
    Ad, Bd, C, D, r, w, dt, u0 = q.Ad, q.Bd, q.C, q.D, q.r, q.w, q.dt, q.u0
    Cb, Db, Cbr, Dbr, Ce, De, limits = q.Cb, q.Db, q.Cbr, q.Dbr, q.Ce, q.De, q.b_lims
    n = Ad.shape[0]
    A_use, B_use, Ct, Dt = Ad, Bd, C, D
    if options.freq_weight is not None:
        A_use, B_use, Ct, Dt = frequency_weighted(Ad, Bd, C, D, options.freq_weight)
        pad = A_use.shape[0] - n
        Cb = np.hstack([Cb, np.zeros((Cb.shape[0], pad))])
        Cbr = np.hstack([Cbr, np.zeros((Cbr.shape[0], pad))])
        Ce = np.hstack([Ce, np.zeros((Ce.shape[0], pad))])
        rt = ss.lfilter(*options.freq_weight, r, axis=1)
    else:
        rt = r
    N = r.shape[1]
    ref_energy = float(np.sum(w * np.sum(rt**2, axis=1)))
    if ref_energy <= 0:
        ref_energy = float(np.sum(w)) * N  # zero target: error measured in output units
    rms = np.sqrt(ref_energy / (N * np.sum(w)))
    row_w = np.sqrt(w / np.sum(w)) / rms
    B_v = B_use * u_s
    Cy, dy = row_w[:, None] * Ct, row_w * Dt * u_s
    inv_lim = 1.0 / limits if limits.size else np.zeros(0)
    Cb_s, db_s = inv_lim[:, None] * Cb, inv_lim * Db * u_s
    Cbr_s, dbr_s = inv_lim[:, None] * Cbr, inv_lim * Dbr * u_s
    de_s = De * u_s
    p, nb = Cy.shape[0], Cb_s.shape[0]
    full = (A_use, B_v, np.vstack([Cy, Cb_s]), np.concatenate([dy, db_s]))
    if options.method == "dense":
        return PreparedQP(u_s, row_w, ref_energy, A_use, B_v, Cy, dy, Cb_s, db_s, Cbr_s, dbr_s,
                          Ce, de_s,
                          None, 0.0, A_use.shape[0], "dense", options.freq_weight, full)
    # the state matrix's block-diagonal form is the model's: once per model in a sweep
    form = shared("block_diagonal", (A_use,), lambda: block_diagonalize(A_use))
    Bm = form.Tinv @ B_v
    rows = np.vstack([Cy, Cb_s, Ce, Cbr_s])
    drows = np.concatenate([dy, db_s, de_s, dbr_s])
    band = auto_band(rt, w, dt) if options.band_hz == "auto" else (
        None if options.band_hz is None else float(options.band_hz))
    # truncation judged on the outputs' relative RMS error under the warm command's spectrum
    # (against the peak gain, a stroke's 1/w^2 low-frequency gain lets the mid-band err by %)
    spectrum = None
    if np.any(u0 != 0):
        spectrum = (np.fft.rfftfreq(N, dt), np.abs(np.fft.rfft(u0 / u_s)))
    tm = truncate(form, Bm, rows @ form.T, drows, dt=dt, band_hz=band, tol=options.truncation_tol,
                  input_spectrum=spectrum)
    # each modal state scaled by its RMS response to the warm command (else to white noise)
    _, Zw, _ = simulate(tm.A, tm.B, tm.C[:1], tm.D[:1], u0 / u_s)
    scale = np.sqrt(np.mean(Zw**2, axis=1))
    if not np.all(scale > 0):
        noise = np.random.default_rng(0).standard_normal(min(N, 2000))
        _, Zn, _ = simulate(tm.A, tm.B, tm.C[:1], tm.D[:1], noise)
        s2 = np.sqrt(np.mean(Zn**2, axis=1))
        scale = np.where(scale > 0, scale, np.where(s2 > 0, s2, 1.0))
    Sinv = 1.0 / scale
    A_s = tm.A.multiply(Sinv[:, None]).multiply(scale[None, :]).tocsr()
    Cs = tm.C * scale[None, :]
    ne = Ce.shape[0]
    e0, r0 = p + nb, p + nb + ne
    return PreparedQP(u_s, row_w, ref_energy, A_s, Sinv * tm.B, Cs[:p], tm.D[:p],
                      Cs[p:e0], tm.D[p:e0], Cs[r0:], tm.D[r0:], Cs[e0:r0], tm.D[e0:r0], band,
                      float(np.max(tm.error_bound, initial=0.0)), A_use.shape[0], "sparse",
                      options.freq_weight, full)


# --------------------------------------------------------------------------------------------


def refine_command(problem: QPProblem, *, options: RefineOptions | None = None,
                   prepared: PreparedQP | None = None, warm: WarmStart | None = None,
                   margins: dict | None = None) -> RefineResult:
    """Refine a command by a constrained quadratic program (see the module docstring).

    Parameters
    ----------
    problem : QPProblem
        The plant, the targets, the warm start and the bounds.
    options : RefineOptions, optional
        Default :class:`RefineOptions()`.
    prepared : PreparedQP, optional
        The model of a previous solve of the same plant, bounds and weights (skips the modal
        transform; with the same bounds OSQP also keeps its factorisation).
    warm : WarmStart, optional
        A previous solve to warm-start from (and reuse, where only q, l, u changed).
    margins : dict, optional
        Name -> (lo, hi) arrays (N,), tightening of each bounded output in units of its limit:
        ``-1 + lo <= s / limit <= 1 - hi`` (the limit loop's per-sample corrections).

    Returns
    -------
    RefineResult

    Raises
    ------
    InputError
        Inconsistent shapes, non-positive limits.
    SolverError
        The solver did not return an optimal solution (infeasible, inaccurate, iteration limit).
    """
    t_start = time.perf_counter()
    options = RefineOptions() if options is None else options
    q = _check(problem)
    Ad, Bd, C, D, r, w, u0, dt = q.Ad, q.Bd, q.C, q.D, q.r, q.w, q.u0, q.dt
    command, b_names, b_lims, e_names, between = (q.command, q.b_names, q.b_lims, q.e_names,
                                                  q.between)
    n, p, N = Ad.shape[0], C.shape[0], r.shape[1]

    signature = (n, p, tuple(b_lims), tuple(w), len(e_names), command.max_abs, options.method,
                 options.freq_weight is None)
    if prepared is not None and prepared.signature != signature:
        prepared, warm = None, None  # built for another plant, limits or weights
    if prepared is None:
        if command.max_abs is not None:
            u_s = float(command.max_abs)
        elif np.any(u0 != 0):
            u_s = float(np.max(np.abs(u0)))
        else:
            u_s = _command_scale(Ad, Bd, C, D, r, w)
        prepared = replace(prepare(q, u_s, options), signature=signature)
    m = prepared
    u_s = m.u_s
    r_s = m.reference(r)
    v0 = u0 / u_s
    ramp = ramp_profile(N, dt, command.ramp_in_s, command.ramp_out_s)
    amp = np.inf if command.max_abs is None else command.max_abs / u_s
    vb = np.where(ramp < 1.0, ramp * (amp if np.isfinite(amp) else np.max(np.abs(v0))), amp)
    if not np.isfinite(amp) and not np.any(v0 != 0):
        vb = np.where(ramp > 0, np.inf, 0.0)
    dv_max = None if command.max_rate is None else command.max_rate * dt / u_s
    lo = -np.ones((len(b_names), N))
    hi = np.ones((len(b_names), N))
    for j, name in enumerate(b_names):
        if margins and name in margins:
            m_lo, m_hi = margins[name]
            lo[j] += m_lo
            hi[j] -= m_hi
    cost = QPCost(options.reg_u, options.reg_rate, qp_weight(N, options.solver))
    if m.method == "dense":
        Gs = toeplitz_rows(m.A, m.b, np.vstack([m.Cy, m.Cb, m.Ce]),
                           np.concatenate([m.dy, m.db, m.de]), N)
        nb = m.Cb.shape[0]
        prob, var = dense_problem(Gs[:p], Gs[p : p + nb], Gs[p + nb :], r_s,
                                  QPBounds(np.minimum(vb, 1e6), dv_max, lo, hi), cost)
        t1 = time.perf_counter()
        prob.solve(solver="CLARABEL")
        if prob.status != "optimal":
            raise SolverError(f"refinement (dense): CLARABEL status {prob.status!r}; expected "
                              "'optimal' (check that the limits leave a feasible command)")
        v = np.asarray(var.value).reshape(-1)
        t_solve = time.perf_counter() - t1
        status, iters, polished, reused, new_warm = ("solved", int(prob.solver_stats.num_iters
                                                     or 0), True, False, None)
        n_used, solver_name = m.A.shape[0], "CLARABEL"
    else:
        data = sparse_qp(m, r_s, QPBounds(vb, dv_max, lo, hi), cost, between=(between, dt))
        x0 = None
        if warm is None or warm.x.size != data.q.size:
            Yw, Zw, _ = simulate(m.A, m.b, m.Cy, m.dy, v0)
            x0 = data.stack(Zw, v0, Yw - r_s)
        x, info, new_warm = solve(data, options.solver, x0=x0, warm=warm)
        _, v = data.split(x)
        status, iters, polished = info.status, info.iterations, info.polished
        reused, t_solve = info.reused_factorisation, info.solve_time_s
        n_used, solver_name = m.b.size, info.solver
    u = v * u_s
    result = _check_on_full_model(q, m, u, v, options)
    return replace(result, status=status, iterations=iters, solve_time_s=t_solve,
                   setup_time_s=(time.perf_counter() - t_start) - t_solve, method=m.method,
                   n_states_used=int(n_used), solver=solver_name, polished=polished,
                   reused_factorisation=reused, prepared=m, warm=new_warm)


def _check_on_full_model(q: _Checked, m: PreparedQP, u, v, options) -> RefineResult:
    """The refined command on the full discrete model: outputs, peaks, ends, errors."""
    Ad, Bd, C, D, r, w, dt, command = q.Ad, q.Bd, q.C, q.D, q.r, q.w, q.dt, q.command
    b_names, Cb, Db, b_lims, e_names, Ce, De = (q.b_names, q.Cb, q.Db, q.b_lims, q.e_names,
                                                q.Ce, q.De)
    p = C.shape[0]
    n = Ad.shape[0]
    Y, _, _ = simulate(Ad, Bd, np.vstack([C, Cb[:, :n], Ce[:, :n]]),
                       np.concatenate([D, Db, De]), u)
    y = Y[:p]
    bounded = {nm: Y[p + i] for i, nm in enumerate(b_names)}
    ends = {nm: float(Y[p + len(b_names) + i, -1]) for i, nm in enumerate(e_names)}
    ends.update(u_first=float(u[0]), u_last=float(u[-1]))
    err_energy = float(np.sum(w * np.sum((y - r) ** 2, axis=1)))
    true_ref = float(np.sum(w * np.sum(r**2, axis=1))) or float(np.sum(w)) * r.shape[1]
    N = u.size
    reg = options.reg_u * np.sum(v**2) / N + options.reg_rate * np.sum(np.diff(v) ** 2) / N
    if m.freq_weight is not None:
        yw = ss.lfilter(*m.freq_weight, y, axis=1)
        rw = ss.lfilter(*m.freq_weight, r, axis=1)
        obj_track = float(np.sum(w * np.sum((yw - rw) ** 2, axis=1))) / m.ref_energy
    else:
        obj_track = err_energy / m.ref_energy
    peaks = {"u": float(np.max(np.abs(u))), "rate": float(np.max(np.abs(np.diff(u))) / dt)}
    peaks.update({nm: float(np.max(np.abs(s))) for nm, s in bounded.items()})
    limits = {}
    if command.max_abs is not None:
        limits["u"] = float(command.max_abs)
    if command.max_rate is not None:
        limits["rate"] = float(command.max_rate)
    limits.update({nm: float(lim) for nm, lim in zip(b_names, b_lims, strict=True)})
    trunc_err = 0.0
    if m.method == "sparse" and m.b.size < m.n_full:
        A_full, B_v, rows, drows = m.full
        Yq, _, _ = simulate(m.A, m.b, np.vstack([m.Cy, m.Cb]), np.concatenate([m.dy, m.db]), v)
        Yf, _, _ = simulate(A_full, B_v, rows, drows, v)
        den = np.linalg.norm(Yf, axis=1)
        trunc_err = float(np.max(np.linalg.norm(Yf - Yq, axis=1) / np.where(den > 0, den, 1.0)))
    return RefineResult(u=u, y=y, bounded=bounded, status="", iterations=0, solve_time_s=0.0,
                        setup_time_s=0.0, objective=float(obj_track + reg), method=m.method,
                        n_states_used=0, n_states_full=int(m.n_full),
                        tracking_error=float(np.sqrt(err_energy / true_ref)), peaks=peaks,
                        limits=limits, end_values=ends, truncation_error=trunc_err,
                        band_hz=m.band_hz)
