"""The rig policy: a command past its rig is refused, refined within it, or its record scaled."""

from __future__ import annotations

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import ACCELERATION, FORCE, STROKE, RigLimitError, RigProfile
from shakerdesign.core.progress import Progress
from shakerdesign.core.units import format_quantity
from shakerdesign.pipeline.result import DesignResult, VoltageCommand


def within_rig(result: DesignResult, rig, *, on_exceed: str = "refuse", refine=None,
               actuator=None, progress: Progress | None = None) -> DesignResult:
    """The unrefined design ``result`` made rig-true: refined, compensated, checked, and
    refined or scaled when it breaks a limit (``on_exceed``), or :class:`RigLimitError`.

    Parameters
    ----------
    result : DesignResult
        An unconstrained design (:func:`run_design`, or its :meth:`DesignResult.scaled`).
    rig : RigProfile or None
        The rig's limits.
    on_exceed : {"refuse", "refine", "scale"}
        What to do when the command breaks a limit.
    refine : RefineSpec or dict, optional
        Refine by QP within the limits whether or not the unrefined command fits.
    actuator : ActuatorModel, optional
        The HMD actuator model (the voltage command is then what the DAQ limits check).
    progress : Progress, optional

    Returns
    -------
    DesignResult
        Within every limit of ``rig``.

    Examples
    --------
    An unconstrained design whose HMD would accelerate at 6.4 m/s^2, on the tower HMD's rig
    (3 m/s^2) played at 50 Hz: refused (with the scale at which it would fit), or played at
    that scale:

    >>> import dataclasses
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> quake = sd.kanai_tajimi(4.0, 50.0, pga=0.05 * sd.G0, seed=1)
    >>> free = sd.run_design(model, sd.HMD(200.0, 2), quake, ["2:acceleration"],
    ...                      envelope_s=(1.0, 2.0))
    >>> rig = dataclasses.replace(sd.hmd_rig(), fs_hz=50.0)
    >>> sd.within_rig(free, rig)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    shakerdesign.core.limits.RigLimitError: ... predicted acceleration 6.41 m/s^2 exceeds ...
    >>> scaled = sd.within_rig(free, rig, on_exceed="scale")
    >>> scaled.policy, round(scaled.scale, 2)
    ('scaled', 0.47)
    >>> scaled.actuator_summary()["device_acceleration_peak_m_s2"] <= 3.0
    True
    """
    if on_exceed not in ("refuse", "refine", "scale"):
        raise InputError(f"on_exceed = {on_exceed!r}: expected 'refuse', 'refine' or 'scale'")
    if actuator is not None and result.exciter.command_unit != "m/s^2":
        raise InputError(f"[actuator]: the actuator model turns an HMD acceleration command "
                         f"(m/s^2) into volts; this {result.exciter.type.upper()} takes "
                         f"{result.exciter.command_unit!r}: remove [actuator] or use an HMD")
    progress = progress or Progress(quiet=True)
    _refuse_absurd(result)
    base = result  # the design before the actuator: what a refinement or a scale starts from
    result = _finish(base, rig, refine, actuator, progress)
    violations = [c for c in result.limit_checks if not c.passed]
    if violations and on_exceed == "refine" and result.refinement is None:
        factor = fit_scale(result.limit_checks)
        _refuse_a_test_of_nothing(violations, factor, (
            "a command refined within the limits would reproduce nothing of the target; lower "
            "the record's scale (pga_g, [load].scale) or check the exciter (mass, floor)"))
        progress.note(f"the command breaks {len(violations)} rig limit(s): refining within them")
        result = _finish(base, rig, refine or {}, actuator, progress)
        violations = [c for c in result.limit_checks if not c.passed]
    elif violations and on_exceed == "scale" and result.refinement is None:
        factor = fit_scale(result.limit_checks)
        _refuse_a_test_of_nothing(violations, factor, (
            "scaled to fit it would be a test of nothing; lower the record's scale (pga_g, "
            "[load].scale), refine (on_exceed = \"refine\") or check the exciter (mass, floor) "
            "and the rig's limits"))
        if factor is not None and factor > 0:
            factor *= 0.999
            progress.note(f"the command breaks the rig: scaling the record by {factor:.4g}")
            result = _finish(base.scaled(factor, "on_exceed = scale"), rig, None, actuator,
                             progress)
            result.policy = "scaled"
            violations = [c for c in result.limit_checks if not c.passed]
    if violations:
        raise RigLimitError(violations, limit_message(violations, result, on_exceed),
                            fit_scale=fit_scale(result.limit_checks)
                            if result.refinement is None else None)
    return result


