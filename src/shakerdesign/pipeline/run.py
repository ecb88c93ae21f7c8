"""The whole job as one call: :func:`design` (model, exciter, load, targets -> a rig-true command).

:func:`design` is what ``shakerdesign design``, ``demo`` and ``benchmark76`` run, and what a
notebook calls in the same words (``sd.design(**job)``): the inverse-transfer-function design
(thesis Eqs. 3.3/3.4, 3.21/3.22) with band-stop and envelope (Eqs. 3.5-3.7), its verification
(Eqs. 3.8, 3.9, 3.23), the QP refinement within the rig's limits, the HMD actuator compensation
(§3.2.5) and the rig check. Its :class:`DesignResult` knows how to summarise (``to_dict``), save
(``save``) and plot (``plot``) itself.

A command past any limit of the rig is never returned as a result: with ``on_exceed="refuse"``
(the default) :class:`RigLimitError` says which limit, by how much and when, the largest record
scale at which the unrefined design fits, and the two ways forward; ``"refine"`` refines within
the limits, ``"scale"`` scales the record down until the command fits (recorded as ``scale``).
"""

from __future__ import annotations

import math

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.progress import Progress
from shakerdesign.drive.filters import BandLimit
from shakerdesign.drive.inverse import (
    DesignOptions,
    design_command,
    propose_bands,
)
from shakerdesign.loads import Load, as_load, check_record_length, resampled_load
from shakerdesign.model.building import BuildingModel, modal_analysis
from shakerdesign.model.exciters import Exciter
from shakerdesign.model.plant import building_plant, parse_output
from shakerdesign.model.reduction import design_model
from shakerdesign.pipeline.policy import (
    _refuse_unstable,
    refuse_mismatches,
    within_rig,
)
from shakerdesign.pipeline.result import DesignResult
from shakerdesign.pipeline.verification import (
    DEFAULT_QUANTITIES,
    reported_quantities,
    verify_command,
)

# Largest model the dense state-space engine takes: its memory grows as (2n)^2 per sample block
# and its frequency responses as n^3 per target; beyond this, reduce the model first.
MAX_DOFS = 400
# A post-roll this short cannot bring the exciter to rest smoothly: no correction then.
REST_MIN_SAMPLES = 6



def _resolve_bands(bands, exciter_plant_c, targets, weights, fs, model):
    """(notches, band limit edges, proposal) from ``"auto"``, ``"none"`` or explicit bands."""
    omega1 = float(modal_analysis(model).omega[0])
    if isinstance(bands, str):
        key = bands.strip().lower()
        if key == "auto":
            prop = propose_bands(exciter_plant_c, targets, 0.8 * np.pi * fs, omega_first=omega1,
                                 weights=weights)
            return prop.notches_rad_s, prop.band_limit, prop
        if key in ("none", ""):
            return [], None, None
        raise InputError(f"band-stop {bands!r}: expected 'auto', 'none' or W1-W2[,W1-W2] rad/s")
    notches = [list(map(float, b)) for b in (bands or [])]
    for w1, w2 in notches:
        if w2 > np.pi * fs:  # the notch's zero (mid-band) would be past what is sampled
            raise InputError(f"bandstop band [{w1:g}, {w2:g}] rad/s: its high edge is above the "
                             f"load's Nyquist frequency {np.pi * fs:.4g} rad/s ({fs / 2:g} Hz); "
                             "give bands in rad/s within it")
    return notches, None, None




