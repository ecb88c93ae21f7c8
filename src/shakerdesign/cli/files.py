"""``shakerdesign export`` and ``shakerdesign inspect``: convert and examine command files.

Both are thin shells over :mod:`shakerdesign.export`: read with :func:`read_command`, check and
write with :func:`write_command`, summarise with :func:`summarize_command`.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from shakerdesign.core.errors import InputError
from shakerdesign.core.units import format_number, format_quantity
from shakerdesign.export.formats import SUFFIXES, format_of, read_command, write_command
from shakerdesign.export.rig import (
    RigProfile,
    check_range,
    conform_command,
    load_rig,
    resample_command,
    rig_from_dict,
    summarize_command,
    violations_line,
)

FORMATS = list(SUFFIXES)


def parse_range(text: str) -> tuple[float, float]:
    """``"LO,HI"`` -> (lo, hi); InputError naming --range otherwise."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"--range: expected LO,HI (two numbers in the command unit), got "
                         f"{text!r}") from None
    return check_range([lo, hi], "--range")


def _positive_fs(value, flag: str) -> float | None:
    if value is None:
        return None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{flag}: expected a positive sample rate in Hz, got {value:g}")
    return float(value)


def _rig_for(args, signal) -> tuple[RigProfile, str]:
    """--rig, else the rig recorded in the file's metadata, else a permissive rig."""
    if getattr(args, "rig", None):
        return load_rig(args.rig), str(args.rig)
    recorded = signal.metadata.get("rig")
    if isinstance(recorded, dict):
        return rig_from_dict(recorded, f"{args.input} metadata rig"), "the file's metadata"
    return RigProfile(name="permissive"), "permissive (finite samples only)"


def _export(args) -> int:
    fmt = format_of(args.out, args.to)
    signal = read_command(args.input, fs=_positive_fs(args.in_fs, "--in-fs"))
    rig, rig_from = _rig_for(args, signal)
    if args.range is not None:
        rig = rig.with_range(*parse_range(args.range))
    target_fs = _positive_fs(args.fs, "--fs")
    in_fs = signal.fs
    if target_fs is not None and target_fs != signal.fs:
        signal = resample_command(signal, target_fs)
    # the rig may resample too (resample = true): report the rate actually written
    signal, _ = conform_command(signal, rig)
    note = f", resampled from {in_fs:g} Hz" if signal.fs != in_fs else ""
    out = write_command(signal, args.out, fmt, force=args.force, rig=rig)
    print(f"wrote {out} ({fmt}, {signal.n_channels} channel(s), {signal.n_samples} samples at "
          f"{signal.fs:g} Hz{note}, {signal.duration_s:g} s; checked against rig: {rig_from})")
    return 0


def _fmt(v, unit: str = "") -> str:
    """A value of the margin table with its unit (engineering prefixes)."""
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, (int, float)):
        return format_quantity(float(v), unit, 4) if unit else format_number(float(v), 4)
    if isinstance(v, list):
        return "[" + ", ".join(format_number(float(x), 4) for x in v) + "]" + \
            (f" {unit}" if unit else "")
    return str(v)


def _margin_row(m, first: str) -> list[str]:
    margin = "" if math.isinf(m.excess) else _fmt(-m.excess, m.unit)
    status = ("not checked" if m.passed and isinstance(m.value, float)
              and math.isnan(m.value) else "ok" if m.passed else "VIOLATED")
    lines = [f"  {first}{m.limit:<10} {_fmt(m.value, m.unit):>12} "
             f"{_fmt(m.allowed, m.unit):>22} {margin:>12}  {status}"]
    if not m.passed:
        lines.append(f"    {m.message()}")
    return lines


def format_channel_checks(results) -> list[str]:
    """The per-channel rig table of ``inspect`` on a drive of several exciters."""
    lines = ["rigs per channel (each channel against its exciter's rig):",
             f"  {'channel':<12} {'rig':<18} {'limit':<10} {'value':>12} {'allowed':>22} "
             f"{'margin':>12}  status"]
    for r in results:
        if r.rig is None:
            lines.append(f"  {r.channel:<12} {'none':<18} (no rig: not checked)")
            continue
        name = r.rig.name or "rig"
        for i, m in enumerate(r.checks):
            first = f"{r.channel if i == 0 else '':<12} {name if i == 0 else '':<18} "
            lines.extend(_margin_row(m, first))
    return lines


