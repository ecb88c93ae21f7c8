"""The front door: a hybrid job designed, checked, rehearsed and written as a run folder.

:func:`run_hybrid` designs the test of a job (refusing an unstable loop with its numbers),
rehearses it beside the monolithic reference and returns a :class:`HybridRun`;
:func:`delay_sweep` maps stability and accuracy against extra delay; :meth:`HybridRun.save`
writes the controller (``controller.mat``, ``.h5``, ``.json``, ``hybrid_controller.c/.h``), the
rehearsal (``rehearsal.csv``, ``rehearsal.h5``, ``FLOOR:QUANTITY [UNIT]`` columns),
``summary.json``, the figures and ``report.html`` into a fresh run folder swapped in at the end.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.limits import EXCITER_LIMITS
from shakerdesign.export.folders import check_out_dir, remove_stale, swap_in
from shakerdesign.hybrid.design import HybridDesign, HybridResult, design_hybrid, rehearse_design
from shakerdesign.hybrid.spec import HybridJob

#: the rig-file key of each exciter limit, by the limit's name (error messages)
_LIMIT_KEYS = {lim.name: lim.key for lim in EXCITER_LIMITS}


@dataclass
class HybridRun:
    """A designed and rehearsed hybrid test (``sweep``: rows of :func:`delay_sweep`)."""

    job: HybridJob
    design: HybridDesign
    result: HybridResult
    ground_label: str
    sweep: list[dict] | None = None
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        d = self.design
        return {"name": self.job.name, "job": str(self.job.path),
                "partition": d.partition.describe(),
                "transfer": d.transfer.to_dict(), "compensator": d.compensator.to_dict(),
                "fs_hz": d.options.fs, "loop_delay_s": d.loop_delay_s,
                "extra_delay_s": d.options.extra_delay_s, "ground_motion": self.ground_label,
                "controller": {"states": d.controller.n_states,
                               "inputs": list(d.controller.input_names),
                               "outputs": list(d.controller.output_names)},
                **self.result.criteria,
                **({"delay_sweep": self.sweep} if self.sweep is not None else {}),
                "notes": self.notes}

    def save(self, out_dir, *, force: bool = False) -> list[Path]:
        """Write the run folder (see the module doc); nothing is left behind on failure."""
        from shakerdesign.hybrid.export import write_controller
        from shakerdesign.hybrid.figures import (
            floors_figure,
            report_html,
            stability_figure,
            tracking_figure,
        )

        out = Path(out_dir)
        check_out_dir(out, force)
        out.parent.mkdir(parents=True, exist_ok=True)
        remove_stale(out)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
        try:
            written = write_controller(self.design.controller, tmp)
            written += _write_rehearsal(self.result, tmp)
            summary = self.to_dict()
            (tmp / "summary.json").write_text(json.dumps(jsonable(summary, finite_only=True),
                                                         indent=2), encoding="utf-8")
            written.append(tmp / "summary.json")
            figs = [tracking_figure(self.result, tmp / "tracking.png"),
                    floors_figure(self.result, tmp / "floors.png"),
                    stability_figure(self.design, tmp / "stability.png", self.sweep)]
            written += figs
            (tmp / "report.html").write_text(report_html(summary, figs), encoding="utf-8")
            written.append(tmp / "report.html")
            swap_in(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return [out / p.name for p in written]


#: The frame each floor quantity of a rehearsal is in, spelled in the channel name.
_FRAMED = {"displacement": "relative_displacement", "relative displacement":
           "relative_displacement", "acceleration": "absolute_acceleration",
           "velocity": "relative_velocity"}


def channel_label(name: str) -> str:
    """A rehearsal signal's column name: ``FLOOR:QUANTITY`` with its frame, what produced it in
    parentheses (``numerical acceleration:5`` -> ``5:absolute_acceleration (numerical)``);
    a name that is not a floor's is kept (``ground acceleration``, ``interface force``).

    Examples
    --------
    >>> from shakerdesign.hybrid.run import channel_label
    >>> channel_label("numerical acceleration:5"), channel_label("displacement:2")
    ('5:absolute_acceleration (numerical)', '2:relative_displacement')
    """
    what, _, floor = name.rpartition(":")
    if not floor.isdigit():
        return name
    for quantity, framed in sorted(_FRAMED.items(), key=lambda kv: -len(kv[0])):
        if what == quantity or what.endswith(f" {quantity}"):
            source = what[: len(what) - len(quantity)].strip()
            return f"{floor}:{framed}" + (f" ({source})" if source else "")
    return f"{floor}:{what.replace(' ', '_')}"


def _write_rehearsal(result: HybridResult, folder: Path) -> list[Path]:
    """``rehearsal.csv`` (one ``time_s,NAME [UNIT],...`` header row) and ``rehearsal.h5`` (a
    dataset per column, its unit as an attribute)."""
    rec = result.record
    cols: dict[str, tuple[str, np.ndarray]] = {"ground acceleration": ("m/s^2", rec.ground)}
    ctrl = result.design.controller
    for name, unit, row in zip(ctrl.output_names, ctrl.output_units, rec.controller_outputs,
                               strict=True):
        cols[channel_label(name)] = (unit, row)
    for name, unit, row in zip(rec.measured_names, result.design.rig.units, rec.measured,
                               strict=True):
        cols[f"{channel_label(name)} (measured)"] = (unit, row)
    m = result.design.partition.model
    for i, f in enumerate(result.floors):
        j = m.index(f)
        cols[f"{f}:relative_displacement (hybrid)"] = ("m", result.hybrid_displacement[i])
        cols[f"{f}:relative_displacement (reference)"] = ("m", result.reference.displacement[j])
        cols[f"{f}:absolute_acceleration (hybrid)"] = ("m/s^2", result.hybrid_acceleration[i])
        cols[f"{f}:absolute_acceleration (reference)"] = ("m/s^2",
                                                          result.reference.acceleration[j])
    data = np.column_stack([rec.time, *(row for _, row in cols.values())])
    header = ",".join(["time_s", *(f"{k} [{u}]" for k, (u, _) in cols.items())])
    csv = folder / "rehearsal.csv"
    np.savetxt(csv, data, delimiter=",", header=header, comments="", fmt="%.10g")
    import h5py

    h5 = folder / "rehearsal.h5"
    with h5py.File(h5, "w") as fh:
        fh.attrs["fs_hz"] = rec.fs
        fh.create_dataset("time_s", data=rec.time).attrs["unit"] = "s"
        for k, (unit, v) in cols.items():
            fh.create_dataset(k, data=v).attrs["unit"] = unit
    return [csv, h5]


def design_job(job: HybridJob, *, controller: str | None = None,
               extra_delay_s: float | None = None, refuse_unstable: bool = True) -> HybridDesign:
    """The job's test designed and its loop analysed (InputError when unstable)."""
    partition = job.partition()
    return design_hybrid(partition, job.specimen(partition), job.transfer_system(),
                         job.options(controller=controller, extra_delay_s=extra_delay_s),
                         refuse_unstable=refuse_unstable)