def _check_inputs(model: BuildingModel, load: Load, targets, band_limit_hz, weights) -> list:
    if model.n_dofs > MAX_DOFS:
        raise InputError(
            f"model {model.name or ''}: {model.n_dofs} DOFs; the design engine takes at most "
            f"{MAX_DOFS} (its memory and time grow with (2n)^2 and n^3): reduce the model "
            "first (Guyan reduction onto the instrumented floors, as the benchmark76 "
            "command's reduced model)")
    if load.n_samples < 8:
        raise InputError(f"load {load.name}: {load.n_samples} sample(s); a record needs at "
                         "least 8")
    if not np.any(load.data):
        raise InputError(f"load {load.name}: every sample is zero: there is no response to "
                         "reproduce (check the record's column and unit)")
    nyq = load.fs / 2
    if band_limit_hz is not None and band_limit_hz[1] is not None and band_limit_hz[1] > nyq:
        raise InputError(f"band_limit_hz = [{band_limit_hz[0]:g}, {band_limit_hz[1]:g}] Hz: the "
                         f"high edge is above the load's Nyquist frequency {nyq:g} Hz "
                         f"(fs = {load.fs:g} Hz)")
    if weights is not None and len(weights) != len(targets):
        raise InputError(f"weights: {len(weights)} given for {len(targets)} target(s); give one "
                         "per target")
    notes = []
    freq = modal_analysis(model).natural_freq_hz
    _refuse_modes_below_the_record(freq, load, model.name)
    above = freq[freq > 0.8 * nyq]
    if above.size:
        notes.append(f"{above.size} mode(s) of the model ({above[0]:.4g} Hz and up) lie above "
                     f"0.8 x Nyquist ({0.8 * nyq:.4g} Hz at fs = {load.fs:g} Hz): they are not "
                     "reproduced; sample faster if they matter")
    return notes


def record_band_hz(load: Load, fraction: float = 0.01) -> tuple[float, float]:
    """The band holding all but ``fraction`` of the record's energy (half below, half above).

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.loads import Load
    >>> t = np.arange(2000) / 100.0
    >>> lo, hi = record_band_hz(Load("ground", np.sin(2 * np.pi * 2.0 * t), 100.0))
    >>> round(lo, 2), round(hi, 2)
    (2.0, 2.0)
    """
    power = np.sum(np.abs(np.fft.rfft(load.data, axis=-1)) ** 2, axis=0)
    freq = np.fft.rfftfreq(load.n_samples, 1.0 / load.fs)
    share = np.cumsum(power) / power.sum()
    lo = int(np.searchsorted(share, fraction / 2))
    hi = int(np.searchsorted(share, 1.0 - fraction / 2))
    return float(freq[lo]), float(freq[min(hi, freq.size - 1)])


def _refuse_modes_below_the_record(freq: np.ndarray, load: Load, name: str) -> None:
    """InputError when the first mode's period is longer than the record and the mode lies
    below the record's band: no building responds to a record like that, a unit slip does
    (a stiffness 1000 times too small gives modes sqrt(1000) = 31.6 times too low)."""
    if freq.size == 0 or not freq[0] > 0:
        return
    f1 = float(freq[0])
    lo, hi = record_band_hz(load)
    if f1 * load.duration_s >= 1.0 or f1 >= lo:
        return
    slip = f1 * math.sqrt(1000.0)
    likely = (f"; a stiffness file in kN/m read as N/m (`stiffness_unit`) gives modes 31.6 "
              f"times too low: read in kN/m, the first mode would be {slip:.4g} Hz, within the "
              "record's band" if lo <= slip <= hi else
              "; check the units of the mass and stiffness files (`mass_unit`, "
              "`stiffness_unit`): a factor 1000 in either moves every mode by 31.6")
    what = f"model {name}" if name else "the model"
    raise InputError(f"{what}: its first mode is {f1:.4g} Hz (a period of "
                     f"{1 / f1:.4g} s, longer than the {load.duration_s:.4g} s record) and "
                     f"below the record's band ({lo:.3g}-{hi:.3g} Hz holds 99 % of its "
                     f"energy){likely}")


