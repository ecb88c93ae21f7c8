"""Core commands: ``modal``, ``design``, ``demo``, ``verify``, ``job``."""

from __future__ import annotations

import argparse
import contextlib
import json
from pathlib import Path

from shakerdesign.cli._common import add_out_args, add_rig_args, apply_rig_args, format_run, say
from shakerdesign.core.errors import InputError


def figure_pool(args):
    """Workers for the run's figures, started now so that they import matplotlib while the job
    loads and designs (:mod:`shakerdesign.present.pool`); nothing with ``--no-figures``."""
    if getattr(args, "no_figures", False):
        return contextlib.nullcontext(None)
    from shakerdesign.present.pool import FigurePool

    return FigurePool()


def run_and_save(job, args, context: dict | None = None, pool=None) -> int:
    """Design ``job`` (``sd.design(**job)``), save its folder (figures drawn by ``pool`` when
    given), print its summary."""
    from shakerdesign.core.progress import Progress
    from shakerdesign.export.folders import check_out_dir
    from shakerdesign.jobs.job import job_toml
    from shakerdesign.pipeline.run import check_design_inputs, design

    check_out_dir(Path(args.out), args.force)
    check_design_inputs(job.model, job.load, job.targets, job.band_limit_hz, job.weights)
    for note in job.notes:
        say(f"note: {note}", args)
    say(f"shakerdesign: {job.name}", args)
    progress = Progress(quiet=args.quiet)
    result = design(**job, progress=progress)
    result.context.update(context or {})
    written = result.save(args.out, force=args.force, figures=not args.no_figures,
                          formats=job.formats, job_toml=job_toml(job),
                          report=not args.no_figures, pool=pool, progress=progress)
    print(format_run(result))
    print(f"  wrote {', '.join(p.name for p in written)} in {args.out}")
    return 0


def _modal(args) -> int:
    from shakerdesign.model.building import modal_analysis, read_model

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
    from shakerdesign.cli.multi import design_multi, is_multi_job_file

    if is_multi_job_file(args.job):  # [[exciter]]: several exciters in one drive
        return design_multi(args)
    with figure_pool(args) as pool:
        from shakerdesign.jobs.job import load_job

        job = load_job(args.job)
        if job.spec is not None and job.spec.design.target_from == "measured":
            raise InputError(f"{args.job} [design].target_from = \"measured\": the test "
                             "building's own target needs its measured FRFs; run `shakerdesign "
                             "campaign` or `shakerdesign iterate` with this job, or set "
                             "target_from = \"model\"")
        return run_and_save(apply_rig_args(job, args), args, pool=pool)


def _demo(args) -> int:
    with figure_pool(args) as pool:
        from shakerdesign.jobs.job import demo_job

        return run_and_save(demo_job(), args, pool=pool)


def _verify(args) -> int:
    from shakerdesign.export.formats import read_command
    from shakerdesign.jobs.job import load_job

    job = load_job(args.job)
    signal = read_command(args.file)
    result = _verify_result(job, signal, str(args.file))
    if args.json:
        print(json.dumps(result))
        return 0 if result["passed"] else 1
    print(f"{args.file}: {signal.n_samples} samples at {signal.fs:g} Hz, t0 = {signal.t0:g} s, "
          f"unit {signal.units[0]}, record scale {result['scale']:.4g}")
    for row in result["errors"]:
        if not row["target"]:
            continue
        print(f"  target floor {row['floor']} {row['quantity']}: e_t {row['e_t']:.4g}, "
              f"e_f {row['e_f']:.4g}, rel_rms {row['rel_rms']:.4g}")
    if "max_rel_diff_to_recorded" in result:
        print(f"  max relative difference to the errors recorded in the file: "
              f"{result['max_rel_diff_to_recorded']:.2e}")
    for problem in result["problems"]:
        print(f"  FAIL: {problem}")
    print("  PASS: the job reproduces the file's recorded errors" if result["passed"]
          else "  verify: FAIL")
    return 0 if result["passed"] else 1