def _command_limit(job: HybridJob, design: HybridDesign) -> float | None:
    rig = job.rig
    if rig is None:
        return None
    if design.transfer.quantity == "acceleration":
        return rig.max_accel_m_s2
    return rig.max_stroke_m


def _refuse_beyond_rig(job: HybridJob, result: HybridResult) -> None:
    """A UTM (displacement) test whose rehearsed command, its rate or the load cell's force
    goes past the job's ``[rig]`` is refused with the peak, the limit and the time."""
    from shakerdesign.core.limits import RigLimitError, violations_line
    from shakerdesign.hybrid.device_tests import utm_checks

    rig, d = job.rig, result.design
    if rig is None or d.transfer.quantity != "displacement":
        return
    rec = result.record
    # the load cell carries the actuator's force only when the device alone is on it (drift)
    force = rec.output("interface force") if d.partition.kind == "drift" else None
    checks = utm_checks(rig, rec.output("command"), force, rec.fs)
    bad = [c for c in checks if not c.passed]
    if bad:
        keys = ", ".join(f"[rig].{_LIMIT_KEYS[c.limit]}" for c in bad)
        raise RigLimitError(bad, f"{job.path}: the rehearsed test is beyond the UTM rig "
                            f"{rig.name!r} ({rig.source}): {violations_line(bad)} ({keys}); "
                            "lower the ground motion or use a rig with a longer stroke")


