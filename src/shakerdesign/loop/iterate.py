"""Iterative drive correction from measured responses (the loop of MTS RPC and Siemens TWR).

Each step (Eq. 3.4's inverse, applied to the measured error instead of the target):

    U_{k+1}(ω) = U_b(ω) + G(ω) α(ω) T̂(ω)⁻¹ (R(ω) − Y_b(ω))

on the zero-padded DFT grid of the drive, where b is the best play so far (the latest unless the
error grew), R the band-limited target on the drive's grid, G the design's band-stop and band
limits (Eqs. 3.5–3.7) and the new drive is enveloped like the design (ramps t1, t2). With several
targets, T̂⁻¹ E is the weighted least-squares Σ wᵢ T̂ᵢ* Eᵢ / Σ wᵢ |T̂ᵢ|².

T̂ is one of

* ``model``: the design model's T_yu (Eqs. 3.2/3.20), α = gain;
* ``measured``: H1 = ⟨U* Y⟩ / ⟨|U|²⟩ from every drive/response pair so far, ⟨·⟩ the sum over
  the plays and a running mean over ``smooth_bins`` neighbouring bins of the padded DFT (Welch's
  segment averaging would cap the resolution far above the 0.02 Hz half-power width of the
  tower's first mode); the ordinary coherence γ² = |⟨U* Y⟩|² / (⟨|U|²⟩⟨|Y|²⟩) from the same
  averages, and α(ω) = gain · γ²(ω), falling where the measurement says little;
* ``blend``: γ² H1 + (1 − γ²) T_yu, with α(ω) = gain · γ²(ω): the model fills in where the
  coherence is low.

Divergence: when a play's target error exceeds the best one before it, the next step starts again
from the best drive with half the gain; after two such plays in a row the iteration stops and
keeps the best drive. With limits, every new drive is projected onto the rig's limits by the
refinement QP (:func:`.projection.project_to_limits`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.fft as sfft
from scipy.ndimage import uniform_filter1d

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import STROKE
from shakerdesign.drive.filters import envelope
from shakerdesign.drive.inverse import design_gain, pad_target
from shakerdesign.loop.drives import hold_ramps
from shakerdesign.model.plant import parse_output
from shakerdesign.verify.metrics import error_metrics

FRF_MODES = ("model", "measured", "blend")


def check_update(frf: str, gain: float) -> None:
    """Refuse an FRF source not in :data:`FRF_MODES` or a gain outside (0, 1] (InputError)."""
    if frf not in FRF_MODES:
        raise InputError(f"`frf` {frf!r}: expected one of {', '.join(FRF_MODES)}")
    if not 0 < gain <= 1:
        raise InputError(f"`gain` {gain:g}: expected 0 < gain <= 1")

#: Bins of the (2×-padded) drive DFT averaged into one H1 / coherence estimate.
SMOOTH_BINS = 5
#: Consecutive plays worse than the best after which the iteration stops.
MAX_WORSE = 2
#: Relative change of the target error that counts as worse / as progress (the 1 % sensor
#: noise moves a converged error by a few tenths of a percent from play to play).
CHANGE_RTOL = 0.01


def trac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Time response assurance criterion (aᵀb)² / (aᵀa · bᵀb) along the last axis (1 = same
    shape, 0 = orthogonal)."""
    num = np.sum(a * b, axis=-1) ** 2
    den = np.sum(a * a, axis=-1) * np.sum(b * b, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


@dataclass
class LoopTarget:
    """What the loop aims at, on the drive's grid and over the record.

    ``reference`` (p, n_cmd): band-limited targets on the drive's grid (what the correction
    tracks); ``full`` (q, n_rec): every floor acceleration's target over the record (what the
    errors are against); ``source``: "model" or "measured".
    """

    names: list[str]
    reference: np.ndarray
    floors: list[str]
    full: np.ndarray
    source: str = "model"
    info: dict = field(default_factory=dict)


@dataclass
class LoopContext:
    """The fixed part of an iteration: grid, filters, model FRF, target, limits."""

    run: Any  # the design's DesignResult
    targets: list[str]
    weights: np.ndarray
    target: LoopTarget
    nfft: int
    omega: np.ndarray
    gain_filter: np.ndarray  # G(ω) of the design
    env: np.ndarray
    model_frf: np.ndarray  # (p, nf) drive → targets, design model (drive's unit)
    limits: dict = field(default_factory=dict)
    drive_unit: str = ""
    drive_t0: float = 0.0
    projection_run: Any = None  # the run whose model projects drives (default: ``run``)
    actuator: Any = None  # ActuatorModel of a voltage drive
    rig: Any = None  # the RigProfile every drive is checked against (None: no rig)

    @property
    def fs(self) -> float:
        return float(self.run.design.fs)

    @property
    def n_cmd(self) -> int:
        return int(self.run.design.command.size)

    @property
    def record_slice(self) -> slice:
        d = self.run.design
        return slice(d.n_preroll, d.n_preroll + d.n_record)

    def predict(self, drive: np.ndarray, channel: str) -> np.ndarray:
        """The design model's ``channel`` (a record channel name) under ``drive`` (for the
        delay search)."""
        plant = self.run.exciter_plant
        u = self._exciter_units(drive)
        name = "device_acceleration" if channel == "exciter_acceleration" else channel
        return plant.simulate(u[None, :])[plant.rows([name])[0]]

    def _exciter_units(self, drive):
        if self.drive_unit == "V":
            return self.actuator.predict_acceleration(drive, self.fs)
        return drive


def model_target(run, floors: list[str]) -> LoopTarget:
    """The design model's target: its band-limited reference and full load response."""
    d = run.design
    rows = [run.floor_outputs.index(f) for f in floors]
    return LoopTarget(list(d.targets), d.reference.copy(), list(floors),
                      run.response_load[rows].copy(), "model")


def reference_on_drive_grid(run, y_record: np.ndarray, free_decay: np.ndarray) -> np.ndarray:
    """The band-limited version of a target (record + free decay) on the drive's grid, as the
    design builds its own reference (same padding, G and slice)."""
    d = run.design
    nfft, n_trial = d.info["nfft"], d.info["n_grid_preroll"]
    n_post = int(round(d.postroll_s * d.fs))
    pad = pad_target(y_record, free_decay, n_trial, n_post, nfft, d.fs, d.envelope_shape)
    G = design_gain(2 * np.pi * sfft.rfftfreq(nfft, 1.0 / d.fs), d.bands_rad_s, d.band_limit)
    banded = sfft.irfft(G * sfft.rfft(pad, axis=-1), n=nfft, axis=-1)
    start = n_trial - d.n_preroll
    return banded[:, start : start + d.command.size]


def make_context(run, *, limits=None, target: LoopTarget | None = None, drive_unit=None,
                 actuator=None, rig=None) -> LoopContext:
    """The loop's fixed part for a design run (its targets, G, envelope and model FRF).

    Parameters
    ----------
    run : DesignResult
        The design on the model (its command, reference, plant and load response).
    limits : dict, optional
        The rig's stroke, acceleration and force limits by
        :class:`~shakerdesign.core.limits.RigProfile` field, SI.
    target : LoopTarget, optional
        What to aim at; default the design model's target (:func:`model_target`).
    drive_unit : str, optional
        The drive's unit; "V" for a voltage drive through ``actuator``.
    actuator : ActuatorModel, optional
        The fitted actuator, whose forward model multiplies the model FRF for a voltage drive.
    rig : RigProfile, optional
        The rig every drive is checked against (its ramps held, its file checks passed).

    Returns
    -------
    LoopContext
    """
    d = run.design
    n = d.command.size
    nfft = sfft.next_fast_len(2 * n)
    omega = 2 * np.pi * sfft.rfftfreq(nfft, 1.0 / d.fs)
    floors = [f"acceleration:{f}" for f in run.model.dofs]
    targets = list(d.targets)
    for name in targets:
        if parse_output(name)[1] != "acceleration":
            raise InputError(f"target {name}: the loop measures accelerations; expected "
                             "FLOOR:acceleration targets")
    T = run.exciter_plant.frequency_response(omega, outputs=targets)[:, 0, :]
    unit = drive_unit or d.command_unit
    if unit == "V":
        if actuator is None:
            raise InputError("a voltage drive needs the job's actuator model")
        T = T * actuator.forward(omega / (2 * np.pi))[None, :]
    return LoopContext(
        run=run, targets=targets, weights=np.asarray(d.weights, dtype=float),
        target=target or model_target(run, floors), nfft=nfft, omega=omega,
        gain_filter=design_gain(omega, d.bands_rad_s, d.band_limit),
        env=envelope(n, d.fs, d.envelope_s[0], d.envelope_s[1], d.envelope_shape),
        model_frf=T, limits=dict(limits or {}), drive_unit=unit, drive_t0=-d.preroll_s,
        actuator=actuator, rig=rig)


def _smooth(x: np.ndarray, bins: int) -> np.ndarray:
    if bins <= 1:
        return x
    if np.iscomplexobj(x):
        return (uniform_filter1d(x.real, bins, axis=-1, mode="nearest")
                + 1j * uniform_filter1d(x.imag, bins, axis=-1, mode="nearest"))
    return uniform_filter1d(x, bins, axis=-1, mode="nearest")


@dataclass
class FRFEstimateLoop:
    """H1 (p, nf) and coherence (p, nf) on the loop's grid from ``n_pairs`` plays."""

    h1: np.ndarray
    coherence: np.ndarray
    n_pairs: int


def estimate_h1(drives, responses, nfft: int, smooth_bins: int = SMOOTH_BINS) -> FRFEstimateLoop:
    """H1 and coherence from every drive (n,) / response (p, n) pair (module doc)."""
    nf = nfft // 2 + 1
    p = np.atleast_2d(responses[0]).shape[0]
    suy = np.zeros((p, nf), dtype=complex)
    syy = np.zeros((p, nf))
    suu = np.zeros(nf)
    for u, y in zip(drives, responses, strict=True):
        U = sfft.rfft(u, nfft)
        Y = sfft.rfft(np.atleast_2d(y), nfft, axis=-1)
        suy += np.conj(U)[None, :] * Y
        suu += np.abs(U) ** 2
        syy += np.abs(Y) ** 2
    suy, suu, syy = _smooth(suy, smooth_bins), _smooth(suu, smooth_bins), _smooth(syy,
                                                                                   smooth_bins)
    tiny = 1e-300
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        h1 = np.where(suu > tiny, suy / np.maximum(suu, tiny), 0.0)
        coh = np.abs(suy) ** 2 / np.maximum(suu * syy, tiny)
    return FRFEstimateLoop(h1, np.clip(np.nan_to_num(coh), 0.0, 1.0), len(drives))


def play_errors(ctx: LoopContext, responses: dict) -> list[dict]:
    """e_t, e_f, nrms_eq323, rel_rms (Eqs. 3.8, 3.9, 3.23) and TRAC of every measured floor
    against the loop's full target over the record."""
    rs = ctx.record_slice
    names = [f for f in ctx.target.floors if f in responses]
    ya = np.vstack([responses[f][rs] for f in names])
    yf = ctx.target.full[[ctx.target.floors.index(f) for f in names]]
    m = error_metrics(ya, yf)
    t = trac(ya, yf)
    rows = []
    for i, name in enumerate(names):
        q, floor = name.split(":")
        rows.append({"floor": int(floor), "quantity": q, "target": name in ctx.targets,
                     **{k: float(v[i]) for k, v in m.items()}, "trac": float(t[i])})
    return rows


def target_error(rows: list[dict], ctx: LoopContext) -> float:
    """The weighted RMS of the targets' rel_rms: the one number the loop minimises."""
    w = ctx.weights
    vals = np.array([next(r["rel_rms"] for r in rows
                          if f"{r['quantity']}:{r['floor']}" == t) for t in ctx.targets])
    return float(np.sqrt(np.sum(w * vals**2) / np.sum(w)))


@dataclass
class IterationResult:
    """One step: the next drive and why (``summary`` JSON-able, per-play history)."""

    drive: np.ndarray
    summary: dict
    frf: FRFEstimateLoop | None = None
    history: list = field(default_factory=list)

    @property
    def status(self) -> str:
        return self.summary["status"]

    def to_dict(self) -> dict:
        return dict(self.summary)


def _gain_schedule(errors: list[float], gain: float):
    """(gain now, index of the best play, plays worse than the best in a row, notes)."""
    best = 0
    g = gain
    worse = 0
    notes = []
    for k in range(1, len(errors)):
        if errors[k] > errors[best] * (1 + CHANGE_RTOL):
            g *= 0.5
            worse += 1
            notes.append(f"play {k}: target rel_rms {errors[k]:.4g} > best {errors[best]:.4g} "
                         f"(play {best}): back to the best drive, gain halved to {g:.4g}")
        elif errors[k] < errors[best]:
            best = k
            worse = 0
    return g, best, worse, notes


#: Stroke limit on the model, as a fraction of the rig's, before any play has measured how the
#: test building's stroke compares with the model's (the floor under the HMD moves otherwise).
FIRST_STROKE_MARGIN = 0.9


def stroke_margin(ctx: LoopContext, base, limits: dict) -> dict:
    """``limits`` with the stroke limit the model must keep so the test building keeps the rig's.

    The HMD's stroke is its motion relative to a floor the model gets wrong; the last play
    measured both, so the model's limit is the rig's times 0.99 × (model peak / measured peak)
    for that drive (never above the rig's), or :data:`FIRST_STROKE_MARGIN` before any play;
    the other limits are kept 0.1 % inside (the refinement holds them to 0.05 %).
    """
    # the refinement holds a limit to 0.05 %: aim 0.1 % inside so the rig never clips
    out = {k: v * (1 - 1e-3) for k, v in limits.items()}
    s_max = limits.get(STROKE.key)
    if not s_max:
        return out
    if base is None or "stroke" not in base.responses:
        out[STROKE.key] = FIRST_STROKE_MARGIN * s_max
        return out
    plant = (ctx.projection_run or ctx.run).exciter_plant
    predicted = np.max(np.abs(plant.simulate(ctx._exciter_units(base.drive)[None, :])[
        plant.rows(["stroke"])[0]]))
    measured = np.max(np.abs(base.responses["stroke"]))
    ratio = predicted / measured if measured > 0 else 1.0
    out[STROKE.key] = float(s_max * min(1.0, 0.99 * ratio))
    return out


def iterate_step(ctx: LoopContext, plays, *, gain: float = 0.7, frf: str = "measured",
                 smooth_bins: int = SMOOTH_BINS, progress=None) -> IterationResult:
    """The next drive from every play so far (module doc: the update, FRFs, divergence).

    Parameters
    ----------
    ctx : LoopContext
        The design's grid, filters, model FRF, target and limits (:func:`make_context`).
    plays : list of AlignedRecord
        Every play so far, oldest first (:func:`.measured.align_record`).
    gain : float
        α of the update, 0 < gain <= 1 (halved after each play worse than the best).
    frf : {"model", "measured", "blend"}
        The transfer function the error is inverted through.
    smooth_bins : int
        Neighbouring bins averaged into H1 and the coherence.
    progress : Progress, optional
        Progress lines of the projection (refinement QP) on stderr.

    Returns
    -------
    IterationResult
        The next drive (or the best one, status "diverged"), per-play errors and a summary.
    """
    check_update(frf, gain)
    if not plays:
        raise InputError("iterate: no measured record")
    history = []
    for k, p in enumerate(plays):
        rows = play_errors(ctx, p.responses)
        history.append({"play": k, "target_rel_rms": target_error(rows, ctx), "errors": rows,
                        "delay_s": p.delay_s, "source": p.source})
    errs = [h["target_rel_rms"] for h in history]
    g, best, worse, notes = _gain_schedule(errs, gain)
    base = plays[best]
    summary = {"plays": len(plays), "frf": frf, "gain_requested": gain, "gain": g,
               "best_play": best, "best_target_rel_rms": errs[best],
               "last_target_rel_rms": errs[-1], "notes": notes,
               "target_source": ctx.target.source}
    if worse >= MAX_WORSE:
        summary["status"] = "diverged"
        summary["message"] = (f"the error grew in {worse} plays in a row (rel_rms "
                              f"{', '.join(f'{e:.3g}' for e in errs)}): stopped, keeping the best "
                              f"drive (play {best}, rel_rms {errs[best]:.4g})")
        return IterationResult(base.drive.copy(), summary, None, history)
    est = None
    T = ctx.model_frf
    alpha = np.full(ctx.omega.size, g)
    if frf in ("measured", "blend"):
        est = estimate_h1([p.drive for p in plays], [p.stack(ctx.targets) for p in plays],
                          ctx.nfft, smooth_bins)
        coh = np.sum(ctx.weights[:, None] * est.coherence, axis=0) / ctx.weights.sum()
        alpha = g * coh
        T = est.h1 if frf == "measured" else est.coherence * est.h1 \
            + (1 - est.coherence) * ctx.model_frf
        band = ctx.gain_filter > 0.5
        summary["coherence_mean_in_band"] = float(np.mean(coh[band])) if band.any() else None
    E = sfft.rfft(ctx.target.reference - base.stack(ctx.targets), ctx.nfft, axis=-1)
    w = ctx.weights[:, None]
    num = np.sum(w * np.conj(T) * E, axis=0)
    den = np.sum(w * np.abs(T) ** 2, axis=0)
    ok = den > 1e-24 * den.max()
    dU = np.zeros_like(num)
    dU[ok] = ctx.gain_filter[ok] * alpha[ok] * num[ok] / den[ok]
    du = sfft.irfft(dU, ctx.nfft)[: ctx.n_cmd]
    # the rig's ramps, when longer than the design's envelope, before the projection keeps the
    # stroke they leave
    drive = hold_ramps(ctx.env * (base.drive + du), ctx.fs, ctx.rig)
    prev_best = min(errs[:-1]) if len(errs) > 1 else np.inf
    stalled = len(errs) > 1 and errs[-1] > prev_best * (1 - CHANGE_RTOL) and not worse
    summary["status"] = "stalled" if stalled else "corrected"
    if stalled:
        summary["message"] = (f"play {len(errs) - 1} improved the best target rel_rms by less "
                              f"than {100 * CHANGE_RTOL:g} % ({prev_best:.4g} -> {errs[-1]:.4g}): "
                              "the drive has converged as far as this FRF and these limits allow")
    summary["correction_rel_rms"] = float(np.sqrt(np.mean(du**2) / max(np.mean(base.drive**2),
                                                                       1e-300)))
    if ctx.limits:
        from shakerdesign.loop.projection import project_to_limits, with_ramps

        if ctx.drive_unit == "V":
            raise InputError("limits on a voltage drive: project the acceleration drive "
                             "(iterate the acceleration command, then compensate)")
        limits = with_ramps(stroke_margin(ctx, base, ctx.limits), ctx.rig)
        drive, refinement = project_to_limits(ctx.projection_run or ctx.run, drive, limits,
                                              progress)
        summary["projection"] = {k: refinement.get(k) for k in
                                 ("limits", "status", "iterations", "solve_time_s", "decimate")}
        summary["projection"]["stroke_limit_on_model_m"] = limits.get(STROKE.key)
        summary["projection"]["model"] = ("identified test building" if ctx.projection_run
                                          is not None else "design model")
    return IterationResult(drive, summary, est, history)