def rig_mismatches(exciter, load, rig, actuator=None) -> list[str]:
    """What no record scale, refinement or margin can fix: the rig plays another sample rate
    (and does not resample), takes another unit, or is shorter than the record itself.

    Examples
    --------
    >>> from shakerdesign.core.limits import RigProfile
    >>> from shakerdesign.loads import Load
    >>> from shakerdesign.model.exciters import HMD
    >>> import numpy as np
    >>> load = Load("ground", np.ones((1, 100)), 100.0, name="quake")
    >>> rig_mismatches(HMD(1500.0, 5), load, RigProfile(fs_hz=200.0, unit="N"))[0][:40]
    'rate: the record is sampled at 100 Hz, t'
    """
    if rig is None:
        return []
    out = []
    fs = float(load.fs)
    if rig.fs_hz is not None and abs(fs - rig.fs_hz) > 1e-9 * rig.fs_hz and not rig.resample:
        out.append(f"rate: the record is sampled at {fs:g} Hz, the rig plays {rig.fs_hz:g} Hz "
                   f"(a command at another rate would play {rig.fs_hz / fs:g} times as fast); "
                   f"give the record at {rig.fs_hz:g} Hz ([load] dt_s or fs_hz) or set "
                   "[rig] resample = true")
    unit = "V" if actuator is not None else exciter.command_unit
    if rig.unit is not None and rig.unit != unit:
        hint = ("; an HMD plays volts through its fitted actuator ([actuator] file)"
                if rig.unit == "V" and exciter.command_unit == "m/s^2" else "")
        out.append(f"unit: the rig's channel takes {rig.unit!r}, the "
                   f"{exciter.type.upper()}'s command is in {unit!r}{hint}")
    record_s = load.n_samples / fs
    if rig.max_duration_s is not None and record_s > rig.max_duration_s:
        out.append(f"duration: the record alone lasts {record_s:.6g} s, the rig plays at most "
                   f"{rig.max_duration_s:g} s; cut the record")
    return out


def refuse_mismatches(exciter, load, rig, actuator=None) -> None:
    """InputError naming every :func:`rig_mismatches` entry (before any design or QP)."""
    found = rig_mismatches(exciter, load, rig, actuator)
    if found:
        name = f" {rig.name}" if rig.name else ""
        raise InputError(f"the job does not fit the rig{name} whatever the record's scale: "
                         + "; ".join(found))


def _refuse_unstable(plant, what: str) -> None:
    """A plant with a growing mode gives an exploding command or response: refuse it."""
    poles = plant.poles()
    scale = max(1.0, float(np.max(np.abs(poles))))
    worst = poles[int(np.argmax(poles.real))]
    if worst.real > 1e-9 * scale:
        raise InputError(f"{what} is unstable: a pole at {worst.real:.4g} {worst.imag:+.4g}j "
                         "rad/s has a positive real part (negative damping?); check the model's "
                         "damping and stiffness")


def _refuse_a_test_of_nothing(violations, factor: float | None, why: str) -> None:
    """RigLimitError when the unrefined design fits only below MIN_REFINE_SCALE of the record:
    refined or scaled, what would be played reproduces nothing of the target."""
    if factor is not None and factor < MIN_REFINE_SCALE:
        raise RigLimitError(violations, (
            f"the record is {1 / factor:.3g} times what the rig can play (the unrefined design "
            f"fits at {factor:.3g} x its scale): {why}"), fit_scale=factor)


def _refuse_absurd(result: DesignResult) -> None:
    """A command nobody would play, whatever the limits: non-finite or mostly cut off."""
    cmd = result.design.command
    if not np.all(np.isfinite(cmd)):
        raise InputError("the designed command has non-finite samples: the exciter cannot "
                         "reproduce this target (a zero of T_yu on the axis?); add band-stop "
                         "bands (bandstop_hz = \"auto\") or another target")
    frac = result.design.truncated_energy_fraction
    if frac > MAX_TRUNCATED_ENERGY:
        raise InputError(f"the command's non-causal part was cut by {100 * frac:.2g} % of its "
                         f"energy (> {100 * MAX_TRUNCATED_ENERGY:g} %): give a longer pre-roll "
                         "(preroll_s) or post-roll (postroll_s, envelope t2), or notch the zeros "
                         "of T_yu (bandstop_hz = \"auto\")")
    for name, x in result.device.items():
        if not np.all(np.isfinite(x)):
            raise InputError(f"the predicted {name} is not finite: the coupled model is "
                             "unstable; check the model's damping and stiffness")


