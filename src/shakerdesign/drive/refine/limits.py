"""The limit loop: a full-rate command within the rig's limits, at rest at both ends.

:func:`refine_to_limits` is the entry point for a designed command:

1. If the command already fits every limit (after :func:`.rest.rest_correction` brings the
   exciter to rest at its end), it is returned at once: no QP.
2. Otherwise the QP is solved on knots every q samples (``decimate``; "auto" takes the largest
   q <= 4 whose knot Nyquist rate fs/(2q) leaves at most 1e-3 of the reference's power above
   it, and a given q that leaves more is refused: the knots would not see that band), with the
   plant discretised at q dt by first-order hold, exact for the command linear between knots,
   which is how it is then played.
3. The full model checks every sample and the response between samples, as the rig plays the
   command (first-order hold) and as its check measures it (exact points of the continuous
   response, ``OVERSAMPLE`` per sample interval: :func:`~shakerdesign.verify.player.held_response`).
   Where a bounded output is over its limit (between knots, between samples, or through the
   modal truncation), the QP's bound is tightened at the knots around it by the overshoot, and
   the QP is solved again with only its bounds changed, so OSQP keeps its factorisation and
   starts from the previous solution. The loop ends when every limit holds on the full model
   between samples too (never over; the tightening aims 0.02 % inside).
4. With ``scenarios`` (other buildings the command may meet: sampled from the identification's
   uncertainty), every limit is held on each of them too: where a scenario's output rises above
   the limit, the design model's bound at the knots around it is tightened by how much that
   scenario's output exceeds the model's there (a tube around the model's output), and the QP is
   solved again; the loop ends when the model and every scenario are within the limits.
"""

from __future__ import annotations

import resource
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError, SolverError
from shakerdesign.core.limits import ACCELERATION, STROKE, VELOCITY, RigProfile
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.drive.refine.options import (
    CommandBound,
    OutputBound,
    RefineOptions,
    ZeroEnd,
)
from shakerdesign.drive.refine.problem import (
    QPProblem,
    RefineResult,
    ramp_profile,
    refine_command,
)
from shakerdesign.drive.refine.rest import RestCorrection, rest_correction
from shakerdesign.verify.player import OVERSAMPLE, held_response

#: Largest fraction of the reference's power the knots may leave above their Nyquist rate.
KNOT_BAND_TOL = 1e-3
#: The QP aims this far inside every limit (in units of the limit) when it tightens a bound.
AIM_INSIDE = 2e-4
#: The first solve's bounds on outputs sit this far inside their limits (in units of them):
#: what the truncation and the Hermite interpolation between knots typically miss (measured
#: on benchmark76: 1.8e-4), so that one solve usually suffices where the hold between samples
#: adds little; where it adds more (up to 6e-4 for the benchmark ATMD) a second solve tightens
#: the knots there, which keeps the limit used to AIM_INSIDE elsewhere.
FIRST_INSIDE = 5e-4
#: A scenario's output this close to its limit (in units of it) tightens the model's bound.
NEAR_LIMIT = 2e-2
#: Points bounded inside each knot interval (on the Hermite interpolant): with one midpoint
#: the benchmark LMS needs three solves, with three (q = 4) one.
BETWEEN_MAX = 3
#: The bounded device outputs (their names in the coupled plant), and the limit of each.
BOUNDED_OUTPUTS = {"stroke": STROKE, "stroke_velocity": VELOCITY,
                   "device_acceleration": ACCELERATION}


def band_above(reference: np.ndarray, fs: float, f_hz: float, weights=None) -> float:
    """Fraction of the (weighted) reference's power above ``f_hz``."""
    r = np.atleast_2d(reference)
    w = np.ones(r.shape[0]) if weights is None else np.asarray(weights, dtype=float)
    rs = r / np.maximum(np.sqrt(np.mean(r**2, axis=1, keepdims=True)), 1e-300)
    power = np.sum(w[:, None] * np.abs(np.fft.rfft(rs, axis=-1)) ** 2, axis=0)
    total = power.sum()
    if total <= 0:
        return 0.0
    freq = np.fft.rfftfreq(r.shape[-1], 1.0 / fs)
    return float(power[freq > f_hz + 1e-12 * fs].sum() / total)


