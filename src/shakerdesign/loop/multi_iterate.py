"""Iterative correction of several exciters' drives: MIMO drive generation.

Each step corrects every exciter's drive at once, bin by bin on the zero-padded DFT grid of
the drive (the multi-input form of :mod:`.iterate`'s update):

    D_{k+1}(ω) = D_b(ω) + α(ω) G(ω) D_e S · H_s⁺(ω) (R(ω) − Y_b(ω)),

b the best play so far, R the band-limited targets on the drive's grid, G the design's
band-stop and band limit, D_e = diag(G_e) each exciter's own band, S = diag(1/s_e) its column
scale (as :func:`~shakerdesign.drive.mimo.mimo_command`) and H_s⁺ the weighted, regularised
pseudo-inverse of the rectangular (targets × exciters) FRF H D_e S
(W the target weights, λ relative to each bin's largest singular value squared, as
:func:`~shakerdesign.drive.mimo.regularised_solve`, and a weight on the correction's double
integral below the first mode: :func:`mimo_correction`). The new drives are enveloped like
the design's.

H is one of

* ``model``: the design model's coupled FRF (every exciter on its floor), α = gain;
* ``measured``: the multi-input H1 estimate H = S_yx S_xx⁻¹ (:func:`estimate_h1_mimo`) from
  every play so far, S_xx (n_e × n_e) the drives' cross-spectral matrix and S_yx the
  responses' cross-spectra with the drives, each averaged over the plays (Welch's averages,
  one whole zero-padded play a segment: the resolution the first mode's 0.02 Hz half-power
  width needs; averaging neighbouring bins as well, ``smooth_bins``, biases H at the modes);
  α = gain · γ²(ω), γ² the multiple coherence (S_yx S_xx⁻¹ S_xy / S_yy) averaged over the
  targets with their weights;
* ``blend``: γ² H1 + (1 − γ²) H_model, α = gain · γ².

S_xx is invertible only if the drives are not coherent: a designed drive is one load seen
through the inverse, D(ω) = v(ω) A(ω), of rank one at every bin. A measured loop therefore
starts with n_e identification plays (:func:`identification_drives`): orthogonal random-phase
multisines, exciter e's phases drawn independently per exciter and bin and turned by
exp(2πj m e / n_e) in play m (±1 for two exciters), so that S_xx summed over them is diagonal
at every bin; each with the amplitude spectrum of the exciter's designed drive (smoothed, with
a floor over the band), within half of every limit of its rig on the design model and silent
over the last part of the grid, where the building decays. Later plays add their (coherent)
pairs to the same sums. The first corrected drive is the inverse of the identified FRF,
D = G D_e S H_s⁺ R (gain 1, α = γ²), every later one the update above. Each new drive is
filtered to the band once more (:func:`banded`) and its rig's ramps held.

Divergence is handled as for one exciter (:func:`.iterate._gain_schedule`): a play worse than
the best restarts from the best drive with half the gain; two in a row stop the iteration.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.fft as sfft

from shakerdesign.core.errors import InputError
from shakerdesign.drive.filters import envelope
from shakerdesign.drive.inverse import design_gain, pad_target
from shakerdesign.loop.drives import hold_ramps
from shakerdesign.loop.iterate import (
    CHANGE_RTOL,
    MAX_WORSE,
    IterationResult,
    _gain_schedule,
    _smooth,
    check_update,
    trac,
)
from shakerdesign.loop.multi_play import floor_channel
from shakerdesign.model.exciter_array import couple_exciters
from shakerdesign.model.plant import building_plant, parse_output
from shakerdesign.verify.metrics import error_metrics

#: What the loop calls an identification play (a drive's ``metadata["loop"]["kind"]``).
IDENTIFICATION = "identification"
#: Share of every rig limit an identification drive may use on the design model.
IDENTIFICATION_SHARE = 0.5
#: Floor of an identification drive's amplitude spectrum, a fraction of its peak in the band.
IDENTIFICATION_FLOOR = 0.05
#: Bins over which the designed drive's amplitude spectrum is smoothed for the multisine.
IDENTIFICATION_SMOOTH = 21
#: Decay times of the slowest mode left silent at the end of an identification drive (the
#: loop's DFT grid is at least this much longer than the drive; at most 40 % of the
#: identification play): the response has decayed within the record (to e⁻⁵), so its DFT leaks
#: little.
DECAY_TIMES = 5.0
#: μ of the update's weight on the correction's double integral (:func:`mimo_correction`).
STROKE_REGULARIZATION = 3e-4
#: S_xx with a condition number above this at a bin counts as singular there.
SXX_RCOND = 1e-8
#: Bins averaged into a multi-input H1: none, the identification plays' orthogonal drives make
#: S_xx invertible at every bin, and an average over bins biases H at the lightly damped modes
#: (where the target's energy is) by tens of percent.
MIMO_SMOOTH_BINS = 1


@dataclass
class MultiLoopContext:
    """The fixed part of a multi-exciter iteration: grid, filters, model FRF, target, rigs.

    ``reference`` (p, n_cmd): the band-limited targets on the drive's grid (tracked);
    ``full`` (q, n_rec): every floor's target over the record (what the errors are against),
    rows ``floors`` (record channel names ``FLOOR:acceleration``); ``model_frf`` (p, n_e, nf).
    """

    run: Any  # the design's MultiExciterResult
    labels: list
    exciters: list
    targets: list  # record channel names of the targets
    weights: np.ndarray
    reference: np.ndarray
    floors: list
    full: np.ndarray
    nfft: int
    omega: np.ndarray
    gain_filter: np.ndarray
    exciter_gain: np.ndarray
    scales: np.ndarray
    env: np.ndarray
    model_frf: np.ndarray
    rigs: dict = field(default_factory=dict)
    regularization: float = 0.0
    stroke_regularization: float = 0.0
    omega_1: float = 1.0  # the first natural frequency, rad/s
    decay_s: float = 0.0  # 1 / (ζ₁ ω₁): the slowest mode's decay time, s

    @property
    def design(self):
        return self.run.design

    @property
    def fs(self) -> float:
        return float(self.design.fs)

    @property
    def n_cmd(self) -> int:
        return int(self.design.commands.shape[1])

    @property
    def t0(self) -> float:
        return -float(self.design.result.preroll_s)

    @property
    def record_slice(self) -> slice:
        return self.design.record

    def plant(self, model=None):
        """The coupled plant of every exciter on ``model`` (default the design model)."""
        return couple_exciters(model or self.run.model, self.exciters,
                               self.labels).discretize(1.0 / self.fs)

    def predict(self, drive: np.ndarray, channel: str) -> np.ndarray:
        """The design model's record ``channel`` (``LABEL:exciter_acceleration``) under
        ``drive`` (n_e, n), for the delay search."""
        label, quantity = channel.split(":")
        name = f"device_acceleration:{label}" if quantity == "exciter_acceleration" \
            else f"{quantity}:{label}"
        return self.plant().simulate(drive, outputs=[name])[0]


def _reference(run, targets: list[str]) -> np.ndarray:
    """The band-limited targets on the drive's grid, as :func:`~shakerdesign.drive.mimo.\
mimo_command` builds them (same padding, G and slice)."""
    d, load = run.design, run.load
    r = d.result
    fs = r.fs
    n_post = int(round(r.postroll_s * fs))
    n_rec = r.n_record
    plant = building_plant(run.model, load.kind, load.floors).select(targets).discretize(
        1.0 / fs)
    y = plant.simulate(np.concatenate([load.data, np.zeros((load.data.shape[0], n_post))],
                                      axis=1))
    nfft, n_trial = r.info["nfft"], r.info["n_grid_preroll"]
    pad = pad_target(y[:, :n_rec], y[:, n_rec:], n_trial, n_post, nfft, fs,
                     d.options.envelope_shape)
    omega = 2 * np.pi * sfft.rfftfreq(nfft, 1.0 / fs)
    G = design_gain(omega, [list(b) for b in d.options.bands], d.options.band_limit)
    banded = sfft.irfft(G * sfft.rfft(pad, axis=-1), n=nfft, axis=-1)
    start = n_trial - r.n_preroll
    return banded[:, start:start + d.commands.shape[1]]


