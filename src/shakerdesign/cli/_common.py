"""What the design commands share: output options, rig flags, and the run's console summary."""

from __future__ import annotations

import math
import sys
from dataclasses import replace

from shakerdesign.core.errors import InputError


def si(value: float | None, unit: str, digits: int = 3) -> str:
    """``11.9 MN``, ``6.06 kN``, ``0.4 m``: the project's one console formatter."""
    from shakerdesign.core.units import format_quantity

    return format_quantity(value, unit, digits)  # type: ignore[arg-type]


def add_out_args(p) -> None:
    p.add_argument("--out", required=True, help="output folder (summary.json, command files, "
                   "figures, report.html); replaced as a whole by a new run")
    p.add_argument("--force", action="store_true", help="replace an earlier run's folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures and the "
                   "report")


def add_rig_args(p) -> None:
    """Flags that override the job's [rig] (which holds every limit)."""
    p.add_argument("--refine", choices=["qp"], help="refine the command by a constrained QP "
                   "within the rig's limits")
    p.add_argument("--scale-to-fit", action="store_true", help="scale the record down until the "
                   "unrefined command fits the rig (same as [rig] on_exceed = \"scale\")")
    p.add_argument("--max-force", type=float, metavar="N", help="force limit, N (overrides "
                   "[rig].max_force_N)")
    p.add_argument("--max-stroke", type=float, metavar="M", help="stroke limit, m (overrides "
                   "[rig].max_stroke_m)")
    p.add_argument("--max-accel", type=float, metavar="M_S2", help="moving-mass acceleration "
                   "limit, m/s^2 (overrides [rig].max_accel_m_s2)")
    p.add_argument("--max-velocity", type=float, metavar="M_S", help="stroke velocity limit, "
                   "m/s (overrides [rig].max_velocity_m_s)")
    p.add_argument("--max-rate", type=float, metavar="RATE", help="command rate limit, command "
                   "unit per s: N/s, or m/s^3 for an HMD (overrides [rig].max_rate)")
    p.add_argument("--weights", metavar="FLOOR:W,...", help="weights of the outputs --refine "
                   "tracks, dimensionless: FLOOR:W (the design's quantity) or "
                   "QUANTITY:FLOOR:W, comma-separated, e.g. 5:1,velocity:4:0.5")


def apply_rig_args(job, args):
    """The job with the command line's limits and policy over its [rig]."""
    from shakerdesign.jobs.job import with_limit_overrides
    from shakerdesign.jobs.schema import RefineSpec, _convert

    job = with_limit_overrides(
        job, max_force_N=args.max_force, max_stroke_m=args.max_stroke,
        max_accel_m_s2=args.max_accel, max_velocity_m_s=args.max_velocity,
        max_rate=args.max_rate)
    if args.scale_to_fit:
        if args.refine:
            raise InputError("--refine and --scale-to-fit: choose one way to meet the limits")
        job = job.replace(on_exceed="scale")
    if args.refine:
        refine = job.refine or RefineSpec()
        if args.weights:
            weights = {}
            for part in args.weights.split(","):
                output, _, w = part.strip().rpartition(":")
                try:
                    weights[output] = float(w)
                except ValueError:
                    raise InputError(f"--weights {args.weights!r}: expected FLOOR:WEIGHT or "
                                     "QUANTITY:FLOOR:WEIGHT, comma-separated") from None
            refine = replace(refine, weights=_convert(
                weights, {"kind": "weights", "check": "positive", "unit": "", "choices": ()},
                "--weights"))
        job = job.replace(refine=refine)
    elif args.weights:
        raise InputError("--weights: only with --refine qp")
    return job