def choose_decimation(reference: np.ndarray, fs: float, *, tol: float = KNOT_BAND_TOL,
                      q_max: int = 4, weights=None) -> int:
    """Knot spacing (samples) for the QP: the largest q <= ``q_max`` whose knot Nyquist rate
    fs/(2q) leaves at most ``tol`` of the reference's power above it.

    Parameters
    ----------
    reference : (p, N) ndarray
        The targets the QP tracks.
    fs : float
        Sample rate, Hz.
    tol : float
        Largest fraction of the reference's power allowed above the knots' Nyquist rate.
    q_max : int
        Largest spacing tried.
    weights : sequence of float, optional
        Weight of each reference row in the power.

    Returns
    -------
    int
        The knot spacing q >= 1.
    """
    for q in range(q_max, 1, -1):
        if band_above(reference, fs, fs / (2 * q), weights) <= tol:
            return q
    return 1


@dataclass
class LimitRefinement:
    """A full-rate command within the limits, and how it was found.

    Attributes
    ----------
    command : (N,) ndarray
        The command (command unit), zero at both ends.
    refined : bool
        False when the unrefined command already fitted (returned at once).
    peaks, limits : dict
        Name -> full-rate peak and its limit: "command", "rate", "stroke", "stroke_velocity".
    end_values : dict
        Stroke and stroke velocity at the last sample (full-rate model), m and m/s.
    decimate : int
        Knot spacing, samples; ``knots`` the number of knots.
    band_above_knots : float
        Fraction of the reference's power above the knots' Nyquist rate.
    attempts : list of dict
        Per solve: largest peak/limit ratios, iterations, time, factorisation reused.
    result : RefineResult or None
        The last QP solve (None when not refined).
    rest : RestCorrection or None
        The post-roll correction of an unrefined command that fitted.
    solve_time_s, setup_time_s, wall_time_s : float
        OSQP time over all solves; building the problems; the whole call.
    iterations : int
        OSQP iterations over all solves.
    peak_memory_mb : float
        The process's peak resident memory after the refinement (ru_maxrss), MB.
    """

    command: np.ndarray
    refined: bool
    peaks: dict
    limits: dict
    end_values: dict
    decimate: int = 1
    knots: int = 0
    band_above_knots: float = 0.0
    attempts: list = field(default_factory=list)
    result: RefineResult | None = field(default=None, repr=False)
    rest: RestCorrection | None = field(default=None, repr=False)
    solve_time_s: float = 0.0
    setup_time_s: float = 0.0
    wall_time_s: float = 0.0
    iterations: int = 0
    peak_memory_mb: float = 0.0

    def to_dict(self) -> dict:
        d = {"refined": self.refined, "decimate": self.decimate, "knots": self.knots,
             "band_above_knots": self.band_above_knots,
             "peaks": dict(self.peaks), "limits": dict(self.limits),
             "end_values": dict(self.end_values), "attempts": list(self.attempts),
             "iterations": int(self.iterations), "solve_time_s": float(self.solve_time_s),
             "setup_time_s": float(self.setup_time_s), "wall_time_s": float(self.wall_time_s),
             "peak_memory_mb": float(self.peak_memory_mb)}
        if self.result is not None:
            d["qp"] = self.result.to_dict()
        if self.rest is not None:
            d["rest_correction"] = self.rest.to_dict()
        return d


def _peak_memory_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _device_signals(full, u: np.ndarray, names=("stroke", "stroke_velocity")) -> dict:
    Y = full.simulate(u[None, :], outputs=list(names))
    return dict(zip(names, Y, strict=True))


def _held_signals(problem: LimitProblem, u: np.ndarray, names) -> dict:
    """The device outputs under ``u`` as the rig plays it: ``OVERSAMPLE`` exact points per
    sample interval of the full model (point ``k * OVERSAMPLE`` is sample ``k``)."""
    Y = held_response(problem.fine, u, list(names), OVERSAMPLE)
    return dict(zip(names, Y, strict=True))


def _signal_names(active: dict) -> tuple[str, ...]:
    """The device outputs the full-rate check simulates: stroke and its velocity (the rest
    correction's end values), and a bounded device acceleration."""
    extra = ("device_acceleration",) if "device_acceleration" in active else ()
    return ("stroke", "stroke_velocity", *extra)