def make_multi_context(run, rigs=None, regularization: float | None = None,
                       stroke_regularization: float = STROKE_REGULARIZATION) -> \
        MultiLoopContext:
    """The loop's fixed part for a multi-exciter design ``run``
    (:class:`~shakerdesign.pipeline.multi_run.MultiExciterResult`).

    Parameters
    ----------
    run : MultiExciterResult
        The design on the model: commands, options, load and model.
    rigs : dict, optional
        Label -> RigProfile or None; default the design's own rigs.
    regularization : float, optional
        λ of the update's pseudo-inverse; default the design's.
    stroke_regularization : float
        μ of the weight on the correction's double integral (:func:`mimo_correction`).

    Returns
    -------
    MultiLoopContext
    """
    d = run.design
    labels, exciters = list(d.labels), list(d.exciters)
    for name in d.targets:
        if parse_output(name)[1] != "acceleration":
            raise InputError(f"target {name}: the loop measures accelerations; expected "
                             "FLOOR:acceleration targets")
    n = d.commands.shape[1]
    fs = d.fs
    from shakerdesign.model.building import modal_analysis

    modes = modal_analysis(run.model)
    omega_1 = 2 * np.pi * float(modes.natural_freq_hz[0])
    zeta = float(modes.damping_ratio[0]) if modes.damping_ratio is not None else 0.02
    decay_s = 1.0 / max(zeta * omega_1, 1e-9)
    # room on the grid for an identification play's free decay after the drive's length
    nfft = sfft.next_fast_len(max(2 * n, n + int(np.ceil(DECAY_TIMES * decay_s * fs))))
    omega = 2 * np.pi * sfft.rfftfreq(nfft, 1.0 / fs)
    o = d.options
    T = couple_exciters(run.model, exciters, labels).discretize(1.0 / fs).frequency_response(
        omega, outputs=list(d.targets))
    G = design_gain(omega, [list(b) for b in o.bands], o.band_limit)
    Ge = np.stack([b.gain(omega) for b in o.exciter_bands]) if o.exciter_bands \
        else np.ones((len(labels), omega.size))
    w = np.asarray(d.weights, dtype=float)
    band = G > 0
    col = np.sqrt(np.einsum("p,pef->ef", w, np.abs(T * Ge[None]) ** 2))
    scales = np.sqrt(np.mean(col[:, band] ** 2, axis=1)) if band.any() else np.ones(len(labels))
    scales[~(scales > 0)] = 1.0
    floor_rows = [i for i, nm in enumerate(d.outputs) if nm.startswith("acceleration:")]
    floors = [floor_channel(parse_output(d.outputs[i])[0]) for i in floor_rows]
    rigs = dict(zip(labels, run.rigs, strict=True)) if rigs is None else dict(rigs)
    lam = float(o.regularization if regularization is None else regularization)
    if not (np.isfinite(stroke_regularization) and stroke_regularization >= 0):
        raise InputError(f"`stroke_regularization` {stroke_regularization!r}: expected >= 0")
    return MultiLoopContext(
        run=run, labels=labels, exciters=exciters,
        targets=[floor_channel(parse_output(t)[0]) for t in d.targets], weights=w,
        reference=_reference(run, list(d.targets)), floors=floors,
        full=d.reference[floor_rows].copy(), nfft=nfft, omega=omega, gain_filter=G,
        exciter_gain=Ge, scales=scales,
        env=envelope(n, fs, o.envelope_s[0], o.envelope_s[1], o.envelope_shape),
        model_frf=T, rigs={lb: rigs.get(lb) for lb in labels}, regularization=lam,
        stroke_regularization=float(stroke_regularization), omega_1=omega_1, decay_s=decay_s)


