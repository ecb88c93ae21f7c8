"""The run's verdict in one headline: within the rig, target error, the other floors, pre-roll.

What a test engineer asks before reading any number: may I play it (the rig's limits and the
share of each used), does the target floor follow, which floors does the single exciter *not*
reproduce, and how much does the building already move during the pre-roll. The console and
``report.html`` both open with :func:`headline_lines`.
"""

from __future__ import annotations

import numpy as np

from shakerdesign.core.units import format_quantity
from shakerdesign.model.plant import (
    QUANTITY_REFERENCE,
    channel_name,
    describe_quantity,
)

#: Checks that carry no peak/limit share (pass/fail facts of the DAQ, not margins).
_NO_SHARE = ("finite", "unit", "channel", "range", "ramp_in", "ramp_out", "fs", "duration")


def command_response(run, outputs):
    """The coupled model's ``outputs`` under the whole command, pre-roll included (the
    verification keeps only the record): (time from ``-preroll_s``, array (len(outputs), N))."""
    d = run.design
    y = run.exciter_plant.simulate(d.command[None, :], outputs=list(outputs))
    return d.time, np.atleast_2d(y)


def limit_label(limit: str) -> str:
    """A limit check's name with its frame where it is an acceleration (the moving mass's,
    absolute)."""
    return "moving-mass absolute acceleration" if limit == "acceleration" else limit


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
    return (f"within the rig {name}: largest use {100 * share:.1f} % of the "
            f"{limit_label(limit)} limit")


def preroll_text(pre: dict) -> str:
    """The pre-roll's peaks (:meth:`DesignResult.preroll_headline`) in one phrase."""
    text = (f"building peak {format_quantity(pre['floor_peak'], pre['unit'], 3)} "
            f"{describe_quantity(pre['quantity'])} at floor {pre['floor']}, "
            f"{100 * pre['share']:.0f} % of the record's target peak")
    if pre.get("stroke_peak_m") is not None:
        text += (f"; stroke peak {format_quantity(pre['stroke_peak_m'], 'm', 3)} (record "
                 f"{format_quantity(pre['stroke_peak_record_m'], 'm', 3)})")
    return text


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
    pre = run.preroll_headline()
    if pre is not None:
        lines.append(f"pre-roll {run.design.preroll_s:.4g} s (t < 0): " + preroll_text(pre))
    return lines