def run_hybrid(job: HybridJob, *, controller: str | None = None,
               extra_delay_s: float | None = None, noise: float = 1.0,
               seed: int | None = None) -> HybridRun:
    """Design, check and rehearse a hybrid job.

    Parameters
    ----------
    job : HybridJob
        From :func:`~shakerdesign.hybrid.spec.load_hybrid_job`.
    controller : str, optional
        ``"itrf"`` or ``"feedforward"`` instead of the job's.
    extra_delay_s : float, optional
        Extra loop delay instead of the job's, s.
    noise : float
        Factor on the job's sensor noise (0: none).
    seed : int, optional
        Noise seed instead of the job's.

    Returns
    -------
    HybridRun
        The design and the rehearsal; InputError when the loop or the rehearsal is unstable,
        :class:`~shakerdesign.core.limits.RigLimitError` when a UTM test's rehearsed command
        (the drift), its rate or the force goes past the job's ``[rig]``.

    Examples
    --------
    >>> from shakerdesign.hybrid.spec import hybrid_job_from_dict
    >>> raw = {"model": {"builtin": "tower5"}, "hybrid": {"partition": "drift",
    ...        "interface_floor": 1, "controller": "feedforward", "fs_hz": 200.0,
    ...        "sine_hz": 0.52, "sine_amplitude_m_s2": 0.25, "sine_duration_s": 5.0,
    ...        "tail_s": 0.0, "band_hz": [0.1, 5.0],
    ...        "transfer": {"preset": "utm-servo"}, "device": {"preset": "eq-4.13"}}}
    >>> run = run_hybrid(hybrid_job_from_dict(raw))
    >>> run.result.criteria["drift"]["nrms_pct"] < 5
    True
    """
    if not noise >= 0:
        raise InputError(f"`noise` {noise}: expected a factor >= 0")
    design = design_job(job, controller=controller, extra_delay_s=extra_delay_s)
    accel, fs_rec, label = job.ground_motion()
    sensors = job.sensors_for(noise, seed, _command_limit(job, design))
    result = rehearse_design(design, accel, fs_rec, sensors=sensors,
                             tail_s=job.hybrid.tail_s)
    run = HybridRun(job, design, result, label)
    verdict = result.criteria["rehearsal"]["verdict"]
    if verdict in ("diverged", "growing"):
        raise InputError(f"the rehearsal {verdict} although the linearised loop is stable "
                         f"({design.stability.describe()}): the nonlinear device or the "
                         "saturation destabilises it; use a stronger compensation or a lower "
                         "load")
    _refuse_beyond_rig(job, result)
    return run


def parse_delays(text: str) -> np.ndarray:
    """``START:STOP:COUNT`` (s) -> COUNT delays from START to STOP.

    Examples
    --------
    >>> parse_delays("0:0.05:11")[:3].tolist()
    [0.0, 0.005, 0.01]
    """
    parts = str(text).split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise InputError(f"`delays` {text!r}: expected START:STOP:COUNT in s, e.g. "
                         "0:0.05:11") from None
    if not (0 <= a <= b and n >= 1):
        raise InputError(f"`delays` {text!r}: expected 0 <= START <= STOP and COUNT >= 1")
    return np.linspace(a, b, n)


def delay_sweep(job: HybridJob, delays, *, controller: str | None = None,
                noise: float = 0.0, seed: int | None = None,
                tail_s: float | None = None) -> tuple[HybridDesign, list[dict]]:
    """Stability and accuracy against extra delay.

    Parameters
    ----------
    job : HybridJob
        The job; its design at zero extra delay must be stable (refused otherwise).
    delays : array_like
        Extra delays, s.
    controller : str, optional
        Instead of the job's.
    noise : float
        Factor on the job's sensor noise (default 0: the verdicts need clean tails).
    seed : int, optional
        Noise seed.
    tail_s : float, optional
        Rest after the record instead of the job's, s.

    Returns
    -------
    (HybridDesign, list of dict)
        The design at zero extra delay and, per delay, the linear loop's spectral radius,
        verdict and growth rate, and the rehearsal's verdict, growth rate and errors.
    """
    design = design_job(job, controller=controller, extra_delay_s=0.0)
    accel, fs_rec, _ = job.ground_motion()
    rows = []
    for tau in np.asarray(delays, float):
        d = design.with_delay(float(tau))
        res = rehearse_design(d, accel, fs_rec, sensors=job.sensors_for(noise, seed),
                              tail_s=job.hybrid.tail_s if tail_s is None else tail_s)
        reh = res.criteria["rehearsal"]
        row = {"extra_delay_s": float(tau), "spectral_radius": d.stability.spectral_radius,
               "predicted_stable": d.stability.stable,
               "predicted_growth_rate_1_s": d.stability.growth_rate,
               "rehearsal_verdict": reh["verdict"],
               "rehearsal_growth_rate_1_s": reh["tail_growth_rate_1_s"]}
        if "floors" in res.criteria:
            row["max_floor_acceleration_nrms_pct"] = max(
                r["acceleration_nrms_pct"] for r in res.criteria["floors"])
            row["tracking_nrms_pct"] = res.criteria["tracking"]["nrms_pct"]
        rows.append(row)
    return design, rows


def sweep_onset(rows: list[dict]) -> float | None:
    """The smallest extra delay at which the rehearsal diverged or grew."""
    for row in rows:
        if row["rehearsal_verdict"] in ("diverged", "growing"):
            return row["extra_delay_s"]
    return None