@dataclass
class MimoFRFEstimate:
    """H1 (p, n_e, nf), the multiple coherence (p, nf) and the condition of S_xx (nf,) on the
    loop's grid, from ``n_pairs`` plays."""

    h1: np.ndarray
    coherence: np.ndarray
    condition: np.ndarray
    n_pairs: int


def estimate_h1_mimo(drives, responses, nfft: int,
                     smooth_bins: int = MIMO_SMOOTH_BINS) -> MimoFRFEstimate:
    """The multi-input H1 = S_yx S_xx⁻¹ from drive (n_e, n) / response (p, n) pairs.

    S_xx[i, j] = ⟨X_i X_j*⟩ and S_yx[p, j] = ⟨Y_p X_j*⟩, ⟨·⟩ the sum over the pairs and the
    running mean over ``smooth_bins`` bins of the ``nfft``-point DFT (module doc). Bins where
    S_xx is singular (condition above 1/:data:`SXX_RCOND`) get the minimum-norm solution.

    Examples
    --------
    Two plays of independent random drives through a constant 2×2 system:

    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> H = np.array([[1.0, 0.5], [-0.2, 2.0]])
    >>> x = [rng.standard_normal((2, 64)) for _ in range(2)]
    >>> est = estimate_h1_mimo(x, [H @ xi for xi in x], 128, smooth_bins=1)
    >>> bool(np.allclose(est.h1[:, :, 10], H))
    True
    """
    X0 = np.atleast_2d(drives[0])
    n_e = X0.shape[0]
    p = np.atleast_2d(responses[0]).shape[0]
    nf = nfft // 2 + 1
    sxx = np.zeros((n_e, n_e, nf), dtype=complex)
    syx = np.zeros((p, n_e, nf), dtype=complex)
    syy = np.zeros((p, nf))
    for x, y in zip(drives, responses, strict=True):
        X = sfft.rfft(np.atleast_2d(x), nfft, axis=-1)
        Y = sfft.rfft(np.atleast_2d(y), nfft, axis=-1)
        sxx += X[:, None, :] * np.conj(X[None, :, :])
        syx += Y[:, None, :] * np.conj(X[None, :, :])
        syy += np.abs(Y) ** 2
    sxx, syx, syy = (_smooth(a, smooth_bins) for a in (sxx, syx, syy))
    A = np.moveaxis(sxx, -1, 0)  # (nf, n_e, n_e), Hermitian
    s = np.linalg.svd(A, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        condition = np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)
    inv = np.linalg.pinv(A, rcond=SXX_RCOND, hermitian=True)
    h1 = np.einsum("fpi,fij->pjf", np.moveaxis(syx, -1, 0), inv)
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.real(np.einsum("pef,pef->pf", h1, np.conj(syx))) / syy
    coh = np.clip(np.nan_to_num(coh), 0.0, 1.0)
    return MimoFRFEstimate(h1, coh, condition, len(drives))


