"""``shakerdesign robustness`` and ``shakerdesign sweep``: thin shells over the study package."""

from __future__ import annotations

import argparse
from pathlib import Path

from shakerdesign.core.errors import InputError
from shakerdesign.core.progress import Progress


def _print_limits(result) -> None:
    """Each rig limit: the share of sampled buildings each command is over it, and its worst."""
    from shakerdesign.core.limits import EXCITER_LIMITS

    units = {lim.key: (lim.name, lim.unit) for lim in EXCITER_LIMITS}
    for variant in result.peaks:
        share = result.share_within_rig(variant)
        if share is not None:
            print(f"  {variant} command within every rig limit on {100 * share:.1f} % of "
                  f"{result.settings['n_samples']} sampled buildings")
    for row in result.limit_table():
        name, unit = units.get(row["limit"], (row["limit"], ""))
        print(f"  {name} limit {row['allowed']:g} {unit}: {row['command']} command over it on "
              f"{100 * row['fraction_over']:.1f} % of {row['n_samples']} sampled buildings "
              f"(worst {row['peak_max']:.4g} {unit})")
    if not result.limits:
        print("  no rig limits in the job: the sampled peaks are not checked")


def _robustness(args) -> int:
    import numpy as np

    from shakerdesign.study.robustness import RobustnessOptions, run_robustness

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if (out / "robustness.json").exists() and not args.force:
        raise InputError(f"--out {out}: already holds a robustness.json; pass --force to "
                         "overwrite")
    options = RobustnessOptions(
        n_samples=args.n_samples, seed=args.seed,
        robust_samples=0 if args.no_robust else args.robust_samples,
        check_samples=args.check_samples)
    result = run_robustness(args.job, freq_cov=args.freq_cov, damping_cov=args.damping_cov,
                            shape_cov=args.shape_cov, modes_file=args.modes_file,
                            options=options, progress=Progress(quiet=args.quiet))
    written = result.save(out, figures=not args.no_figures, force=args.force)
    for name, stats in result.target_summary().items():
        r, e_t, e_f = stats["rel_rms"], stats["e_t"], stats["e_f"]
        print(f"  target {name} over {args.n_samples} sampled buildings (nominal command): "
              f"rel_rms median {r['median']:.3g}, 90th pct {r['p90']:.3g}; e_t median "
              f"{e_t['median']:.3g}, 90th pct {e_t['p90']:.3g}; e_f median {e_f['median']:.3g}, "
              f"90th pct {e_f['p90']:.3g}")
    if result.robust_errors is not None:
        within = (result.robust_info or {}).get("within_rig", {})
        refined = (f", refined within the rig on {within['scenarios']} sampled buildings"
                   if within.get("refined") else "")
        for name, stats in result.target_summary(result.robust_errors).items():
            r = stats["rel_rms"]
            print(f"  target {name} (robust command, designed on {args.robust_samples} other "
                  f"samples{refined}): rel_rms median {r['median']:.3g}, 90th pct "
                  f"{r['p90']:.3g} -> {result.robust_verdict()}")
        if within and not within.get("refined"):
            print(f"  robust command: no command within the rig found ({within['why']})")
    _print_limits(result)
    peaks = result.peaks["nominal"]
    if "stroke_peak_m" in peaks:
        s = peaks["stroke_peak_m"]
        print(f"  stroke peak median {np.median(s):.4g} m, 90th pct "
              f"{np.percentile(s, 90):.4g} m, max {s.max():.4g} m")
    if result.virtual_test is not None:
        v = result.virtual_test
        print(f"  virtual test on {v['n_samples']} samples agrees with the fast path to "
              f"{v['max_rel_difference']:.2e} of the peak")
    print(f"  sampling {result.timings_s['samples']:.2f} s; wrote "
          f"{', '.join(p.name for p in written)} in {out}")
    return 0


def _sweep(args) -> int:
    from shakerdesign.study.sweep import SweepOptions, load_grid, run_sweep

    grid = load_grid(args.grid)
    options = SweepOptions(workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                           retry_failed=args.retry_failed, threads=args.threads)
    result = run_sweep(grid, args.out_dir, options, progress=Progress(quiet=args.quiet))
    c = result.counts()
    print(f"  {len(result.records)} of {grid.n_cases} cases: {c['ok']} ok, {c['failed']} failed,"
          f" {c['error']} error; ran {len(result.ran)} in {result.elapsed_s:.1f} s, skipped "
          f"{len(result.skipped)} finished")
    print(f"  wrote {', '.join(p.name for p in result.written)} in {args.out_dir}")
    return 0 if c["error"] == 0 else 1


