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

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.limits import EXCITER_LIMITS
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.drive.ensemble import ensemble_command
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.model.building import BuildingModel, modal_analysis
from shakerdesign.model.plant import channel_name, parse_output
from shakerdesign.model.uncertainty import (  # noqa: F401 (the study's sampler, public here)
    BuildingSamples,
    ModalUncertainty,
    _check_cov,
    _lognormal,
    modal_uncertainty,
    sample_buildings,
)
from shakerdesign.pipeline.run import REST_MIN_SAMPLES
from shakerdesign.study._io import csv_text
from shakerdesign.study._sampling import METRICS, design_player, played_on_samples
from shakerdesign.verify.metrics import error_metrics
from shakerdesign.verify.player import FrequencyPlayer

if TYPE_CHECKING:
    from shakerdesign.export.rig import RigProfile

LIMIT_PEAKS = {lim.key: lim.peak_key for lim in EXCITER_LIMITS}
#: The share of sampled buildings a robust command may be over a rig limit on and still be
#: offered as a test command (within the rig on >= 95 % of the buildings it may meet).
ROBUST_OVER_SHARE = 0.05
#: Sampled buildings (at most; no more than the robust design's) a robust command that breaks
#: the rig is refined within it on, besides the design model (the scenario-limited refinement).
ROBUST_RIG_SCENARIOS = 30