def _scenario_ratios(scenarios, u: np.ndarray, bounds: dict) -> tuple[list[dict], dict]:
    """Each scenario's bounded device outputs under ``u``, and the largest peak/limit of each
    output over the scenarios."""
    names = [nm for nm in BOUNDED_OUTPUTS if bounds.get(nm) is not None]
    sigs = [_device_signals(sc, u, names) for sc in scenarios]
    worst = {nm: max(float(np.max(np.abs(sg[nm]))) for sg in sigs) / bounds[nm]
             for nm in names} if sigs else {}
    return sigs, worst


def _check(u, signals, bounds: dict, fs: float) -> tuple[dict, dict]:
    """Peaks of the command, its rate and the device outputs (between samples where
    ``signals`` hold the held response), and each peak over its limit."""
    peaks = {"command": float(np.max(np.abs(u))),
             "rate": float(np.max(np.abs(np.diff(u))) * fs)}
    peaks.update({nm: float(np.max(np.abs(s))) for nm, s in signals.items()})
    ratios = {nm: peaks[nm] / lim for nm, lim in bounds.items() if lim is not None}
    return peaks, ratios


def _tighten(margins: dict, name: str, s_norm: np.ndarray, knots: np.ndarray,
             step: int = 1) -> None:
    """Tighten the knots' bounds of ``name`` (``s_norm``: the full model's signal over its
    limit, ``step`` points per sample interval)."""
    _tighten_around(margins, name, s_norm[knots * step], s_norm, knots, step)


def _tighten_around(margins: dict, name: str, at_knots: np.ndarray, other: np.ndarray,
                    knots: np.ndarray, step: int = 1, only_near: bool = False) -> None:
    """Tighten the knots' bounds of ``name`` by how much ``other`` (over the same limit,
    ``step`` points per sample interval: the full model's held response, or a scenario's
    samples) rises around each knot above the model's knot values ``at_knots``.

    At every knot the bound is tightened by at least how much the signal rises between the
    knots around it above its values at them (what the Hermite bound between knots, the hold
    between samples and the truncation still miss), so that the next solution, which may touch
    the limit at other knots, stays inside there as well; where it is over, by the overshoot on
    top. ``only_near``: only knots where ``other`` comes near its limit (the model's bound then
    leaves room for that scenario).
    """
    lo, hi = margins.setdefault(name, (np.zeros(knots.size), np.zeros(knots.size)))
    n_samples = (other.size - 1) // step + 1
    edges = np.concatenate([knots, [n_samples]]) * step
    for k in range(knots.size):
        a, b = edges[max(k - 1, 0)], edges[min(k + 2, knots.size)]
        seg, kseg = other[a:b], at_knots[max(k - 1, 0) : min(k + 2, knots.size)]
        for side, arr, kv in ((hi, seg, kseg), (lo, -seg, -kseg)):
            top = float(np.max(arr))
            if only_near and top < 1.0 - NEAR_LIMIT:
                continue
            excess = max(top - float(np.max(kv)), 0.0) + AIM_INSIDE
            over = top - (1.0 - AIM_INSIDE)
            side[k] = max(side[k] + max(over, 0.0), excess) if top > 1.0 else max(side[k], excess)


@dataclass(frozen=True)
class LimitProblem:
    """What :func:`refine_to_limits` tracks, on which plant, starting from which command.

    Attributes
    ----------
    plant : StateSpacePlant
        The continuous coupled building + exciter (input "command"; outputs include the
        targets, "stroke" and "stroke_velocity").
    fs : float
        Command sample rate, Hz.
    reference : (p, N) array_like
        Targets of ``targets`` over the whole command grid (pre-roll to post-roll).
    targets : list of str
        Tracked outputs, ``"<quantity>:<floor>"`` (acceleration, velocity or displacement).
    command_unit : str
        "N" (LMS, ATMD) or "m/s^2" (HMD).
    device_mass_kg : float
        Exciter mass (an HMD's force limit bounds mass x command).
    weights : (p,) array_like, optional
        Target weights.
    u_init : (N,) array_like, optional
        The unrefined (inverse-TF) command: returned if it fits; else the warm start.
    envelope_s : (t1, t2)
        The design's ramps; the command's ramp bounds unless the limits give ramps.
    full : DiscretePlant, optional
        ``plant`` discretised at 1/fs (computed if not given).
    fine : DiscretePlant, optional
        ``plant`` discretised at 1 / (``OVERSAMPLE`` fs): the response between samples
        (computed if not given).
    scenarios : tuple of DiscretePlant
        The exciter on other buildings (sampled from the identification's uncertainty),
        discretised at 1/fs: the limits are held on each of them as well.
    exciter_floor : int, optional
        The exciter's floor: with it a stroke-velocity limit is also held between the knots
        (its derivative, the stroke acceleration, is device minus floor acceleration).
    """

    plant: Any
    fs: float
    reference: Any
    targets: list
    command_unit: str
    device_mass_kg: float
    weights: Any = None
    u_init: Any = None
    envelope_s: tuple = (0.0, 0.0)
    full: Any = None
    exciter_floor: int | None = None
    scenarios: tuple = ()
    fine: Any = None