def mimo_correction(ctx: MultiLoopContext, frf: np.ndarray, error: np.ndarray,
                    alpha: np.ndarray) -> np.ndarray:
    """α G D_e S H_s⁺ E: the drives' correction spectra (n_e, nf) for the error spectra E
    (p, nf) through ``frf`` (p, n_e, nf) (module doc).

    H_s⁺ is the filtered SVD inverse of W^½ H D_e S at each bin, singular values σ mapped to
    σ / (σ² + λ σ₁² + μ(ω)²): λ the design's relative regularisation, and μ(ω) = μ σ_max
    (ω₁ / ω)² a Tikhonov weight on the correction's double integral (the displacement an HMD's
    acceleration or an LMS's force asks of its moving mass), σ_max the largest σ₁ over the
    band, ω₁ the first natural frequency and μ ``ctx.stroke_regularization``. Below the first
    mode the building hardly responds, so the sensor noise in E there would be inverted into
    drives whose stroke grows from play to play; μ = 3·10⁻⁴ keeps the two-HMD tower's stroke
    at a quarter of its rig's and changes the converged rel_rms by less than 0.001.
    """
    s = ctx.exciter_gain / ctx.scales[:, None]
    sw = np.sqrt(ctx.weights)
    A = np.moveaxis(sw[:, None, None] * frf * s[None], -1, 0)  # (nf, p, n_e)
    b = (sw[:, None] * error).T
    U, S, Vh = np.linalg.svd(A, full_matrices=False)
    band = ctx.gain_filter > 0.5
    s_max = float(S[band, 0].max()) if band.any() else float(S[:, 0].max(initial=0.0))
    with np.errstate(divide="ignore", over="ignore"):
        shape = (ctx.omega_1 / ctx.omega) ** 4
    mu2 = (ctx.stroke_regularization * s_max) ** 2 * np.nan_to_num(shape, posinf=1e300)
    den = S**2 + ctx.regularization * S[:, :1] ** 2 + mu2[:, None]
    floor = max(1e-12 * float(S[:, 0].max(initial=0.0)), np.finfo(float).tiny)
    with np.errstate(divide="ignore", invalid="ignore"):
        filt = np.where((S > SXX_RCOND * S[:, :1]) & (S > floor), S / den, 0.0)
    V = np.einsum("fie,fi->ef", Vh.conj(), np.einsum("fti,ft->fi", U.conj(), b) * filt)
    return alpha * ctx.gain_filter * s * V