def format_summary(path, fmt: str, summary, rig_lines: list[str] | None = None) -> str:
    """The text report of ``shakerdesign inspect`` (``rig_lines``: the rig section, when each
    channel has its own rig)."""
    s = summary
    last = s.t0_s + (s.n_samples - 1) / s.fs_hz if s.n_samples else s.t0_s
    lines = [
        f"file:       {path}",
        f"format:     {fmt}",
        f"channels:   {', '.join(f'{c} [{u}]' if u else c for c, u in zip(s.channels, s.units, strict=True))}",  # noqa: E501
        f"fs:         {s.fs_hz:.9g} Hz (dt {1 / s.fs_hz:.6g} s)",
        f"t0:         {s.t0_s:.6g} s",
        f"duration:   {s.duration_s:.6g} s ({s.n_samples} samples; last at {last:.6g} s)",
        "",
        f"{'channel':<16} {'unit':<7} {'peak':>11} {'rms':>11} {'min':>11} {'max':>11} "
        f"{'start':>11} {'end':>11} {'max rate/s':>11}",
    ]
    for c in s.stats:
        lines.append(f"{c.name:<16} {c.unit:<7} {c.peak:>11.5g} {c.rms:>11.5g} {c.min:>11.5g} "
                     f"{c.max:>11.5g} {c.start:>11.4g} {c.end:>11.4g} {c.max_rate:>11.5g}"
                     + (f"  ({c.n_nonfinite} non-finite)" if c.n_nonfinite else ""))
    if rig_lines is not None:
        lines += ["", *rig_lines]
    elif s.rig is not None:
        lines += ["", f"rig {s.rig.get('name') or ''}".rstrip() + ":",
                  f"  {'limit':<10} {'value':>12} {'allowed':>22} {'margin':>12}  status"]
        for m in s.margins:
            lines.extend(_margin_row(m, ""))
    else:
        lines += ["", "rig: none (give --rig RIG.toml for limit margins)"]
    md = {k: v for k, v in s.metadata.items()}
    lines += ["", "metadata:", json.dumps(md, indent=2, sort_keys=True) if md else "  (none)"]
    return "\n".join(lines)


def _channel_rigs(args, signal, plain: list[str], per_channel: list[str]) -> dict:
    """Channel -> rig: the file's recorded rigs, under a plain --rig for every channel, under
    --rig LABEL=RIG.toml for that channel."""
    from shakerdesign.export.channel_rigs import recorded_rigs

    rigs = recorded_rigs(signal)
    if plain:
        rigs = dict.fromkeys(signal.channels, load_rig(plain[0]))
    for item in per_channel:
        label, _, path = item.partition("=")
        if label not in signal.channels:
            raise InputError(f"--rig {item}: {args.file} has no channel {label!r} (channels: "
                             f"{', '.join(signal.channels)})")
        rigs[label] = load_rig(path)
    return rigs


def _inspect_channels(args, fmt, signal, plain, per_channel) -> int:
    """``inspect`` of a drive of several exciters: every channel against its own rig."""
    from shakerdesign.export.channel_rigs import channel_limit_checks

    results = channel_limit_checks(signal, _channel_rigs(args, signal, plain, per_channel))
    summary = summarize_command(signal, None)
    if args.json:
        d = {"file": str(args.file), "format": fmt, **summary.to_dict(),
             "channel_checks": [r.to_dict() for r in results],
             "n_violations": sum(not c.passed for r in results for c in r.checks)}
        print(json.dumps(d, indent=2, default=str))
    else:
        print(format_summary(Path(args.file), fmt, summary, format_channel_checks(results)))
    failed = [r for r in results if not r.passed]
    if failed:
        print(f"shakerdesign inspect: {args.file}: " + "; ".join(
            violations_line([c for c in r.checks if not c.passed]) for r in failed),
            file=sys.stderr)
        return 1
    return 0