# --------------------------------------------------------------------------------------------
# The fast path (the frequency-domain player of the verify layer)
# --------------------------------------------------------------------------------------------
def virtual_test_difference(player: FrequencyPlayer, model: BuildingModel,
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
    from shakerdesign.loop.play import play, record_channel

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
    columns = np.vstack([record.channel(record_channel(o)) for o in played])
    pairs = [(fast.command[rows], columns[:, window]),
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
def robust_command(player: FrequencyPlayer, samples: BuildingSamples,
                   nominal_run) -> tuple[np.ndarray, dict]:
    """The command minimising the expected squared target error over ``samples``
    (:func:`shakerdesign.drive.ensemble.ensemble_command` on the nominal design's grid,
    brought back to rest on the design model as the pipeline does for every command).
    Returns the command and ``{"truncated_energy_fraction", "singular_bins", "n_samples"}``.
    """
    d = nominal_run.design
    plants, responses = [], []
    for model in samples.models:
        coupled, _ = player.plants(model)
        plants.append(coupled)
        responses.append(player.own_response(model, list(d.targets)))
    rest = nominal_run.exciter_plant if player.n_post >= REST_MIN_SAMPLES else None
    return ensemble_command(d, plants, responses, rest)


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
        """Per target, by its channel name ``FLOOR:QUANTITY``: each metric's percentiles over
        the evaluation samples (the nominal command's, or ``errors``)."""
        errors = self.nominal_errors if errors is None else errors
        out = {}
        for t in self.targets:
            j = self.floor_outputs.index(t)
            out[channel_name(*parse_output(t))] = {m: _percentiles(errors[m][:, j])
                                                   for m in METRICS}
        return out

    def robust_outside_rig(self) -> bool:
        """Whether the robust command breaks the rig: its command file is refused, or it is
        over a limit on more than :data:`ROBUST_OVER_SHARE` of the evaluation samples."""
        if (self.robust_info or {}).get("refused_by_rig"):
            return True
        return any(row["command"] == "robust" and row["fraction_over"] > ROBUST_OVER_SHARE
                   for row in self.limit_table())

    def robust_helps(self) -> bool | None:
        """Whether the robust command lowers the median and the 90th percentile of the target
        rel_rms (the first target) on the evaluation samples, within the rig's limits (a
        command outside them helps no test)."""
        if self.robust_errors is None:
            return None
        if self.robust_outside_rig():
            return False
        first = channel_name(*parse_output(self.targets[0]))
        nom = self.target_summary()[first]["rel_rms"]
        rob = self.target_summary(self.robust_errors)[first]["rel_rms"]
        return bool(rob["median"] < nom["median"] and rob["p90"] < nom["p90"])

    def robust_verdict(self) -> str | None:
        """"helps", "does not help" or "outside the rig's limits" (None without a robust
        command)."""
        if self.robust_errors is None:
            return None
        if self.robust_outside_rig():
            return "outside the rig's limits"
        return "helps" if self.robust_helps() else "does not help"

    def to_dict(self) -> dict:
        out = {
            "settings": self.settings,
            "errors_reference": "each sampled building's own response to the full, unfiltered "
                                "load over t = 0 ... T",
            "targets": [channel_name(*parse_output(t)) for t in self.targets],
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
            out["robust"] = {**(self.robust_info or {}), "helps": self.robust_helps(),
                             "verdict": self.robust_verdict(),
                             "share_within_rig": self.share_within_rig("robust")}
        if self.virtual_test is not None:
            out["virtual_test"] = self.virtual_test
        if self.limits:
            out["limits"] = self.limit_table()
        return out

    def share_within_rig(self, variant: str) -> float | None:
        """The share of evaluation samples on which ``variant``'s command stays within every
        rig limit the samples' peaks measure (None without limits)."""
        within = None
        for limit, allowed in self.limits.items():
            key = LIMIT_PEAKS.get(limit)
            if key in self.peaks.get(variant, {}):
                ok = self.peaks[variant][key] <= allowed
                within = ok if within is None else within & ok
        return None if within is None else float(np.mean(within))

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
                             "fraction_over": float(np.mean(values > allowed)),
                             "n_samples": int(values.size)})
        return rows

    def save(self, out_dir, *, figures: bool = True, force: bool = False) -> list[Path]:
        """robustness.json, robustness_floors.csv, robustness_samples.csv, robustness.png and,
        with a robust variant, command_robust.csv; each written to a temporary name first."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        names = ["robustness.json", "robustness_floors.csv", "robustness_samples.csv"]
        for name in names:
            if (out / name).exists() and not force:
                raise InputError(f"{out / name}: already exists; pass `force` to overwrite")
        written = []
        if self.robust_command is not None:
            from shakerdesign.core.limits import RigLimitError

            try:
                written.append(self._write_robust_command(out / "command_robust.csv", force))
            except RigLimitError as exc:  # reported, and no file: the rig would refuse it
                self.robust_info = {**(self.robust_info or {}), "refused_by_rig": str(exc)}
        text = json.dumps(jsonable(self.to_dict(), finite_only=True), indent=2) + "\n"
        written.append(write_text_atomic(out / names[0], text, force=True))
        written.append(write_text_atomic(out / names[1], csv_text(self.floor_table()),
                                         force=True))
        written.append(write_text_atomic(out / names[2], csv_text(self.sample_rows()),
                                         force=True))
        if figures:
            from shakerdesign.study.robustness_figure import robustness_figure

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
                        row[f"{variant}_{m}_{channel_name(*parse_output(t))}"] = errs[m][i, j]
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
        # the largest peaks over the evaluation samples: what the rig's limits are checked on;
        # refined within the rig, its design-model peaks, as a design's command file records
        # (the margin is the reserve for the buildings it may meet)
        predicted = {"force_peak_N": peaks.get("force_peak_N"),
                     "stroke_peak_m": peaks.get("stroke_peak_m"),
                     "velocity_peak_m_s": peaks.get("stroke_velocity_peak_m_s")}
        predicted = (self.robust_info or {}).get("within_rig", {}).get("design_model_peaks") \
            or predicted
        meta = {"robust_design": self.robust_info, "uncertainty": s["uncertainty"],
                "job": s.get("job"), "targets": [channel_name(*parse_output(t))
                                                  for t in self.targets],
                "predicted": {k: None if v is None else float(np.max(v))
                              for k, v in predicted.items()}}
        sig = CommandSignal(self.robust_command[None, :], s["fs_hz"], ["command"],
                            [s["command_unit"]], t0=-s["preroll_s"], metadata=meta)
        return write_command(sig, path, force=force, rig=self.rig)


#: The most sampled buildings a study draws (memory and time grow with each).
MAX_STUDY_SAMPLES = 10_000


@dataclass(frozen=True)
class RobustnessOptions:
    """How many sampled buildings a robustness study draws, and how.

    Attributes
    ----------
    n_samples : int
        Evaluation samples (the distributions reported).
    seed : int
        Seed of the sampling (evaluation and robust-design samples are independent streams).
    robust_samples : int
        Samples the robust variant is designed on (0: no robust variant).
    check_samples : int
        Evaluation samples also played through the time-stepped virtual test, to check that the
        fast path agrees with it (:func:`virtual_test_difference`).
    threads : int or None
        BLAS threads while sampling (1: the products are small; None: leave as is).

    Examples
    --------
    >>> RobustnessOptions(n_samples=50, robust_samples=0).check_samples
    20
    """

    n_samples: int = 300
    seed: int = 0
    robust_samples: int = 100
    check_samples: int = 20
    threads: int | None = 1

    def check(self) -> None:
        """The counts and the seed, refused in one line before any work."""
        n, seed = self.n_samples, self.seed
        if n < 1:
            raise InputError(f"`n_samples` {n}: expected at least 1")
        if self.robust_samples < 0 or self.check_samples < 0:
            raise InputError("`robust_samples` and `check_samples`: expected >= 0")
        for name, count in (("n_samples", n), ("robust_samples", self.robust_samples)):
            if count > MAX_STUDY_SAMPLES:  # each is a model, its modes and its responses
                raise InputError(f"`{name}` {count}: at most {MAX_STUDY_SAMPLES} sampled "
                                 "buildings (the percentiles settle within a few hundred)")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError(f"`seed` {seed}: expected a whole number >= 0")


def robustness_study(nominal_run, uncertainty: ModalUncertainty,
                     options: RobustnessOptions | None = None, *,
                     progress: Progress | None = None,
                     settings: dict | None = None) -> RobustnessResult:
    """Play a designed command on sampled test buildings: the study of one design.

    :func:`run_robustness` is the same study of a job (designed first, its COVs turned into
    a :class:`ModalUncertainty`, its rig's limits checked over the samples).

    Parameters
    ----------
    nominal_run : DesignResult
        The design (on the design model) whose command is played.
    uncertainty : ModalUncertainty
        COVs of the modal frequencies, damping ratios and shapes.
    options : RobustnessOptions, optional
        The sample counts, the seed and the BLAS threads (default: ``RobustnessOptions()``).
    progress : Progress, optional
        One line per stage (the robust design, the virtual-test check) and one every 50
        sampled buildings played, with the time so far and the time left. None: silent.
    settings : dict, optional
        Extra provenance stored with the result (the job's name, the command line...).

    Returns
    -------
    RobustnessResult

    Examples
    --------
    A seeded 8 s earthquake designed on the tower, its command played on 5 towers sampled
    with 1 % frequency and 20 % damping COVs:

    >>> import shakerdesign as sd
    >>> job = {"model": {"builtin": "tower5"},
    ...        "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
    ...        "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 8.0,
    ...                 "fs_hz": 50.0, "pga_g": 0.01, "seed": 1},
    ...        "design": {"targets": ["5:acceleration"], "band_limit_hz": [0.15, 8.0],
    ...                   "envelope_s": [2.0, 5.0]}}
    >>> run = sd.design(**sd.job_from_dict(job))
    >>> cov = sd.modal_uncertainty(5, freq_cov=0.01, damping_cov=0.2)
    >>> options = sd.RobustnessOptions(n_samples=5, robust_samples=0, check_samples=0)
    >>> result = sd.robustness_study(run, cov, options)
    >>> result.nominal_errors["rel_rms"].shape  # sampled buildings x floor outputs
    (5, 10)
    >>> round(result.target_summary()["5:acceleration"]["rel_rms"]["median"], 2)
    0.06
    """
    from shakerdesign.study._threads import blas_threads

    options = RobustnessOptions() if options is None else options
    with blas_threads(options.threads):
        return _robustness_study(nominal_run, uncertainty, options, as_progress(progress),
                                 settings)


def _robustness_study(nominal_run, uncertainty, options: RobustnessOptions,
                      progress: Progress, settings) -> RobustnessResult:
    options.check()
    n_samples, seed, robust_samples = options.n_samples, options.seed, options.robust_samples
    check_samples = options.check_samples
    timings: dict = {}
    t0 = time.perf_counter()
    model = nominal_run.model
    eval_rng, robust_rng = (np.random.default_rng(s)
                            for s in np.random.SeedSequence(seed).spawn(2))
    player = design_player(nominal_run)
    samples = sample_buildings(model, uncertainty, n_samples, eval_rng)
    commands = [nominal_run.design.command]
    robust_info = robust_u = None
    if robust_samples:
        t = time.perf_counter()
        train = sample_buildings(model, uncertainty, robust_samples, robust_rng)
        robust_u, robust_info = robust_command(player, train, nominal_run)
        if nominal_run.refinement:
            robust_info["note"] = ("the nominal command was refined within the job's limits; "
                                   "the robust one is the unconstrained inverse: read its peaks")
        commands.append(robust_u)
        timings["robust_design"] = time.perf_counter() - t
        progress.say(f"robust command designed on {robust_samples} samples "
                     f"({timings['robust_design']:.2f} s)")
    variants = ["nominal", "robust"][: len(commands)]
    target_j = player.outputs.index(nominal_run.design.targets[0])
    t = time.perf_counter()
    played = dict(zip(variants, commands, strict=True))
    errors, peaks = played_on_samples(player, samples.models, played, progress)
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
        progress.say(f"virtual test on {k} samples: largest difference {max(diffs):.2e} of "
                     f"the peak ({timings['virtual_test_check']:.2f} s)")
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
                   shape_cov: float = 0.0, modes_file=None,
                   options: RobustnessOptions | None = None,
                   progress: Progress | None = None) -> RobustnessResult:
    """The robustness study of a job: design ``job`` on its model, then
    :func:`robustness_study` with the COVs of :func:`modal_uncertainty` and the job's rig
    limits checked over the samples.

    Parameters
    ----------
    job : path, dict or Job
        The job whose command is studied (a job file, a parsed job dict, or
        :func:`shakerdesign.load_job`'s result).
    freq_cov, damping_cov, shape_cov : float
        COVs (ratios) of every mode's frequency, damping ratio and shape components.
    modes_file : path, optional
        An identification's ``modes.json`` whose per-mode COVs replace the given ones.
    options : RobustnessOptions, optional
        The sample counts and the seed, as in :func:`robustness_study`.
    progress : Progress, optional
        A line when the job is designed, then :func:`robustness_study`'s. None: silent.

    Returns
    -------
    RobustnessResult

    Examples
    --------
    A seeded 8 s earthquake on the tower (a job as a dict), its command played on 5 towers
    sampled with the default COVs; the progress lines go to stdout here (stderr by default):

    >>> import sys
    >>> import shakerdesign as sd
    >>> job = {"name": "toy quake", "model": {"builtin": "tower5"},
    ...        "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
    ...        "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 8.0,
    ...                 "fs_hz": 50.0, "pga_g": 0.01, "seed": 1},
    ...        "design": {"targets": ["5:acceleration"], "band_limit_hz": [0.15, 8.0],
    ...                   "envelope_s": [2.0, 5.0]}}
    >>> options = sd.RobustnessOptions(n_samples=5, robust_samples=0, check_samples=0)
    >>> result = sd.run_robustness(job, options=options,
    ...                            progress=sd.Progress(stream=sys.stdout))  # doctest: +ELLIPSIS
    shakerdesign robustness: toy quake: designed in ... s
      sample 5/5 (... s, ETA ... s)
    >>> round(result.target_summary()["5:acceleration"]["rel_rms"]["median"], 2)
    0.06
    """
    from shakerdesign.jobs.job import Job, job_from_dict, load_job
    from shakerdesign.pipeline.run import design

    options = RobustnessOptions() if options is None else options
    for value, name in ((freq_cov, "`freq_cov`"), (damping_cov, "`damping_cov`"),
                        (shape_cov, "`shape_cov`")):
        _check_cov(value, name)  # bad arguments are refused before the design, in one line
    options.check()
    t = time.perf_counter()
    if isinstance(job, dict):
        parsed = job_from_dict(job)
    else:
        parsed = job if isinstance(job, Job) else load_job(job)
    run = design(**parsed)
    t_design = time.perf_counter() - t
    as_progress(progress).say(f"shakerdesign robustness: {parsed.name}: designed in "
                              f"{t_design:.2f} s")
    n_modes = modal_analysis(run.model).omega.size
    uncertainty = modal_uncertainty(n_modes, freq_cov, damping_cov, shape_cov, modes_file)
    result = robustness_study(run, uncertainty, options, progress=progress,
                              settings={"job": parsed.name})
    result.timings_s["design"] = t_design
    rig = parsed.rig
    result.limits = {} if rig is None else rig.exciter_values()
    result.rig = rig
    if rig is not None and rig.exciter_limits() and parsed.actuator is None \
            and result.robust_command is not None and robust_breaks(result, rig):
        scenarios = {"scenarios": min(ROBUST_RIG_SCENARIOS, options.robust_samples),
                     "freq_cov": freq_cov, "damping_cov": damping_cov, "seed": options.seed + 1,
                     **({"modes_file": str(modes_file)} if modes_file else {})}
        from shakerdesign.study.robust_rig import robust_within_rig

        robust_within_rig(result, run, parsed.refine, scenarios, as_progress(progress))
    return result


def robust_breaks(result: RobustnessResult, rig) -> bool:
    """Whether the robust command is over a rig limit on too many samples, or over a limit less
    the rig's margin on one (its command file, checked on those peaks, would be refused)."""
    peaks = result.peaks.get("robust", {})
    return result.robust_outside_rig() or any(
        lim.peak_key in peaks and float(np.max(peaks[lim.peak_key])) > rig.allowed(lim)
        for lim in rig.exciter_limits())