def multi_play_errors(ctx: MultiLoopContext, responses: dict) -> list[dict]:
    """e_t, e_f, nrms_eq323, rel_rms (Eqs. 3.8, 3.9, 3.23) and TRAC of every measured floor
    against the loop's target over the record."""
    rs = ctx.record_slice
    names = [f for f in ctx.floors if f in responses]
    ya = np.vstack([responses[f][rs] for f in names])
    yf = ctx.full[[ctx.floors.index(f) for f in names]]
    m = error_metrics(ya, yf)
    t = trac(ya, yf)
    rows = []
    for i, name in enumerate(names):
        floor, q = name.split(":")
        rows.append({"floor": int(floor), "quantity": q, "channel": name,
                     "target": name in ctx.targets, **{k: float(v[i]) for k, v in m.items()},
                     "trac": float(t[i])})
    return rows


def target_rel_rms(rows: list[dict], ctx: MultiLoopContext) -> dict:
    """Each target's rel_rms from :func:`multi_play_errors`'s rows."""
    by = {r["channel"]: r["rel_rms"] for r in rows}
    return {t: by[t] for t in ctx.targets}


def weighted_error(per_target: dict, ctx: MultiLoopContext) -> float:
    """The weighted RMS of the targets' rel_rms: the number the gain schedule follows."""
    v = np.array([per_target[t] for t in ctx.targets])
    return float(np.sqrt(np.sum(ctx.weights * v**2) / np.sum(ctx.weights)))


def banded(ctx: MultiLoopContext, drives: np.ndarray) -> np.ndarray:
    """``drives`` (n_e, n_cmd) within the design's band and each exciter's, enveloped.

    The correction's cut to the grid and its envelope leak below the band; an HMD's stroke is
    the double integral of its command, so that leak (below 0.1 Hz on the tower) grows the
    stroke from play to play where no target asks for it. Filtering once more, and
    enveloping, keeps every drive in the band the design drives.
    """
    G = ctx.gain_filter * ctx.exciter_gain
    x = sfft.irfft(G * sfft.rfft(ctx.env * drives, ctx.nfft, axis=-1), ctx.nfft, axis=-1)
    return ctx.env * x[:, :ctx.n_cmd]


def _hold(ctx: MultiLoopContext, drives: np.ndarray) -> np.ndarray:
    return np.vstack([hold_ramps(u, ctx.fs, ctx.rigs.get(lb))
                      for u, lb in zip(drives, ctx.labels, strict=True)])


def identification_length(ctx: MultiLoopContext) -> int:
    """Samples of an identification play: the loop's DFT grid (the drive's length and the
    slowest mode's free decay), within every rig's longest command, at least the drive's."""
    n = ctx.nfft
    for rig in ctx.rigs.values():
        if rig is not None and rig.max_duration_s:
            n = min(n, int(rig.max_duration_s * ctx.fs))
    return max(n, ctx.n_cmd)


