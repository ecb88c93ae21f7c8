"""The frontier: how big a record the rig can reproduce, and how well.

For a range of record scales — the peak ground acceleration in g for an earthquake, the
uncontrolled RMS acceleration of the (first) target floor in m/s^2 for wind — :func:`frontier`
designs the command at each scale within the rig's limits: the unrefined inverse-TF design where
it fits (its relative errors do not depend on the scale, the design being linear in the load),
the QP-refined one where it does not. It reports the target error and the exciter's peaks at
every scale, and the largest scale whose target error stays within ``max_error``: the question a
lab asks first ("how big an earthquake can our HMD reproduce, and how well?").
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.core.units import G0
from shakerdesign.export.atomic import write_atomic, write_text_atomic


@dataclass(frozen=True)
class FrontierPoint:
    """One record scale: the command's target error and peaks within the rig."""

    scale: float  # in ``FrontierResult.scale_unit``
    refined: bool
    target_rel_rms: float
    target_e_f: float
    target_e_t: float
    unrefined_rel_rms: float | None  # where the unrefined design fits the rig, else None
    peaks: dict  # stroke_peak_m, force_peak_N, device_acceleration_peak_m_s2, ...
    solve_time_s: float

    def to_dict(self) -> dict:
        return {"scale": self.scale, "refined": self.refined,
                "target_rel_rms": self.target_rel_rms, "target_e_f": self.target_e_f,
                "target_e_t": self.target_e_t, "unrefined_rel_rms": self.unrefined_rel_rms,
                **self.peaks, "solve_time_s": self.solve_time_s}


@dataclass
class FrontierResult:
    """The target error and peaks over record scales, and the largest scale within an error.

    Examples
    --------
    Two scales, the second past a 5 % error: the largest scale within it, and where the
    error crosses it (linear between the two):

    >>> from shakerdesign.pipeline.frontier import FrontierPoint, FrontierResult
    >>> points = [FrontierPoint(0.02, False, 0.03, 0.01, 0.01, 0.03, {}, 0.0),
    ...           FrontierPoint(0.06, True, 0.07, 0.02, 0.03, None, {}, 0.2)]
    >>> result = FrontierResult("pga", "g", "acceleration:2", 0.05, 0.03, points)
    >>> result.largest_scale, round(result.crossing_scale, 6)
    (0.02, 0.04)
    >>> result.to_dict()["largest_scale_within_max_error"]
    0.02
    """

    scale_name: str  # "pga" or "rms"
    scale_unit: str  # "g" or "m/s^2"
    target: str
    max_error: float
    unrefined_fit_scale: float | None  # largest scale the unrefined design fits at
    points: list[FrontierPoint] = field(default_factory=list)
    limits: dict = field(default_factory=dict)
    refused: dict = field(default_factory=dict)  # scale -> why no command within the rig

    @property
    def largest_scale(self) -> float | None:
        """The largest scale whose target rel_rms is within ``max_error`` (None if none is)."""
        ok = [p.scale for p in self.points if p.target_rel_rms <= self.max_error]
        return max(ok) if ok else None

    @property
    def crossing_scale(self) -> float | None:
        """Where the target rel_rms crosses ``max_error``, interpolated linearly between the two
        scales around the first crossing (None where it never crosses inside the range)."""
        pts = self.points
        for a, b in zip(pts, pts[1:], strict=False):
            if a.target_rel_rms <= self.max_error < b.target_rel_rms:
                w = (self.max_error - a.target_rel_rms) / (b.target_rel_rms - a.target_rel_rms)
                return a.scale + w * (b.scale - a.scale)
        return None

    def to_dict(self) -> dict:
        return {"scale_name": self.scale_name, "scale_unit": self.scale_unit,
                "target": self.target, "max_error": self.max_error,
                "unrefined_fit_scale": self.unrefined_fit_scale,
                "largest_scale_within_max_error": self.largest_scale,
                "crossing_scale_interpolated": self.crossing_scale,
                "limits": self.limits, "points": [p.to_dict() for p in self.points],
                "refused": {str(k): v for k, v in self.refused.items()}}

    def save(self, out_dir) -> list[Path]:
        """frontier.csv, frontier.json and frontier.png in ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        rows = [p.to_dict() for p in self.points]
        def write_csv(tmp: Path) -> None:
            with open(tmp, "w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
                fh.write(f"# scale: {self.scale_name} in {self.scale_unit}; target "
                         f"{self.target}; peaks in SI (m, N, m/s^2)\n")
                writer.writeheader()
                writer.writerows(rows)

        write_atomic(out / "frontier.csv", write_csv, force=True)
        write_text_atomic(out / "frontier.json",
                          json.dumps(jsonable(self.to_dict(), finite_only=True), indent=2),
                          force=True)
        from shakerdesign.present.figures import frontier_figure

        return [out / "frontier.csv", out / "frontier.json",
                frontier_figure(self, out / "frontier.png")]


#: The most record scales a frontier designs (each a refined design of a few seconds).
MAX_SCALES = 200


def parse_scales(text: str) -> np.ndarray:
    """``LO:HI:N`` (N scales evenly spaced from LO to HI) or ``A,B,C``."""
    try:
        if ":" in text:
            lo, hi, n = text.split(":")
            lo_f, hi_f, n_i = float(lo), float(hi), int(n)
            if not (0 < lo_f <= hi_f and n_i >= 1):
                raise ValueError
            values = np.linspace(lo_f, hi_f, min(n_i, MAX_SCALES + 1))
        else:
            values = np.array([float(v) for v in text.split(",")])
    except ValueError:  # (InputError is one too: nothing above raises it)
        raise InputError(f"`scales` {text!r}: expected LO:HI:N with 0 < LO <= HI and N >= 1, "
                         "or A,B,C") from None
    if not np.all(np.isfinite(values) & (values > 0)):
        raise InputError(f"`scales` {text!r}: expected positive scales")
    if values.size > MAX_SCALES:  # a refined design each (seconds): refused, not attempted
        raise InputError(f"`scales` {text!r}: more than {MAX_SCALES} scales; at most "
                         f"{MAX_SCALES} are designed (a refined design each)")
    return values


def _current_scale(job, base) -> tuple[str, str, float]:
    """(name, unit, value) of the job's load at scale 1."""
    if job.load.kind == "ground":
        return "pga", "g", float(np.max(np.abs(job.load.data))) / G0
    target = base.design.targets[0]
    row = base.floor_outputs.index(target)
    return "rms", "m/s^2", float(np.sqrt(np.mean(base.response_load[row] ** 2)))


