"""Core subcommands: ``modal``, ``design``, ``demo``, ``verify``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .errors import InputError


def _fmt_run(run) -> str:
    """A short human summary of a run: target errors, actuator peaks, limit checks."""
    lines = []
    for name in run.design.targets:
        q, fl = name.split(":")
        r = run.errors.get(int(fl), q)
        lines.append(f"  target {name}: e_t={r['e_t']:.3g} e_f={r['e_f']:.3g} "
                     f"rel_rms={r['rel_rms']:.3g} nrms_eq323={r['nrms_eq323']:.3g}")
    a = run.actuator_summary()
    lines.append(f"  force peak {a['force_peak_N'] / 1e3:.4g} kN "
                 f"(rms {a['force_rms_N'] / 1e3:.4g}),"
                 f" stroke peak {a['stroke_peak_m']:.4g} m (rms {a['stroke_rms_m']:.4g}),"
                 f" device accel peak {a['device_acceleration_peak_m_s2']:.4g} m/s^2")
    lines.append(f"  pre-roll {run.design.preroll_s:g} s, truncated energy "
                 f"{run.design.truncated_energy_fraction:.2e}, bands {run.design.bands_rad_s}")
    for row in run.extra.get("limits_check", []):
        state = "ok" if row["ok"] else "EXCEEDED"
        lines.append(f"  limit {row['limit']} = {row['allowed']:g}: peak {row['peak']:.4g} "
                     f"({100 * row['ratio']:.1f} %) {state}")
    if "voltage" in run.extra:
        v = run.extra["voltage"]
        lines.append(f"  voltage command peak {v['peak_V']:.4g} V (rms {v['rms_V']:.3g} V), "
                     f"actuator round trip rel_rms {v['roundtrip_rel_rms']:.2e}")
    return "\n".join(lines)


def _out_dir(path: str, force: bool) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if (out / "summary.json").exists() and not force:
        raise InputError(f"--out {out}: already holds a summary.json; pass --force to overwrite")
    return out


def _rig(job):
    if not job.rig:
        return None
    from .export.rig import load_rig, rig_from_dict

    table = {k: v for k, v in job.rig.items() if k != "scale_to_fit"}
    if "file" in table:
        return load_rig(table["file"])
    return rig_from_dict(table, "[rig]")


def _run_and_save(job, args, raw_job: dict | None = None) -> int:
    from .jobs import dump_toml, run_job
    from .pipeline import Progress

    out = _out_dir(args.out, args.force)
    progress = Progress(quiet=args.quiet)
    if not args.quiet:
        print(f"shakerdesign: {job.name}", file=sys.stderr)
    run = run_job(job, progress)
    written = run.save(out, force=args.force, rig=_rig(job), figures=not args.no_figures,
                       formats=job.formats)
    if raw_job is not None:
        (out / "job.toml").write_text(dump_toml(raw_job))
        written.append(out / "job.toml")
    print(_fmt_run(run))
    print(f"  wrote {', '.join(p.name for p in written)} in {out}")
    return 0


def _common_out(p):
    p.add_argument("--out", required=True, help="output folder (summary.json, command files, "
                   "figures)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def _modal(args) -> int:
    from .model import modal_analysis, read_model

    model = read_model(args.mass, args.stiffness, args.damping, mass_unit=args.mass_unit,
                       stiffness_unit=args.stiffness_unit, damping_unit=args.damping_unit)
    modes = modal_analysis(model)
    if args.json:
        print(json.dumps(modes.to_dict()))
    else:
        for i, f in enumerate(modes.natural_freq_hz, 1):
            z = "" if modes.damping_ratio is None else f"  damping {modes.damping_ratio[i - 1]:.4%}"
            print(f"mode {i:3d}: {f:.6g} Hz{z}")
    return 0


def _design(args) -> int:
    from .jobs import load_job

    job = load_job(args.job)
    _apply_refine_flags(job, args)
    return _run_and_save(job, args)


def _apply_refine_flags(job, args) -> None:
    if getattr(args, "refine", None):
        job.refine = refine_from_args(args)


def refine_from_args(args) -> dict:
    if args.refine != "qp":
        raise InputError(f"--refine {args.refine!r}: expected 'qp'")
    spec = {"method": "qp"}
    for key, flag in (("max_force_N", "max_force"), ("max_stroke_m", "max_stroke"),
                      ("max_rate_N_s", "max_rate")):
        value = getattr(args, flag, None)
        if value is not None:
            if not value > 0:
                raise InputError(f"--{flag.replace('_', '-')} {value}: expected > 0")
            spec[key] = value
    if getattr(args, "weights", None):
        spec["weights"] = args.weights
    return spec


def add_refine_flags(p) -> None:
    p.add_argument("--refine", choices=["qp"], help="refine the command by a constrained QP")
    p.add_argument("--max-force", type=float, help="force limit for --refine, N")
    p.add_argument("--max-stroke", type=float, help="stroke limit for --refine, m")
    p.add_argument("--max-rate", type=float, help="command rate limit for --refine, unit/s")
    p.add_argument("--weights", help="floor:weight,... target weights for --refine")


def _demo(args) -> int:
    from .jobs import DEMO_JOB, demo_job

    return _run_and_save(demo_job(), args, raw_job=DEMO_JOB)


def _verify(args) -> int:
    from .export.formats import read_command
    from .jobs import load_job
    from .pipeline import verify_file

    job = load_job(args.job)
    signal = read_command(args.file)
    result = verify_file(job, signal, where=str(args.file))
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{args.file}: {signal.n_samples} samples at {signal.fs:g} Hz, t0 = {signal.t0:g} s, "
          f"unit {signal.units[0]}")
    for row in result["errors"]:
        mark = " <- target" if row["target"] else ""
        print(f"  floor {row['floor']:3d} {row['quantity']:12s} e_t={row['e_t']:.4g} "
              f"e_f={row['e_f']:.4g} rel_rms={row['rel_rms']:.4g}{mark}")
    recorded = result.get("recorded_target_errors")
    if recorded:
        print(f"  recorded in the file: {recorded}")
        print(f"  max relative difference to the recorded target errors: "
              f"{result['max_rel_diff_to_recorded']:.2e}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("modal", help="natural frequencies (and damping) of a model",
                       description="Modal analysis of M, K (and C) read from files.")
    p.add_argument("--mass", required=True, help="mass matrix file (txt/csv/npy/npz, "
                   "FILE.mat:VAR, FILE.h5:/dataset)")
    p.add_argument("--stiffness", required=True, help="stiffness matrix file")
    p.add_argument("--damping", help="damping matrix file (optional)")
    p.add_argument("--mass-unit", default="kg", choices=["kg", "t"])
    p.add_argument("--stiffness-unit", default="N/m", choices=["N/m", "kN/m", "MN/m"])
    p.add_argument("--damping-unit", default=None,
                   help="N*s/m or kN*s/m (default: the stiffness unit's force unit)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_modal)

    p = sub.add_parser("design", help="design a command from a job file",
                       description="Design the command of a TOML job (see cli/*.toml).")
    p.add_argument("job", help="job file (TOML)")
    _common_out(p)
    add_refine_flags(p)
    p.set_defaults(func=_design)

    p = sub.add_parser("demo", help="the embedded default: tower5 + HMD under a seeded quake",
                       description="The five-story tower of the thesis (Eqs. 3.26-3.28) with a "
                       "1.5 t HMD on the 5th floor under a seeded Kanai-Tajimi earthquake; "
                       "no external files.")
    _common_out(p)
    p.set_defaults(func=_demo)

    p = sub.add_parser("verify", help="re-simulate a command file against a job's target",
                       description="Re-simulate the job's model under the file's command and "
                       "print the errors against the job's target response.")
    p.add_argument("file", help="command file (csv/txt/h5/mat/rsp/drv)")
    p.add_argument("--job", required=True, help="the job file the command was designed for")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_verify)