def _finish(result: DesignResult, rig, refine, actuator, progress: Progress) -> DesignResult:
    """Refine (if asked), end at rest, compensate the actuator, check the rig."""
    if refine is not None:
        result = refine_within(result, rig, refine, progress)
    if actuator is not None:
        result = compensate(result, actuator)
    result.rig = rig
    result.limit_checks = rig_checks(result, rig) if rig is not None else []
    if result.refinement and result.refinement.get("refined"):
        result.policy = "refined"
    return result


def refine_within(result: DesignResult, rig, refine, progress: Progress) -> DesignResult:
    """The QP refinement of ``result``'s command within ``rig``'s exciter limits."""
    from shakerdesign.pipeline.refinement import refine_run

    if rig is None or not rig.exciter_limits():
        raise InputError(f"refinement: the rig sets no exciter limit ({FORCE.key}, "
                         f"{STROKE.key}, {ACCELERATION.key}): give them in [rig] or by "
                         f"`{FORCE.key}` / `{STROKE.key}`")
    refined = refine_run(result, _refine_spec(result, refine), progress=progress, limits=rig)
    for k in ("name", "f1_hz", "notes", "context", "scale"):
        setattr(refined, k, getattr(result, k))
    return refined


def _refine_spec(result: DesignResult, refine) -> dict:
    """The ``[refine]`` table as a dict (``weights`` by target name); the rig adds its limits."""
    from dataclasses import asdict, is_dataclass

    spec = (asdict(refine) if is_dataclass(refine) and not isinstance(refine, type)
            else dict(refine or {}))
    spec = {k: v for k, v in spec.items() if v is not None}
    spec.setdefault("method", "qp")
    if isinstance(spec.get("weights"), (list, tuple)):  # one weight per target
        spec["weights"] = dict(zip(result.design.targets, spec["weights"], strict=True))
    return spec


def compensate(result: DesignResult, actuator) -> DesignResult:
    """``result`` played through the HMD's actuator (V -> m/s^2, thesis §3.2.5): the voltage
    command, and the run re-verified on what that voltage plays.

    The voltage is the compensator applied to the designed acceleration over the actuator's band
    of trust (with a quiet lead and tail of ``actuator.settle_s``), its post-roll corrected so
    that the HMD it plays ends at rest (:func:`~shakerdesign.drive.refine.rest.
    rest_correction_through`); the HMD then plays G_fit(jw) V, which lacks what the band window
    removed. That played acceleration, over the
    voltage's whole length, becomes the run's command: its errors, peaks and rig checks are those
    of the voltage file, and its acceleration file is what the voltage plays.
    """
    from dataclasses import replace

    from shakerdesign.drive.refine.rest import rest_correction_through
    from shakerdesign.pipeline.verification import replay_command

    d = result.design
    fs = d.fs
    n_settle = int(np.ceil(actuator.settle_s * fs))
    accel = np.concatenate([np.zeros(n_settle), d.command, np.zeros(n_settle)])
    volts = actuator.command_voltage(accel, fs)
    # The band window drops what the actuator cannot be trusted to play (below its band: the
    # slow part of the stroke), so the voltage's HMD would not end at rest although the designed
    # acceleration does; the post-roll of the voltage itself is corrected on what it plays.
    n_post = int(round(d.postroll_s * fs)) + n_settle
    if n_post >= 6:
        volts = rest_correction_through(
            result.exciter_plant, lambda v: actuator.predict_acceleration(v, fs), volts,
            n_post).command
    played = actuator.predict_acceleration(volts, fs)
    band = actuator.band_limited(accel, fs)
    in_band = float(np.sqrt(np.mean((played - band) ** 2) / np.mean(band**2)))
    lost = float(np.sqrt(np.mean((played - accel) ** 2) / np.mean(accel**2)))
    pad = n_settle / fs
    reference = None if d.reference is None else np.pad(d.reference,
                                                        ((0, 0), (n_settle, n_settle)))
    design = replace(d, command=played, preroll_s=d.preroll_s + pad,
                     postroll_s=d.postroll_s + pad, reference=reference,
                     info={**d.info, "actuator_settle_samples": n_settle})
    out = replay_command(result, design)
    out.voltage = VoltageCommand(volts, -design.preroll_s, str(actuator.frf.get("file", "")),
                                 tuple(actuator.band_hz), lost, in_band)
    if lost > 1e-3:
        out.notes = [*out.notes, (
            f"the actuator model (trusted over {actuator.band_hz[0]:g}-"
            f"{actuator.band_hz[1]:g} Hz) plays the designed acceleration to rel_rms "
            f"{lost:.3g}: the errors, peaks and checks are those of what the voltage plays")]
    return out


