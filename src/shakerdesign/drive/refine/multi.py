"""Several exciters' commands refined together, each exciter within its own rig.

:func:`refine_exciters_to_limits` is the limit loop of :func:`~.limits.refine_to_limits` for
the drive of several exciters (:func:`~shakerdesign.drive.mimo.design_mimo`): one QP whose
decision vector stacks every exciter's command (:mod:`.multi_qp`), minimising the weighted
relative error of all targets, with every exciter's own limits (command: force, or an HMD's
acceleration; rate and ramps; stroke, stroke velocity and an LMS's or ATMD's moving-mass
acceleration, each less the rig's margin) and every exciter at rest at the end.

1. Commands that already fit every rig (after the joint post-roll rest correction the caller
   made) are returned at once: no QP.
2. Otherwise the QP is solved on knots every q samples (the single-exciter choice of q), on
   the plant discretised at q dt by first-order hold.
3. The full-rate model of all exciters together checks every sample of every exciter's
   outputs; where one is over its limit the QP's bound is tightened at the knots around it
   (:func:`~.limits._tighten`), until every limit holds. A drive that still breaks a limit
   after ``max_solves`` solves is refused with each exciter's peaks over its limits.
4. With ``scenarios`` (the same exciters on other buildings the drive may meet: sampled from
   the identification's uncertainty), every exciter's limits are held on each of them too, as
   for one exciter (:mod:`.limits`, step 4): where a scenario's output rises above its bound,
   the design model's bound at the knots around it is tightened by how much that scenario's
   output exceeds the model's there, and the QP is solved again; the loop ends when the model
   and every scenario are within every exciter's bounds.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError, SolverError
from shakerdesign.core.limits import ACCELERATION, STROKE, VELOCITY, RigProfile
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.drive.refine.formulations import QPCost
from shakerdesign.drive.refine.limits import (
    AIM_INSIDE,
    BETWEEN_MAX,
    FIRST_INSIDE,
    KNOT_BAND_TOL,
    _tighten,
    _tighten_around,
    band_above,
    choose_decimation,
)
from shakerdesign.drive.refine.multi_qp import (
    MultiBound,
    MultiQPBounds,
    MultiQPModel,
    commands_of,
    multi_sparse_qp,
    prepare_multi,
    warm_point,
)
from shakerdesign.drive.refine.options import RefineOptions, qp_weight
from shakerdesign.drive.refine.problem import ramp_profile
from shakerdesign.drive.refine.solver import solve
from shakerdesign.model.exciter_array import device_output
from shakerdesign.verify.player import OVERSAMPLE

#: A command below its bound is held under this share of its peak on the rig's ramps.
RAMP_INSIDE = 0.99
#: The bounded device outputs of each exciter and the limit of each (as for one exciter).
BOUNDED = (("stroke", STROKE), ("stroke_velocity", VELOCITY),
           ("device_acceleration", ACCELERATION))


@dataclass(frozen=True)
class ExciterLimitProblem:
    """What :func:`refine_exciters_to_limits` tracks, with which exciters, from which drive.

    Attributes
    ----------
    plant : StateSpacePlant
        The building with every exciter (:func:`~shakerdesign.model.exciter_array.\
couple_exciters`): inputs ``command:<label>``, outputs the targets and each exciter's
        ``stroke:<label>``, ``stroke_velocity:<label>``, ``device_acceleration:<label>``.
    fs : float
        Command sample rate, Hz.
    reference : (p, N) array_like
        Targets of ``targets`` over the whole command grid (pre-roll to post-roll).
    targets : sequence of str
        Tracked plant outputs.
    labels : sequence of str
        One per exciter, in the plant's input order.
    exciters : sequence of Exciter
        Their command units, masses and floors.
    weights : (p,) array_like, optional
        Target weights (default 1 each).
    u_init : (n_e, N) array_like
        The designed commands (at rest at the end): returned if they fit, else the warm start.
    envelope_s : (t1, t2)
        The design's ramps: the commands' ramp bounds where a rig gives none.
    full : DiscretePlant, optional
        ``plant`` discretised at 1/fs (computed if not given).
    scenarios : tuple of DiscretePlant
        Other buildings with the same exciters (``plant``'s inputs and device outputs),
        discretised at 1/fs, on which every exciter's limits are held too (default none).
    fine : DiscretePlant, optional
        ``plant`` discretised at 1 / (``OVERSAMPLE`` fs): every exciter's outputs between the
        samples, as the rig plays the commands (computed if not given).

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> from shakerdesign.model.exciter_array import couple_exciters
    >>> model = sd.shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    >>> exciters = [sd.LMS(200.0, 1), sd.HMD(100.0, 2)]
    >>> problem = ExciterLimitProblem(couple_exciters(model, exciters), 50.0, np.zeros((2, 100)),
    ...                               ["acceleration:1", "acceleration:2"], ["lms1", "hmd2"],
    ...                               exciters)
    >>> problem.plant.inputs
    ['command:lms1', 'command:hmd2']
    """

    plant: Any
    fs: float
    reference: Any
    targets: Sequence[str]
    labels: Sequence[str]
    exciters: Sequence[Any]
    weights: Any = None
    u_init: Any = None
    envelope_s: tuple = (0.0, 0.0)
    full: Any = None
    scenarios: tuple = ()
    fine: Any = None


@dataclass
class ExciterRefinement:
    """Commands of several exciters within their rigs, and how they were found.

    Attributes
    ----------
    commands : (n_e, N) ndarray
        The commands (each in its command unit), zero at both ends.
    refined : bool
        False when the given commands already fitted (returned at once).
    peaks, limits : dict
        Label -> name -> full-rate peak of "command", "rate" and each bounded output, and the
        bound held on it (the rig's limit less its margin).
    end_values : dict
        Label -> stroke and stroke velocity at the last sample (full-rate model).
    decimate, knots : int
        Knot spacing (samples) and number of knots.
    band_above_knots : float
        Fraction of the reference's power above the knots' Nyquist rate.
    attempts : list of dict
        Per solve: the largest peak/limit of each exciter, iterations, solver, times.
    n_states_used, n_states_full : int
        States in the QP's (truncated) model and in the coupled plant.
    truncation_bound : float
        The truncation's error bound over the band (relative, worst input and output).
    solve_time_s, setup_time_s, wall_time_s : float
    iterations : int
    peaks_before : dict
        Label -> name -> full-rate peak under the given (designed) commands.
    scenario_peak_over_bound : dict
        Label -> bounded output -> its largest peak over its bound on the ``scenarios``
        (empty without them).
    """

    commands: np.ndarray
    refined: bool
    peaks: dict
    limits: dict
    end_values: dict
    decimate: int = 1
    knots: int = 0
    band_above_knots: float = 0.0
    attempts: list = field(default_factory=list)
    n_states_used: int = 0
    n_states_full: int = 0
    truncation_bound: float = 0.0
    solve_time_s: float = 0.0
    setup_time_s: float = 0.0
    wall_time_s: float = 0.0
    iterations: int = 0
    peaks_before: dict = field(default_factory=dict)
    scenario_peak_over_bound: dict = field(default_factory=dict)

    def used_of_limit(self) -> dict[str, dict[str, float]]:
        """Label -> name -> peak over the bound held (<= 1 within the rig)."""
        return {lb: {nm: self.peaks[lb][nm] / v for nm, v in lims.items()}
                for lb, lims in self.limits.items()}

    def to_dict(self) -> dict:
        return {"refined": self.refined, "decimate": self.decimate, "knots": self.knots,
                "band_above_knots": self.band_above_knots, "peaks": self.peaks,
                "limits": self.limits, "peak_over_bound": self.used_of_limit(),
                "end_values": self.end_values, "attempts": list(self.attempts),
                "n_states_used": self.n_states_used, "n_states_full": self.n_states_full,
                "truncation_bound": self.truncation_bound, "iterations": self.iterations,
                "solve_time_s": self.solve_time_s, "setup_time_s": self.setup_time_s,
                "wall_time_s": self.wall_time_s,
                **({"scenario_peak_over_bound": self.scenario_peak_over_bound}
                   if self.scenario_peak_over_bound else {})}


def _bounds(problem: ExciterLimitProblem, rigs: Sequence[RigProfile | None]) -> dict:
    """Label -> name -> the bound held: "command" and "rate" on the command, each bounded
    device output its rig limits (an HMD's acceleration is its command: bounded there)."""
    out: dict = {}
    for label, ex, rig in zip(problem.labels, problem.exciters, rigs, strict=True):
        if rig is None:
            out[label] = {}
            continue
        b = {"command": rig.command_limit(ex.command_unit, ex.mass_kg), "rate": rig.max_rate}
        for name, lim in BOUNDED:
            if not (name == "device_acceleration" and ex.command_unit == "m/s^2"):
                b[name] = rig.allowed(lim)
        out[label] = {k: float(v) for k, v in b.items() if v is not None}
    return out


def _signals(full, commands: np.ndarray, labels) -> dict:
    names = [device_output(q, lb) for lb in labels for q, _ in BOUNDED]
    Y = full.simulate(commands, outputs=names)
    out: dict = {lb: {} for lb in labels}
    for name, y in zip(names, Y, strict=True):
        quantity, label = name.split(":")
        out[label][quantity] = y
    return out


def _held_signals(fine, commands: np.ndarray, labels) -> dict:
    """The bounded device outputs as the rig plays ``commands`` (first-order hold):
    ``OVERSAMPLE`` exact points per sample interval of the full model, point
    ``k * OVERSAMPLE`` being sample ``k``, as the single exciter's check
    (:func:`~shakerdesign.verify.player.held_response`)."""
    N = commands.shape[1]
    t = np.arange((N - 1) * OVERSAMPLE + 1) / OVERSAMPLE
    return _signals(fine, np.array([np.interp(t, np.arange(N), u) for u in commands]), labels)


def _check(commands, signals, bounds: dict, labels, fs: float):
    """Label -> name -> peak, and -> peak over its bound."""
    peaks, ratios = {}, {}
    for j, lb in enumerate(labels):
        u = commands[j]
        pk = {"command": float(np.max(np.abs(u))), "rate": float(np.max(np.abs(np.diff(u))) * fs)}
        pk.update({nm: float(np.max(np.abs(s))) for nm, s in signals[lb].items()})
        peaks[lb] = pk
        ratios[lb] = {nm: pk[nm] / v for nm, v in bounds[lb].items()}
    return peaks, ratios


def _scenario_ratios(scenarios, commands: np.ndarray, bounds: dict, labels):
    """Each scenario's bounded device outputs under ``commands``, and label -> output -> the
    largest peak over its bound across the scenarios (the command and its rate are the same on
    every building: checked on the model)."""
    sigs = [_signals(sc, commands, labels) for sc in scenarios]
    worst = {lb: {nm: max(float(np.max(np.abs(sg[lb][nm]))) for sg in sigs) / bounds[lb][nm]
                  for nm, _ in BOUNDED if nm in bounds[lb]} for lb in labels} if sigs else {}
    return sigs, worst


def _worst(ratios: dict) -> tuple[str, str, float]:
    """(label, limit, ratio) of the largest peak over bound."""
    flat = [(lb, nm, v) for lb, r in ratios.items() for nm, v in r.items()]
    return max(flat, key=lambda t: t[2]) if flat else ("", "", 0.0)


@dataclass(frozen=True)
class _Knots:
    """The QP on the knots: the plant's rows at q dt and every exciter's bounds there."""

    model: MultiQPModel
    q: int
    knots: np.ndarray
    above: float
    u_max: np.ndarray  # (m,) command bound held (inf: none)
    rate: np.ndarray  # (m,) rate bound (inf: none)
    ramps: tuple  # per exciter (ramp_in_s, ramp_out_s)
    rig_ramps: tuple  # per exciter, the ramps its rig checks on the command's own peak


def _knot_model(problem: ExciterLimitProblem, r: np.ndarray, bounds: dict, rigs,
                options: RefineOptions) -> _Knots:
    fs, weights = problem.fs, problem.weights
    q = choose_decimation(r, fs, weights=weights) if options.decimate == "auto" \
        else int(options.decimate)
    above = band_above(r, fs, fs / (2 * q), weights)
    if q > 1 and above > KNOT_BAND_TOL:
        raise InputError(f"refinement: decimate = {q} puts the knots' Nyquist rate at "
                         f"{fs / (2 * q):.4g} Hz, above which the target carries "
                         f"{100 * above:.3g} % of its power (at most {100 * KNOT_BAND_TOL:g} %); "
                         "choose a smaller decimate or 'auto'")
    coarse = problem.full if q == 1 else problem.plant.discretize(q / fs)
    trows = coarse.rows(list(problem.targets))
    between = min(q - 1, BETWEEN_MAX)
    bounded = []
    for label, ex in zip(problem.labels, problem.exciters, strict=True):
        b = bounds[label]
        sr, vr, ar = coarse.rows([device_output(nm, label) for nm, _ in BOUNDED])
        if "stroke" in b:
            bounded.append(MultiBound(f"stroke:{label}", coarse.Cd[sr], coarse.Dd[sr], b["stroke"],
                                      coarse.Cd[vr], coarse.Dd[vr], between))
        if "stroke_velocity" in b:
            # its derivative, the stroke acceleration: device minus floor acceleration
            (fr,) = coarse.rows([f"acceleration:{ex.floor}"])
            bounded.append(MultiBound(f"stroke_velocity:{label}", coarse.Cd[vr], coarse.Dd[vr],
                                      b["stroke_velocity"], coarse.Cd[ar] - coarse.Cd[fr],
                                      coarse.Dd[ar] - coarse.Dd[fr], between))
        if "device_acceleration" in b:
            bounded.append(MultiBound(f"device_acceleration:{label}", coarse.Cd[ar],
                                      coarse.Dd[ar], b["device_acceleration"]))
    ends = coarse.rows([device_output(nm, lb) for lb in problem.labels
                        for nm in ("stroke", "stroke_velocity")])
    model = MultiQPModel(coarse.Ad, coarse.Bd, coarse.Cd[trows], coarse.Dd[trows],
                         tuple(bounded), coarse.Cd[ends], coarse.Dd[ends], q / fs)
    u_max = np.array([bounds[lb].get("command", np.inf) for lb in problem.labels])
    rate = np.array([bounds[lb].get("rate", np.inf) for lb in problem.labels])
    t1, t2 = (float(v) for v in problem.envelope_s)
    ramps = tuple((rig.ramp_in_s or t1, rig.ramp_out_s or t2) if rig is not None else (t1, t2)
                  for rig in rigs)
    rig_ramps = tuple((0.0, 0.0) if rig is None else (rig.ramp_in_s, rig.ramp_out_s)
                      for rig in rigs)
    return _Knots(model, q, np.arange(0, r.shape[1], q), above, u_max, rate, ramps, rig_ramps)


def refine_exciters_to_limits(problem: ExciterLimitProblem,
                              rigs: Sequence[RigProfile | None], *,
                              options: RefineOptions | None = None,
                              progress: Progress | None = None) -> ExciterRefinement:
    """Commands of several exciters tracking the reference, each within its own rig (see the
    module doc).

    Parameters
    ----------
    problem : ExciterLimitProblem
        The coupled plant, the targets and weights, the designed commands, the envelope.
    rigs : sequence of RigProfile or None
        One per exciter (None: that exciter unlimited, only brought to rest).
    options : RefineOptions, optional
        Regularisation, truncation, decimation, solver, ``max_solves``.
    progress : Progress, optional
        One note per solve.

    Returns
    -------
    ExciterRefinement

    Raises
    ------
    InputError
        No exciter has a limit; shapes that do not match.
    SolverError
        The solver failed, or a limit still broken after ``options.max_solves`` solves (the
        message names each exciter's largest peak over its limit).

    Examples
    --------
    Two LMS on a two-storey building, the roof's within a 0.2 m stroke:

    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> from shakerdesign.model.exciter_array import couple_exciters
    >>> model = sd.shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    >>> exciters = [sd.LMS(200.0, 1), sd.LMS(200.0, 2)]
    >>> plant = couple_exciters(model, exciters)
    >>> t = np.arange(400) / 50.0
    >>> ref = np.vstack([np.sin(2 * np.pi * t), np.sin(2 * np.pi * t)]) * np.sin(np.pi * t / 8)
    >>> from shakerdesign.core.limits import FORCE, STROKE
    >>> rig = sd.RigProfile(**{STROKE.key: 0.02, FORCE.key: 2000.0})
    >>> out = refine_exciters_to_limits(ExciterLimitProblem(
    ...     plant, 50.0, ref, ["acceleration:1", "acceleration:2"], ["lms1", "lms2"], exciters,
    ...     u_init=np.zeros((2, 400)), envelope_s=(1.0, 1.0)), [rig, rig])
    >>> out.refined, max(max(r.values()) for r in out.used_of_limit().values()) <= 1.0
    (True, True)
    """
    t_wall = time.perf_counter()
    options = RefineOptions() if options is None else options
    say = as_progress(progress).note
    labels = list(problem.labels)
    m = len(labels)
    if len(rigs) != m or len(problem.exciters) != m:
        raise InputError(f"refinement: {len(rigs)} rigs and {len(problem.exciters)} exciters "
                         f"for {m} labels; give one of each per exciter")
    if not any(r is not None and r.any for r in rigs):
        raise InputError("refinement: no exciter has a limit; expected at least one `rig` with "
                         "a force (or HMD acceleration), stroke, velocity or rate limit")
    r = np.atleast_2d(np.asarray(problem.reference, dtype=float))
    N = r.shape[1]
    u0 = np.zeros((m, N)) if problem.u_init is None \
        else np.atleast_2d(np.asarray(problem.u_init, dtype=float))
    if u0.shape != (m, N):
        raise InputError(f"refinement: the commands are {u0.shape}, expected ({m}, {N}) (one "
                         "row per exciter, as long as the reference)")
    missing = [t for t in problem.targets if t not in problem.plant.outputs]
    if missing:
        raise InputError(f"refinement: target {missing[0]!r} is not an output of the model")
    w = np.ones(r.shape[0]) if problem.weights is None \
        else np.asarray(problem.weights, dtype=float).reshape(-1)
    full = problem.plant.discretize(1.0 / problem.fs) if problem.full is None else problem.full
    fine = (problem.plant.discretize(1.0 / (OVERSAMPLE * problem.fs)) if problem.fine is None
            else problem.fine)
    problem = replace(problem, full=full, fine=fine)
    bounds = _bounds(problem, rigs)
    fs = problem.fs
    sig = _held_signals(fine, u0, labels)
    before, ratios = _check(u0, sig, bounds, labels, fs)
    _, scen0 = _scenario_ratios(problem.scenarios, u0, bounds, labels)
    if np.any(u0 != 0) and max(_worst(ratios)[2], _worst(scen0)[2]) <= 1.0:
        say("the designed commands fit every exciter's rig: no refinement needed")
        return ExciterRefinement(u0, False, before, bounds, _ends(sig),
                                 wall_time_s=time.perf_counter() - t_wall, peaks_before=before,
                                 scenario_peak_over_bound=scen0)
    kn = _knot_model(problem, r, bounds, rigs, options)
    out = _limit_loop(problem, kn, r, w, u0, bounds, options, say)
    return replace(out, wall_time_s=time.perf_counter() - t_wall, peaks_before=before)


def _ends(sig: dict) -> dict:
    return {lb: {nm: float(s[nm][-1]) for nm in ("stroke", "stroke_velocity")}
            for lb, s in sig.items()}


def _excesses(ratios: dict) -> str:
    """"lms50's force bound by 12.3 %; ..." for every peak over its bound."""
    over = [f"{lb}'s {nm} bound by {100 * (v - 1):.3g} %" for lb, rr in ratios.items()
            for nm, v in rr.items() if v > 1.0]
    return "; ".join(over) if over else "no bound"


def _limit_loop(problem: ExciterLimitProblem, kn: _Knots, r, w, u0, bounds, options, say):
    """Solve on the knots, check every exciter on the full model, tighten where over."""
    labels, fs, N = list(problem.labels), problem.fs, r.shape[1]
    knots, q, m = kn.knots, kn.q, len(labels)
    L = knots.size
    t0 = time.perf_counter()
    before_ratios = _check(u0, _held_signals(problem.fine, u0, labels), bounds, labels, fs)[1]
    # scale of each command: its bound, else its designed peak
    peak0 = np.max(np.abs(u0), axis=1)
    u_s = np.where(np.isfinite(kn.u_max), kn.u_max, np.where(peak0 > 0, peak0, 1.0))
    pm = prepare_multi(kn.model, r[:, knots], w, u0[:, knots], u_s,
                       band_hz=options.band_hz, tol=options.truncation_tol)
    r_s = pm.row_w[:, None] * r[:, knots]
    v0 = u0[:, knots] / u_s[:, None]
    vb = np.empty((m, L))
    ramps = [ramp_profile(L, q / fs, *r_) for r_ in kn.ramps]
    ramps_full = [ramp_profile(N, 1.0 / fs, *r_) if any(r_) else None for r_ in kn.rig_ramps]
    for j, ramp in enumerate(ramps):
        amp = kn.u_max[j] * (1 - AIM_INSIDE / 2) / u_s[j]
        on_ramp = amp if np.isfinite(amp) else max(float(np.max(np.abs(v0[j]))), 1.0)
        vb[j] = np.where(ramp < 1.0, ramp * on_ramp, amp)
    dv = kn.rate * (1 - AIM_INSIDE / 2) * q / fs / u_s if np.isfinite(kn.rate).any() else None
    names = [b.name for b in kn.model.bounded]
    margins = {nm: (np.full(L, FIRST_INSIDE), np.full(L, FIRST_INSIDE)) for nm in names}
    cost = QPCost(options.reg_u, options.reg_rate, qp_weight(L, options.solver))
    setup = time.perf_counter() - t0
    attempts: list = []
    x0 = warm_point(pm, r_s, v0) if options.solver.solver == "OSQP" else None
    for i in range(options.max_solves):
        t1 = time.perf_counter()
        lo = np.array([-1.0 + margins[nm][0] for nm in names]).reshape(-1, L)
        hi = np.array([1.0 - margins[nm][1] for nm in names]).reshape(-1, L)
        data = multi_sparse_qp(pm, r_s, MultiQPBounds(vb, dv, lo, hi), cost, q / fs)
        try:
            x, info, _ = solve(data, options.solver, x0=x0)
        except SolverError as exc:
            raise SolverError(f"refinement of {m} exciters: {exc}; the designed commands "
                              "exceed " + _excesses(before_ratios)) from None
        x0 = x
        U = commands_of(x, pm, L) * u_s[:, None]
        commands = np.array([np.interp(np.arange(N), knots, U[j]) for j in range(m)])
        commands[:, 0] = 0.0  # the QP's v[0] = 0 holds to the solver's tolerance
        commands[:, knots[-1]:] = 0.0  # the QP ends at zero on the last knot
        commands = np.clip(commands, -kn.u_max[:, None], kn.u_max[:, None])
        sig = _held_signals(problem.fine, commands, labels)
        peaks, ratios = _check(commands, sig, bounds, labels, fs)
        scen, worst = _scenario_ratios(problem.scenarios, commands, bounds, labels)
        # a rig's ramps scale with the command's own peak: a command below its bound must
        # ramp under that peak, so its ramp bound follows the peak it reached (1 % under it:
        # the peak may fall a little when the ramps tighten)
        for j, lb in enumerate(labels):
            if ramps_full[j] is None:
                continue
            peak = peaks[lb]["command"]
            ramp_over = float(np.max(np.abs(commands[j]) - peak * ramps_full[j]))
            if ramp_over > 1e-12 * peak:
                ratios[lb]["ramp"] = 1.0 + ramp_over / peak
                vb[j] = np.minimum(vb[j], np.where(ramps[j] < 1.0, ramps[j] * RAMP_INSIDE * peak
                                                   / u_s[j], vb[j]))
        label, limit, over = _worst(ratios)
        s_label, s_limit, s_over = _worst(worst)
        attempts.append({"peak_over_bound": {lb: dict(v) for lb, v in ratios.items()},
                         **({"scenario_peak_over_bound": {lb: dict(v) for lb, v in
                                                          worst.items()}} if worst else {}),
                         "iterations": info.iterations, "solver": info.solver,
                         "solve_time_s": info.solve_time_s, "setup_time_s": info.setup_time_s,
                         "wall_s": time.perf_counter() - t1})
        say(f"QP solve {i + 1} ({m} exciters): {L} knots (1/{q} of {N} samples), "
            f"{info.iterations} iterations, {info.solve_time_s:.2f} s, largest peak/limit "
            f"{over:.5f} ({label} {limit}) [{time.perf_counter() - t1:.2f} s]")
        if worst:
            say(f"  on {len(scen)} scenario buildings: largest peak/limit {s_over:.5f} "
                f"({s_label} {s_limit})")
        if max(over, s_over) <= 1.0:
            break
        for b in kn.model.bounded:
            quantity, lb = b.name.split(":")
            s_norm = sig[lb][quantity] / b.limit
            _tighten(margins, b.name, s_norm, knots, OVERSAMPLE)
            for sg in scen if worst.get(lb, {}).get(quantity, 0.0) > 1.0 else ():
                _tighten_around(margins, b.name, s_norm[knots * OVERSAMPLE],
                                sg[lb][quantity] / b.limit, knots, only_near=True)
    else:
        on_scen = {f"{lb} (on a scenario building)": v for lb, v in worst.items()}
        raise SolverError(
            f"refinement of {m} exciters: after {len(attempts)} solves (decimate = {q}) the "
            f"commands still exceed {_excesses({**ratios, **on_scen})}; try decimate = 1 or "
            "more solves")
    return ExciterRefinement(
        commands, True, peaks, bounds, _ends(sig), decimate=q, knots=int(L),
        band_above_knots=kn.above, attempts=attempts, n_states_used=int(pm.B.shape[0]),
        n_states_full=int(pm.n_full), truncation_bound=pm.error_bound,
        solve_time_s=float(sum(a["solve_time_s"] for a in attempts)),
        setup_time_s=setup + float(sum(a["setup_time_s"] for a in attempts)),
        iterations=int(sum(a["iterations"] for a in attempts)),
        scenario_peak_over_bound=worst)
