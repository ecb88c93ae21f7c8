"""The inverse-transfer-function command (Eqs. 3.3/3.4 and 3.21/3.22) on the FFT grid.

    U(ω) = G(ω) · T_yu(ω)⁻¹ · Y_target(ω),   Y_target = T_yf F  (or T_yb Ü_b for ground motion)

Steps, and how each naive failure is handled:

1. The target response y_f is simulated (exactly, FOH) from the bare building under the full
   load over the record [0, T], then continued as the building's free decay after T, tapered to
   zero over the post-roll (the exciter brings the building to rest after the record).
2. The inverse is taken of the *discrete* model's response T_yu(e^{jωΔt}), so the command is
   exact for the simulator that verifies it (no continuous/discrete mismatch near Nyquist).
3. One exciter and several targets: weighted least squares per frequency,
   U = Σ wᵢ T̄ᵢ Yᵢ / Σ wᵢ |Tᵢ|²; one target: U = Y / T (Eq. 3.4).
4. Zeros of T_yu make the inverse blow up: the band-stop filter G (Eqs. 3.5–3.7) over bands given
   or proposed from the zeros (:func:`propose_bands`); zeros at the origin get a high-pass edge.
5. The inverse is non-causal (zero-phase notches and band limits; non-minimum-phase zeros): the
   design grid leaves a trial pre-roll as long as the record before t = 0, and the command keeps
   the shortest non-causal part whose cut changes the targets by less than ``noncausal_tol``
   (10⁻⁵ relative RMS over the record; reported as ``noncausal_s``); the energy cut off is
   reported as ``truncated_energy_fraction``, not dropped silently.
6. The envelope (ramps t1 up, t2 down) is applied to the command: the ramp-up precedes the
   non-causal part (pre-roll = t1 + noncausal_s), the ramp-down covers the post-roll, so the
   command starts and ends at zero while the record itself is played at full amplitude.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.fft as sfft

from shakerdesign.core.errors import InputError
from shakerdesign.drive.filters import BandLimit, bandstop_gain, envelope, merge_bands
from shakerdesign.model.plant import DiscretePlant, StateSpacePlant


@dataclass
class BandProposal:
    """Bands proposed from the zeros of the target transfer functions."""

    notches_rad_s: list[list[float]]
    band_limit: BandLimit | None
    zeros_rad_s: list[complex]

    def to_dict(self) -> dict:
        return {
            "notches_rad_s": self.notches_rad_s,
            "band_limit": self.band_limit.to_dict() if self.band_limit else None,
            "zeros_rad_s": [[float(z.real), float(z.imag)] for z in self.zeros_rad_s],
        }


@dataclass(frozen=True)
class BandRules:
    """Which zeros of T_yu :func:`propose_bands` notches, and how wide (see its doc).

    Attributes
    ----------
    max_zeta : float
        Zeros damped less than this are notched.
    halfwidth_per_zeta, min_halfwidth : float
        A notch's relative half-width is ``max(halfwidth_per_zeta * zeta_z, min_halfwidth)``.
    highpass_fraction : float
        The high-pass edge over zeros at the origin, as a fraction of the first natural
        frequency.
    """

    max_zeta: float = 0.2
    halfwidth_per_zeta: float = 2.0
    min_halfwidth: float = 0.01
    highpass_fraction: float = 0.3


def propose_bands(plant: StateSpacePlant, targets: list[str], omega_max: float, *,
                  omega_first: float, weights=None,
                  rules: BandRules = BandRules()) -> BandProposal:
    """Bands over the zeros of T_yu where its inverse blows up.

    For each target, the transmission zeros z of (command → target) are found; zeros cancelled by
    a pole (decoupled exciter states) are ignored. A lightly damped zero (ζ_z < ``max_zeta``) at
    ω_z = |z| < ``omega_max`` gets a notch [ω_z(1 − h), ω_z(1 + h)] with
    h = max(``halfwidth_per_zeta`` · ζ_z, ``min_halfwidth``), kept only where the weighted gain
    √(Σ wᵢ|Tᵢ|²) at ω_z is below a tenth of its peak over [ω_z/2, 2ω_z] (with several targets a
    zero of one is not a zero of the combination). Zeros at the origin (|z| < 10⁻³ ω₁, e.g. force to
    acceleration) get a high-pass edge rising from 0 at ``highpass_fraction``·ω₁/2 to 1 at
    ``highpass_fraction``·ω₁. Overlapping notches are merged.

    Parameters
    ----------
    plant : StateSpacePlant
        The coupled building + exciter (input ``"command"``).
    targets : list of str
        Target outputs.
    omega_max : float
        Highest frequency considered, rad/s.
    omega_first : float
        The first natural frequency, rad/s (scale of "at the origin" and of the high-pass).
    weights : sequence of float, optional
        Weight of each target in the combined gain.
    rules : BandRules
        ``max_zeta``, ``halfwidth_per_zeta``, ``min_halfwidth``, ``highpass_fraction`` as
        described above.

    Returns
    -------
    BandProposal
        The notches (rad/s), the high-pass band limit or None, and the zeros found.

    Examples
    --------
    A force on the first floor of a two-storey chain: its acceleration has an antiresonance
    (notched) and a zero at the origin (the high-pass edge).

    >>> import numpy as np
    >>> from shakerdesign.model.building import modal_analysis, rayleigh_damping, shear_building
    >>> from shakerdesign.model.exciters import LMS
    >>> model = shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(rayleigh_damping(model, 0.02))
    >>> plant = LMS(200.0, 1).couple(model)
    >>> prop = propose_bands(plant, ["acceleration:1"], 2 * np.pi * 40,
    ...                      omega_first=modal_analysis(model).omega[0])
    >>> len(prop.notches_rad_s), prop.band_limit is not None
    (1, True)
    """
    max_zeta, halfwidth_per_zeta = rules.max_zeta, rules.halfwidth_per_zeta
    min_halfwidth, highpass_fraction = rules.min_halfwidth, rules.highpass_fraction
    weights = np.ones(len(targets)) if weights is None else np.asarray(weights, dtype=float)
    scale = max(omega_first, 1e-12)
    found, notches, origin = [], [], False
    for name in targets:
        poles = plant.select([name], ["command"]).observed().poles()
        for z in plant.zeros(name, "command"):
            if np.min(np.abs(poles - z)) < 1e-6 * max(abs(z), scale):
                continue  # cancelled by a pole: not a zero of the transfer function
            if abs(z) < 1e-3 * scale:
                origin = True
                found.append(z)
                continue
            if z.imag <= 0:
                continue
            wz = abs(z)
            zeta = -z.real / wz
            if abs(zeta) >= max_zeta or wz >= omega_max:
                continue
            found.append(z)
            h = max(halfwidth_per_zeta * abs(zeta), min_halfwidth)
            notches.append([wz * (1 - h), min(wz * (1 + h), omega_max)])
    kept = []
    if notches:
        centres = np.array([0.5 * (a + b) for a, b in notches])
        grid = np.concatenate([centres, np.geomspace(centres.min() / 2, centres.max() * 2, 2000)])
        T = plant.frequency_response(grid, outputs=targets, inputs=["command"])[:, 0, :]
        gain = np.sqrt(np.einsum("p,pf->f", weights, np.abs(T) ** 2))
        for k, band in enumerate(notches):
            wz = centres[k]
            local = gain[len(centres):][(grid[len(centres):] >= wz / 2)
                                       & (grid[len(centres):] <= 2 * wz)]
            if local.size and gain[k] < 0.1 * local.max():
                kept.append(band)
    merged = merge_bands(kept)
    limit = None
    if origin:
        w = highpass_fraction * omega_first
        limit = BandLimit(lo_stop=w / 2, lo_pass=w)
    return BandProposal([[float(a), float(b)] for a, b in merged], limit, found)


@dataclass
class CommandDesign:
    """The designed command and everything needed to check and replay it."""

    command: np.ndarray  # (N_cmd,) in the exciter's command unit
    fs: float
    preroll_s: float
    postroll_s: float
    targets: list[str]
    weights: list[float]
    bands_rad_s: list[list[float]]
    band_limit: BandLimit | None
    envelope_s: tuple[float, float]
    target: np.ndarray  # (p, N) target outputs over the record
    target_band: np.ndarray  # (p, N) band-limited target G·y_f over the record
    n_record: int
    truncated_energy_fraction: float
    noncausal_s: float
    singular_bins: int
    command_unit: str = "N"
    envelope_shape: str = "cosine"
    proposal: BandProposal | None = None
    info: dict = field(default_factory=dict)
    reference: np.ndarray | None = None  # (p, N_cmd) band-limited target on the command's grid

    @property
    def time(self) -> np.ndarray:
        """Time of each command sample, s; t = 0 is the start of the record."""
        return np.arange(self.command.size) / self.fs - self.preroll_s

    @property
    def n_preroll(self) -> int:
        return int(round(self.preroll_s * self.fs))

    def to_dict(self) -> dict:
        return {
            "targets": self.targets, "weights": self.weights, "fs_hz": self.fs,
            "bandstop_rad_s": self.bands_rad_s,
            "band_limit": self.band_limit.to_dict() if self.band_limit else None,
            "envelope_s": list(self.envelope_s), "preroll_s": self.preroll_s,
            "postroll_s": self.postroll_s, "command_duration_s": self.command.size / self.fs,
            "truncated_energy_fraction": self.truncated_energy_fraction,
            "noncausal_s": self.noncausal_s, "singular_bins": self.singular_bins,
            "command_unit": self.command_unit,
        } | ({"preroll_taper": self.info["preroll_taper"]} if "preroll_taper" in self.info
             else {})


def inverse_spectrum(T: np.ndarray, Y: np.ndarray, weights: np.ndarray):
    """Per-frequency (weighted least-squares) inverse; bins where T vanishes give U = 0."""
    num = np.einsum("p,pf,pf->f", weights, T.conj(), Y)
    den = np.einsum("p,pf->f", weights, np.abs(T) ** 2)
    tiny = den <= 1e-24 * den.max()
    U = np.zeros_like(num)
    U[~tiny] = num[~tiny] / den[~tiny]
    return U, int(tiny.sum())


def design_gain(omega, bands, band_limit: BandLimit | None) -> np.ndarray:
    """G(ω) of the design: the band-stop notches (Eq. 3.6) times the band-limit edges."""
    G = bandstop_gain(omega, bands)
    return G if band_limit is None else G * band_limit.gain(omega)


def pad_target(y: np.ndarray, free_decay: np.ndarray, n_lead: int, n_post: int, nfft: int,
               fs: float, envelope_shape: str = "cosine") -> np.ndarray:
    """The target on the FFT grid: ``n_lead`` zeros, the record, then its free decay tapered to
    zero over the post-roll (the exciter brings the building to rest), zeros after.

    Parameters
    ----------
    y : (p, N) array
        The target over the record.
    free_decay : (p, M) array
        Its continuation after the record with the load removed.
    n_lead, n_post, nfft : int
        Samples of zeros before the record, of post-roll, and of the whole grid.
    fs : float
        Sample rate, Hz.
    envelope_shape : {"cosine", "linear"}
        Shape of the post-roll taper.

    Returns
    -------
    (p, nfft) array
    """
    y = np.atleast_2d(y)
    n_rec = y.shape[1]
    out = np.zeros((y.shape[0], nfft))
    out[:, n_lead : n_lead + n_rec] = y
    if n_post:
        taper = envelope(2 * n_post, fs, n_post / fs, n_post / fs, envelope_shape)[n_post:]
        out[:, n_lead + n_rec : n_lead + n_rec + n_post] = np.atleast_2d(free_decay)[:, :n_post] \
            * taper
    return out


def shortest_noncausal(cut_error, n_max: int, tol: float) -> int:
    """The shortest non-causal part (samples before t = 0, at most ``n_max``) whose cut changes
    the targets by at most ``tol``: a bisection, ``cut_error(n)`` (the relative RMS change of
    the targets when all but the last ``n`` pre-roll samples are dropped) falling as ``n``
    grows.

    Examples
    --------
    >>> shortest_noncausal(lambda n: 1.0 / (1 + n), 1000, 0.01)
    99
    """
    lo, hi = 0, n_max
    if cut_error(0) <= tol:
        hi = 0
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if cut_error(mid) <= tol:
            hi = mid
        else:
            lo = mid
    return hi


@dataclass(frozen=True)
class DesignOptions:
    """How :func:`design_command` shapes the command.

    Attributes
    ----------
    targets : list of str
        The target output names, one per row of ``target_response``.
    fs : float
        Sample rate, Hz.
    weights : sequence of float, optional
        Least-squares weight of each target (several targets).
    bands : list of [w1, w2]
        Band-stop notches, rad/s (Eq. 3.6).
    band_limit : BandLimit, optional
        High-/low-pass edges applied together with the notches.
    envelope_s : (t1, t2)
        Ramp-up and ramp-down of the command (Fig. 3.2b), s.
    envelope_shape : {"cosine", "linear"}
        Shape of the envelope ramps.
    preroll_s, postroll_s : float, optional
        Time before t = 0 and after T; by default t1 + the non-causal length, and t2.
    command_unit : str
        Unit of the command (N, m/s^2) recorded in the design.
    proposal : BandProposal, optional
        The automatic band proposal the bands came from, kept for the record.
    noncausal_tol : float
        Relative RMS change of the targets the cut of the non-causal part may cause.
    preroll_taper : float
        Fraction (0 to 1) of the pre-roll after the ramp-up t1 that the ramp-up is extended
        over: a smooth envelope on the non-causal part, which the building then follows more
        gently before t = 0 (0: the ramp-up is t1 alone; 1: it ends at t = 0). The energy it
        takes off counts in ``truncated_energy_fraction``.
    """

    targets: list
    fs: float
    weights: Any = None
    bands: Any = ()
    band_limit: BandLimit | None = None
    envelope_s: tuple = (0.0, 0.0)
    envelope_shape: str = "cosine"
    preroll_s: float | None = None
    postroll_s: float | None = None
    command_unit: str = "N"
    proposal: BandProposal | None = None
    noncausal_tol: float = 1e-5
    preroll_taper: float = 0.0


def design_command(exciter: DiscretePlant, target_response: np.ndarray, free_decay: np.ndarray,
                   options: DesignOptions) -> CommandDesign:
    """Design the command that makes ``exciter`` reproduce ``target_response``.

    Parameters
    ----------
    exciter : DiscretePlant
        The coupled building + exciter model (input ``"command"``), discretised at 1/fs.
    target_response : (p, N) array
        The target outputs ``targets`` under the full load over the record (t = 0 … T).
    free_decay : (p, M) array
        Their continuation after T with the load removed (M ≥ post-roll samples).
    options : DesignOptions
        The targets, sample rate, band-stop, envelope and roll lengths.

    Returns
    -------
    CommandDesign
        The command on its own time axis (pre-roll, record, post-roll) and its bookkeeping.
    """
    targets, fs, weights = options.targets, options.fs, options.weights
    bands, band_limit, envelope_s = options.bands, options.band_limit, options.envelope_s
    envelope_shape, preroll_s, postroll_s = (options.envelope_shape, options.preroll_s,
                                             options.postroll_s)
    command_unit, proposal, noncausal_tol = (options.command_unit, options.proposal,
                                             options.noncausal_tol)
    y = np.atleast_2d(np.asarray(target_response, dtype=float))
    p, n_rec = y.shape
    if p != len(targets):
        raise ValueError("one target_response row per target")
    w = np.ones(p) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (p,) or np.any(w < 0) or not np.any(w > 0):
        raise InputError(f"target weights {list(w)}: expected {p} non-negative values, one > 0")
    t1, t2 = (float(v) for v in envelope_s)
    dt = 1.0 / fs
    rows = exciter.rows(targets)

    def grid(nfft):
        omega = 2 * np.pi * sfft.rfftfreq(nfft, dt)
        T = exciter.frequency_response(omega, outputs=[exciter.outputs[r] for r in rows])[:, 0, :]
        return omega, T, design_gain(omega, bands, band_limit)

    post_s = t2 if postroll_s is None else float(postroll_s)
    n_post = int(round(post_s * fs))
    post_s = n_post / fs
    free_decay = np.atleast_2d(free_decay)
    if free_decay.shape[1] < n_post:
        raise ValueError("free_decay shorter than the post-roll")
    n1 = int(round(t1 * fs))
    # Design on a grid with room for a long non-causal part (a trial pre-roll as long as the
    # record, or the pre-roll asked for), then keep what the command needs: the non-causal
    # part holding all but ``noncausal_tol`` of the command's energy, preceded by the ramp-up.
    n_trial = n_rec + n1 if preroll_s is None else int(np.ceil(float(preroll_s) * fs - 1e-9))
    n_guard = n_trial + n_post
    nfft = sfft.next_fast_len(n_trial + n_rec + n_post + n_guard)
    omega, T, G = grid(nfft)
    y_pad = pad_target(y, free_decay, n_trial, n_post, nfft, fs, envelope_shape)
    Y = sfft.rfft(y_pad, axis=-1)
    U, singular = inverse_spectrum(T, Y, w)
    U = G * U
    u_full = sfft.irfft(U, n=nfft)
    y_rms = np.sqrt(np.mean(y**2, axis=-1))
    y_rms[y_rms == 0] = 1.0

    def cut_error(n_nc: int) -> float:
        """Relative RMS, over the record, of the targets' response to what a cut drops."""
        dropped = u_full.copy()
        dropped[n_trial - n_nc : n_trial + n_rec + n_post] = 0.0
        resp = sfft.irfft(T * sfft.rfft(dropped)[None, :], n=nfft, axis=-1)
        err = np.sqrt(np.mean(resp[:, n_trial : n_trial + n_rec] ** 2, axis=-1)) / y_rms
        return float(np.max(err))

    n_nc = shortest_noncausal(cut_error, n_trial, noncausal_tol)
    if preroll_s is None:
        n_pre = min(n_trial, n_nc + n1)
    else:
        n_pre = n_trial
    total = float(np.sum(u_full**2))
    start = n_trial - n_pre
    n_cmd = n_pre + n_rec + n_post
    kept = u_full[start : start + n_cmd]
    taper = float(options.preroll_taper)
    if not (np.isfinite(taper) and 0.0 <= taper <= 1.0):
        raise InputError(f"`preroll_taper` = {taper!r}: expected a fraction from 0 to 1")
    if taper == 0.0:
        truncated = 0.0 if total == 0 else float(1.0 - np.sum(kept**2) / total)
        command = kept * envelope(n_cmd, fs, t1, t2, envelope_shape)
    else:
        # the ramp-up reaches into the non-causal part: what it takes off there is cut too
        n_up = n1 + int(round(taper * (n_pre - n1)))
        shaped = envelope(n_cmd, fs, n_up / fs, t2, envelope_shape)
        lost = np.sum(kept[n1:n_pre] ** 2 * (1.0 - shaped[n1:n_pre] ** 2))
        truncated = 0.0 if total == 0 else float(1.0 - (np.sum(kept**2) - lost) / total)
        command = kept * shaped
    y_banded = sfft.irfft(G * Y, n=nfft, axis=-1)
    y_band = y_banded[:, n_trial : n_trial + n_rec]
    pre_s = n_pre / fs
    noncausal = n_nc / fs
    return CommandDesign(
        command=command, fs=fs, preroll_s=pre_s, postroll_s=post_s, targets=list(targets),
        weights=[float(v) for v in w], bands_rad_s=[[float(a), float(b)] for a, b in bands],
        band_limit=band_limit, envelope_s=(t1, t2), target=y, target_band=y_band,
        n_record=n_rec, truncated_energy_fraction=truncated, noncausal_s=float(noncausal),
        singular_bins=singular, command_unit=command_unit, envelope_shape=envelope_shape,
        proposal=proposal,
        info={"nfft": nfft, "n_grid_preroll": n_trial} | (
            {"preroll_taper": taper} if taper else {}),
        reference=y_banded[:, start : start + n_cmd],
    )
