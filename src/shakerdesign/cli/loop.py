"""``shakerdesign play``, ``iterate`` and ``campaign``: the closed loop on the command line.

Thin shells over :mod:`.play`, :mod:`.iterate` and :mod:`.campaign`: parse, call, print, exit.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from shakerdesign.core.errors import InputError


def _measured_base(out: str) -> Path:
    p = Path(out)
    if p.suffix.lower() in (".csv", ".h5", ".rsp"):
        p = p.with_suffix("")
    if not p.parent.is_dir():
        raise InputError(f"--out {out}: folder {p.parent} does not exist")
    return p


def _explicit_limits(args) -> dict:
    limits = {}
    for key, flag in (("max_stroke_m", "max_stroke"), ("max_accel_m_s2", "max_accel"),
                      ("max_force_N", "max_force")):
        value = getattr(args, flag, None)
        if value is not None:
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"--{flag.replace('_', '-')} {value:g}: expected > 0")
            limits[key] = float(value)
    return limits


def _rig_of(args, recorded, what: str):
    """The rig profile a play is checked against: ``--rig``, else the one ``what`` records;
    None only with ``--no-rig-check`` (refused otherwise)."""
    if args.rig and args.no_rig_check:
        raise InputError("--rig and --no-rig-check: give one")
    if args.rig:
        from shakerdesign.export.rig import load_rig

        return load_rig(args.rig)
    if args.no_rig_check:
        return None
    if recorded is None:
        raise InputError(f"{what} records no rig profile: give the rig with --rig RIG.toml, or "
                         "pass --no-rig-check to play without one")
    return recorded


def _play_limits(args, command):
    """A rig profile (checked, the play refused past it), or with --max-stroke/--max-accel/
    --max-force a table the play saturates at."""
    from shakerdesign.loop.play import recorded_rig

    explicit = _explicit_limits(args)
    if explicit:
        if args.rig:
            raise InputError("--rig and --max-stroke/--max-accel/--max-force: give the limits in "
                             "one place")
        return explicit
    rig = _rig_of(args, recorded_rig(command, str(args.drive_file)), str(args.drive_file))
    return {} if rig is None else rig


def _loop_rig(args, recorded, what: str, progress):
    """The rig of an iteration or a campaign: ``--rig``, else the job's ``[rig]``, else
    ``recorded()`` (the drive's); an empty profile with ``--no-rig-check`` or (with a note)
    when none is recorded: a virtual test plays on no hardware."""
    from shakerdesign.core.limits import RigProfile
    from shakerdesign.jobs.job import load_job

    found = None
    if not args.rig and not args.no_rig_check:
        found = load_job(args.job).rig or (recorded() if recorded else None)
        if found is None:  # a virtual test harms no rig: said plainly, not refused
            progress.note(f"note: {what} records no rig profile: the drives are checked "
                          "against no rig's limits (give --rig RIG.toml, or --no-rig-check to "
                          "silence this)")
            return RigProfile()
    rig = _rig_of(args, found, what)
    return RigProfile() if rig is None else rig


def _print_margins(summary: dict) -> None:
    rig = summary.get("rig")
    if rig is None:
        limits = summary.get("limits") or {}
        if limits:
            print(f"limits (the command saturates at them): "
                  f"{', '.join(f'{k} {v:g}' for k, v in limits.items())}; "
                  f"{summary['saturated_samples']} saturated samples")
        else:
            print("no rig limits checked (--no-rig-check)")
        return
    margins = summary.get("rig_margins") or []
    head = f"rig {rig.get('name') or '(unnamed)'}: every limit holds on the test building"
    if not margins:
        head = f"rig {rig.get('name') or '(unnamed)'}: sets no exciter limit"
    print(head)
    for m in margins:
        print(f"  {m['name']} limit {m['limit']:g} {m['unit']}: peak {m['peak']:.4g} "
              f"{m['unit']} at t = {m['time_s']:.2f} s ({100 * m['share']:.1f} % of it)")


def _play(args) -> int:
    from shakerdesign.export.formats import read_command
    from shakerdesign.loop.building import load_building
    from shakerdesign.loop.play import play, write_measured

    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    if not formats:
        raise InputError(f"--formats {args.formats!r}: expected at least one of csv, h5, rpc3")
    if len(formats) < len(args.formats.split(",")):  # "csv,,h5": a format left out by a typo
        raise InputError(f"--formats {args.formats!r}: an empty entry; expected csv, h5 or rpc3 "
                         "separated by single commas")
    for f in formats:
        if f not in ("csv", "h5", "rpc3"):
            raise InputError(f"--formats {args.formats}: {f!r} is not csv, h5 or rpc3")
    base = _measured_base(args.out)
    command = read_command(_command_path(args.drive_file))
    building = load_building(args.building)
    from shakerdesign.loop.multi_play import is_multi_command

    if is_multi_command(command) or building.exciters:
        return _play_multi(args, command, building, base, formats)
    actuator = None
    if args.actuator:
        from shakerdesign.model.actuator import load_actuator

        actuator = load_actuator(args.actuator)
    limits = _play_limits(args, command)
    result = play(command, building, noise=args.noise, delay_s=args.delay_s, actuator=actuator,
                  seed=args.seed, limits=limits, where=str(args.drive_file))
    written = write_measured(result.record, base, formats, force=args.force)
    s = result.summary
    print(f"played {args.drive_file} on {args.building}: {s['n_samples']} samples at "
          f"{s['fs_hz']:g} Hz, noise {s['noise_fraction_of_rms']:g} x RMS, delay "
          f"{s['delay_s']:g} s, stroke peak {s['stroke_peak_m']:.4g} m")
    _print_margins(s)
    for p in written:
        print(f"wrote {p}")
    return 0


def _command_path(given) -> Path:
    """A command file, or the multi-channel command (command.h5, else .csv) of a design
    folder."""
    p = Path(given)
    if p.is_dir():
        for name in ("command.h5", "command.csv"):
            if (p / name).is_file():
                return p / name
        raise InputError(f"{given}: a folder without command.h5 or command.csv")
    return p


def _multi_rigs(args):
    """The rigs of a multi-exciter play or loop: ``--rig`` for every channel, none with
    ``--no-rig-check``, else (None) each channel's own."""
    if args.rig and args.no_rig_check:
        raise InputError("--rig and --no-rig-check: give one")
    if args.rig:
        from shakerdesign.export.rig import load_rig

        return load_rig(args.rig)
    return {} if args.no_rig_check else None


def _play_multi(args, command, building, base, formats) -> int:
    from shakerdesign.loop.multi_play import MultiPlayOptions, play_multi
    from shakerdesign.loop.play import write_measured

    if args.actuator or _explicit_limits(args):
        raise InputError(f"{args.drive_file}: --actuator and --max-stroke/--max-accel/"
                         "--max-force are single-exciter options; a multi-channel play checks "
                         "each channel against its rig (--rig, or the ones the file records)")
    rigs = _multi_rigs(args)
    result = play_multi(command, building, MultiPlayOptions(args.noise, args.seed, args.delay_s,
                                                       rigs), where=str(args.drive_file))
    written = write_measured(result.record, base, formats, force=args.force)
    s = result.summary
    print(f"played {args.drive_file} ({', '.join(command.channels)}) on {args.building}: "
          f"{s['n_samples']} samples at {s['fs_hz']:g} Hz, noise "
          f"{s['noise_fraction_of_rms']:g} x RMS, delay {s['delay_s']:g} s")
    for label, peaks in s["peaks"].items():
        rig = s["rigs"].get(label)
        print(f"  {label}: stroke peak {peaks['stroke_peak_m']:.4g} m, rig "
              f"{'(none: not checked)' if rig is None else rig.get('name') or '(unnamed)'}")
    for m in s["rig_margins"]:
        print(f"  {m['channel']} {m['name']} limit {m['limit']:g} {m['unit']}: peak "
              f"{m['peak']:.4g} {m['unit']} at t = {m['time_s']:.2f} s "
              f"({100 * m['share']:.1f} % of it)")
    for p in written:
        print(f"wrote {p}")
    return 0


def _is_multi_job(path) -> bool:
    from shakerdesign.cli.multi import is_multi_job_file

    p = Path(path)
    return is_multi_job_file(p / "job.toml" if p.is_dir() else p)


def _iterate_multi(args) -> int:
    from shakerdesign.core.progress import Progress
    from shakerdesign.export.formats import read_command
    from shakerdesign.loop.multi_iterate import MultiIterateOptions
    from shakerdesign.loop.multi_iterate_run import MultiIterateRun, iterate_multi_files

    if args.columns:
        raise InputError("--columns: a multi-exciter iteration reads command-format records "
                         "(csv, h5, rsp) with every drive channel")
    drive = read_command(_command_path(args.drive))
    result = iterate_multi_files(args.job, drive, list(args.measured), args.out,
                                 MultiIterateRun(MultiIterateOptions(args.gain, args.frf),
                                                 _multi_rigs(args), str(args.drive)),
                                 force=args.force, progress=Progress())
    s = result.summary
    for k, h in enumerate(s["history"]):
        print(f"play {k}: " + ", ".join(f"{t} rel_rms {v:.4g}" for t, v in h.items()))
    print(f"next gain {s['gain']:.3g}; status {s['status']}")
    if s.get("message"):
        print(s["message"])
    print(f"wrote {Path(args.out) / 'command.csv'}, command.h5 and summary.json")
    return 0


def _campaign_multi(args, building) -> int:
    from shakerdesign.core.progress import Progress
    from shakerdesign.loop.multi_campaign import MultiCampaignOptions, run_multi_campaign

    rigs = _multi_rigs(args)
    options = MultiCampaignOptions(
        iterations=args.iterations, noise=args.noise, seed=args.seed, delay_s=args.delay_s,
        gain=args.gain, frf=args.frf, tolerance=args.tolerance,
        rigs=None if rigs is None else rigs if isinstance(rigs, dict) else
        dict.fromkeys(_multi_labels(args.job), rigs))
    result = run_multi_campaign(args.job, building, Path(args.out), options, force=args.force,
                                progress=Progress())
    print(json.dumps({"status": result.status, "best_play": result.best_play,
                      "targets_rel_rms": [{t: round(v, 5) for t, v in p.items()}
                                          for p in result.targets_rel_rms]}))
    print(result.message)
    return 0


def _multi_labels(job) -> list[str]:
    from shakerdesign.jobs.multi import load_multi_job

    p = Path(job)
    return list(load_multi_job(p / "job.toml" if p.is_dir() else p).labels)


def _check_loop_flags(args) -> None:
    """The flags a play or an iteration checks deep inside, checked before any work (one
    line, no progress printed first)."""
    gain = getattr(args, "gain", None)
    if gain is not None and not (math.isfinite(gain) and 0 < gain <= 1):
        raise InputError(f"--gain {gain:g}: expected 0 < gain <= 1")
    seed = getattr(args, "seed", None)
    if seed is not None and seed < 0:
        raise InputError(f"--seed {seed}: expected a whole number >= 0")
    for flag, key in (("--noise", "noise"), ("--delay-s", "delay_s")):
        x = getattr(args, key, None)
        if x is not None and not (math.isfinite(x) and x >= 0):
            raise InputError(f"{flag} {x:g}: expected a number >= 0")


def _iterate(args) -> int:
    from shakerdesign.core.progress import Progress
    from shakerdesign.export.formats import read_command
    from shakerdesign.loop.iterate_run import IterateOptions, iterate_files

    _check_loop_flags(args)
    if _is_multi_job(args.job):
        return _iterate_multi(args)
    drive = read_command(args.drive)
    column_map = None
    if args.columns:
        from shakerdesign.loop.measured import read_column_map

        column_map = read_column_map(args.columns)
    records = [(m, column_map) for m in args.measured]
    from shakerdesign.loop.play import recorded_rig

    progress = Progress()
    rig = _loop_rig(args, lambda: recorded_rig(drive, str(args.drive)),
                    f"the job {args.job} (or {args.drive})", progress)
    options = IterateOptions(gain=args.gain, frf=args.frf, drive_where=str(args.drive), rig=rig)
    result = iterate_files(args.job, drive, records, args.out, options, force=args.force,
                           progress=progress)
    s = result.summary
    print(f"{s['plays']} play(s): target rel_rms {', '.join(f'{h:.4g}' for h in s['history'])}"
          f"; next gain {s['gain']:.3g}; status {s['status']}")
    if s.get("message"):
        print(s["message"])
    print(f"wrote {Path(args.out) / 'command.csv'} and summary.json")
    return 0


def _campaign(args) -> int:
    from shakerdesign.core.progress import Progress
    from shakerdesign.loop.building import load_building
    from shakerdesign.loop.campaign import run_campaign

    _check_loop_flags(args)
    building = load_building(args.building)
    if _is_multi_job(args.job):
        return _campaign_multi(args, building)
    out = Path(args.out)
    progress = Progress()
    rig = _loop_rig(args, None, f"the job {args.job}", progress)
    result = run_campaign(args.job, building, out, iterations=args.iterations, noise=args.noise,
                          seed=args.seed, delay_s=args.delay_s, gain=args.gain, frf=args.frf,
                          tolerance=args.tolerance, force=args.force,
                          reference=not args.no_reference, rig=rig,
                          progress=progress)
    print(json.dumps({"status": result.status, "best_play": result.best_play,
                      "target_rel_rms": [round(v, 5) for v in result.target_rel_rms]}))
    print(result.message)
    return 0


def _common(p) -> None:
    p.add_argument("--noise", type=float, default=0.01,
                   help="sensor noise, a fraction of each response channel's RMS (default 0.01 = "
                        "1 %%)")
    p.add_argument("--delay-s", type=float, default=0.0,
                   help="DAQ delay of the recorded responses behind the drive, s (default 0)")
    p.add_argument("--seed", type=int, default=1,
                   help="seed of the sensor noise (play k of a campaign uses seed + k)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")


def _rig_args(p, what: str) -> None:
    p.add_argument("--rig", help=f"rig profile TOML {what} is checked against (default: the "
                   "one the command file or the job records); past any of its limits nothing "
                   "is played or written (exit 2)")
    p.add_argument("--no-rig-check", action="store_true",
                   help=f"run {what} without any rig profile (a play is refused otherwise when "
                        "the command records none)")


def _loop_args(p) -> None:
    p.add_argument("--gain", type=float, default=0.7,
                   help="correction gain alpha, 0 < gain <= 1 (default 0.7)")
    p.add_argument("--frf", choices=("model", "measured", "blend"), default="measured",
                   help="transfer function the error is inverted through: the design model's, "
                        "H1 from the plays (default), or H1 blended with the model where the "
                        "coherence is low")


def register(sub) -> None:
    p = sub.add_parser("play", help="the virtual test: play a command on a test building and "
                       "write the record a DAQ would export",
                       description="Play COMMAND on the test building BUILDING (a TOML file "
                       "with a [model] table like a job's, or model_from_job, and an optional "
                       "[perturb] table) with sensor noise and a DAQ delay, checked against the "
                       "rig profile the command file records (or --rig): a play past any of "
                       "its limits exits 2 before anything is written; write OUT.csv and "
                       "OUT.h5 (time in s, drive in the "
                       "command's unit, every floor's acceleration in m/s^2, exciter "
                       "acceleration in m/s^2, stroke in m).")
    # dest is not "command": the CLI names the subcommand in its messages by args.command
    p.add_argument("drive_file", metavar="COMMAND", help="command file (csv, h5, txt, mat, drv; "
                   "a multi-channel one plays every exciter at once), or a design folder")
    p.add_argument("--building", required=True, help="test building TOML ([model], [perturb], "
                   "and [[exciter]] tables for several exciters)")
    p.add_argument("--out", required=True,
                   help="measured record path without suffix (writes OUT.csv, OUT.h5, ...)")
    p.add_argument("--actuator", help="actuator.json (fit-actuator) to play a voltage command "
                   "through the HMD's fitted dynamics")
    _rig_args(p, "the play")
    p.add_argument("--max-stroke", type=float,
                   help="instead of a rig: stroke beyond which the play trips, m")
    p.add_argument("--max-accel", type=float,
                   help="instead of a rig: HMD acceleration at which the command saturates, "
                        "m/s^2")
    p.add_argument("--max-force", type=float,
                   help="instead of a rig: exciter force at which the command saturates, N "
                        "(for an HMD the command saturates at this force over its mass)")
    p.add_argument("--formats", default="csv,h5",
                   help="record formats, comma-separated: csv, h5, rpc3 (.rsp) (default csv,h5)")
    _common(p)
    p.set_defaults(func=_play)

    p = sub.add_parser("iterate", help="correct a drive from measured records (one step)",
                       description="Compute the next drive u_k+1 = u_k + alpha T^-1 (y_target - "
                       "y_k) from the measured records of every play so far (in play order; the "
                       "last is the play of --drive), within the job's limits; write "
                       "DIR/command.csv, command.h5, summary.json and figures.")
    p.add_argument("--job", required=True, help="the design job (TOML)")
    p.add_argument("--drive", required=True, help="the drive played in the last record")
    p.add_argument("--measured", action="append", required=True,
                   help="a measured record (repeat for earlier plays, oldest first)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--columns", help="column map TOML for a DAQ's own table (fs_hz, "
                   "skip_header, [columns] name = [column, scale, unit]); default: the records "
                   "are command-format files (csv, h5, rsp)")
    _loop_args(p)
    _rig_args(p, "the next drive")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(func=_iterate)

    p = sub.add_parser("campaign", help="design -> play -> iterate on a virtual test building",
                       description="Design the job's command, then play it on the test "
                       "building and correct it until the target's rel_rms is within "
                       "--tolerance, the iteration diverges or stalls, or --iterations plays "
                       "are done; writes every drive, every record, summary.json and figures.")
    p.add_argument("job", help="the design job (TOML)")
    p.add_argument("--building", required=True, help="test building TOML ([model], [perturb])")
    p.add_argument("--iterations", type=int, default=6,
                   help="most plays, the first with the design's drive (default 6)")
    p.add_argument("--tolerance", type=float, default=0.03,
                   help="stop at this target rel_rms, measured (default 0.03)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-reference", action="store_true",
                   help="skip the virtual test's references (own-response errors, constrained "
                        "optimum)")
    _rig_args(p, "every drive")
    _loop_args(p)
    _common(p)
    p.set_defaults(func=_campaign)
