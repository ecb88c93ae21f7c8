"""The loop's drives as command files of their own: their ramps held, their peaks and errors.

Every drive the loop writes (an iteration's next drive, a campaign's plays and the drive it
keeps) is a command file like a design's: its header carries the peaks the design model
predicts for *this* drive (:func:`predicted_header`), its errors on the design model against
the job's target, and the rig profile it was checked against; before it is written the rig's
ramps are held (:func:`hold_ramps`) and every check of the rig on the command file itself (rate,
range, ramps, length, rate of samples) and on the exciter's limits must pass
(:func:`conform_drive`), or nothing is written.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shakerdesign.core.limits import (
    ACCELERATION,
    EXCITER_LIMITS,
    FORCE,
    RigLimitError,
    RigProfile,
    violations_line,
)
from shakerdesign.export.rig import Violation, check_command, ramp_envelope, zero_tolerance
from shakerdesign.export.signal import CommandSignal
from shakerdesign.verify.metrics import FloorErrors

#: Relative clearance kept below a ramp bound (the check compares in floating point).
RAMP_CLEARANCE = 1e-6
#: Passes of :func:`hold_ramps` (a taper that lowers the peak lowers the bound too).
RAMP_PASSES = 4


def effective_rig(rig: RigProfile | None) -> RigProfile | None:
    """``rig``, or None when it checks nothing (an empty ``RigProfile()``: no rig)."""
    if rig is None or replace(rig, name="") == RigProfile():
        return None
    return rig


def _ramp_taper(x: np.ndarray, fs: float, length: float, peak: float, z: float) -> np.ndarray:
    """The non-decreasing factor (0 ... 1 over the ramp, 1 beyond) that brings ``|x|`` within
    the rig's ramp bound ``peak w(t / length) + z`` from the first sample."""
    n = x.size
    m = min(n, int(np.ceil(length * fs)) + 1)
    tau = np.arange(m) / fs / length
    bound = (peak * ramp_envelope(tau) + z) * (1 - RAMP_CLEARANCE)
    bound[0] = z * (1 - RAMP_CLEARANCE)
    ax = np.abs(x[:m])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(ax > bound, bound / np.where(ax > 0, ax, 1.0), 1.0)
    # the smallest ratio at or after each sample: a taper rising monotonically to 1
    taper = np.minimum.accumulate(ratio[::-1])[::-1]
    out = np.ones(n)
    out[:m] = taper
    return out


def hold_ramps(drive: np.ndarray, fs: float, rig: RigProfile | None) -> np.ndarray:
    """``drive`` tapered where it breaks the rig's ``ramp_in_s`` / ``ramp_out_s`` bound.

    The bound is the one :func:`shakerdesign.export.rig.check_command` measures,
    ``|u(t)| <= peak w(t / ramp) + zero_tol`` with ``w(τ) = max(τ, (1 - cos πτ) / 2)``; a drive
    within it is returned unchanged, one past it is multiplied by the largest non-decreasing
    factor that brings it within (a monotone fade, no clipping).

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.core.limits import RigProfile
    >>> u = np.ones(200)
    >>> held = hold_ramps(u, 100.0, RigProfile(ramp_in_s=1.0, zero_tol=0.01))
    >>> bool(held[0] <= 0.01), bool(held[-1] == 1.0)
    (True, True)
    """
    x = np.asarray(drive, dtype=float).copy()
    if rig is None or not (rig.ramp_in_s or rig.ramp_out_s) or x.size == 0:
        return x
    for _ in range(RAMP_PASSES):
        peak = float(np.max(np.abs(x)))
        z = zero_tolerance(rig, peak)
        before = x.copy()
        if rig.ramp_in_s:
            x *= _ramp_taper(x, fs, rig.ramp_in_s, peak, z)
        if rig.ramp_out_s:
            x *= _ramp_taper(x[::-1], fs, rig.ramp_out_s, peak, z)[::-1]
        if np.array_equal(before, x):
            break
    return x


def predicted_peaks(run, drive: np.ndarray) -> dict:
    """The peaks of ``run``'s exciter outputs under ``drive`` (the exciter's input), by the
    command file's header keys (``stroke_peak_m``, ``accel_peak_m_s2`` ...)."""
    plant = run.exciter_plant
    y = plant.simulate(np.asarray(drive, dtype=float)[None, :])
    return {lim.header_key: float(np.max(np.abs(y[plant.rows([lim.output])[0]])))
            for lim in EXCITER_LIMITS if lim.output in plant.outputs}


def model_errors(run, drive: np.ndarray) -> list:
    """The target errors of the design model's response to ``drive`` against its response to
    the job's load (what ``verify`` re-simulates from the file and the job)."""
    plant = run.exciter_plant
    d = run.design
    names = list(d.targets)
    rows = [run.floor_outputs.index(t) for t in names]
    y = plant.simulate(np.asarray(drive, dtype=float)[None, :])[plant.rows(names)]
    y_t = y[:, d.n_preroll : d.n_preroll + d.n_record]
    return FloorErrors.compare(names, y_t, run.response_load[rows][:, : d.n_record]).to_list()


def conform_drive(signal: CommandSignal, rig: RigProfile | None, exciter, where: str) -> None:
    """Refuse (RigLimitError, nothing written) a drive ``rig`` would not play: the checks on
    the file's own samples (rate, range, ramps, length, sample rate) and the command's own
    bound (the force, or an HMD's acceleration and force over its mass) on every sample.

    The stroke and velocity depend on the building the drive is played on: the play checks
    them there (:func:`.play.play`); the header records the design model's.
    """
    if rig is None:
        return
    broken = check_command(signal, rig.without_exciter_limits())
    bound = rig.command_limit(exciter.command_unit, float(getattr(exciter, "mass_kg", 1.0)))
    x = np.abs(signal.data[0])
    if bound is not None and signal.units[0] == exciter.command_unit and x.size \
            and x.max() > bound * (1 + 1e-9):
        k = int(np.argmax(x))
        lim = FORCE if exciter.command_unit == "N" else ACCELERATION
        broken.append(Violation(lim.name, float(x[k]), bound, float(x[k] - bound), "command",
                                 lim.unit, float(signal.time[k]), k))
    if broken:
        raise RigLimitError(broken, f"not writing {where}: {violations_line(broken)}")