def check_design_inputs(model: BuildingModel, load, targets, band_limit_hz=None,
                        weights=None) -> tuple[list[str], list[str]]:
    """The targets as output names, and notes, after every check a design makes before any
    work (targets on the model's floors and once each, weights, band limit, record length,
    model size): what the CLI calls first, so bad input is one line and no progress.

    Parameters
    ----------
    model : BuildingModel
    load : Load, GroundMotion or WindLoad
    targets : sequence of str
        ``"FLOOR:QUANTITY"``.
    band_limit_hz : (lo, hi), optional
    weights : sequence of float, optional

    Returns
    -------
    (list of str, list of str)
        The targets as ``"quantity:floor"`` output names, and notes for the user.
    """
    load = as_load(load)
    names = []
    for t in targets:
        floor, quantity = parse_output(t)
        model.index(floor)
        names.append(f"{quantity}:{floor}")
    if len(set(names)) != len(names):
        raise InputError(f"targets {names}: each output may be targeted once")
    return names, _check_inputs(model, load, names, band_limit_hz, weights)


def run_design(model: BuildingModel, exciter: Exciter, load, targets, *, weights=None,
               bands="auto", band_limit_hz=None, envelope_s=(0.0, 0.0),
               envelope_shape: str = "cosine", preroll_s=None, postroll_s=None,
               quantities=DEFAULT_QUANTITIES, progress: Progress | None = None,
               preroll_taper: float = 0.0) -> DesignResult:
    """The unconstrained inverse-TF design of ``targets`` under ``load``, verified.

    Parameters
    ----------
    model, exciter : BuildingModel, Exciter
        The design model and the exciter coupled to it.
    load : Load, GroundMotion or WindLoad
        The load the target response is computed from.
    targets : list of str
        Target outputs, ``"75:acceleration"``; with several, a weighted least-squares design.
    weights : list of float, optional
        One weight per target.
    bands : "auto" | "none" | list of [w1, w2]
        Band-stop notches in rad/s (Eq. 3.6), or proposed from the zeros of T_yu.
    band_limit_hz : (lo, hi), optional
        Band-limit the target to [lo, hi] Hz (half-cosine edges).
    envelope_s, envelope_shape, preroll_s, postroll_s
        Envelope ramps t1, t2 (s) and their shape; pre- and post-roll (s, default automatic).
    quantities : tuple of str
        Floor quantities verified and reported (with every quantity a target names).
    progress : Progress, optional
        Where step timings go.
    preroll_taper : float
        Fraction of the pre-roll after t1 the ramp-up is extended over (0: none; 1: to t = 0),
        a smooth envelope on the non-causal part (:class:`~shakerdesign.drive.inverse.
        DesignOptions`).

    Returns
    -------
    DesignResult
        The command, its predicted responses and its errors on every floor.

    Examples
    --------
    A two-storey building, a 200 kg HMD on its roof and 4 s of a 0.05 g synthetic earthquake
    at 50 Hz; the target is the roof's absolute acceleration:

    >>> import dataclasses
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])          # kg, N/m
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> quake = sd.kanai_tajimi(4.0, 50.0, pga=0.05 * sd.G0, seed=1)
    >>> result = sd.run_design(model, sd.HMD(200.0, 2), quake, ["2:acceleration"],
    ...                        envelope_s=(1.0, 2.0))
    >>> err = result.target_errors()[0]                   # Eqs. 3.8, 3.9 on the target
    >>> err["floor"], err["quantity"], round(err["e_t"], 3)
    (2, 'acceleration', 0.018)
    >>> round(result.actuator_summary()["stroke_peak_m"], 3)   # m: no rig holds it here
    0.067
    """
    progress = progress or Progress(quiet=True)
    load = as_load(load)
    fs = load.fs
    dt = 1.0 / fs
    # a sparse or large model: its modal reduction (static correction, error checked)
    model, reduction = design_model(model, exciter.floor, targets, fs, band_limit_hz, MAX_DOFS)
    names, notes = check_design_inputs(model, load, targets, band_limit_hz, weights)

    with progress.step("building the models"):
        exciter_c = exciter.couple(model)
        _refuse_unstable(exciter_c, f"{model.name or 'the model'} with the {exciter.type.upper()}")
        exciter_d = exciter_c.discretize(dt)
        target_c = building_plant(model, load.kind, load.floors)
        floor_outputs = [f"{q}:{f}" for q in reported_quantities(names, quantities)
                         for f in model.dofs]
        target_c = target_c.select(floor_outputs)
        target_d = target_c.discretize(dt)

    with progress.step("proposing band-stop bands" if bands == "auto" else "band-stop bands"):
        notches, limit, proposal = _resolve_bands(bands, exciter_c, names, weights, fs, model)
        if band_limit_hz is not None:
            limit = BandLimit.from_hz(*band_limit_hz)

    t2 = float(envelope_s[1])
    post_s = t2 if postroll_s is None else float(postroll_s)
    pad_s = post_s + max(float(preroll_s or 0.0), float(envelope_s[0]))  # t1 is in the pre-roll
    check_record_length(load.n_samples + pad_s * fs, f"the record with its pre- and post-roll "
                        f"({load.n_samples} + {pad_s * fs:.4g} samples at {fs:g} Hz)")
    n_post = int(round(post_s * fs))
    with progress.step(f"target response ({load.n_samples} samples)"):
        padded = np.concatenate([load.data, np.zeros((load.data.shape[0], n_post))], axis=1)
        y_all = target_d.simulate(padded)
    n_rec = load.n_samples
    rows = [floor_outputs.index(nm) for nm in names]

    with progress.step("inverse-transfer-function design"):
        design = design_command(exciter_d, y_all[rows, :n_rec], y_all[rows, n_rec:], DesignOptions(
            targets=names, fs=fs, weights=None if weights is None else list(weights),
            bands=notches, band_limit=limit, envelope_s=envelope_s,
            envelope_shape=envelope_shape, preroll_s=preroll_s, postroll_s=postroll_s,
            command_unit=exciter.command_unit, proposal=proposal, preroll_taper=preroll_taper))
    n_post_cmd = int(round(design.postroll_s * fs))
    if n_post_cmd >= REST_MIN_SAMPLES:
        from shakerdesign.drive.refine.rest import rest_correction

        with progress.step("exciter back at rest"):
            # the smallest post-roll change that ends stroke and stroke velocity at zero
            # (exact on the discrete model; the record itself is untouched)
            design.command = rest_correction(exciter_d, design.command, n_post_cmd).command
    result = verify_command(model, exciter, load, design, exciter_d, floor_outputs, y_all,
                            progress)
    result.f1_hz = float(modal_analysis(model).natural_freq_hz[0])
    result.notes.extend(notes)
    if reduction is not None:
        result.context["reduction"] = reduction.to_dict()
    return result