def frontier(job, scales, *, max_error: float = 0.05,
             progress: Progress | None = None) -> FrontierResult:
    """The target error within ``job``'s rig at each record scale (see the module doc).

    Parameters
    ----------
    job : Job
        A design job with a ``rig`` that sets exciter limits.
    scales : sequence of float
        Record scales: PGA in g (ground motion) or the target floor's uncontrolled RMS
        acceleration in m/s^2 (wind).
    max_error : float
        The target rel_rms a scale must stay within to count.
    progress : Progress, optional
        Progress lines (one per scale).

    Returns
    -------
    FrontierResult
        One point per scale, and the largest scale within ``max_error``.

    Examples
    --------
    A two-storey building with a 200 kg HMD on the tower HMD's rig (3 m/s^2) played at 50 Hz,
    under 4 s of a synthetic earthquake: at 0.005 g the unrefined design fits; at 0.05 g the
    command is refined within the limit and loses accuracy:

    >>> import dataclasses
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> job = sd.Job(name="toy", model=model, exciter=sd.HMD(200.0, 2),
    ...              load=sd.kanai_tajimi(4.0, 50.0, pga=0.05 * sd.G0, seed=1),
    ...              targets=["2:acceleration"], envelope_s=(1.0, 2.0),
    ...              rig=dataclasses.replace(sd.hmd_rig(), fs_hz=50.0))
    >>> result = sd.frontier(job, [0.005, 0.05], max_error=0.06)
    >>> [point.refined for point in result.points], result.largest_scale
    ([False, True], 0.005)
    >>> round(result.unrefined_fit_scale, 4)               # g: where the unrefined design fits
    0.0234
    """
    from shakerdesign.core.limits import ACCELERATION, FORCE, STROKE, RigLimitError
    from shakerdesign.pipeline.policy import fit_scale, rig_checks, within_rig
    from shakerdesign.pipeline.run import run_design

    progress = as_progress(progress)
    if job.rig is None or not job.rig.exciter_limits():
        raise InputError(f"frontier: the job's [rig] sets no exciter limit ({STROKE.key}, "
                         f"{ACCELERATION.key}, {FORCE.key}): the frontier is at the rig's "
                         "limits")
    if not (math.isfinite(max_error) and max_error > 0):
        raise InputError(f"`max_error` {max_error:g}: expected > 0")
    shape = {k: job[k] for k in ("weights", "bands", "band_limit_hz", "envelope_s",
                                 "envelope_shape", "preroll_s", "postroll_s")}
    base = run_design(job.model, job.exciter, job.load, list(job.targets), **shape)
    name, unit, current = _current_scale(job, base)
    if not current > 0:
        raise InputError(f"frontier: the job's load has zero {name}")
    fit = fit_scale(rig_checks(base, job.rig))
    base_err = base.target_errors()[0]
    result = FrontierResult(name, unit, base.design.targets[0], max_error,
                            None if fit is None else fit * current,
                            limits=job.rig.exciter_values())
    for s in sorted(float(x) for x in scales):
        factor = s / current
        with progress.step(f"{name} {s:.4g} {unit}"):
            # the unrefined design is linear in the record: scaled, not designed again
            try:
                r = within_rig(base.scaled(factor, f"frontier: {name} {s:g} {unit}"), job.rig,
                               on_exceed="refine", refine=job.refine, actuator=job.actuator,
                               progress=Progress(quiet=True))
            except RigLimitError as exc:  # a scale the rig cannot reproduce at all
                result.points.append(FrontierPoint(s, True, math.nan, math.nan, math.nan, None,
                                                   {}, 0.0))
                result.refused[s] = str(exc)
                continue
        err = r.target_errors()[0]
        a = r.actuator_summary()
        peaks = {k: a[k] for k in ("stroke_peak_m", "force_peak_N",
                                   "device_acceleration_peak_m_s2", "stroke_velocity_peak_m_s")
                 if k in a}
        fits = fit is not None and factor <= fit
        result.points.append(FrontierPoint(
            s, r.refinement is not None, err["rel_rms"], err["e_f"], err["e_t"],
            base_err["rel_rms"] if fits else None, peaks,
            float((r.refinement or {}).get("solve_time_s", 0.0))))
    return result