def format_run(result) -> str:
    """The run: the verdict first (rig, target, other floors, pre-roll), then the errors of the
    targets, every floor's, peaks, limits, policy."""
    from shakerdesign.model.plant import QUANTITY_REFERENCE, channel_name, describe_quantity
    from shakerdesign.present.verdict import headline_lines

    lines = ["verdict:"] + [f"  {line}" for line in headline_lines(result)] + ["details:"]
    d = result.design
    for row in result.target_errors():
        lines.append(f"  target {channel_name(row['floor'], row['quantity'])} "
                     f"({QUANTITY_REFERENCE.get(row['quantity'], '')}): "
                     f"rel_rms {row['rel_rms']:.3g}, "
                     f"e_t {row['e_t']:.3g}, e_f {row['e_f']:.3g}, Eq. 3.23 "
                     f"{row['nrms_eq323']:.3g}")
    quantity = result.target_errors()[0]["quantity"]
    per_floor = [f"{r['floor']}: {r['rel_rms']:.3g}" for r in result.errors.rows
                 if r["quantity"] == quantity]
    if len(per_floor) <= 12:
        lines.append(f"  every floor's {describe_quantity(quantity)} rel_rms: "
                     f"{', '.join(per_floor)}")
    else:
        worst = max((r for r in result.errors.rows if r["quantity"] == quantity),
                    key=lambda r: r["rel_rms"])
        lines.append(f"  {describe_quantity(quantity)} rel_rms over {len(per_floor)} floors: worst "
                     f"{worst['rel_rms']:.3g} at floor {worst['floor']} (all in summary.json)")
    a = result.actuator_summary()
    parts = [f"force peak {si(a['force_peak_N'], 'N')} (rms {si(a['force_rms_N'], 'N')})",
             f"stroke peak {si(a['stroke_peak_m'], 'm')} (rms {si(a['stroke_rms_m'], 'm')})",
             "moving-mass absolute acceleration peak "
             f"{si(a['device_acceleration_peak_m_s2'], 'm/s^2')}"]
    lines.append("  " + ", ".join(parts))
    lines.append(f"  at the end: stroke {si(a['stroke_end_m'], 'm', 2)}, stroke velocity "
                 f"{si(a['stroke_velocity_end_m_s'], 'm/s', 2)}")
    from shakerdesign.core.units import format_band

    bands = ", ".join(f"{format_band(lo / (2 * math.pi), hi / (2 * math.pi))} "
                      f"({format_band(lo, hi, 'rad/s')})" for lo, hi in d.bands_rad_s) or "none"
    lines.append(f"  pre-roll {d.preroll_s:.4g} s, truncated energy "
                 f"{d.truncated_energy_fraction:.2g}, band-stop {bands}")
    if result.voltage is not None:
        v = result.voltage
        lines.append(f"  voltage command peak {si(v.peak_V, 'V')} (rms {si(v.rms_V, 'V')}), "
                     f"actuator round trip rel_rms {v.roundtrip_rel_rms:.2g}")
    if result.rig is not None:
        name = result.rig.name or "the job's [rig]"
        lines.append(f"  rig {name}: every limit holds")
        for c in result.limit_checks:
            if c.limit in ("finite", "unit", "channel"):
                continue
            lines.append("    " + check_line(c))
    if result.policy == "refined":
        r = result.refinement or {}
        lines.append(f"  refined by QP within the rig's limits: {r.get('iterations', '?')} "
                     f"iterations, {r.get('solve_time_s', float('nan')):.3g} s of solve")
    elif result.policy == "scaled":
        lines.append(f"  record scaled by {result.scale:.4g} to fit the rig (the load played is "
                     "in summary.json: load)")
    for note in result.notes:
        lines.append(f"  note: {note}")
    return "\n".join(lines)


def check_line(c) -> str:
    """One limit check: the value, the limit and the margin, with units."""
    unit = c.unit or ""
    if c.limit == "range":
        lo, hi = c.allowed
        return (f"range [{lo:g}, {hi:g}] {unit}: worst {si(c.value, unit)}, margin "
                f"{si(-c.excess, unit)}")
    if c.limit in ("ramp_in", "ramp_out", "fs"):
        state = "ok" if c.passed else "FAILS"
        return f"{c.limit}: {state}"
    when = f" at t = {c.time_s:.4g} s" if c.time_s is not None else ""
    pct = 100 * c.value / float(c.allowed) if c.allowed else float("nan")
    from shakerdesign.present.verdict import limit_label

    return (f"{limit_label(c.limit)} limit {si(float(c.allowed), unit)}: peak "
            f"{si(c.value, unit)}{when} "
            f"({pct:.1f} % of it)")


def say(text: str, args) -> None:
    if not args.quiet:
        print(text, file=sys.stderr, flush=True)