def _check_preroll_bound(value) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not (np.isfinite(value) and value > 0):
        raise InputError(f"`preroll_motion_max` = {value!r}: expected a fraction of the "
                         "record's target peak > 0 (0.1 = 10 %)")
    return float(value)


def _preroll_line(result: DesignResult, bound: float) -> str:
    pre = result.preroll_motion()
    worst = max(pre["floors"], key=lambda r: r["preroll_peak"])
    return (f"the building moves during the {pre['preroll_s']:.4g} s pre-roll: floor "
            f"{worst['floor']} {worst['quantity']} peaks at {worst['preroll_peak']:.4g} "
            f"({100 * pre['preroll_peak_fraction']:.3g} % of the record's target peak "
            f"{pre['target_record_peak']:.4g}) against `preroll_motion_max` = {bound:g} "
            f"({100 * bound:g} %)")


def _refuse_preroll(result: DesignResult, bound: float, when: str) -> None:
    if result.preroll_motion()["preroll_peak_fraction"] > bound:
        raise InputError(f"{_preroll_line(result, bound)} {when}; a longer envelope ramp "
                         "(envelope_s t1), band-stop bands on the zeros of T_yu, or a larger "
                         "bound")


# Each shortening of an automatic pre-roll keeps this fraction of it; at most this many tries.
PREROLL_SHORTEN, PREROLL_TRIES = 0.75, 10
#: The reshapings tried first: the ramp-up extended over these fractions of the non-causal part.
PREROLL_TAPERS = (0.25, 0.5, 0.75, 1.0)