def identification_drives(ctx: MultiLoopContext, seed: int = 0,
                          share: float = IDENTIFICATION_SHARE) -> list[np.ndarray]:
    """The identification plays' drives: n_e orthogonal random-phase multisines (module doc).

    Exciter e's multisine has the amplitude spectrum of its designed drive (smoothed over
    :data:`IDENTIFICATION_SMOOTH` bins, floored at :data:`IDENTIFICATION_FLOOR` of its peak
    over its band, times G D_e) and phases φ_e(ω) uniform and independent per exciter and bin
    (``seed``); in play m its spectrum is turned by exp(2πj m e / n_e) (the DFT matrix: ±1,
    a Hadamard pattern, for two exciters), so that summed over the n_e plays S_xx is diagonal
    at every bin. Each is enveloped like the design and followed by :data:`DECAY_TIMES` decay
    times of the slowest mode of silence (at most 40 % of the play), and exciter e is scaled in
    every play alike to at most ``share`` of every limit of its rig (and of its command bound)
    on the design model.

    Returns
    -------
    list of (n_e, n_id) arrays
        One per identification play, :func:`identification_length` samples from the drive's
        t0: the multisine over the drive's length, then silence while the building decays.
    """
    fs, n_e = ctx.fs, len(ctx.labels)
    n = identification_length(ctx)
    n_act = min(ctx.n_cmd, n - int(min(DECAY_TIMES * ctx.decay_s * fs, 0.4 * n)))
    f_act = sfft.rfftfreq(n_act, 1.0 / fs)
    spec = _smooth(np.abs(sfft.rfft(ctx.design.commands, ctx.nfft, axis=-1)),
                   IDENTIFICATION_SMOOTH)
    shaping = ctx.gain_filter * ctx.exciter_gain
    rng = np.random.default_rng(seed)
    o = ctx.design.options
    env = envelope(n_act, fs, max(o.envelope_s[0], 1.0), max(o.envelope_s[1], 1.0),
                   o.envelope_shape)
    spectra = np.zeros((n_e, f_act.size), dtype=complex)
    for e in range(n_e):
        band = shaping[e] > 0.5
        peak = spec[e, band].max() if band.any() else spec[e].max()
        amp = np.maximum(spec[e], IDENTIFICATION_FLOOR * peak) * shaping[e]
        spectra[e] = np.interp(2 * np.pi * f_act, ctx.omega, amp) \
            * np.exp(1j * rng.uniform(0.0, 2 * np.pi, f_act.size))
    turn = np.exp(2j * np.pi * np.outer(np.arange(n_e), np.arange(n_e)) / n_e)  # (m, e)
    plays = []
    for m in range(n_e):
        drives = np.zeros((n_e, n))
        drives[:, :n_act] = sfft.irfft(turn[m][:, None] * spectra, n_act, axis=-1) * env
        plays.append(drives)
    # each exciter at its designed drive's RMS over the record, then within its rig
    for e in range(n_e):
        rms = np.sqrt(np.mean(plays[0][e, :n_act] ** 2))
        ref = np.sqrt(np.mean(ctx.design.commands[e, ctx.record_slice] ** 2))
        for d in plays:
            d[e] *= ref / rms if rms > 0 else 0.0
    for _ in range(2):  # the exciters couple through the building: scale, then check again
        scale = np.min([_rig_scale(ctx, d, share) for d in plays], axis=0)
        for d in plays:
            d *= scale[:, None]
    return [_hold(ctx, d) for d in plays]


def _rig_scale(ctx: MultiLoopContext, drives: np.ndarray, share: float) -> np.ndarray:
    """Per exciter, the factor that brings its outputs on the design model within ``share``
    of each limit of its rig (1 where already within, or with no rig)."""
    from shakerdesign.verify.multi_player import played_responses

    played = played_responses(ctx.run.model, ctx.exciters, drives, ctx.fs, [], ctx.labels)
    out = np.ones(len(ctx.labels))
    for e, (lb, ex) in enumerate(zip(ctx.labels, ctx.exciters, strict=True)):
        rig = ctx.rigs.get(lb)
        if rig is None:
            continue
        ratios = [played.peak(lb, lim.output)[0] / rig.allowed(lim)
                  for lim in rig.exciter_limits()]
        bound = rig.command_limit(ex.command_unit, ex.mass_kg)
        if bound:
            ratios.append(np.max(np.abs(drives[e])) / bound)
        worst = max(ratios, default=0.0)
        if worst > share:
            out[e] = share / worst
    return out


@dataclass(frozen=True)
class MultiIterateOptions:
    """The correction: ``gain`` (0 < gain <= 1), ``frf`` (model | measured | blend) and
    ``smooth_bins`` of the H1 estimate.

    Examples
    --------
    >>> MultiIterateOptions().frf
    'measured'
    """

    gain: float = 0.8
    frf: str = "measured"
    smooth_bins: int = MIMO_SMOOTH_BINS