@dataclass(frozen=True)
class _KnotQP:
    """The QP on the knots: the plant at q dt, its rows, the bounds held at the knots."""

    coarse: Any
    q: int
    knots: np.ndarray
    above: float
    trows: Any
    u_max: float | None
    command: CommandBound
    bounded: list
    zero_end: list


def refine_to_limits(problem: LimitProblem, limits: RigProfile, *,
                     options: RefineOptions | None = None,
                     progress: Progress | None = None,
                     previous: LimitRefinement | None = None) -> LimitRefinement:
    """A command for ``problem.plant`` tracking its reference within ``limits`` (see the
    module doc).

    Parameters
    ----------
    problem : LimitProblem
        The plant, the targets and their weights, the unrefined command, the design's envelope.
    limits : RigProfile
        The rig's limits (its ramps, when set, replace the design's envelope).
    options : RefineOptions, optional
        Default :class:`RefineOptions()`.
    progress : Progress, optional
        One note per solve (None: silent).
    previous : LimitRefinement, optional
        A refinement of the same plant within the same limits (another record scale of a
        frontier): its model is reused and its solution warm-starts the first solve, and OSQP
        keeps its factorisation (only the reference, i.e. the residual rows' bounds, changes).

    Returns
    -------
    LimitRefinement
    """
    t_wall = time.perf_counter()
    options = RefineOptions() if options is None else options
    say = as_progress(progress).note
    r = np.atleast_2d(np.asarray(problem.reference, dtype=float))
    N = r.shape[1]
    if not limits.any:
        raise InputError("refinement: no limit given; expected at least a force (or HMD "
                         "acceleration), stroke, velocity or rate limit")
    missing = [t for t in problem.targets if t not in problem.plant.outputs]
    if missing:
        raise InputError(f"refinement: target {missing[0]!r} is not an output of the model "
                         "(expected '<acceleration|velocity|displacement>:<floor>' of a floor "
                         "it has)")
    u_init = problem.u_init
    u0 = np.zeros(N) if u_init is None else np.asarray(u_init, dtype=float).reshape(-1)
    if u0.size != N:
        raise InputError(f"refinement: the command has {u0.size} samples, the reference {N}")
    full = problem.plant.discretize(1.0 / problem.fs) if problem.full is None else problem.full
    fine = (problem.plant.discretize(1.0 / (OVERSAMPLE * problem.fs)) if problem.fine is None
            else problem.fine)
    problem = replace(problem, full=full, fine=fine)
    u_max = limits.command_limit(problem.command_unit, problem.device_mass_kg)
    bounds = {"command": u_max, "rate": limits.max_rate, "stroke": limits.allowed(STROKE),
              "stroke_velocity": limits.allowed(VELOCITY)}
    if problem.command_unit != "m/s^2":  # an HMD's acceleration is its command
        bounds["device_acceleration"] = limits.allowed(ACCELERATION)
    active = {k: v for k, v in bounds.items() if v is not None}

    # 1. the unrefined command, brought to rest at its end, if it fits
    if u_init is not None and np.any(u0 != 0):
        fitted = _unrefined_fits(problem, u0, active)
        if fitted is not None:
            say("the unrefined command fits every limit: no refinement needed")
            return replace(fitted, wall_time_s=time.perf_counter() - t_wall,
                           peak_memory_mb=_peak_memory_mb())
    # 2. knots, 3. the limit loop on the full-rate model
    kq = _knot_qp(problem, r, limits, u_max, options)
    u, result, sig, peaks, ratios, attempts = _limit_loop(problem, kq, r, u0, active, options,
                                                          previous, say)
    ramp = ramp_profile(N, 1.0 / problem.fs, kq.command.ramp_in_s, kq.command.ramp_out_s)
    peaks["ramp_excess"] = float(np.max(np.abs(u) - peaks["command"] * ramp, initial=0.0))
    return LimitRefinement(
        u, True, peaks, active, {nm: float(s[-1]) for nm, s in sig.items()}, decimate=kq.q,
        knots=int(kq.knots.size), band_above_knots=kq.above, attempts=attempts, result=result,
        solve_time_s=float(sum(a["solve_time_s"] for a in attempts)),
        setup_time_s=float(sum(a["setup_time_s"] for a in attempts)),
        wall_time_s=time.perf_counter() - t_wall,
        iterations=int(sum(a["iterations"] for a in attempts)), peak_memory_mb=_peak_memory_mb())


