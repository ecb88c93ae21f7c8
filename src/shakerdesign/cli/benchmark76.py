"""``shakerdesign benchmark76``: the 76-story wind benchmark (thesis §3.1) in one command."""

from __future__ import annotations

from shakerdesign.cli._common import add_out_args, add_rig_args, apply_rig_args, say
from shakerdesign.core.errors import InputError


def _parse_pair(text: str, flag: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"{flag} {text!r}: expected T1,T2 in s") from None
    if not (a >= 0 and b >= 0):
        raise InputError(f"{flag} {text!r}: expected T1,T2 >= 0 s")
    return a, b


def _check_kept_floors(targets: str, kept) -> None:
    """Each target floor must be one the reduced model keeps (the others are condensed out)."""
    from shakerdesign.model.plant import parse_output

    for name in (t.strip() for t in targets.split(",") if t.strip()):
        try:
            floor = parse_output(name)[0]
        except InputError:
            continue  # the job's own check names a malformed target
        if floor not in kept:
            raise InputError(f"--target {name}: floor {floor} is not among the kept floors of "
                             f"the reduced model ({', '.join(str(f) for f in kept)}); pick one "
                             "of them or drop --reduced")


def _bands(args, parse_bands_text):
    """The band-stop notches in rad/s from whichever one of ``--bandstop-hz`` (Hz) and
    ``--bandstop-rad-s`` (or ``--bandstop``, its former spelling) is given; auto by default."""
    import math

    given = [(flag, value) for flag, value in (("--bandstop-hz", args.bandstop_hz),
                                               ("--bandstop-rad-s", args.bandstop_rad_s),
                                               ("--bandstop", args.bandstop))
             if value is not None]
    if len(given) > 1:
        raise InputError(f"{' and '.join(f for f, _ in given)} both give the band-stop notches; "
                         "keep one (--bandstop-hz, in Hz)")
    if not given:
        return "auto"
    flag, text = given[0]
    if flag != "--bandstop-hz":
        return parse_bands_text(text, flag)
    bands = parse_bands_text(text, flag, unit="Hz")
    return bands if isinstance(bands, str) else tuple(
        (2 * math.pi * a, 2 * math.pi * b) for a, b in bands)


def _handler(args) -> int:
    from shakerdesign.benchmark76.case import benchmark76_case, benchmark76_job
    from shakerdesign.cli.core import figure_pool, run_and_save
    from shakerdesign.core.progress import Progress
    from shakerdesign.jobs.schema import parse_bands_text

    for flag, value in (("--duration", args.duration), ("--fs", args.fs)):
        if not value > 0:
            raise InputError(f"{flag} {value:g}: expected > 0")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: expected a whole number >= 0")
    from pathlib import Path

    from shakerdesign.export.folders import check_out_dir

    check_out_dir(Path(args.out), args.force)
    bands = _bands(args, parse_bands_text)
    envelope = _parse_pair(args.envelope, "--envelope")
    rig = None
    if args.rig:  # read as a job's [rig] file is: with the default margin unless it gives one
        from shakerdesign.jobs.job import build_rig
        from shakerdesign.jobs.schema import RigSpec

        rig = build_rig(RigSpec(file=args.rig), Path.cwd(), "--rig")
    with figure_pool(args) as pool:
        progress = Progress(quiet=args.quiet)
        say(f"shakerdesign benchmark76: {args.exciter.upper()} 500 t on floor 76, "
            f"{'reduced 23-DOF' if args.reduced else 'full 76-DOF'} model", args)
        with progress.step("model and wind"):
            case = benchmark76_case(args.matrices, exciter=args.exciter,
                                    duration_s=args.duration, fs=args.fs, seed=args.seed,
                                    wind_file=args.wind, reduced=args.reduced)
        if case.reduced:
            _check_kept_floors(args.target, case.model.dofs)
        job = benchmark76_job(case, args.target, bands=bands, envelope_s=envelope, rig=rig)
        job = apply_rig_args(job, args)
        if job.rig is None:
            say("  note: no rig profile (--rig or --max-force/--max-stroke): the command is "
                "checked for plausibility only, not against an exciter's limits", args)
        kept = case.model.dofs if case.reduced else None
        return run_and_save(job, args, pool=pool, context={"benchmark76": {
            "reduced": case.reduced, "kept_floors": kept}})


def register(sub) -> None:
    p = sub.add_parser(
        "benchmark76", help="the 76-story wind benchmark (thesis section 3.1)",
        description="Design and verify an LMS or ATMD command on the 76-story benchmark under a "
        "seeded synthetic across-wind load (or --wind FILE), within a rig profile when given "
        "(cli/rig-benchmark76-lms.toml, cli/rig-benchmark76-atmd.toml).")
    p.add_argument("--matrices", help="76dof_MKC_matrix.mat (default: "
                   "$SHAKERDESIGN_DATA/benchmark76/76dof_MKC_matrix.mat)")
    p.add_argument("--exciter", default="lms", choices=["lms", "atmd"],
                   help="500 t LMS, or 500 t ATMD tuned to 0.16 Hz with 20 %% damping")
    p.add_argument("--target", default="75:acceleration",
                   help="FLOOR:QUANTITY[,FLOOR:QUANTITY...] (several: weighted least squares; "
                   "default 75:acceleration)")
    p.add_argument("--bandstop-hz", metavar="BANDS", help="band-stop notches: auto | none | "
                   "F1-F2[,F1-F2] in Hz (default auto)")
    p.add_argument("--bandstop-rad-s", metavar="BANDS", help="the band-stop notches in rad/s: "
                   "auto | none | W1-W2[,W1-W2] (instead of --bandstop-hz)")
    p.add_argument("--bandstop", metavar="BANDS", help="former spelling of --bandstop-rad-s "
                   "(rad/s)")
    p.add_argument("--envelope", default="100,100", help="T1,T2 ramps in s (default 100,100)")
    p.add_argument("--duration", type=float, default=900.0, help="wind record length, s "
                   "(default 900)")
    p.add_argument("--fs", type=float, default=10.0, help="sampling rate, Hz (default 10)")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic wind (default 0)")
    p.add_argument("--wind", help="a per-floor force record (.mat/.csv/.h5/.npz) instead")
    p.add_argument("--reduced", action="store_true", help="Guyan-reduced 23-DOF model")
    p.add_argument("--rig", metavar="RIG.toml", help="the rig profile the command must fit")
    add_out_args(p)
    add_rig_args(p)
    p.set_defaults(func=_handler)