def multi_iterate_step(ctx: MultiLoopContext, plays,
                       options: MultiIterateOptions = MultiIterateOptions()) -> IterationResult:
    """The next drives (n_e, n_cmd) from every play so far (module doc).

    Parameters
    ----------
    ctx : MultiLoopContext
        :func:`make_multi_context`.
    plays : list of AlignedRecord
        Every play so far, oldest first (:func:`.multi_play.align_multi`); those whose
        ``info["drive_kind"]`` is ``"identification"`` feed the FRF estimate only.
    options : MultiIterateOptions

    Returns
    -------
    IterationResult
        ``drive`` (n_e, n_cmd), the per-play history (each target's rel_rms) and a summary.
    """
    o = options
    check_update(o.frf, o.gain)
    if not plays:
        raise InputError("iterate: no measured record")
    history = []
    for k, p in enumerate(plays):
        rows = multi_play_errors(ctx, p.responses)
        per = target_rel_rms(rows, ctx)
        history.append({"play": k, "kind": p.info.get("drive_kind") or "drive",
                        "target_rel_rms": weighted_error(per, ctx), "targets": per,
                        "errors": rows, "delay_s": p.delay_s, "source": p.source})
    cand = [k for k, h in enumerate(history) if h["kind"] != IDENTIFICATION]
    if not cand and o.frf == "model":
        raise InputError("iterate: only identification plays; the model FRF needs a play of "
                         "a drive")
    errs = [history[k]["target_rel_rms"] for k in cand]
    g, best_i, worse, notes = _gain_schedule(errs, o.gain) if cand else (1.0, 0, 0, [])
    best = cand[best_i] if cand else None
    summary: dict = {"plays": len(plays), "frf": o.frf, "gain_requested": o.gain, "gain": g,
                     "best_play": best, "notes": notes,
                     "best_targets_rel_rms": None if best is None else history[best]["targets"],
                     "last_targets_rel_rms": history[-1]["targets"]}
    if worse >= MAX_WORSE and best is not None:
        summary["status"] = "diverged"
        summary["message"] = (f"the error grew in {worse} plays in a row: stopped, keeping the "
                              f"best drives (play {best})")
        return IterationResult(plays[best].drive.copy(), summary, None, history)
    est = None
    H = ctx.model_frf
    alpha = np.full(ctx.omega.size, g)
    if o.frf in ("measured", "blend"):
        est = estimate_h1_mimo([p.drive for p in plays], [p.stack(ctx.targets) for p in plays],
                               ctx.nfft, o.smooth_bins)
        band = ctx.gain_filter > 0.5
        singular = float(np.mean(est.condition[band] > 1 / SXX_RCOND)) if band.any() else 0.0
        if o.frf == "measured" and singular > 0.5:
            raise InputError(f"iterate: the plays' drives are coherent (S_xx singular in "
                             f"{100 * singular:.0f} % of the band): a measured FRF of several "
                             "exciters needs an identification play (incoherent drives), or "
                             "`frf` blend / model")
        coh = np.sum(ctx.weights[:, None] * est.coherence, axis=0) / ctx.weights.sum()
        alpha = g * coh
        H = est.h1 if o.frf == "measured" else est.coherence[:, None] * est.h1 \
            + (1 - est.coherence[:, None]) * ctx.model_frf
        summary["coherence_mean_in_band"] = float(np.mean(coh[band])) if band.any() else None
        summary["sxx_condition_median_in_band"] = float(np.median(est.condition[band])) \
            if band.any() else None
    if best is None:
        base_drive = np.zeros((len(ctx.labels), ctx.n_cmd))
        E = sfft.rfft(ctx.reference, ctx.nfft, axis=-1)
        summary["start"] = "the inverse of the identified FRF"
    else:
        base_drive = plays[best].drive
        E = sfft.rfft(ctx.reference - plays[best].stack(ctx.targets), ctx.nfft, axis=-1)
    dU = mimo_correction(ctx, H, E, alpha)
    du = sfft.irfft(dU, ctx.nfft, axis=-1)[:, :ctx.n_cmd]
    drive = _hold(ctx, banded(ctx, base_drive + du))
    stalled = len(errs) > 1 and not worse and errs[-1] > min(errs[:-1]) * (1 - CHANGE_RTOL)
    summary["status"] = "stalled" if stalled else "corrected"
    base_rms = max(float(np.mean(base_drive**2)), 1e-300)
    summary["correction_rel_rms"] = float(np.sqrt(np.mean(du**2) / base_rms)) \
        if best is not None else None
    return IterationResult(drive, summary, None, history)