def _unrefined_fits(problem: LimitProblem, u0: np.ndarray, active: dict) \
        -> LimitRefinement | None:
    """The unrefined command, brought to rest at its end, if it fits every limit (else None)."""
    fs, full = problem.fs, problem.full
    n_post = int(round(float(problem.envelope_s[1]) * fs))
    rest = None
    cand = u0
    if n_post >= 6:
        rest = rest_correction(full, u0, n_post)
        cand = rest.command
    sig = _held_signals(problem, cand, _signal_names(active))
    peaks, ratios = _check(cand, sig, active, fs)
    _, worst = _scenario_ratios(problem.scenarios, cand, active)
    if max(ratios.values()) > 1.0 or max(worst.values(), default=0.0) > 1.0:
        return None
    return LimitRefinement(cand, False, peaks, active,
                           {nm: float(s[-1]) for nm, s in sig.items()}, rest=rest)


def _knot_qp(problem: LimitProblem, r: np.ndarray, limits: RigProfile, u_max: float | None,
             options: RefineOptions) -> _KnotQP:
    """The knot spacing (``decimate``, refused when the knots would miss the target's band),
    the plant at the knots and the bounds the QP holds there."""
    fs, N, weights = problem.fs, r.shape[1], problem.weights
    if options.decimate == "auto":
        q = choose_decimation(r, fs, weights=weights)
    else:
        q = int(options.decimate)
    above = band_above(r, fs, fs / (2 * q), weights)
    if q > 1 and above > KNOT_BAND_TOL:
        raise InputError(f"refinement: decimate = {q} puts the knots' Nyquist rate at "
                         f"{fs / (2 * q):.4g} Hz, above which the target carries "
                         f"{100 * above:.3g} % of its power (at most {100 * KNOT_BAND_TOL:g} %); "
                         "choose a smaller decimate or 'auto'")
    coarse = problem.full if q == 1 else problem.plant.discretize(q / fs)
    knots = np.arange(0, N, q)
    sr, vr = coarse.rows(["stroke", "stroke_velocity"])
    bounded = []
    s_max, v_max = limits.allowed(STROKE), limits.allowed(VELOCITY)
    if s_max is not None:
        # between the knots too: the stroke's Hermite interpolant through its velocity
        bounded.append(OutputBound("stroke", coarse.Cd[sr], coarse.Dd[sr, 0], s_max,
                                   c_rate=coarse.Cd[vr], d_rate=coarse.Dd[vr, 0],
                                   between=min(q - 1, BETWEEN_MAX)))
    if v_max is not None:
        rate_row: dict = {}
        floor = problem.exciter_floor
        if floor is not None and f"acceleration:{floor}" in coarse.outputs:
            ar, fr = coarse.rows(["device_acceleration", f"acceleration:{floor}"])
            rate_row = {"c_rate": coarse.Cd[ar] - coarse.Cd[fr],
                        "d_rate": coarse.Dd[ar, 0] - coarse.Dd[fr, 0],
                        "between": min(q - 1, BETWEEN_MAX)}
        bounded.append(OutputBound("stroke_velocity", coarse.Cd[vr], coarse.Dd[vr, 0],
                                   v_max, **rate_row))
    a_max = limits.allowed(ACCELERATION)
    if a_max is not None and problem.command_unit != "m/s^2":
        # an LMS's or ATMD's moving mass: its absolute acceleration is an output of the plant
        (ar,) = coarse.rows(["device_acceleration"])
        bounded.append(OutputBound("device_acceleration", coarse.Cd[ar], coarse.Dd[ar, 0],
                                   a_max))
    zero_end = [ZeroEnd("stroke", coarse.Cd[sr], coarse.Dd[sr, 0]),
                ZeroEnd("stroke_velocity", coarse.Cd[vr], coarse.Dd[vr, 0])]
    command = CommandBound(
        None if u_max is None else u_max * (1 - AIM_INSIDE / 2),
        None if limits.max_rate is None else limits.max_rate * (1 - AIM_INSIDE / 2),
        limits.ramp_in_s or problem.envelope_s[0], limits.ramp_out_s or problem.envelope_s[1])
    return _KnotQP(coarse, q, knots, above, coarse.rows(problem.targets), u_max, command,
                   bounded, zero_end)