def rig_checks(result: DesignResult, rig: RigProfile) -> list:
    """Every limit of ``rig`` measured on ``result``: the exciter's (force, stroke, velocity,
    acceleration, on the predicted device outputs between samples, as the rig plays the command
    and as ``inspect`` checks its file: :func:`~shakerdesign.export.replay.peak_between_samples`,
    with the time of each peak) and the DAQ's (range, rate, ramps, rate of samples, length) on
    the signal the rig plays."""
    from shakerdesign.export.replay import peak_between_samples
    from shakerdesign.export.rig import LimitCheck, evaluate_limits

    checks = []
    d = result.design
    limits = [lim for lim in rig.exciter_limits()
              if lim.output in result.device and rig.allowed(lim) is not None]
    peaks = peak_between_samples(result.exciter, result.model, d.command, d.fs,
                                 [lim.output for lim in limits]) if limits else {}
    for lim in limits:
        allowed = float(rig.allowed(lim))  # type: ignore[arg-type]  # not None: filtered above
        value, t_peak = peaks[lim.output]
        t = t_peak - d.preroll_s
        detail = ""
        if rig.margin and value > allowed:
            u = lim.unit
            detail = (f"{lim.name} {format_quantity(value, u)} exceeds the rig's {lim.name} "
                      f"limit {format_quantity(getattr(rig, lim.key), u)} less its "
                      f"{100 * rig.margin:g} % margin ({format_quantity(allowed, u)}) by "
                      f"{format_quantity(value - allowed, u)}")
        checks.append(LimitCheck(lim.name, value, allowed, value - allowed, "predicted",
                                 lim.unit, t, int(round(t_peak * d.fs)), detail=detail))
    checks.extend(evaluate_limits(result.played_signal(), rig.without_exciter_limits()))
    return checks


# Limits whose measure scales with the record (so the largest fitting scale is allowed/value).
_LINEAR_LIMITS = ("force", "stroke", "velocity", "acceleration", "range", "rate")


def fit_scale(checks) -> float | None:
    """The largest record scale at which every linear limit holds (None if none applies)."""
    scales = []
    for c in checks:
        if c.limit not in _LINEAR_LIMITS:
            continue
        if c.limit == "range":
            lo, hi = c.allowed
            value = c.value
            bound = hi if value > 0 else lo
            if value == 0:
                continue
            scales.append(abs(bound) / abs(value) if bound * value > 0 else 0.0)
        elif c.value > 0:
            scales.append(float(c.allowed) / c.value)
    return min(scales) if scales else None


def limit_message(violations, result: DesignResult, policy: str) -> str:
    """One line: every broken limit with its amount and time, the fitting scale, the way out."""
    parts = [v.message() for v in violations]
    factor = fit_scale(result.limit_checks)
    head = "the designed command breaks the rig" + (
        f" {result.rig.name}" if result.rig is not None and result.rig.name else "")
    if result.refinement is not None:
        return (f"{head} even after QP refinement: {'; '.join(parts)}; the limits cannot be "
                "met at this record scale: lower the record's scale (pga_g, or [load].scale)")
    fit = "" if factor is None else (
        f"; the unrefined design fits at {factor:.4g} x this record's scale")
    return (f"{head}: {'; '.join(parts)}{fit}; nothing written. Ways forward: refine within the "
            "limits (`refine` qp, or [rig] on_exceed = \"refine\") or scale the record to fit "
            "(`scale_to_fit`, or [rig] on_exceed = \"scale\")")


# A command whose non-causal part had to be cut by more than this fraction of its energy is not
# the design any more (thesis §3.1.3: the pre-roll holds the non-causal part).
MAX_TRUNCATED_ENERGY = 0.01


# A record more than this many times beyond the rig is not refined: within the limits the
# command could reproduce only a thousandth of the target (rel_rms ~ 1), a useless test.
MIN_REFINE_SCALE = 1e-3

