"""The run's verdict in one headline: within the rig, target error, the other floors, pre-roll.

What a test engineer asks before reading any number: may I play it (the rig's limits and the
share of each used), does the target floor follow, which floors does the single exciter *not*
reproduce, and how much does the building already move during the pre-roll. The console and
``report.html`` both open with :func:`headline_lines`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shakerdesign.core.units import format_quantity
from shakerdesign.model.plant import (
    QUANTITY_REFERENCE,
    QUANTITY_UNITS,
    channel_name,
    describe_quantity,
)

#: Checks that carry no peak/limit share (pass/fail facts of the DAQ, not margins).
_NO_SHARE = ("finite", "unit", "channel", "range", "ramp_in", "ramp_out", "fs", "duration")


@dataclass(frozen=True)
class PrerollMotion:
    """Peaks of the building and the exciter before t = 0, beside the record's.

    ``floor_peak`` is the largest |response| of the target quantity over every floor during
    the pre-roll, at ``floor``; ``record_target_peak`` the target's peak over the record.
    """

    quantity: str
    floor: int
    floor_peak: float
    record_target_peak: float
    stroke_peak_m: float | None

    @property
    def share(self) -> float:
        """The pre-roll peak as a fraction of the record's target peak."""
        return self.floor_peak / self.record_target_peak if self.record_target_peak else 0.0


def command_response(run, outputs):
    """The coupled model's ``outputs`` under the whole command, pre-roll included (the
    verification keeps only the record): (time from ``-preroll_s``, array (len(outputs), N))."""
    d = run.design
    y = run.exciter_plant.simulate(d.command[None, :], outputs=list(outputs))
    return d.time, np.atleast_2d(y)


def preroll_motion(run) -> PrerollMotion | None:
    """The building's and the exciter's peaks during the pre-roll (None without one)."""
    d = run.design
    n_pre = d.n_preroll
    if n_pre <= 0:
        return None
    target = d.targets[0]
    quantity = target.split(":")[0]
    names = [n for n in run.floor_outputs if n.split(":")[0] == quantity]
    _, y = command_response(run, names)
    peaks = np.max(np.abs(y[:, :n_pre]), axis=1)
    k = int(np.argmax(peaks))
    i = run.floor_outputs.index(target)
    stroke = run.device.get("stroke")
    return PrerollMotion(
        quantity, int(names[k].split(":")[1]), float(peaks[k]),
        float(np.max(np.abs(run.response_load[i]))),
        None if stroke is None else float(np.max(np.abs(stroke[:n_pre]))))


def _rig_line(run) -> str:
    if run.rig is None:
        return "no rig profile: the command is not checked against any limit"
    name = run.rig.name or "the job's [rig]"
    failed = [c for c in run.limit_checks if not c.passed]
    shares = [(c.value / float(c.allowed), c.limit) for c in run.limit_checks
              if c.limit not in _NO_SHARE and c.allowed and c.value is not None]
    if failed:
        return f"OUTSIDE the rig {name}: {', '.join(c.limit for c in failed)} broken"
    if not shares:
        return f"within the rig {name}"
    share, limit = max(shares)
    return f"within the rig {name}: largest use {100 * share:.1f} % of the {limit} limit"


def headline_lines(run) -> list[str]:
    """The verdict, a few plain lines (no indentation): rig, target, other floors, pre-roll.

    Examples
    --------
    >>> from shakerdesign.present.verdict import headline_lines
    >>> callable(headline_lines)
    True
    """
    lines = [_rig_line(run)]
    targets = run.target_errors()
    for row in targets:
        what = QUANTITY_REFERENCE.get(row["quantity"], "")
        lines.append(f"target {channel_name(row['floor'], row['quantity'])} ({what}): "
                     f"rel_rms {row['rel_rms']:.3g}")
    quantity = targets[0]["quantity"]
    worst_target = max(r["rel_rms"] for r in targets)
    target_floors = {r["floor"] for r in targets if r["quantity"] == quantity}
    others = [r for r in run.errors.rows
              if r["quantity"] == quantity and r["floor"] not in target_floors]
    if others:
        errs = [r["rel_rms"] for r in others]
        off = sorted(r["floor"] for r in others if r["rel_rms"] > worst_target)
        span = f"{min(errs):.3g}" if len(errs) == 1 else f"{min(errs):.3g} to {max(errs):.3g}"
        text = f"other floors' {describe_quantity(quantity)} rel_rms {span}"
        if off:
            shown = ", ".join(map(str, off[:12])) + (" ..." if len(off) > 12 else "")
            text += (f": floor{'s' if len(off) > 1 else ''} {shown} not reproduced (worse than "
                     "the target; one exciter reproduces one floor)")
        else:
            text += ": every floor within the target's error"
        lines.append(text)
    pre = preroll_motion(run)
    if pre is not None:
        unit = QUANTITY_UNITS.get(pre.quantity, "")
        text = (f"pre-roll {run.design.preroll_s:.4g} s (t < 0): building peak "
                f"{format_quantity(pre.floor_peak, unit, 3)} {describe_quantity(pre.quantity)}"
                f" at floor {pre.floor}, {100 * pre.share:.0f} % of the record's target peak")
        if pre.stroke_peak_m is not None:
            text += f"; stroke peak {format_quantity(pre.stroke_peak_m, 'm', 3)}"
        lines.append(text)
    return lines