def _inspect(args) -> int:
    from shakerdesign.export.channel_rigs import is_multi_exciter_signal

    fmt = format_of(args.file)
    signal = read_command(args.file, fs=_positive_fs(args.fs, "--fs"))
    given = list(args.rig or [])
    per_channel = [g for g in given if "=" in g and "/" not in g.partition("=")[0]]
    plain = [g for g in given if g not in per_channel]
    if len(plain) > 1:
        raise InputError(f"--rig {' '.join(plain)}: give one rig profile for every channel, or "
                         "LABEL=RIG.toml per channel")
    if per_channel or is_multi_exciter_signal(signal):
        return _inspect_channels(args, fmt, signal, plain, per_channel)
    rig = load_rig(plain[0]) if plain else None
    summary = summarize_command(signal, rig)
    if args.json:
        d = {"file": str(args.file), "format": fmt, **summary.to_dict()}
        print(json.dumps(d, indent=2, default=str))
    else:
        print(format_summary(Path(args.file), fmt, summary))
    if summary.violations:
        # not playable on this rig: a script must not mistake it for a pass
        print(f"shakerdesign inspect: {args.file}: {violations_line(summary.violations)}",
              file=sys.stderr)
        return 1
    return 0


def _report(args) -> int:
    from shakerdesign.present.report import report_for_folder

    out = report_for_folder(args.folder, args.out, title=args.title)
    print(f"wrote {out}")
    return 0


def register(subparsers) -> None:
    """Add ``export``, ``inspect`` and ``report`` to the ``shakerdesign`` command line."""
    p = subparsers.add_parser(
        "export", help="convert a command file to another format through the rig's checks",
        description="Read a command file (csv, txt, h5, mat, drv/rsp), check it against the rig "
        "profile (finite, range, rate, ramps, sample rate, length, predicted force/stroke/"
        "velocity) and write it atomically in another format. A violation writes nothing and "
        "exits 2 naming every violated limit, its excess and the worst sample's time.")
    p.add_argument("input", metavar="IN", help="command file to read")
    p.add_argument("--to", required=True, choices=FORMATS, help="output format")
    p.add_argument("--out", required=True, metavar="FILE", help="output file")
    p.add_argument("--rig", metavar="RIG.toml",
                   help="rig profile (default: the rig recorded in IN, else finite-only)")
    p.add_argument("--range", metavar="LO,HI",
                   help="command range overriding the rig's, in the command unit; write "
                   "negative values with '=', e.g. --range=-10,10")
    p.add_argument("--fs", type=float, metavar="HZ",
                   help="resample to this rate first, Hz (default: keep the input's rate)")
    p.add_argument("--in-fs", type=float, metavar="HZ",
                   help="sample rate of a one-column TXT input without its .json sidecar, Hz")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(func=_export)

    q = subparsers.add_parser(
        "inspect", help="print a command file's metadata, statistics and rig margins",
        description="Print format, channels, units, fs, t0, duration, per-channel peak/RMS/"
        "min/max/start/end/max rate, the metadata, and the margin to each rig limit (from "
        "--rig or the rig recorded in the file). A drive of several exciters (a channel per "
        "exciter) is checked channel by channel, each against its exciter's rig (the file's "
        "recorded ones, --rig RIG.toml for all, --rig LABEL=RIG.toml for one). Exits 1 when "
        "any rig check is violated (all of them listed), 2 on a bad or corrupt file.")
    q.add_argument("file", metavar="FILE", help="command file")
    q.add_argument("--rig", metavar="[LABEL=]RIG.toml", action="append",
                   help="rig profile to report margins against; LABEL=RIG.toml for one "
                   "channel of a multi-channel file (repeatable)")
    q.add_argument("--fs", type=float, metavar="HZ",
                   help="sample rate of a one-column TXT without its .json sidecar, Hz")
    q.add_argument("--json", action="store_true", help="print the summary as JSON")
    q.set_defaults(func=_inspect)

    r = subparsers.add_parser(
        "report", help="write a run folder's one-page report.html (figures embedded)",
        description="Read DIR/summary.json and DIR/*.png of a design run and write one "
        "self-contained HTML page: model, exciter, load with its scale, rig margins, errors "
        "per floor and the figures (base64, no external links).")
    r.add_argument("folder", metavar="DIR", help="run folder (what `design --out` wrote)")
    r.add_argument("--out", metavar="FILE", help="report file (default: DIR/report.html)")
    r.add_argument("--title", help="heading of the page (default: the run's name)")
    r.set_defaults(func=_report)