def _limit_loop(problem: LimitProblem, kq: _KnotQP, r: np.ndarray, u: np.ndarray,
                active: dict, options: RefineOptions, previous: LimitRefinement | None,
                say: Callable[[str], None]):
    """Solve on the knots, check every sample on the full model, tighten where it is over;
    until every limit holds (SolverError after ``options.max_solves``)."""
    coarse, knots, q, bounded = kq.coarse, kq.knots, kq.q, kq.bounded
    fs, N = problem.fs, r.shape[1]
    u_max = kq.u_max
    margins: dict = {b.name: (np.full(knots.size, FIRST_INSIDE), np.full(knots.size, FIRST_INSIDE))
               for b in bounded}
    prepared = warm = None
    if previous is not None and previous.result is not None and previous.decimate == q \
            and previous.knots == knots.size:
        prepared, warm = previous.result.prepared, previous.result.warm
    attempts: list = []
    result = None
    for i in range(options.max_solves):
        t0 = time.perf_counter()
        qp = QPProblem(coarse.Ad, coarse.Bd[:, 0], coarse.Cd[kq.trows], coarse.Dd[kq.trows, 0],
                       r[:, knots], dt=q / fs, weights=problem.weights, u_init=u[knots],
                       command=kq.command, bounded=bounded, zero_end=kq.zero_end)
        result = refine_command(qp, options=options, prepared=prepared, warm=warm,
                                margins=margins)
        prepared, warm = result.prepared, result.warm
        u = np.interp(np.arange(N), knots, result.u)
        u[0] = 0.0  # the QP's v[0] = 0 holds to the solver's tolerance; the file holds 0
        u[knots[-1]:] = 0.0  # the QP ends at zero on the last knot
        if u_max is not None:
            u = np.clip(u, -u_max, u_max)  # OSQP's eps_abs: at most 1e-5 of the limit
        sig = _held_signals(problem, u, _signal_names(active))
        peaks, ratios = _check(u, sig, active, fs)
        scen, worst = _scenario_ratios(problem.scenarios, u, active)
        over = max([*ratios.values(), *worst.values()])
        attempts.append({"peak_over_limit": dict(ratios), "iterations": result.iterations,
                         **({"scenario_peak_over_limit": dict(worst)} if worst else {}),
                         "solver": result.solver, "wall_s": time.perf_counter() - t0,
                         "solve_time_s": result.solve_time_s,
                         "setup_time_s": result.setup_time_s,
                         "reused_factorisation": result.reused_factorisation})
        say(f"QP solve {i + 1}: {knots.size} knots (1/{q} of {N} samples), "
            f"{result.iterations} iterations, {result.solve_time_s:.2f} s, largest peak/limit "
            f"{over:.5f}{' (factorisation reused)' if result.reused_factorisation else ''} "
            f"[{time.perf_counter() - t0:.2f} s]")
        if worst:
            say(f"  on {len(scen)} scenario buildings: largest peak/limit "
                + ", ".join(f"{nm} {v:.5f}" for nm, v in worst.items()))
        if over <= 1.0:
            break
        for b in bounded:
            held = sig[b.name] / b.limit
            _tighten(margins, b.name, held, knots, OVERSAMPLE)
            for sg in scen if worst.get(b.name, 0.0) > 1.0 else ():
                _tighten_around(margins, b.name, held[knots * OVERSAMPLE], sg[b.name] / b.limit,
                                knots, only_near=True)
    else:
        both = {**ratios, **{f"{k} (on a scenario building)": v for k, v in worst.items()}}
        name = max(both, key=lambda k: both[k])
        raise SolverError(f"refinement: the refined command still exceeds the {name} limit by "
                          f"{100 * (both[name] - 1):.3f} % after {len(attempts)} solves "
                          f"(decimate = {q}); try decimate = 1 or tighter solver eps")
    assert result is not None
    return u, result, sig, peaks, ratios, attempts