def _preroll_fraction(result: DesignResult) -> float:
    return float(result.preroll_motion()["preroll_peak_fraction"])


def _reshaped(bound: float, designed, pre):
    """The design with the pre-roll's length ``pre`` (None: automatic) kept and its ramp-up
    extended over the non-causal part, the least extension that holds ``bound``; None when
    none does within ``MAX_TRUNCATED_ENERGY``."""
    from shakerdesign.pipeline.policy import MAX_TRUNCATED_ENERGY

    for taper in PREROLL_TAPERS:
        trial = designed(pre, taper)
        if trial.design.truncated_energy_fraction > MAX_TRUNCATED_ENERGY:
            return None
        if _preroll_fraction(trial) <= bound:
            return trial
    return None


def _hold_preroll(result: DesignResult, bound: float, designed, progress: Progress, *,
                  given: bool):
    """The design with the pre-roll's motion within ``bound``: as it is; else reshaped (the
    ramp-up extended over the non-causal part, a smooth envelope that starts the building
    moving gently, the pre-roll's length kept); else, for an automatic pre-roll, shortened (the
    non-causal part cut within ``MAX_TRUNCATED_ENERGY``); else InputError with the numbers."""
    from shakerdesign.pipeline.policy import MAX_TRUNCATED_ENERGY

    if _preroll_fraction(result) <= bound:
        return result
    pre = result.design.preroll_s
    trial = _reshaped(bound, designed, pre if given else None)
    if trial is not None:
        taper = trial.design.info["preroll_taper"]
        progress.note(f"pre-roll reshaped: the ramp-up extended over {100 * taper:g} % of its "
                      f"non-causal part, so the building's motion before t = 0 stays within "
                      f"{100 * bound:g} % of the target peak ({pre:.4g} s kept)")
        trial.notes.append(f"pre-roll of {pre:.4g} s reshaped: ramp-up over {100 * taper:g} % "
                           f"of its non-causal part (`preroll_motion_max` = {bound:g})")
        return trial
    if not given:
        for _ in range(PREROLL_TRIES):
            pre *= PREROLL_SHORTEN
            trial = designed(pre, 0.0)
            if trial.design.truncated_energy_fraction > MAX_TRUNCATED_ENERGY:
                break
            if _preroll_fraction(trial) <= bound:
                progress.note(f"pre-roll shortened to {pre:.4g} s so the building's motion "
                              f"before t = 0 stays within {100 * bound:g} % of the target peak")
                trial.notes.append(f"pre-roll shortened from {result.design.preroll_s:.4g} s to "
                                   f"{pre:.4g} s (`preroll_motion_max` = {bound:g})")
                return trial
    cut = f"with the non-causal cut within {100 * MAX_TRUNCATED_ENERGY:g} % of its energy"
    _refuse_preroll(result, bound, f"and no smoother ramp-up over the pre-roll given "
                    f"(`preroll_s`) holds it {cut}" if given else "and neither a smoother "
                    f"ramp-up nor a shorter pre-roll holds it {cut}")
    return result


def _at_rig_rate(load: Load, rig, progress: Progress) -> Load:
    """The record at the rig's rate when the rig resamples (``resample = true``): the command
    is then designed, verified and checked at the rate it is played."""
    if rig is None or not rig.resample or rig.fs_hz is None \
            or abs(load.fs - rig.fs_hz) <= 1e-9 * rig.fs_hz:
        return load
    progress.note(f"the record is resampled from {load.fs:g} Hz to the rig's {rig.fs_hz:g} Hz "
                  "(resample = true)")
    return resampled_load(load, rig.fs_hz)


