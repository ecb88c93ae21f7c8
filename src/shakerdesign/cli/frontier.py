"""``shakerdesign frontier``: the target error within the rig over record scales."""

from __future__ import annotations

from pathlib import Path

from shakerdesign.cli._common import say, si
from shakerdesign.core.errors import InputError


def _handler(args) -> int:
    import math

    from shakerdesign.core.progress import Progress
    from shakerdesign.export.folders import check_out_dir
    from shakerdesign.jobs.job import load_job
    from shakerdesign.pipeline.frontier import frontier, parse_scales
    from shakerdesign.pipeline.run import check_design_inputs

    scales = parse_scales(args.scales)
    if not (math.isfinite(args.max_error) and args.max_error > 0):
        raise InputError(f"--max-error {args.max_error:g}: expected > 0")
    job = load_job(args.job)
    check_design_inputs(job.model, job.load, job.targets, job.band_limit_hz, job.weights)
    check_out_dir(Path(args.out), args.force, marker="frontier.json")
    for note in job.notes:
        say(f"note: {note}", args)
    say(f"shakerdesign frontier: {job.name}, {len(scales)} scales", args)
    result = frontier(job, scales, max_error=args.max_error, progress=Progress(quiet=args.quiet))
    bad = [p.scale for p in result.points if not math.isfinite(p.target_rel_rms)]
    if bad:  # a scale the arithmetic cannot carry (1e300 g) gives NaN errors, not a frontier
        raise InputError(f"--scales {args.scales}: at {', '.join(f'{b:g}' for b in bad)} "
                         f"{result.scale_unit} the design's errors are not finite (the scaled "
                         "record overflows); give physical scales; nothing written")
    result.save(args.out)
    u = result.scale_unit
    limits = ", ".join(f"{k} {v:g}" for k, v in result.limits.items())
    print(f"  within {limits}; target {result.target}")
    for p in result.points:
        unref = "  -  " if p.unrefined_rel_rms is None else f"{p.unrefined_rel_rms:.3g}"
        how = f"refined; unrefined {unref}" if p.refined else "unrefined, it fits"
        print(f"  {result.scale_name} {p.scale:8.4g} {u}: rel_rms {p.target_rel_rms:.3g} "
              f"({how}), stroke "
              f"{si(p.peaks.get('stroke_peak_m'), 'm')}, "
              f"force {si(p.peaks.get('force_peak_N'), 'N')}")
    if result.unrefined_fit_scale is not None:
        print(f"  the unrefined design fits up to {result.scale_name} "
              f"{result.unrefined_fit_scale:.4g} {u}")
    best = result.largest_scale
    print(f"  wrote frontier.csv, frontier.json, frontier.png in {args.out}")
    if best is None:
        print(f"no scale keeps the target rel_rms within {args.max_error:g} (the smallest gives "
              f"{result.points[0].target_rel_rms:.3g})")
    else:
        cross = result.crossing_scale
        between = "" if cross is None else f" (the error crosses {args.max_error:g} at " \
            f"{cross:.4g} {u}, interpolated)"
        print(f"largest {result.scale_name} with target rel_rms <= {args.max_error:g}: "
              f"{best:.4g} {u}{between}")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "frontier", help="how big a record the rig reproduces, and how well",
        description="Design the job's command at each record scale within its rig (refined "
        "where the unrefined design does not fit) and report the target error and the peaks: "
        "a table (frontier.csv/json), a figure, and the largest scale within --max-error.")
    p.add_argument("job", help="job file (TOML) with a [rig] that sets exciter limits")
    p.add_argument("--scales", required=True, metavar="LO:HI:N",
                   help="record scales: PGA in g for a ground motion, the target floor's "
                   "uncontrolled RMS acceleration in m/s^2 for wind; LO:HI:N or A,B,C")
    p.add_argument("--max-error", type=float, default=0.05,
                   help="target rel_rms a scale must stay within (default 0.05)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="replace an earlier frontier's folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=_handler)
