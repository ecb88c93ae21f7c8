"""Several exciters in one drive: the inverse of the rectangular transfer matrix, bin by bin.

With n_e exciters and n_t ≥ n_e targets the transfer matrix T(e^{jωΔt}) (n_t × n_e, the
discrete coupled model's, as in :mod:`shakerdesign.drive.inverse`) has no inverse; the command
spectrum at each DFT bin is the weighted, Tikhonov-regularised least-squares solution (the
multi-input form of Eqs. 3.3/3.4 and 3.21/3.22)

    U = G_t · D_e S · argmin_V ‖W^½ (T D_e S V − Y)‖² + λ σ₁² ‖V‖²,

W = diag(wᵢ) the target weights, G_t the design gain (band-stop notches, Eq. 3.6, and band
limit, as for one exciter), D_e = diag(G_e) each exciter's own band-stop and band limit (where
G_e = 0 that exciter is absent and the others do what they can), S = diag(1/s_e) a constant
scale per exciter (the RMS of its column over the band, so that λ weighs N and m/s² alike), σ₁
the bin's largest singular value of W^½ T D_e S, λ the relative regularisation. It is solved by
the SVD of each bin: singular values below ``rcond`` σ₁ are dropped (counted as singular bins);
with λ = 0 the solution is the pseudo-inverse, and for n_t = n_e with full rank the exact
inverse T⁻¹ Y. With one exciter and one target it is :func:`~shakerdesign.drive.inverse.\
design_command`'s U = G Y / T.

The target on the grid (its pre-roll room, the record, the free decay tapered over the post-
roll: :func:`~shakerdesign.drive.inverse.pad_target`), the cut of the non-causal part
(:func:`~shakerdesign.drive.inverse.shortest_noncausal`, the targets changed by less than
``noncausal_tol``) and the envelope are those of the single-exciter design, applied to every
exciter's command on one common time axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.fft as sfft

from shakerdesign.core.errors import InputError
from shakerdesign.drive.filters import BandLimit, envelope
from shakerdesign.drive.inverse import design_gain, pad_target, shortest_noncausal
from shakerdesign.loads import as_load
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.exciter_array import checked_labels, couple_exciters
from shakerdesign.model.exciters import Exciter
from shakerdesign.model.plant import DiscretePlant, building_plant, output_name, parse_output
from shakerdesign.verify.player import DFTResponse


@dataclass(frozen=True)
class ExciterBand:
    """Where one exciter may act: its own band-stop notches (rad/s, Eq. 3.6) and band limit.

    Examples
    --------
    >>> band = ExciterBand.from_hz(0.2, 8.0)        # an HMD driven from 0.2 to 8 Hz
    >>> float(band.gain([0.0, 2 * 3.14159 * 1.0, 2 * 3.14159 * 20.0])[1])
    1.0
    """

    notches: tuple = ()
    band_limit: BandLimit | None = None

    @classmethod
    def from_hz(cls, lo_hz: float | None, hi_hz: float | None, taper: float = 0.2,
                notches: tuple = ()) -> ExciterBand:
        """Pass band [lo_hz, hi_hz] with half-cosine edges (:meth:`BandLimit.from_hz`)."""
        return cls(tuple(notches), BandLimit.from_hz(lo_hz, hi_hz, taper))

    def gain(self, omega) -> np.ndarray:
        """G_e(ω): the notches times the band-limit edges."""
        return design_gain(omega, [list(b) for b in self.notches], self.band_limit)

    def to_dict(self) -> dict:
        return {"notches_rad_s": [list(map(float, b)) for b in self.notches],
                "band_limit": self.band_limit.to_dict() if self.band_limit else None}


@dataclass(frozen=True)
class MimoOptions:
    """How :func:`design_mimo` shapes the commands.

    Attributes
    ----------
    weights : sequence of float, optional
        Least-squares weight of each target (default 1 each).
    bands : sequence of [w1, w2]
        Band-stop notches of the design, rad/s (Eq. 3.6), on the target and every command.
    band_limit : BandLimit, optional
        Band limit of the design (the band-limited target is the reference of ``rel_rms_band``).
    exciter_bands : sequence of ExciterBand
        One per exciter, or empty: where each exciter may act (on top of ``bands``).
    envelope_s : (t1, t2)
        Ramp-up and ramp-down of every command, s (Fig. 3.2b).
    envelope_shape : {"cosine", "linear"}
    preroll_s, postroll_s : float, optional
        As for one exciter: by default t1 + the non-causal length, and t2.
    regularization : float
        λ, relative to each bin's largest singular value squared (0: the pseudo-inverse).
    rcond : float
        Singular values below ``rcond`` times the bin's largest are dropped.
    noncausal_tol : float
        Relative RMS change of the targets the cut of the non-causal part may cause.
    quantities : tuple of str
        Floor quantities predicted for every floor (with every quantity a target names).
    labels : tuple of str
        One name per exciter, its command channel's (default: type and floor, ``lms50``).
    """

    weights: Any = None
    bands: Sequence = ()
    band_limit: BandLimit | None = None
    exciter_bands: Sequence[ExciterBand] = ()
    envelope_s: tuple = (0.0, 0.0)
    envelope_shape: str = "cosine"
    preroll_s: float | None = None
    postroll_s: float | None = None
    regularization: float = 0.0
    rcond: float = 1e-10
    noncausal_tol: float = 1e-5
    quantities: tuple = ("acceleration", "displacement")
    labels: tuple = ()


@dataclass(frozen=True)
class MimoCommands:
    """The kernel's result: one command per exciter on a common time axis, and bookkeeping.

    Attributes
    ----------
    commands : (n_e, N_cmd) array
        Each exciter's command, in its command unit; t = 0 is the start of the record.
    fs, preroll_s, postroll_s : float
    n_record : int
    target_band : (n_t, N) array
        The band-limited targets G_t y over the record.
    singular_bins : int
        Bins where a singular value of the weighted transfer matrix was dropped.
    noncausal_s : float
        The non-causal part kept before t = 0 (the longest over the targets).
    truncated_energy_fraction : tuple of float
        Per exciter, the energy of its command the cut dropped.
    condition : float
        The largest condition number of W^½ T D_e S over the bins of the design band.
    info : dict
        ``nfft``, ``n_grid_preroll``, the exciter scales.
    target_grid : (n_t, N_cmd) array, optional
        The band-limited targets on the command's time axis (zero before the record, the
        tapered free decay after it): what a refinement tracks.
    """

    commands: np.ndarray
    fs: float
    preroll_s: float
    postroll_s: float
    n_record: int
    target_band: np.ndarray
    singular_bins: int
    noncausal_s: float
    truncated_energy_fraction: tuple
    condition: float
    info: dict = field(default_factory=dict)
    target_grid: np.ndarray | None = None

    @property
    def time(self) -> np.ndarray:
        """Time of each command sample, s."""
        return np.arange(self.commands.shape[1]) / self.fs - self.preroll_s

    @property
    def n_preroll(self) -> int:
        return int(round(self.preroll_s * self.fs))


def _weights(weights, n_t: int) -> np.ndarray:
    w = np.ones(n_t) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (n_t,) or not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise InputError(f"`weights` {list(np.atleast_1d(w))}: expected {n_t} non-negative "
                         "values, one > 0")
    return w


def _exciter_gains(omega: np.ndarray, bands: Sequence[ExciterBand], n_e: int) -> np.ndarray:
    if not bands:
        return np.ones((n_e, omega.size))
    if len(bands) != n_e:
        raise InputError(f"`exciter_bands`: {len(bands)} given for {n_e} exciters; give one "
                         "per exciter (or none)")
    return np.stack([b.gain(omega) for b in bands])


def regularised_solve(T: np.ndarray, Y: np.ndarray, weights: np.ndarray,
                      regularization: float = 0.0, rcond: float = 1e-10):
    """argmin_U ‖W^½ (T U − Y)‖² + λ σ₁² ‖U‖² at every bin, by the SVD of W^½ T.

    Parameters
    ----------
    T : (n_t, n_e, nf) complex array
    Y : (n_t, nf) complex array
    weights : (n_t,) array
    regularization : float
        λ relative to each bin's σ₁².
    rcond : float
        Singular values ≤ ``rcond`` σ₁ (or ≤ 10⁻¹² of the largest over all bins) are dropped.

    Returns
    -------
    U : (n_e, nf) complex array
    dropped : (nf,) bool array
        Bins where a singular value was dropped (rank below n_e).
    condition : (nf,) array
        σ₁ / σ_min of each bin (inf where singular).

    Examples
    --------
    A square, well-conditioned system is inverted exactly.

    >>> import numpy as np
    >>> T = np.array([[2.0, 1.0], [1.0, 3.0]], dtype=complex)[:, :, None]
    >>> U, dropped, cond = regularised_solve(T, np.array([[1.0], [2.0]], dtype=complex),
    ...                                      np.ones(2))
    >>> np.round(U[:, 0].real, 12).tolist(), bool(dropped[0])
    ([0.2, 0.6], False)
    """
    sw = np.sqrt(weights)
    A = np.moveaxis(sw[:, None, None] * T, -1, 0)  # (nf, n_t, n_e)
    b = (sw[:, None] * Y).T  # (nf, n_t)
    Us, S, Vh = np.linalg.svd(A, full_matrices=False)
    s1 = S[:, :1]
    floor = max(1e-12 * float(s1.max(initial=0.0)), np.finfo(float).tiny)
    keep = (S > rcond * s1) & (S > floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        filt = np.where(keep, S / (S**2 + regularization * s1**2), 0.0)
        condition = np.where(keep.all(axis=1), S[:, 0] / S[:, -1], np.inf)
    coef = np.einsum("fti,ft->fi", Us.conj(), b) * filt
    U = np.einsum("fie,fi->ef", Vh.conj(), coef)
    return U, ~keep.all(axis=1), condition


def mimo_command(plant: DiscretePlant, targets: Sequence[str], target_response: np.ndarray,
                 free_decay: np.ndarray, options: MimoOptions = MimoOptions()) -> MimoCommands:
    """The commands that make ``plant`` (one input per exciter) reproduce ``target_response``.

    Parameters
    ----------
    plant : DiscretePlant
        The building with every exciter (:func:`~shakerdesign.model.exciter_array.\
couple_exciters`), discretised at 1/fs.
    targets : sequence of str
        The target outputs (plant output names), one per row of ``target_response``.
    target_response : (n_t, N) array
        The targets under the full load over the record.
    free_decay : (n_t, M) array
        Their continuation after the record with the load removed (M ≥ post-roll samples).
    options : MimoOptions

    Returns
    -------
    MimoCommands
    """
    fs = 1.0 / plant.dt
    y = np.atleast_2d(np.asarray(target_response, dtype=float))
    n_t, n_rec = y.shape
    n_e = len(plant.inputs)
    if n_t != len(targets):
        raise InputError(f"`target_response`: {n_t} rows for {len(targets)} targets")
    if n_t < n_e:
        raise InputError(f"{len(targets)} target(s) for {n_e} exciters: expected at least as "
                         "many targets as exciters")
    w = _weights(options.weights, n_t)
    if not options.regularization >= 0:
        raise InputError(f"`regularization` {options.regularization}: expected >= 0")
    t1, t2 = (float(v) for v in options.envelope_s)
    post_s = t2 if options.postroll_s is None else float(options.postroll_s)
    n_post = int(round(post_s * fs))
    free_decay = np.atleast_2d(free_decay)
    if free_decay.shape[1] < n_post:
        raise InputError(f"`free_decay`: {free_decay.shape[1]} samples for a post-roll of "
                         f"{n_post}")
    n1 = int(round(t1 * fs))
    n_trial = n_rec + n1 if options.preroll_s is None \
        else int(np.ceil(float(options.preroll_s) * fs - 1e-9))
    nfft = sfft.next_fast_len(n_trial + n_rec + n_post + n_trial + n_post)
    omega = 2 * np.pi * sfft.rfftfreq(nfft, 1.0 / fs)
    T = plant.frequency_response(omega, outputs=list(targets))  # (n_t, n_e, nf)
    G = design_gain(omega, [list(b) for b in options.bands], options.band_limit)
    Ge = _exciter_gains(omega, options.exciter_bands, n_e)
    band = G > 0
    # one scale per exciter (its column's RMS over the band): λ then weighs N and m/s^2 alike
    col = np.sqrt(np.einsum("p,pef->ef", w, np.abs(T * Ge[None]) ** 2))
    scale = np.sqrt(np.mean(col[:, band] ** 2, axis=1)) if band.any() else np.ones(n_e)
    scale[~(scale > 0)] = 1.0
    Ts = T * (Ge / scale[:, None])[None]
    Y = sfft.rfft(pad_target(y, free_decay, n_trial, n_post, nfft, fs, options.envelope_shape),
                  axis=-1)
    V, dropped, condition = regularised_solve(Ts, Y, w, options.regularization, options.rcond)
    U = G * (Ge / scale[:, None]) * V
    u_full = sfft.irfft(U, n=nfft, axis=-1)
    y_rms = np.sqrt(np.mean(y**2, axis=-1))
    y_rms[y_rms == 0] = 1.0

    def cut_error(n_nc: int) -> float:
        dropped_part = u_full.copy()
        dropped_part[:, n_trial - n_nc : n_trial + n_rec + n_post] = 0.0
        spec = np.einsum("pef,ef->pf", T, sfft.rfft(dropped_part, axis=-1))
        resp = sfft.irfft(spec, n=nfft, axis=-1)[:, n_trial : n_trial + n_rec]
        return float(np.max(np.sqrt(np.mean(resp**2, axis=-1)) / y_rms))

    n_nc = shortest_noncausal(cut_error, n_trial, options.noncausal_tol)
    n_pre = min(n_trial, n_nc + n1) if options.preroll_s is None else n_trial
    start = n_trial - n_pre
    n_cmd = n_pre + n_rec + n_post
    kept = u_full[:, start : start + n_cmd]
    total = np.sum(u_full**2, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        truncated = np.where(total > 0, 1.0 - np.sum(kept**2, axis=-1) / total, 0.0)
    commands = kept * envelope(n_cmd, fs, t1, t2, options.envelope_shape)[None, :]
    banded = sfft.irfft(G * Y, n=nfft, axis=-1)
    y_band = banded[:, n_trial : n_trial + n_rec]
    in_band = band & ~dropped
    return MimoCommands(
        commands=commands, fs=fs, preroll_s=n_pre / fs, postroll_s=n_post / fs,
        n_record=n_rec, target_band=y_band, singular_bins=int(dropped.sum()),
        noncausal_s=n_nc / fs, truncated_energy_fraction=tuple(float(v) for v in truncated),
        condition=float(condition[in_band].max()) if in_band.any() else float("inf"),
        info={"nfft": nfft, "n_grid_preroll": n_trial,
              "exciter_scales": [float(v) for v in scale]},
        target_grid=banded[:, start : start + n_cmd])


@dataclass(frozen=True)
class MimoDesign:
    """Commands for several exciters, the predicted response of every floor and the errors.

    Attributes
    ----------
    exciters : tuple of Exciter
    labels : tuple of str
        One per exciter (``lms50``): the command channels' names.
    targets : tuple of str
        Target outputs (``"acceleration:75"``).
    weights : tuple of float
    result : MimoCommands
        The commands and the design's bookkeeping.
    outputs : tuple of str
        Every floor output predicted.
    predicted : (q, N_cmd) array
        Their response from rest to the commands over the command's time axis (on a DFT grid,
        the free response added exactly: :class:`~shakerdesign.verify.player.DFTResponse`).
    reference : (q, N) array
        Their response to the full, unfiltered load over the record.
    options : MimoOptions
    """

    exciters: tuple
    labels: tuple
    targets: tuple
    weights: tuple
    result: MimoCommands
    outputs: tuple
    predicted: np.ndarray
    reference: np.ndarray
    options: MimoOptions

    @property
    def commands(self) -> np.ndarray:
        return self.result.commands

    @property
    def fs(self) -> float:
        return self.result.fs

    @property
    def time(self) -> np.ndarray:
        return self.result.time

    @property
    def record(self) -> slice:
        """The record's samples on the command's time axis."""
        n_pre = self.result.n_preroll
        return slice(n_pre, n_pre + self.result.n_record)

    def floor_rel_rms(self, response: np.ndarray | None = None) -> dict[str, float]:
        """rms(z_a − z_f) / rms(z_f) over the record for every floor output, z_a the predicted
        response (or ``response``, (q, N_cmd) on the command's axis), z_f the full load's."""
        z = self.predicted if response is None else np.asarray(response)
        diff = z[:, self.record] - self.reference
        ref = np.sqrt(np.sum(self.reference**2, axis=-1))
        ref[ref == 0] = 1.0
        rel = np.sqrt(np.sum(diff**2, axis=-1)) / ref
        return {name: float(v) for name, v in zip(self.outputs, rel, strict=True)}

    @property
    def rel_rms(self) -> dict[str, float]:
        """The targets' rel_rms against the full, unfiltered load's response."""
        every = self.floor_rel_rms()
        return {t: every[t] for t in self.targets}

    @property
    def rel_rms_band(self) -> dict[str, float]:
        """The targets' rel_rms against the band-limited target G_t y."""
        out = {}
        for i, t in enumerate(self.targets):
            z = self.predicted[self.outputs.index(t), self.record]
            ref = self.result.target_band[i]
            out[t] = float(np.sqrt(np.sum((z - ref) ** 2) / max(np.sum(ref**2), 1e-300)))
        return out

    def to_dict(self) -> dict:
        r = self.result
        return {
            "exciters": [dict(ex.to_dict(), label=lb)
                         for ex, lb in zip(self.exciters, self.labels, strict=True)],
            "targets": list(self.targets), "weights": list(self.weights), "fs_hz": r.fs,
            "preroll_s": r.preroll_s, "postroll_s": r.postroll_s,
            "command_duration_s": r.commands.shape[1] / r.fs,
            "noncausal_s": r.noncausal_s, "singular_bins": r.singular_bins,
            "condition": r.condition, "regularization": self.options.regularization,
            "truncated_energy_fraction": dict(zip(self.labels, r.truncated_energy_fraction,
                                                  strict=True)),
            "exciter_bands": [b.to_dict() for b in self.options.exciter_bands],
            "rel_rms": self.rel_rms, "rel_rms_band": self.rel_rms_band,
            "floors_rel_rms": self.floor_rel_rms(),
        }


def _target_names(model: BuildingModel, targets: Sequence[str]) -> list[str]:
    names = []
    for t in targets:
        floor, quantity = parse_output(t)
        model.index(floor)
        names.append(output_name(floor, quantity))
    if len(set(names)) != len(names):
        raise InputError(f"targets {names}: each output may be targeted once")
    return names


def design_mimo(model: BuildingModel, exciters: Sequence[Exciter], load, targets: Sequence[str],
                options: MimoOptions = MimoOptions()) -> MimoDesign:
    """Design one command per exciter so that the targets respond as under ``load``.

    Parameters
    ----------
    model : BuildingModel
        The design model.
    exciters : sequence of Exciter
        LMS, ATMD, HMD in any mix, each on its floor.
    load : Load, GroundMotion or WindLoad
        The load whose response is the target.
    targets : sequence of str
        ``"FLOOR:QUANTITY"``, at least as many as exciters.
    options : MimoOptions
        Weights, bands (common and per exciter), envelope, regularisation.

    Returns
    -------
    MimoDesign
        The commands, the predicted response of every floor and each target's rel_rms.

    Examples
    --------
    Two LMS on a two-storey building reproduce both floors' accelerations under a quake.

    >>> import shakerdesign as sd
    >>> model = sd.shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    >>> quake = sd.kanai_tajimi(5.0, 100.0, pga=1.0, seed=2)
    >>> design = design_mimo(model, [sd.LMS(200.0, 1), sd.LMS(200.0, 2)], quake,
    ...                      ["1:acceleration", "2:acceleration"], MimoOptions(
    ...                          band_limit=sd.BandLimit.from_hz(0.5, 30.0), envelope_s=(0.5, 1.0)))
    >>> design.commands.shape[0], max(design.rel_rms_band.values()) < 1e-3
    (2, True)
    """
    load = as_load(load)
    if not exciters:
        raise InputError("`exciters`: none given; expected at least one exciter")
    names = _target_names(model, targets)
    fs = load.fs
    quantities = list(dict.fromkeys([*options.quantities, *(n.split(":")[0] for n in names)]))
    outputs = [output_name(f, q) for q in quantities for f in model.dofs]
    labels = checked_labels(exciters, options.labels)
    plant = couple_exciters(model, exciters, labels).discretize(1.0 / fs)
    target_d = building_plant(model, load.kind, load.floors).select(outputs).discretize(1.0 / fs)
    post_s = float(options.envelope_s[1]) if options.postroll_s is None \
        else float(options.postroll_s)
    n_post = int(round(post_s * fs))
    n_rec = load.n_samples
    padded = np.concatenate([load.data, np.zeros((load.data.shape[0], n_post))], axis=1)
    y_all = target_d.simulate(padded)
    rows = [outputs.index(n) for n in names]
    result = mimo_command(plant, names, y_all[rows, :n_rec], y_all[rows, n_rec:], options)
    n_cmd = result.commands.shape[1]
    # from rest on one DFT grid, the free response added exactly (no wrap-around)
    predicted = DFTResponse(plant, outputs, n_cmd)(result.commands)
    w = _weights(options.weights, len(names))
    return MimoDesign(tuple(exciters), tuple(labels), tuple(names),
                      tuple(float(v) for v in w), result, tuple(outputs), predicted,
                      y_all[:, :n_rec], options)
