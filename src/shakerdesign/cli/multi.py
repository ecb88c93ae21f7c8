"""``shakerdesign design JOB`` for a job with ``[[exciter]]``: several exciters in one drive.

:func:`design_multi` is what ``design`` runs when the job file holds an array of exciter
tables: the library's :func:`~shakerdesign.pipeline.multi_run.run_multi`, the run folder, and
the console summary (targets, every floor, every exciter against its rig).
"""

from __future__ import annotations

from pathlib import Path

from shakerdesign.cli._common import say, si
from shakerdesign.core.errors import InputError
from shakerdesign.model.plant import channel_name, parse_output

#: ``design`` flags that set one exciter's limits: a multi-exciter job's limits are each
#: exciter's own rig file (``--refine qp`` refines within all of them).
SINGLE_EXCITER_FLAGS = {"scale_to_fit": "--scale-to-fit",
                        "max_force": "--max-force", "max_stroke": "--max-stroke",
                        "max_accel": "--max-accel", "max_velocity": "--max-velocity",
                        "max_rate": "--max-rate", "weights": "--weights"}


def is_multi_job_file(path) -> bool:
    """Whether the job file ``path`` has ``[[exciter]]`` (False when it cannot be read: the
    single-exciter reader then says why)."""
    from shakerdesign.core.readers import read_toml

    try:
        raw = read_toml(Path(path), "job file")
    except InputError:
        return False
    # the test of jobs.multi.is_multi_exciter, without importing the design kernels here:
    # a single-exciter design starts its figure workers before they load
    return isinstance(raw, dict) and isinstance(raw.get("exciter"), list)


def format_multi_run(result) -> str:
    """The run: every exciter's rig verdict first, then targets, every floor, every exciter."""
    from shakerdesign.model.plant import describe_quantity

    summary = result.to_dict()
    lines = ["verdict:"]
    margins = summary["rig_margin"]
    for label in result.design.labels:
        rows = margins.get(label, {}).get("limits", {})
        if not rows:
            lines.append(f"  {label}: no rig profile (limits not checked)")
            continue
        worst = max(rows, key=lambda k: rows[k]["used_of_limit"])
        w = rows[worst]
        lines.append(f"  {label}: within its rig {margins[label]['rig']}; closest: {worst} "
                     f"{si(w['peak'], w['unit'])} of {si(w['limit'], w['unit'])} "
                     f"({100 * w['used_of_limit']:.1f} % of the limit)")
    lines.append("details:")
    ref = summary.get("refinement")
    if ref is not None and ref["refined"]:
        lines.append(f"  refined by QP within every exciter's rig: {len(ref['attempts'])} "
                     f"solve(s), {ref['iterations']} iterations, {ref['knots']} knots (1/"
                     f"{ref['decimate']} of the samples), {ref['n_states_used']} of "
                     f"{ref['n_states_full']} states; target rel_rms "
                     + ", ".join(f"{channel_name(*parse_output(t))} "
                                 f"{ref['rel_rms_before'][t]:.3g} -> "
                                 f"{ref['rel_rms_after'][t]:.3g}" for t in ref["rel_rms_after"]))
    elif ref is not None:
        lines.append("  refinement not needed: the designed commands fit every exciter's rig")
    scen = (ref or {}).get("scenarios") or {}
    for key, what in (("designed_on", "held on"), ("checked_on", "checked on")):
        check = scen.get(key)
        if check is None:
            continue
        lines.append(f"  limits {what} {check['buildings']} sampled buildings (COV "
                     f"{100 * scen['freq_cov']:g} % frequency, {100 * scen['damping_cov']:g} % "
                     f"damping, seed {scen['seed'] + (key == 'checked_on')}): "
                     + "; ".join(f"{lb} {nm} {100 * r['share_within_limit']:.1f} % within "
                                 f"(worst {si(r['worst_peak'], r['unit'])})"
                                 for lb, rows in check["exciters"].items()
                                 for nm, r in rows.items()))
    for row in summary["targets"]:
        lines.append(f"  target {row['channel']} ({row['frame']}): rel_rms {row['rel_rms']:.3g}"
                     f", within the band {row['rel_rms_band']:.3g}")
    quantity = summary["targets"][0]["quantity"]
    floors = [r for r in summary["floors"] if r["quantity"] == quantity]
    if len(floors) <= 12:
        lines.append(f"  every floor's {describe_quantity(quantity)} rel_rms: "
                     + ", ".join(f"{r['floor']}: {r['rel_rms']:.3g}" for r in floors))
    else:
        worst_floor = max(floors, key=lambda r: r["rel_rms"])
        lines.append(f"  {describe_quantity(quantity)} rel_rms over {len(floors)} floors: worst "
                     f"{worst_floor['rel_rms']:.3g} at floor {worst_floor['floor']} (all in "
                     "summary.json)")
    for label, p in summary["exciter_peaks"].items():
        lines.append(f"  {label}: command peak {si(p['command_peak'], p['command_unit'])}, "
                     f"force peak {si(p['force_peak_N'], 'N')}, stroke peak "
                     f"{si(p['stroke_peak_m'], 'm')}, moving-mass acceleration peak "
                     f"{si(p['device_acceleration_peak_m_s2'], 'm/s^2')}; at the end stroke "
                     f"{si(p['stroke_end_m'], 'm', 2)}, stroke velocity "
                     f"{si(p['stroke_velocity_end_m_s'], 'm/s', 2)}")
    lines.append(f"  pre-roll {summary['preroll_s']:.4g} s, post-roll {summary['postroll_s']:.4g}"
                 f" s, condition of the weighted transfer matrix {summary['condition']:.3g}, "
                 f"singular bins {summary['singular_bins']}")
    for note in summary["notes"]:
        lines.append(f"  note: {note}")
    return "\n".join(lines)


def design_multi(args) -> int:
    """Design, check and save a multi-exciter job (``shakerdesign design JOB``)."""
    from shakerdesign.core.progress import Progress
    from shakerdesign.export.folders import check_out_dir
    from shakerdesign.jobs.multi import load_multi_job
    from shakerdesign.pipeline.multi_run import run_multi

    given = [flag for dest, flag in SINGLE_EXCITER_FLAGS.items() if getattr(args, dest, None)]
    if given:
        raise InputError(f"{args.job}: {', '.join(given)}: single-exciter options; a job with "
                         "[[exciter]] takes each exciter's limits from its own `rig` file "
                         "(--refine qp refines the commands within all of them)")
    job = load_multi_job(args.job)
    if getattr(args, "refine", None) and job.refine is None:
        from dataclasses import replace

        from shakerdesign.jobs.multi import refine_options

        job = replace(job, refine=refine_options({"method": args.refine}, str(args.job)))
    check_out_dir(Path(args.out), args.force)
    say(f"shakerdesign: {job.name}", args)
    result = run_multi(job, Progress(quiet=args.quiet))
    written = result.save(args.out, force=args.force, figures=not args.no_figures,
                          formats=job.formats, job_toml=job.resolved_toml())
    print(format_multi_run(result))
    print(f"  wrote {', '.join(p.name for p in written)} in {args.out}")
    return 0
