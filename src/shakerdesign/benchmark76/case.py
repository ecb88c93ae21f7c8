"""The 76-story benchmark case (thesis §3.1) on the same public pieces as any other model.

Model: the benchmark's 76-DOF M, K, C (shared data, never copied), optionally Guyan-reduced onto
23 floors with the wind lumped consistently (Tᵀ f). Load: the seeded synthetic across-wind record
of :mod:`shakerdesign.loads.wind`, calibrated so the uncontrolled 75th floor has an RMS
acceleration of 0.10 m/s² (the benchmark's order), or a user's own record. Exciters: a 500 t LMS,
or a 500 t ATMD tuned to 0.16 Hz with 20 % damping, on the 76th floor.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from ..errors import InputError
from ..exciters import ATMD, LMS
from ..loads import as_load
from ..model import modal_analysis
from ..pipeline import Progress, run_design
from .model import DEFAULT_KEPT_FLOORS, guyan_reduce, load_benchmark76, lump_wind

EXCITER_MASS_KG = 500e3
EXCITER_FLOOR = 76
ATMD_FREQ_HZ = 0.16
ATMD_DAMPING = 0.20
CALIBRATION_RMS_M_S2 = 0.10


@dataclass
class Benchmark76Case:
    model: object
    wind: object
    exciter: object
    reduced: bool


def make_exciter(kind: str):
    if kind == "lms":
        return LMS(EXCITER_MASS_KG, EXCITER_FLOOR)
    if kind == "atmd":
        return ATMD(EXCITER_MASS_KG, EXCITER_FLOOR, ATMD_FREQ_HZ, ATMD_DAMPING)
    raise InputError(f"--exciter {kind!r}: expected 'lms' or 'atmd'")


def build_case(matrices=None, *, exciter: str = "lms", duration_s: float = 900.0,
               fs: float = 10.0, seed: int = 0, wind_file=None, reduced: bool = False,
               calibrate_rms: float | None = CALIBRATION_RMS_M_S2) -> Benchmark76Case:
    """Model, wind and exciter of the benchmark (see the module doc)."""
    from ..loads import wind as wmod

    model = load_benchmark76(matrices)
    if wind_file is not None:
        wind = wmod.read_wind(wind_file, fs=None)
        wmod.check_wind_fits(wind, model, where=str(wind_file))
    else:
        wind = wmod.synthetic_across_wind(duration_s, fs, seed=seed)
        if calibrate_rms is not None:
            wind = wmod.calibrate_wind(wind, model, 75, calibrate_rms)
    if reduced:
        model, T = guyan_reduce(model, DEFAULT_KEPT_FLOORS)
        wind = lump_wind(wind, DEFAULT_KEPT_FLOORS, method="consistent", T=T)
    return Benchmark76Case(model, wind, make_exciter(exciter), reduced)


def run_case(case: Benchmark76Case, target: str = "75:acceleration", *, bands="auto",
             envelope_s=(100.0, 100.0), progress=None, weights=None):
    targets = [t for t in target.split(",") if t] if isinstance(target, str) else list(target)
    run = run_design(case.model, case.exciter, as_load(case.wind), targets, weights=weights,
                     bands=bands, envelope_s=envelope_s, progress=progress)
    run.extra["f1_hz"] = float(modal_analysis(case.model).natural_freq_hz[0])
    run.extra["benchmark76"] = {"reduced": case.reduced, "kept_floors": case.model.dofs
                                if case.reduced else None}
    return run


def _parse_bands(text: str):
    key = text.strip().lower()
    if key in ("auto", "none"):
        return key
    bands = []
    for part in text.split(","):
        try:
            a, b = (float(x) for x in part.split("-"))
        except ValueError:
            raise InputError(f"--bandstop {text!r}: expected auto, none or W1-W2[,W1-W2] "
                             "in rad/s") from None
        if not 0 <= a < b:
            raise InputError(f"--bandstop band {part!r}: expected 0 <= W1 < W2 (rad/s)")
        bands.append([a, b])
    return bands


def _parse_pair(text: str, flag: str):
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"{flag} {text!r}: expected T1,T2 in s") from None
    return a, b


def _handler(args) -> int:
    from .._cli_core import _fmt_run, _out_dir, refine_from_args

    out = _out_dir(args.out, args.force)
    progress = Progress(quiet=args.quiet)
    if not args.quiet:
        print(f"shakerdesign benchmark76: {args.exciter.upper()} 500 t on floor 76, "
              f"{'reduced 23-DOF' if args.reduced else 'full 76-DOF'} model", file=sys.stderr)
    with progress.step("model and wind"):
        case = build_case(args.matrices, exciter=args.exciter, duration_s=args.duration,
                          fs=args.fs, seed=args.seed, wind_file=args.wind, reduced=args.reduced)
    run = run_case(case, args.target, bands=_parse_bands(args.bandstop),
                   envelope_s=_parse_pair(args.envelope, "--envelope"), progress=progress)
    if args.refine:
        from ..refine_run import refine_run

        run = refine_run(run, refine_from_args(args), progress=progress)
    written = run.save(out, force=args.force, figures=not args.no_figures)
    print(_fmt_run(run))
    print(f"  wrote {', '.join(p.name for p in written)} in {out}")
    return 0


def register_benchmark76(sub) -> None:
    from .._cli_core import _common_out, add_refine_flags

    p = sub.add_parser(
        "benchmark76", help="the 76-story wind benchmark (thesis section 3.1)",
        description="Design and verify an LMS or ATMD command on the 76-story benchmark under a "
        "seeded synthetic across-wind load (or --wind FILE).")
    p.add_argument("--matrices", help="76dof_MKC_matrix.mat (default: $SHAKERDESIGN_BENCHMARK76 "
                   "or the data path)")
    p.add_argument("--exciter", default="lms", choices=["lms", "atmd"])
    p.add_argument("--target", default="75:acceleration",
                   help="FLOOR:QUANTITY[,FLOOR:QUANTITY...] (several: weighted least squares)")
    p.add_argument("--bandstop", default="auto", help="auto | none | W1-W2[,W1-W2] (rad/s)")
    p.add_argument("--envelope", default="100,100", help="T1,T2 ramps in s (default 100,100)")
    p.add_argument("--duration", type=float, default=900.0, help="wind record length, s")
    p.add_argument("--fs", type=float, default=10.0, help="sampling rate, Hz")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic wind")
    p.add_argument("--wind", help="a per-floor force record (.mat/.csv/.h5/.npz) instead")
    p.add_argument("--reduced", action="store_true", help="Guyan-reduced 23-DOF model")
    _common_out(p)
    add_refine_flags(p)
    p.set_defaults(func=_handler)