def _verify_result(job, signal, where: str) -> dict:
    from shakerdesign.pipeline.verification import verify_file

    return verify_file(job, signal, where=where)


def _job(args) -> int:
    from shakerdesign.core.errors import InputError
    from shakerdesign.jobs.job import load_job
    from shakerdesign.jobs.schema import schema_reference
    from shakerdesign.pipeline.policy import refuse_mismatches

    if args.check is None:
        print(schema_reference())
        return 0
    job = load_job(args.check)
    try:
        refuse_mismatches(job.exciter, job.load, job.rig, job.actuator)
    except InputError as exc:
        raise InputError(f"{args.check}: invalid job: {exc}") from None
    for note in job.notes:
        print(f"note: {note}")
    print(f"{args.check}: valid job: {job.exciter.type.upper()} {job.exciter.mass_kg:g} kg on "
          f"floor {job.exciter.floor}, {job.load.kind} load {job.load.duration_s:g} s at "
          f"{job.load.fs:g} Hz, targets {', '.join(job.targets)}"
          + (f", rig {job.rig.name or job.rig.source}" if job.rig is not None else ""))
    return 0


def register(sub) -> None:
    from shakerdesign.jobs.schema import schema_reference

    p = sub.add_parser("modal", help="natural frequencies (and damping) of a model",
                       description="Modal analysis of M, K (and C) read from files.")
    p.add_argument("--mass", required=True, help="mass matrix file (txt/csv/npy/npz, "
                   "FILE.mat:VAR, FILE.h5:/dataset)")
    p.add_argument("--stiffness", required=True, help="stiffness matrix file")
    p.add_argument("--damping", help="damping matrix file (optional)")
    p.add_argument("--mass-unit", default="kg", choices=["kg", "t"],
                   help="unit of the mass file (default kg)")
    p.add_argument("--stiffness-unit", default="N/m", choices=["N/m", "kN/m", "MN/m"],
                   help="unit of the stiffness file (default N/m)")
    p.add_argument("--damping-unit", help="N*s/m or kN*s/m (default: the stiffness unit's "
                   "force unit times s/m)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_modal)

    p = sub.add_parser("design", help="design a command from a job file",
                       description="Design the command of a TOML job (see cli/README.md and "
                       "`shakerdesign job --help`). A command past any limit of the job's "
                       "[rig] is not written: exit 2 with the limit, the amount, the time, the "
                       "scale that fits and the ways forward.")
    p.add_argument("job", help="job file (TOML)")
    add_out_args(p)
    add_rig_args(p)
    p.set_defaults(func=_design)

    p = sub.add_parser("demo", help="the embedded default: tower5 + HMD under a seeded quake",
                       description="The five-story tower of the thesis (Eqs. 3.26-3.28) with a "
                       "1.5 t HMD on the 5th floor under a seeded Kanai-Tajimi earthquake at "
                       "0.05 g, refined within the tower's HMD profile (stroke 0.4 m, "
                       "acceleration 3 m/s^2); no external files.")
    add_out_args(p)
    p.set_defaults(func=_demo)

    p = sub.add_parser("verify", help="re-simulate a command file against a job's target",
                       description="Re-simulate the job's model under the file's command (at "
                       "the record scale it was designed at) and compare with the errors the "
                       "file records: exit 1 with FAIL when they differ beyond round-off or the "
                       "job's targets are not the file's.")
    p.add_argument("file", help="command file (csv/txt/h5/mat/drv/rsp/rpc3)")
    p.add_argument("--job", required=True, help="the job file the command was designed for")
    p.add_argument("--json", action="store_true", help="print JSON (with passed and problems)")
    p.set_defaults(func=_verify)

    p = sub.add_parser("job", help="the job-file schema; check a job file",
                       description=schema_reference(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--check", metavar="JOB", help="validate JOB and print what it describes")
    p.set_defaults(func=_job)