def design(model: BuildingModel, exciter: Exciter, load, targets, *, weights=None,
           bands="auto", band_limit_hz=None, envelope_s=(0.0, 0.0),
           envelope_shape: str = "cosine", preroll_s=None, postroll_s=None, rig=None,
           on_exceed: str = "refuse", refine=None, actuator=None, name: str = "",
           progress: Progress | None = None, preroll_motion_max=None) -> DesignResult:
    """Design, verify, refine, compensate and check the command of one exciter.

    Parameters
    ----------
    model : BuildingModel
        The design model (M, C, K in SI).
    exciter : Exciter
        ``LMS``, ``ATMD`` or ``HMD`` on one floor of ``model``.
    load : Load, GroundMotion or WindLoad
        The earthquake or wind the building should respond to.
    targets : sequence of str
        Target outputs ``"FLOOR:QUANTITY"``; several: weighted least squares (``weights``).
    weights : sequence of float, optional
        One weight per target.
    bands, band_limit_hz, envelope_s, envelope_shape, preroll_s, postroll_s
        The shaping of the command (thesis Eqs. 3.5-3.7); see :func:`run_design`.
    rig : RigProfile, optional
        The rig's limits (exciter force, stroke, velocity, acceleration; DAQ range, rate,
        ramps, rate). Every returned command is within them.
    on_exceed : {"refuse", "refine", "scale"}
        What to do when the unrefined command breaks a limit of ``rig``.
    refine : RefineSpec or dict, optional
        Refine by QP within the rig's limits even when the unrefined command fits (its weights,
        knots and solver settings).
    actuator : ActuatorModel, optional
        The HMD actuator model: the rig then plays (and is checked on) the voltage command.
    name : str
        A label for the run.
    progress : Progress, optional
        Step timings (and progress lines on stderr unless quiet).
    preroll_motion_max : float, optional
        Largest peak of a target quantity on any floor during the pre-roll (t < 0), as a
        fraction of the record's target peak: the pre-roll is first reshaped (its ramp-up
        extended over the non-causal part, the length kept), then an automatic pre-roll is
        shortened, until it holds (while the truncated non-causal energy stays within
        bounds); else InputError with the numbers.

    Returns
    -------
    DesignResult
        The command within the rig, its verification on every floor, the limit checks, and the
        refinement report or the record scale actually played.

    Examples
    --------
    The design of :func:`run_design`'s example on the tower HMD's rig (at most 3 m/s^2),
    played at 50 Hz: the unrefined command needs 6.4 m/s^2, so it is refined by QP within it:

    >>> import dataclasses
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> quake = sd.kanai_tajimi(4.0, 50.0, pga=0.05 * sd.G0, seed=1)
    >>> rig = dataclasses.replace(sd.hmd_rig(), fs_hz=50.0)
    >>> result = sd.design(model, sd.HMD(200.0, 2), quake, ["2:acceleration"],
    ...                    envelope_s=(1.0, 2.0), rig=rig, on_exceed="refine")
    >>> result.policy, all(check.passed for check in result.limit_checks)
    ('refined', True)
    >>> result.actuator_summary()["device_acceleration_peak_m_s2"] <= 3.0
    True
    >>> result.target_errors()[0]["e_t"] < 0.05           # the price of the limit: a few %
    True
    """
    progress = progress or Progress(quiet=True)
    bound = _check_preroll_bound(preroll_motion_max)
    refuse_mismatches(exciter, as_load(load), rig, actuator)
    load = _at_rig_rate(as_load(load), rig, progress)

    def designed(pre, taper=0.0):
        return run_design(model, exciter, load, list(targets), weights=weights,
                          bands=bands, band_limit_hz=band_limit_hz, envelope_s=envelope_s,
                          envelope_shape=envelope_shape, preroll_s=pre,
                          postroll_s=postroll_s, progress=progress, preroll_taper=taper)

    result = designed(preroll_s)
    if bound is not None:
        result = _hold_preroll(result, bound, designed, progress,
                               given=preroll_s is not None)
    result = within_rig(result, rig, on_exceed=on_exceed, refine=refine, actuator=actuator,
                        progress=progress)
    if bound is not None:
        result.context["preroll_motion_max"] = bound
        _refuse_preroll(result, bound, "after the rig's limits were applied")
    result.name = name
    result.timings = dict(progress.timings)
    return result
