"""What error to expect on a building known only within its identification's uncertainty.

A command is designed on the design model (Eqs. 3.21/3.22). The test building it is played on
differs: its modal frequencies, damping ratios (and mode shapes) are drawn here around the design
model's, with the coefficients of variation of the identification (``modes.json``: bootstrap COV
per mode, the counterpart of Table 3.4) or given ones. On every sampled building the same command
is played and compared, floor by floor, with that building's *own* response to the load (e_t
Eq. 3.8, e_f Eq. 3.9, rel_rms), and the exciter's peaks are collected.

The sampled building keeps the design model's mass matrix; with Φ its mass-normalised mode
shapes, ω and ζ its modal frequencies and damping ratios (ζ from the diagonal of ΦᵀCΦ),

    K' = M Φ' diag(ω'²) Φ'ᵀ M,    C' = C − M Φ diag(2ζω) Φᵀ M + M Φ' diag(2ζ'ω') Φ'ᵀ M,

so that a non-classical part of C is kept and a zero COV gives the design model back exactly.
ω' and ζ' are lognormal with mean ω, ζ and the given COV (positive by construction, exact COV);
a perturbed shape is φ + cov_φ · max|φ| · ε, re-normalised to Φ'ᵀ M Φ' = I by Löwdin's
symmetric orthonormalisation (the closest M-orthonormal set).

The fast path plays the command in the frequency domain without any per-sample file or time loop:
the exact first-order-hold discrete model of each sample (the one the verifier simulates) is
evaluated on one DFT grid; the DFT gives the periodic response, and the difference to the
response from rest is the free response A^k (ξ₀ − ξ_p,0), added exactly, so the result equals the
time-stepped simulation to rounding (see :func:`virtual_test_difference`).

The robust variant minimises the expected squared relative error over a separate set of sampled
buildings, per frequency: U = G · Σᵢ Σₚ wᵢₚ T̄ᵢₚ Yᵢₚ / Σᵢ Σₚ wᵢₚ |Tᵢₚ|² with wᵢₚ = wₚ / ms(yᵢₚ)
(the weighted least squares of Eq. 3.4 taken over the samples as well as the targets), with the
nominal design's band gain G, pre-roll and envelope, and is judged on the evaluation samples,
not on those it was designed on.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import scipy.fft as sfft

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.limits import EXCITER_LIMITS
from shakerdesign.core.readers import read_json_object
from shakerdesign.model.building import BuildingModel, modal_analysis
from shakerdesign.model.plant import (
    DiscretePlant,
    _observed_states,
    _schur_freqresp,
    building_plant,
)
from shakerdesign.pipeline.run import REST_MIN_SAMPLES
from shakerdesign.study._io import csv_text, write_atomic
from shakerdesign.verify.metrics import error_metrics

if TYPE_CHECKING:
    from shakerdesign.export.rig import RigProfile

METRICS = ("rel_rms", "e_t", "e_f")
LIMIT_PEAKS = {lim.key: lim.peak_key for lim in EXCITER_LIMITS}
QUANTITIES = ("acceleration", "displacement")
DEVICE_PEAKS = (("stroke", "stroke_peak_m"), ("stroke_velocity", "stroke_velocity_peak_m_s"),
                ("device_acceleration", "device_acceleration_peak_m_s2"),
                ("force", "force_peak_N"))


# --------------------------------------------------------------------------------------------
# The uncertainty
# --------------------------------------------------------------------------------------------
@dataclass
class ModalUncertainty:
    """Coefficients of variation per mode (ratios, not %), mode 1 first."""

    freq_cov: np.ndarray
    damping_cov: np.ndarray
    shape_cov: np.ndarray
    source: str = "given"

    def to_dict(self) -> dict:
        return {"freq_cov": self.freq_cov.tolist(), "damping_cov": self.damping_cov.tolist(),
                "shape_cov": self.shape_cov.tolist(), "source": self.source}


def _check_cov(value: float, flag: str) -> float:
    value = float(value)
    if not (np.isfinite(value) and 0 <= value < 1):
        raise InputError(f"{flag} {value:g}: expected a coefficient of variation in [0, 1) "
                         "(0.01 = 1 %)")
    return value


def modal_uncertainty(n_modes: int, freq_cov: float = 0.01, damping_cov: float = 0.2,
                      shape_cov: float = 0.0, modes_file=None) -> ModalUncertainty:
    """The COVs to sample with: the given ones, or per mode from an identification.

    Parameters
    ----------
    n_modes : int
        Modes of the design model.
    freq_cov, damping_cov, shape_cov : float
        COV (a ratio) of every modal frequency, damping ratio, and mode-shape component (the
        last relative to the mode's largest component).
    modes_file : path, optional
        A ``modes.json`` (``shakerdesign identify``: bootstrap COV per mode, Table 3.4's
        counterpart) whose ``natural_freq_cov``, ``damping_ratio_cov`` (and ``mode_shape_cov``
        when present) replace the given values; mode k of the file stands for mode k of the
        model; modes it lacks, or whose COV is missing (NaN, null), keep the given values.

    Returns
    -------
    ModalUncertainty
    """
    f = np.full(n_modes, _check_cov(freq_cov, "--freq-cov"))
    z = np.full(n_modes, _check_cov(damping_cov, "--damping-cov"))
    s = np.full(n_modes, _check_cov(shape_cov, "--shape-cov"))
    if modes_file is None:
        return ModalUncertainty(f, z, s)
    path = Path(modes_file)
    no_cov = ("no 'natural_freq_cov' list (write it with shakerdesign identify, which "
              "bootstraps the COV)")
    doc = read_json_object(path, "modes file", no_cov)
    if "natural_freq_cov" not in doc:
        raise InputError(f"{path}: {no_cov}")
    for key, arr in (("natural_freq_cov", f), ("damping_ratio_cov", z), ("mode_shape_cov", s)):
        values = doc.get(key)
        if values is None:
            continue
        if not isinstance(values, list):
            raise InputError(f"{path}: {key!r} must be a list, one COV per mode")
        for k, v in enumerate(values[:n_modes]):
            if v is None or (isinstance(v, float) and not np.isfinite(v)):
                continue
            arr[k] = _check_cov(v, f"{path}: {key}[{k}] =")
    return ModalUncertainty(f, z, s, source=str(path))


def _lognormal(rng: np.random.Generator, cov: np.ndarray, size: int) -> np.ndarray:
    """Factors with mean 1 and coefficient of variation ``cov`` (one column per entry)."""
    sigma = np.sqrt(np.log1p(cov**2))
    return np.exp(sigma * rng.standard_normal((size, cov.size)) - 0.5 * sigma**2)


@dataclass
class BuildingSamples:
    """Sampled test buildings: modal frequencies (Hz) and damping ratios, one row a sample."""

    models: list[BuildingModel]
    natural_freq_hz: np.ndarray
    damping_ratio: np.ndarray


def sample_buildings(model: BuildingModel, uncertainty: ModalUncertainty, n_samples: int,
                     rng: np.random.Generator) -> BuildingSamples:
    """``n_samples`` test buildings around ``model`` (see the module docstring for the model)."""
    modes = modal_analysis(model)
    phi, omega, zeta = modes.mode_shapes, modes.omega, modes.damping_ratio
    if model.C is None or zeta is None:
        raise InputError("sample_buildings: the design model has no damping matrix C")
    n = omega.size
    MPhi = model.M @ phi
    residual_C = model.C - MPhi @ np.diag(2 * zeta * omega) @ MPhi.T
    f_fac = _lognormal(rng, uncertainty.freq_cov[:n], n_samples)
    z_fac = _lognormal(rng, uncertainty.damping_cov[:n], n_samples)
    shape_noise = rng.standard_normal((n_samples, *phi.shape))
    models, freqs, zetas = [], np.empty((n_samples, n)), np.empty((n_samples, n))
    for i in range(n_samples):
        w, zt = omega * f_fac[i], zeta * z_fac[i]
        if np.any(uncertainty.shape_cov[:n] > 0):
            p = phi + uncertainty.shape_cov[:n] * np.max(np.abs(phi), axis=0) * shape_noise[i]
            lam, vec = np.linalg.eigh(p.T @ model.M @ p)
            p = p @ (vec / np.sqrt(lam)) @ vec.T  # Löwdin: P (PᵀMP)^(-1/2)
            MP = model.M @ p
        else:
            MP = MPhi
        K = MP @ np.diag(w**2) @ MP.T
        C = residual_C + MP @ np.diag(2 * zt * w) @ MP.T
        models.append(BuildingModel(model.M, K, C, list(model.dofs), f"{model.name} sample {i}"))
        freqs[i], zetas[i] = w / (2 * np.pi), zt
    return BuildingSamples(models, freqs, zetas)


# --------------------------------------------------------------------------------------------
# The fast path: exact responses from rest on one DFT grid
# --------------------------------------------------------------------------------------------
def _powers_times(A: np.ndarray, x0: np.ndarray, n: int) -> np.ndarray:
    """[x0, A x0, A² x0, ...] (n columns) by doubling: log2(n) products, no eigenvectors."""
    out = np.empty((A.shape[0], n))
    out[:, 0] = x0
    filled, Ap = 1, A
    while filled < n:
        m = min(filled, n - filled)
        out[:, filled : filled + m] = Ap @ out[:, :m]
        filled += m
        Ap = Ap @ Ap
    return out


class DFTResponse:
    """Responses from rest of a discrete plant's ``outputs`` for inputs of up to ``n_fft`` samples.

    y = C ξ + D u with ξ the FOH state (ξ₀ = −Γ u₀: the physical state starts at zero). The
    periodic state ξ_p = IDFT((zI − A)⁻¹ B U) is corrected by the free response A^k (ξ₀ − ξ_p,0),
    exact for k = 0 … n_fft − 1. Only the states the outputs see are kept (an exciter mass that
    no floor output sees is a pole at z = 1 with no effect on them).
    """

    def __init__(self, plant: DiscretePlant, outputs: list[str], n_fft: int):
        rows = plant.rows(outputs)
        C = plant.Cd[rows]
        keep = _observed_states(plant.Ad, C)
        self.A = plant.Ad[np.ix_(keep, keep)]
        lam, V = np.linalg.eig(self.A)
        if keep.size and np.max(np.abs(lam)) >= 1 - 1e-12:
            raise InputError(f"outputs {outputs}: they see a state that does not decay (a free "
                             "rigid-body motion); their response from rest has no DFT form")
        B = plant.Bd[keep]
        self.C, self.D = C[:, keep], plant.Dd[rows]
        self.gamma = plant.gamma[keep] if plant.gamma is not None else np.zeros_like(B)
        self.n_fft = int(n_fft)
        z = np.exp(2j * np.pi * sfft.rfftfreq(self.n_fft))
        if np.linalg.cond(V) < 1e8:
            # (zI − A)⁻¹ B = V diag(1/(z − λ)) V⁻¹ B: one product per frequency instead of a
            # back-substitution (distinct, well-separated poles: a damped building).
            VB = np.linalg.solve(V, B.astype(complex))
            R = 1.0 / (z[None, :] - lam[:, None])
            self.X = np.stack([V @ (VB[:, [i]] * R) for i in range(B.shape[1])], axis=1)
        else:  # (nearly) defective: the Schur form is exact there
            self.X = _schur_freqresp(self.A, B, np.eye(keep.size), np.zeros_like(B), z)
        self.outputs = list(outputs)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """(p, n_fft) outputs for inputs ``u`` (m, N ≤ n_fft), zero after N."""
        u = np.atleast_2d(u)
        if u.shape[1] > self.n_fft:
            raise ValueError("input longer than the DFT grid")
        U = sfft.rfft(u, n=self.n_fft, axis=-1)
        Xi = self.X[:, 0, :] * U[0]
        for i in range(1, U.shape[0]):
            Xi += self.X[:, i, :] * U[i]
        xi = sfft.irfft(Xi, n=self.n_fft, axis=-1)
        xi += _powers_times(self.A, -self.gamma @ u[:, 0] - xi[:, 0], self.n_fft)
        u_pad = np.zeros((u.shape[0], self.n_fft))
        u_pad[:, : u.shape[1]] = u
        return self.C @ xi + self.D @ u_pad


def _rigid_device(exciter) -> bool:
    """Whether the exciter's mass moves freely (no spring, no damper to its floor: LMS, HMD)."""
    k_t, c_t, _, _ = exciter._device_matrices()
    return k_t == 0 and c_t == 0


@dataclass
class SampleResponse:
    """One sampled building under the command and under the load (record window)."""

    command: np.ndarray  # (q, N_rec) floor outputs under the command
    load: np.ndarray  # (q, N_rec) floor outputs under the load
    load_decay: np.ndarray  # (q, n_post) free decay after the record
    device: dict  # name -> (N_cmd,) exciter outputs over the whole command


class FastPlayer:
    """Plays one or more commands on sampled buildings in the frequency domain (no files)."""

    def __init__(self, nominal_run, floor_outputs: list[str] | None = None):
        self.run = nominal_run
        d = nominal_run.design
        self.exciter, self.load = nominal_run.exciter, nominal_run.load
        self.fs, self.dt = d.fs, 1.0 / d.fs
        self.n_pre, self.n_rec = d.n_preroll, d.n_record
        self.n_cmd = d.command.size
        self.n_post = self.n_cmd - self.n_pre - self.n_rec
        self.n_fft = sfft.next_fast_len(self.n_cmd)
        self.outputs = floor_outputs or [f"{q}:{f}" for q in QUANTITIES
                                         for f in nominal_run.model.dofs]
        self.rigid = _rigid_device(self.exciter)
        floor = self.exciter.floor
        self.motion = [f"displacement:{floor}", f"velocity:{floor}"]
        plant = nominal_run.exciter_plant
        self.device_names = [n for n, _ in DEVICE_PEAKS if n in plant.outputs]
        self._free_motion: dict = {}

    def free_mass_motion(self, command: np.ndarray) -> tuple[np.ndarray, dict]:
        """A free exciter mass (LMS, HMD) moves with the command alone, on any building: its
        absolute displacement and velocity (x_d = stroke + x_floor, v_d likewise), and the
        device acceleration and force, from one time-stepped run on the design model."""
        key = hashlib.sha1(command.tobytes()).hexdigest()
        if key not in self._free_motion:
            plant = self.run.exciter_plant
            y = plant.simulate(command[None, :])
            motion = y[plant.rows(["stroke", "stroke_velocity"])] + y[plant.rows(self.motion)]
            fixed = {n: y[plant.rows([n])[0]] for n in ("device_acceleration", "force")
                     if n in plant.outputs}
            self._free_motion[key] = (motion, fixed)
        return self._free_motion[key]

    def plants(self, model: BuildingModel):
        coupled = self.exciter.couple(model).discretize(self.dt)
        target = building_plant(model, self.load.kind, self.load.floors).select(self.outputs)
        return coupled, target.discretize(self.dt)

    def play(self, model: BuildingModel, commands: list[np.ndarray]) -> list[SampleResponse]:
        """Each command (N_cmd,) on ``model``; the load response is shared by all."""
        coupled, target = self.plants(model)
        extra = self.motion if self.rigid else self.device_names
        cmd = DFTResponse(coupled, self.outputs + extra, self.n_fft)
        ld = DFTResponse(target, self.outputs, self.n_fft)(self.load.data)
        q = len(self.outputs)
        window = slice(self.n_pre, self.n_pre + self.n_rec)
        out = []
        for u in commands:
            y = cmd(u[None, :])
            if self.rigid:
                motion, fixed = self.free_mass_motion(u)
                stroke = motion - y[q:, : self.n_cmd]
                device = {"stroke": stroke[0], "stroke_velocity": stroke[1], **fixed}
            else:
                device = dict(zip(extra, y[q:, : self.n_cmd], strict=True))
            out.append(SampleResponse(y[:q, window], ld[:, : self.n_rec],
                                      ld[:, self.n_rec : self.n_rec + self.n_post], device))
        return out


def virtual_test_difference(player: FastPlayer, model: BuildingModel,
                            command: np.ndarray) -> float:
    """Largest difference between the fast path and the virtual test on ``model``, relative to
    each output's peak.

    The command is played through the closed loop's virtual test (:func:`shakerdesign.loop.play`:
    a command file's signal on the test building, here with no noise and no delay) and the
    floor accelerations and the stroke it records are compared with the fast path's; the
    responses to the load (which ``play`` does not make) with the time-stepped FOH simulation
    of the same sampled building.
    """
    from shakerdesign.export.signal import CommandSignal
    from shakerdesign.loop.play import play

    fast = player.play(model, [command])[0]
    signal = CommandSignal(command[None, :], player.fs, ["command"],
                           [player.exciter.command_unit], t0=-player.n_pre / player.fs,
                           metadata={"exciter": player.exciter.to_dict()})
    record = play(signal, model, player.exciter, noise=0.0, delay_s=0.0).record
    window = slice(player.n_pre, player.n_pre + player.n_rec)
    played = [o for o in player.outputs if o.startswith("acceleration:")]
    rows = [player.outputs.index(o) for o in played]
    _, target = player.plants(model)
    y_load = target.simulate(np.concatenate(
        [player.load.data, np.zeros((player.load.data.shape[0], player.n_post))], axis=1))
    pairs = [(fast.command[rows], np.vstack([record.channel(o) for o in played])[:, window]),
             (fast.load, y_load[:, : player.n_rec]),
             (fast.load_decay, y_load[:, player.n_rec :]),
             (fast.device["stroke"][None, :], record.channel("stroke")[None, :])]
    worst = 0.0
    for a, b in pairs:
        scale = np.max(np.abs(b), axis=-1, keepdims=True)
        scale[scale == 0] = 1.0
        worst = max(worst, float(np.max(np.abs(a - b) / scale)))
    return worst


# --------------------------------------------------------------------------------------------
# The robust variant
# --------------------------------------------------------------------------------------------
def robust_command(player: FastPlayer, samples: BuildingSamples) -> tuple[np.ndarray, dict]:
    """The command minimising the expected squared target error over ``samples``.

    On the nominal design's own FFT grid: per frequency, the weighted least squares of Eq. 3.4
    over every (sample, target) pair, each weighted by the target's weight over the sample's
    own mean-square target response (so that the sum is the mean rel_rms² over the samples),
    times the design's band gain G (Eqs. 3.5–3.7); cut to the nominal command's pre-roll and
    length, shaped by the same envelope (Fig. 3.2b) and its post-roll corrected so the exciter
    ends at rest, as the pipeline does for every command. Returns the command and
    ``{"truncated_energy_fraction", "singular_bins", "n_samples"}``.
    """
    from shakerdesign.drive.filters import envelope
    from shakerdesign.drive.inverse import _inverse_spectrum, design_gain, pad_target

    d = player.run.design
    nfft, n_trial = d.info["nfft"], d.info["n_grid_preroll"]
    omega = 2 * np.pi * sfft.rfftfreq(nfft, player.dt)
    rows = [player.outputs.index(t) for t in d.targets]
    T_all, Y_all, inv_ms = [], [], []
    for model in samples.models:
        coupled, target = player.plants(model)
        T_all.append(coupled.frequency_response(omega, outputs=d.targets)[:, 0, :])
        y = DFTResponse(target, [player.outputs[r] for r in rows], player.n_fft)(
            player.load.data)
        pad = pad_target(y[:, : player.n_rec], y[:, player.n_rec :], n_trial, player.n_post,
                         nfft, player.fs, d.envelope_shape)
        Y_all.append(sfft.rfft(pad, axis=-1))
        inv_ms.append(1.0 / np.mean(y[:, : player.n_rec] ** 2, axis=-1))
    # each (sample, target) pair weighted by 1 / its own mean square: the sum is the mean of
    # the samples' rel_rms² (per target weight), the quantity the study reports
    weights = (np.asarray(d.weights, dtype=float)[None, :] * np.array(inv_ms)).ravel()
    U, singular = _inverse_spectrum(np.concatenate(T_all), np.concatenate(Y_all), weights)
    u_full = sfft.irfft(design_gain(omega, d.bands_rad_s, d.band_limit) * U, n=nfft)
    start = n_trial - player.n_pre
    kept = u_full[start : start + player.n_cmd]
    total = float(np.sum(u_full**2))
    info = {"truncated_energy_fraction": 0.0 if total == 0 else
            float(1 - np.sum(kept**2) / total), "singular_bins": singular,
            "n_samples": len(samples.models)}
    t1, t2 = d.envelope_s
    command = kept * envelope(player.n_cmd, player.fs, t1, t2, d.envelope_shape)
    if player.n_post >= REST_MIN_SAMPLES:
        from shakerdesign.drive.refine.rest import rest_correction

        # the exciter back at rest on the design model, as every designed command is
        command = rest_correction(player.run.exciter_plant, command, player.n_post).command
    return command, info


# --------------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------------
def _percentiles(values: np.ndarray) -> dict:
    return {"median": float(np.nanmedian(values)), "p90": float(np.nanpercentile(values, 90)),
            "mean": float(np.nanmean(values)), "max": float(np.nanmax(values))}


@dataclass
class RobustnessResult:
    """The error distributions over the sampled test buildings, nominal and robust command."""

    settings: dict
    floor_outputs: list[str]
    targets: list[str]
    nominal_errors: dict  # metric -> (S, q) over the evaluation samples
    peaks: dict  # command -> {peak key -> (S,)}
    samples: BuildingSamples
    design_model_errors: dict  # metric -> (q,) of the nominal command on the design model
    robust_errors: dict | None = None
    robust_info: dict | None = None
    robust_command: np.ndarray | None = None
    virtual_test: dict | None = None
    timings_s: dict = field(default_factory=dict)
    example: dict = field(default_factory=dict)  # the p90 sample's target time histories
    limits: dict = field(default_factory=dict)  # the job's [limits], checked over the samples
    rig: RigProfile | None = None  # the job's rig: the robust command file must obey it

    def floor_table(self) -> list[dict]:
        """One row per floor output and command: median and 90th percentile of each metric."""
        rows = []
        variants = [("nominal", self.nominal_errors)]
        if self.robust_errors is not None:
            variants.append(("robust", self.robust_errors))
        for j, name in enumerate(self.floor_outputs):
            quantity, floor = name.split(":")
            for variant, errs in variants:
                row = {"floor": int(floor), "quantity": quantity, "command": variant,
                       "target": name in self.targets,
                       "design_model_rel_rms": self.design_model_errors["rel_rms"][j]}
                for m in METRICS:
                    stats = _percentiles(errs[m][:, j])
                    row[f"{m}_median"], row[f"{m}_p90"] = stats["median"], stats["p90"]
                rows.append(row)
        return rows

    def target_summary(self, errors: dict | None = None) -> dict:
        errors = self.nominal_errors if errors is None else errors
        out = {}
        for t in self.targets:
            j = self.floor_outputs.index(t)
            out[t] = {m: _percentiles(errors[m][:, j]) for m in METRICS}
        return out

    def robust_helps(self) -> bool | None:
        """Whether the robust command lowers the median and the 90th percentile of the target
        rel_rms (the first target) on the evaluation samples."""
        if self.robust_errors is None:
            return None
        nom = self.target_summary()[self.targets[0]]["rel_rms"]
        rob = self.target_summary(self.robust_errors)[self.targets[0]]["rel_rms"]
        return bool(rob["median"] < nom["median"] and rob["p90"] < nom["p90"])

    def to_dict(self) -> dict:
        out = {
            "settings": self.settings,
            "errors_reference": "each sampled building's own response to the full, unfiltered "
                                "load over t = 0 ... T",
            "targets": self.targets,
            "target_nominal": self.target_summary(),
            "floors": self.floor_table(),
            "peaks": {cmd: {k: _percentiles(v) for k, v in p.items()}
                      for cmd, p in self.peaks.items()},
            "sampled_natural_freq_hz": {"median": np.median(self.samples.natural_freq_hz,
                                                             axis=0).tolist(),
                                        "std": np.std(self.samples.natural_freq_hz,
                                                      axis=0).tolist()},
            "sampled_damping_ratio": {"median": np.median(self.samples.damping_ratio,
                                                          axis=0).tolist(),
                                      "std": np.std(self.samples.damping_ratio,
                                                    axis=0).tolist()},
            "timing_s": self.timings_s,
        }
        if self.robust_errors is not None:
            out["target_robust"] = self.target_summary(self.robust_errors)
            out["robust"] = {**(self.robust_info or {}), "helps": self.robust_helps()}
        if self.virtual_test is not None:
            out["virtual_test"] = self.virtual_test
        if self.limits:
            out["limits"] = self.limit_table()
        return out

    def limit_table(self) -> list[dict]:
        """Each job limit against the sampled peaks: the worst peak and the share of samples
        over it, for each command."""
        rows = []
        for limit, allowed in self.limits.items():
            key = LIMIT_PEAKS.get(limit)
            for variant, peaks in self.peaks.items():
                if key not in peaks:
                    continue
                values = peaks[key]
                rows.append({"limit": limit, "allowed": allowed, "command": variant,
                             "peak_max": float(values.max()),
                             "fraction_over": float(np.mean(values > allowed))})
        return rows

    def save(self, out_dir, *, figures: bool = True, force: bool = False) -> list[Path]:
        """robustness.json, robustness_floors.csv, robustness_samples.csv, robustness.png and,
        with a robust variant, command_robust.csv; each written to a temporary name first."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        names = ["robustness.json", "robustness_floors.csv", "robustness_samples.csv"]
        for name in names:
            if (out / name).exists() and not force:
                raise InputError(f"{out / name}: already exists; pass --force to overwrite")
        written = []
        if self.robust_command is not None:
            from shakerdesign.core.limits import RigLimitError

            try:
                written.append(self._write_robust_command(out / "command_robust.csv", force))
            except RigLimitError as exc:  # reported, and no file: the rig would refuse it
                self.robust_info = {**(self.robust_info or {}), "refused_by_rig": str(exc)}
        written += [write_atomic(out / names[0], json.dumps(jsonable(self.to_dict(),
                                                                      finite_only=True),
                                                             indent=2) + "\n")]
        written.append(write_atomic(out / names[1], csv_text(self.floor_table())))
        written.append(write_atomic(out / names[2], csv_text(self.sample_rows())))
        if figures:
            written.append(robustness_figure(self, out / "robustness.png"))
        return written

    def sample_rows(self) -> list[dict]:
        rows = []
        s = self.samples
        for i in range(s.natural_freq_hz.shape[0]):
            row: dict = {"sample": i}
            for k in range(s.natural_freq_hz.shape[1]):
                row[f"freq_hz_mode{k + 1}"] = s.natural_freq_hz[i, k]
            for k in range(s.damping_ratio.shape[1]):
                row[f"damping_ratio_mode{k + 1}"] = s.damping_ratio[i, k]
            variants = [("nominal", self.nominal_errors)]
            if self.robust_errors is not None:
                variants.append(("robust", self.robust_errors))
            for variant, errs in variants:
                for t in self.targets:
                    j = self.floor_outputs.index(t)
                    for m in METRICS:
                        row[f"{variant}_{m}_{t.replace(':', '')}"] = errs[m][i, j]
                for key, values in self.peaks[variant].items():
                    row[f"{variant}_{key}"] = values[i]
            rows.append(row)
        return rows

    def _write_robust_command(self, path: Path, force: bool) -> Path:
        from shakerdesign.export.formats import write_command
        from shakerdesign.export.signal import CommandSignal

        s = self.settings
        assert self.robust_command is not None
        peaks = self.peaks["robust"]
        # the largest peaks over the evaluation samples: what the rig's limits are checked on
        predicted = {"force_peak_N": peaks.get("force_peak_N"),
                     "stroke_peak_m": peaks.get("stroke_peak_m"),
                     "velocity_peak_m_s": peaks.get("stroke_velocity_peak_m_s")}
        meta = {"robust_design": self.robust_info, "uncertainty": s["uncertainty"],
                "job": s.get("job"), "targets": self.targets,
                "predicted": {k: None if v is None else float(np.max(v))
                              for k, v in predicted.items()}}
        sig = CommandSignal(self.robust_command[None, :], s["fs_hz"], ["command"],
                            [s["command_unit"]], t0=-s["preroll_s"], metadata=meta)
        return write_command(sig, path, force=force, rig=self.rig)


def _peaks(device: dict) -> dict:
    return {key: float(np.max(np.abs(device[name]))) for name, key in DEVICE_PEAKS
            if name in device}


#: The most sampled buildings a study draws (memory and time grow with each).
MAX_STUDY_SAMPLES = 10_000


def robustness_study(nominal_run, uncertainty: ModalUncertainty, *, n_samples: int = 300,
                     seed: int = 0, robust_samples: int = 100, check_samples: int = 20,
                     progress=None, settings: dict | None = None,
                     threads: int | None = 1) -> RobustnessResult:
    """Play ``nominal_run``'s command on ``n_samples`` sampled test buildings.

    Parameters
    ----------
    nominal_run : DesignResult
        The design (on the design model) whose command is played.
    uncertainty : ModalUncertainty
        COVs of the modal frequencies, damping ratios and shapes.
    n_samples : int
        Evaluation samples (the distributions reported).
    seed : int
        Seed of the sampling (evaluation and robust-design samples are independent streams).
    robust_samples : int
        Samples the robust variant is designed on (0: no robust variant).
    check_samples : int
        Evaluation samples also played through the time-stepped virtual test, to check that the
        fast path agrees with it (:func:`virtual_test_difference`).
    progress : callable, optional
        Called with one line of text per stage (e.g. printed to stderr).
    settings : dict, optional
        Extra provenance stored with the result (the job's name, the command line...).
    threads : int or None
        BLAS threads while sampling (1: the products are small; None: leave as is).

    Returns
    -------
    RobustnessResult
    """
    from shakerdesign.study._threads import blas_threads

    with blas_threads(threads):
        return _robustness_study(nominal_run, uncertainty, n_samples, seed, robust_samples,
                                 check_samples, progress, settings)


def _check_counts(n_samples, robust_samples, check_samples, seed) -> None:
    """The study's counts and seed, refused in one line before any work."""
    if n_samples < 1:
        raise InputError(f"--samples {n_samples}: expected at least 1")
    if robust_samples < 0 or check_samples < 0:
        raise InputError("--robust-samples and --check: expected >= 0")
    for flag, n in (("--samples", n_samples), ("--robust-samples", robust_samples)):
        if n > MAX_STUDY_SAMPLES:  # each is a model, its modes and its responses: refused
            raise InputError(f"{flag} {n}: at most {MAX_STUDY_SAMPLES} sampled buildings (the "
                             "percentiles settle within a few hundred)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"--seed {seed}: expected a whole number >= 0")


def _robustness_study(nominal_run, uncertainty, n_samples, seed, robust_samples, check_samples,
                      progress, settings) -> RobustnessResult:
    _check_counts(n_samples, robust_samples, check_samples, seed)
    say = progress or (lambda line: None)
    timings: dict = {}
    t0 = time.perf_counter()
    model = nominal_run.model
    eval_rng, robust_rng = (np.random.default_rng(s)
                            for s in np.random.SeedSequence(seed).spawn(2))
    player = FastPlayer(nominal_run)
    samples = sample_buildings(model, uncertainty, n_samples, eval_rng)
    commands = [nominal_run.design.command]
    robust_info = robust_u = None
    if robust_samples:
        t = time.perf_counter()
        train = sample_buildings(model, uncertainty, robust_samples, robust_rng)
        robust_u, robust_info = robust_command(player, train)
        if nominal_run.refinement:
            robust_info["note"] = ("the nominal command was refined within the job's limits; "
                                   "the robust one is the unconstrained inverse: read its peaks")
        commands.append(robust_u)
        timings["robust_design"] = time.perf_counter() - t
        say(f"robust command designed on {robust_samples} samples "
            f"({timings['robust_design']:.2f} s)")
    variants = ["nominal", "robust"][: len(commands)]
    q = len(player.outputs)
    errors = {v: {m: np.empty((n_samples, q)) for m in METRICS} for v in variants}
    peaks: dict = {v: {} for v in variants}
    target_j = player.outputs.index(nominal_run.design.targets[0])
    t = time.perf_counter()
    for i, sample_model in enumerate(samples.models):
        for v, resp in zip(variants, player.play(sample_model, commands), strict=True):
            m = error_metrics(resp.command, resp.load)
            for key in METRICS:
                errors[v][key][i] = m[key]
            for key, value in _peaks(resp.device).items():
                peaks[v].setdefault(key, np.empty(n_samples))[i] = value
        if (i + 1) % 50 == 0 or i + 1 == n_samples:
            el = time.perf_counter() - t
            eta = el / (i + 1) * (n_samples - i - 1)
            say(f"  sample {i + 1}/{n_samples} ({el:.1f} s, ETA {eta:.1f} s)")
    timings["samples"] = time.perf_counter() - t
    # The example shown in the figure: the sample at the 90th percentile of the target rel_rms.
    rel = errors["nominal"]["rel_rms"][:, target_j]
    k90 = int(np.argsort(rel)[min(n_samples - 1, int(np.ceil(0.9 * n_samples)) - 1)])
    ex = player.play(samples.models[k90], commands)
    example = {"sample": k90, "output": player.outputs[target_j], "fs_hz": player.fs,
               "own_response": ex[0].load[target_j],
               **{v: r.command[target_j] for v, r in zip(variants, ex, strict=True)}}
    design_fast = player.play(model, [nominal_run.design.command])[0]
    design_errors = error_metrics(design_fast.command, design_fast.load)
    virtual = None
    if check_samples:
        t = time.perf_counter()
        k = min(check_samples, n_samples)
        diffs = [virtual_test_difference(player, samples.models[i], nominal_run.design.command)
                 for i in range(k)]
        timings["virtual_test_check"] = time.perf_counter() - t
        virtual = {"n_samples": k, "max_rel_difference": max(diffs),
                   "what": "fast frequency-domain path vs the time-stepped exact-FOH simulation "
                           "of the coupled sampled building (no noise, no delay), relative to "
                           "each output's peak"}
        say(f"virtual test on {k} samples: largest difference {max(diffs):.2e} of the peak "
            f"({timings['virtual_test_check']:.2f} s)")
    timings["total"] = time.perf_counter() - t0
    d = nominal_run.design
    info = {"n_samples": n_samples, "seed": seed, "robust_samples": robust_samples,
            "uncertainty": uncertainty.to_dict(), "fs_hz": d.fs, "preroll_s": d.preroll_s,
            "command_unit": d.command_unit,
            "distributions": "lognormal frequencies and damping ratios (mean = design model, "
                             "COV as given); shapes additive, COV of the largest component",
            **(settings or {})}
    return RobustnessResult(
        settings=info, floor_outputs=player.outputs, targets=list(d.targets),
        nominal_errors=errors["nominal"], peaks=peaks, samples=samples,
        design_model_errors={k: np.asarray(v) for k, v in design_errors.items()},
        robust_errors=errors.get("robust"), robust_info=robust_info, robust_command=robust_u,
        virtual_test=virtual, timings_s=timings, example=example,
    )


def run_robustness(job, *, freq_cov: float = 0.01, damping_cov: float = 0.2,
                   shape_cov: float = 0.0, modes_file=None, n_samples: int = 300, seed: int = 0,
                   robust_samples: int = 100, check_samples: int = 20,
                   quiet: bool = False) -> RobustnessResult:
    """Design ``job`` (a job file or dict) on its model, then :func:`robustness_study` with the
    COVs of :func:`modal_uncertainty` (progress lines on stderr unless ``quiet``).

    Parameters
    ----------
    job : path or dict
        The job whose command is studied.
    freq_cov, damping_cov, shape_cov : float
        COVs (ratios) of every mode's frequency, damping ratio and shape components.
    modes_file : path, optional
        An identification's ``modes.json`` whose per-mode COVs replace the given ones.
    n_samples, seed, robust_samples, check_samples
        As in :func:`robustness_study`.

    Returns
    -------
    RobustnessResult
    """
    from shakerdesign.study._design import run_design_job

    def say(line: str) -> None:
        if not quiet:
            print(line, file=sys.stderr, flush=True)

    for value, flag in ((freq_cov, "--freq-cov"), (damping_cov, "--damping-cov"),
                        (shape_cov, "--shape-cov")):
        _check_cov(value, flag)  # bad flags are refused before the design, in one line
    _check_counts(n_samples, robust_samples, check_samples, seed)
    t = time.perf_counter()
    parsed, run = run_design_job(job)
    t_design = time.perf_counter() - t
    say(f"shakerdesign robustness: {parsed.name}: designed in {t_design:.2f} s")
    n_modes = modal_analysis(run.model).omega.size
    uncertainty = modal_uncertainty(n_modes, freq_cov, damping_cov, shape_cov, modes_file)
    result = robustness_study(run, uncertainty, n_samples=n_samples, seed=seed,
                              robust_samples=robust_samples, check_samples=check_samples,
                              progress=say, settings={"job": parsed.name})
    result.timings_s["design"] = t_design
    rig = parsed.rig
    result.limits = {} if rig is None else rig.exciter_values()
    result.rig = rig
    return result


# --------------------------------------------------------------------------------------------
# The figure
# --------------------------------------------------------------------------------------------
def robustness_figure(result: RobustnessResult, path) -> Path:
    """Per floor median/90th percentile of rel_rms, the target's distribution, the stroke peaks,
    and the 90th-percentile sample's target: own response vs the command's, and the difference."""
    from matplotlib.figure import Figure  # no pyplot: no backend switch, no global figures
    from matplotlib.ticker import MaxNLocator

    variants = [("nominal", result.nominal_errors, "tab:blue")]
    if result.robust_errors is not None:
        variants.append(("robust", result.robust_errors, "tab:orange"))
    fig = Figure(figsize=(12, 8))
    axes = fig.subplots(2, 2)
    ax = axes[0, 0]
    acc = [j for j, n in enumerate(result.floor_outputs) if n.startswith("acceleration:")]
    floors = np.array([int(result.floor_outputs[j].split(":")[1]) for j in acc])
    for k, (name, errs, color) in enumerate(variants):
        off = (k - 0.5 * (len(variants) - 1)) * 0.3
        med = np.nanmedian(errs["rel_rms"][:, acc], axis=0)
        p90 = np.nanpercentile(errs["rel_rms"][:, acc], 90, axis=0)
        ax.barh(floors + off, p90, height=0.28, color=color, alpha=0.35,
                label=f"{name}: 90th percentile")
        ax.barh(floors + off, med, height=0.28, color=color, label=f"{name}: median")
    ax.plot(result.design_model_errors["rel_rms"][acc], floors, "k|", ms=14,
            label="on the design model")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("relative RMS error of floor acceleration [-]")
    ax.set_ylabel("floor [-]")
    ax.set_title("error against each sample's own response")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    target = result.targets[0]
    j = result.floor_outputs.index(target)
    for name, errs, color in variants:
        ax.hist(errs["rel_rms"][:, j], bins=30, color=color, alpha=0.55, label=name)
        ax.axvline(np.nanmedian(errs["rel_rms"][:, j]), color=color, ls="--")
        ax.axvline(np.nanpercentile(errs["rel_rms"][:, j], 90), color=color, ls=":")
    ax.set_xlabel(f"relative RMS error of the target {target} [-] (-- median, : 90th pct)")
    ax.set_ylabel("samples [-]")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    for name, _, color in variants:
        stroke = result.peaks[name].get("stroke_peak_m")
        if stroke is not None:
            ax.hist(stroke, bins=30, color=color, alpha=0.55, label=name)
    ax.set_xlabel("exciter stroke peak [m]")
    ax.set_ylabel("samples [-]")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    ex = result.example
    t = np.arange(ex["own_response"].size) / ex["fs_hz"]
    ax.plot(t, ex["own_response"], "k", lw=1.0, label="target: the sample's own response")
    ax.plot(t, ex["nominal"], "tab:blue", lw=0.8, label="achieved: nominal command")
    ax.plot(t, ex["nominal"] - ex["own_response"], "tab:red", lw=0.8,
            label="difference (nominal)")
    if "robust" in ex:
        ax.plot(t, ex["robust"] - ex["own_response"], "tab:orange", lw=0.8,
                label="difference (robust)")
    unit = "m/s^2" if ex["output"].startswith("acceleration") else "m"
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{ex['output']} [{unit}]")
    ax.set_title(f"sample {ex['sample']} (90th percentile of the target error)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)