GRID_EXAMPLE = """GRID.toml (relative paths from the base job's folder):

  base = "tower5-elcentro-hmd.toml"     # a job file, or an inline [base] table
  [sweep]
  name = "records x floors"             # optional; figures = true for per-case figures
  [grid]                                # dotted job keys -> lists; cases = their product
  "load.file" = ["${SHAKERDESIGN_DATA}/ground_motions/elcentro_1940_ns.txt",
                 "${SHAKERDESIGN_DATA}/ground_motions/kobe_1995_ns.txt"]
  "design.targets" = [["3:acceleration"], ["5:acceleration"]]
  "design.band_limit_hz" = [[0.15, 8.0], [0.4, 8.0]]
  "robustness.seed" = [1, 2]            # optional: model samples (a robustness study a case)
"""


def register(sub) -> None:
    p = sub.add_parser(
        "robustness", help="error to expect on buildings within the identification's "
        "uncertainty", description="Design the job's command on its model, play it (frequency "
        "domain) on sampled test buildings (modal frequencies, damping ratios and optionally "
        "shapes drawn with the identification's COV or the given ones), and report per floor "
        "the median and 90th percentile of rel_rms, e_t (Eq. 3.8) and e_f (Eq. 3.9) against "
        "each sample's own response, the exciter's peaks, and a robust command designed on "
        "other samples (refined within the job's rig on sampled buildings when it breaks "
        "it), with the share of buildings each command keeps within the rig.")
    p.add_argument("job", help="job file (TOML)")
    p.add_argument("--modes", dest="modes_file", metavar="modes.json",
                   help="identification output whose natural_freq_cov / damping_ratio_cov "
                   "(/ mode_shape_cov) give the COV per mode; modes it lacks keep the flags' "
                   "values")
    p.add_argument("--freq-cov", type=float, default=0.01, metavar="COV",
                   help="COV of every modal frequency, "
                   "a ratio (0.01 = 1 %%; default 0.01)")
    p.add_argument("--damping-cov", type=float, default=0.2, metavar="COV",
                   help="COV of every modal damping "
                   "ratio, a ratio (default 0.2)")
    p.add_argument("--shape-cov", type=float, default=0.0, metavar="COV",
                   help="COV of the mode-shape "
                   "components, as a ratio of each mode's largest component (default 0: "
                   "shapes as designed)")
    p.add_argument("--samples", dest="n_samples", type=int, default=300, metavar="N",
                   help="sampled test buildings the "
                   "distributions are taken over (default 300)")
    p.add_argument("--robust-samples", type=int, default=100, metavar="N",
                   help="other sampled buildings "
                   "the robust command is designed on (default 100)")
    p.add_argument("--no-robust", action="store_true", help="skip the robust command")
    p.add_argument("--check", dest="check_samples", type=int, default=20, metavar="N",
                   help="samples also played through the "
                   "time-stepped virtual test to check the fast path (default 20; 0 to skip)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the sampling (default 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (robustness.json, "
                   "robustness_floors.csv, robustness_samples.csv, robustness.png, "
                   "command_robust.csv)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--no-figures", action="store_true", help="skip robustness.png")
    p.set_defaults(func=_robustness)

    p = sub.add_parser(
        "sweep", help="run a grid of jobs (joblib or a Dask cluster) into one results table",
        description="Expand GRID.toml (a base job and a [grid] of dotted job keys -> lists; "
        "see shakerdesign.study.sweep) into cases, design each into DIR/cases/<id>/, and write "
        "DIR/results.csv (and results.parquet with pandas + pyarrow): one row per case, "
        "failures with their reason.", epilog=GRID_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("grid", help="grid file (TOML)")
    p.add_argument("--out", dest="out_dir", required=True, metavar="DIR", help="sweep folder")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="worker processes (default 1: in "
                   "this process); with --scheduler local the LocalCluster's size")
    p.add_argument("--scheduler", metavar="local|ADDRESS", help="run on Dask "
                   "(dask.distributed): 'local' starts a LocalCluster of --workers processes, "
                   "an address such as tcp://10.0.0.5:8786 uses that Dask scheduler's workers; "
                   "without it, joblib on this machine")
    p.add_argument("--resume", action="store_true", help="skip the cases a previous run of "
                   "the same grid finished (same job), run the rest")
    p.add_argument("--retry-failed", action="store_true", help="with --resume, run failed "
                   "cases again too")
    p.add_argument("--blas-threads", dest="threads", type=int, default=1, metavar="N",
                   help="BLAS threads per worker "
                   "(default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=_sweep)
