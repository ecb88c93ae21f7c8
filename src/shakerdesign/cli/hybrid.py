"""``shakerdesign hybrid``: a real-time hybrid test designed, checked and rehearsed offline
(a thin shell over :func:`shakerdesign.hybrid.run.run_hybrid` and
:func:`shakerdesign.hybrid.run.delay_sweep`)."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path


def _hybrid(args) -> int:
    from shakerdesign.core.errors import InputError
    from shakerdesign.export.folders import check_out_dir
    from shakerdesign.hybrid.run import delay_sweep, parse_delays, run_hybrid, sweep_onset
    from shakerdesign.hybrid.spec import load_hybrid_job

    for flag, value in (("--delay-s", args.delay_s), ("--noise", args.noise)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise InputError(f"{flag} {value:g}: expected a number >= 0")
    check_out_dir(Path(args.out), args.force)  # refuse before any work
    from shakerdesign.core.readers import read_toml
    from shakerdesign.hybrid.device_jobs import is_device_job

    raw = read_toml(Path(args.job), "job file")
    if is_device_job(raw):
        return _device_job(args, raw)
    job = load_hybrid_job(args.job)
    noise = 1.0 if args.noise is None else args.noise
    run = run_hybrid(job, controller=args.controller, extra_delay_s=args.delay_s, noise=noise,
                     seed=args.seed)
    d = run.design
    print(f"shakerdesign hybrid: {job.name}", file=sys.stderr)
    print(f"  {d.partition.kind} partition at floor {d.partition.interface_floor}, "
          f"{d.options.controller} at {d.options.fs:g} Hz, loop delay "
          f"{1e3 * d.loop_delay_s:.3g} ms")
    print(f"  linear loop: {d.stability.describe()}")
    c = run.result.criteria
    tr = c.get("tracking")
    if tr:
        print(f"  tracking: delay {tr['delay_ms']:.3g} ms, nRMS {tr['nrms_pct']:.3g} %, "
              f"peak {tr['peak_pct']:.3g} %")
    for row in c.get("floors", []):
        print(f"  floor {row['floor']}: displacement nRMS {row['displacement_nrms_pct']:.3g} "
              f"%, acceleration nRMS {row['acceleration_nrms_pct']:.3g} %")
    if args.delays is not None:
        _, rows = delay_sweep(job, parse_delays(args.delays), controller=args.controller,
                              seed=args.seed)
        run.sweep = rows
        onset = sweep_onset(rows)
        dm = d.stability.delay_margin_s
        print(f"  delay sweep: predicted margin "
              f"{'-' if dm is None else f'{1e3 * dm:.3g} ms'}, rehearsal unstable from "
              f"{'-' if onset is None else f'{1e3 * onset:.3g} ms'}")
    written = run.save(args.out, force=args.force)
    print(f"  wrote {len(written)} files in {args.out}")
    return 0


def _device_job(args, raw) -> int:
    """A job whose [hybrid].device is a device file: the thesis's device studies."""
    from shakerdesign.hybrid.device_jobs import device_job_from_dict, run_device_job, save_summary

    job = device_job_from_dict(raw, Path(args.job).parent, str(args.job))
    if args.controller is not None:
        job = replace(job, compensation=args.controller)
    summary = run_device_job(job)
    print(f"shakerdesign hybrid: {job.name}", file=sys.stderr)
    print(f"  {job.compensation} compensation at {job.fs:g} Hz")
    for c in summary["cases"]:
        print(f"  {c['case']}: hybrid vs conventional nRMS "
              f"{c['hybrid_vs_conventional_nrms_pct']:.3g} %"
              + (" (flagged below)" if c.get("flag") else ""))
    for flag in summary["flags"]:
        print(f"  flagged: {flag}")
    written = save_summary(summary, args.out, force=args.force)
    print(f"  wrote {len(written)} files in {args.out}")
    return 0


def register(subparsers) -> None:
    """Add ``hybrid`` to the ``shakerdesign`` command line."""
    p = subparsers.add_parser(
        "hybrid", help="design and rehearse a real-time hybrid test (thesis ch. 2, 4)",
        description="Partition the job's model ([hybrid] table), design the compensation of "
        "the table or actuator, check the loop's stability (poles, delay and gain margins; an "
        "unstable design is refused), rehearse the test beside the monolithic reference, and "
        "write the controller (controller.mat/.h5/.json, hybrid_controller.c/.h), the "
        "rehearsal (rehearsal.csv/.h5), summary.json, figures and report.html into --out.")
    p.add_argument("job", metavar="JOB", help="hybrid job (TOML), e.g. "
                   "cli/hybrid-utm-mr.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (a new run)")
    p.add_argument("--controller", choices=("itrf", "feedforward", "none"),
                   help="compensation (default: the job's)")
    p.add_argument("--delay-s", type=float, metavar="S",
                   help="extra loop delay beyond the computation sample, s (default: the "
                   "job's)")
    p.add_argument("--noise", type=float, metavar="FACTOR",
                   help="scale the job's sensor noise (0: none; default 1)")
    p.add_argument("--seed", type=int, help="noise seed (default: the job's)")
    p.add_argument("--delays", metavar="START:STOP:COUNT",
                   help="also sweep the extra delay, s (e.g. 0:0.05:11)")
    p.add_argument("--force", action="store_true", help="replace an earlier run in DIR")
    p.set_defaults(func=_hybrid)
