"""``shakerdesign fit-actuator``: identify the HMD actuator and write ``actuator.json``.

A thin shell over :func:`shakerdesign.model.actuator.fit_actuator`: read the test record, fit the
forward model and the inverse, write the model and a figure like the thesis's Fig. 3.25.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError

#: The forward fit's largest in-band misfit to the measured FRF that is still written: a model
#: further off would compensate the wrong actuator (the 5/5 fit of the tower's test is within
#: 0.9 dB and 8 deg).
FIT_MAG_DB_MAX = 3.0
FIT_PHASE_DEG_MAX = 30.0

HELP = "fit the HMD actuator (command V -> HMD acceleration) and its inverse from a test"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "fit-actuator",
        help=HELP,
        description=HELP + ". Writes DIR/actuator.json (forward fit, inverse, fs, band, fit "
        "errors) and DIR/actuator_fit.png (measured vs fitted inverse, as the thesis's "
        "Fig. 3.25).",
    )
    p.add_argument("data", metavar="DATA", help="test record (text table, one row a sample)")
    p.add_argument("--preset", choices=["tower5-whitenoise"],
                   help="known file layout: tower5-whitenoise = column 1 command [V], column 2 "
                   "HMD acceleration [V x 9.8 = m/s^2], 100 Hz")
    p.add_argument("--input-column", type=int, metavar="N",
                   help="1-based column of the command voltage (without --preset)")
    p.add_argument("--output-column", type=int, metavar="N",
                   help="1-based column of the HMD acceleration (without --preset)")
    p.add_argument("--fs", type=float, metavar="HZ", help="sampling rate, Hz (without --preset)")
    p.add_argument("--input-scale", type=float, default=1.0, metavar="X",
                   help="factor from the stored input to volts (default 1)")
    p.add_argument("--output-scale", type=float, default=1.0, metavar="X",
                   help="factor from the stored output to m/s^2 (default 1)")
    p.add_argument("--order", default="5,5", metavar="NUM,DEN",
                   help="numerator,denominator degrees of the forward fit (default 5,5)")
    p.add_argument("--inverse-order", metavar="NUM,DEN",
                   help="degrees of the directly fitted inverse (default DEN,DEN)")
    p.add_argument("--band", default="0.3-10", metavar="F1-F2",
                   help="fit band in Hz (default 0.3-10, where the tower's test has coherence "
                   ">= 0.8)")
    p.add_argument("--nperseg", type=int, default=1024, metavar="N",
                   help="Welch segment length, samples (default 1024)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite DIR/actuator.json")
    p.set_defaults(func=handler)


def _pair(text: str, flag: str, kind=int) -> tuple:
    parts = text.replace(",", " ").split() if flag != "--band" else text.split("-")
    try:
        values = tuple(kind(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) != 2:
        example = "0.3-10" if flag == "--band" else "5,5"
        raise InputError(f"{flag} {text!r}: expected two numbers like {example}")
    return values


def _read(args):
    """(command V, accel m/s^2, fs Hz, source dict) from the flags."""
    path = Path(args.data)
    if not path.exists():
        raise InputError(f"{path}: file not found")
    for flag, x in (("--input-scale", args.input_scale), ("--output-scale", args.output_scale)):
        if not (math.isfinite(x) and x != 0):
            raise InputError(f"{flag} {x:g}: expected a finite, non-zero factor")
    if args.preset is not None:
        given = [f for f, v in (("--input-column", args.input_column),
                                ("--output-column", args.output_column), ("--fs", args.fs),
                                ("--input-scale", args.input_scale != 1.0 or None),
                                ("--output-scale", args.output_scale != 1.0 or None))
                 if v is not None]
        if given:  # the preset sets them: a flag it would ignore is refused, not dropped
            raise InputError(f"{', '.join(given)}: the preset {args.preset} sets the columns, "
                             "scales and rate; give them without --preset")
    if args.preset == "tower5-whitenoise":
        from shakerdesign.fe_update.testdata import read_tower5_whitenoise

        rec = read_tower5_whitenoise(path)
        return rec.channel("command"), rec.channel("hmd"), rec.fs, dict(rec.source)
    missing = [f for f, v in (("--input-column", args.input_column),
                              ("--output-column", args.output_column), ("--fs", args.fs))
               if v is None]
    if missing:
        raise InputError(f"{path}: without --preset give {', '.join(missing)}")
    for flag, col in (("--input-column", args.input_column),
                      ("--output-column", args.output_column)):
        if col < 1:
            raise InputError(f"{flag} {col}: columns are counted from 1")
    if not args.fs > 0:
        raise InputError(f"--fs {args.fs}: expected a positive sampling rate in Hz")
    if args.input_column == args.output_column:
        raise InputError(f"--input-column and --output-column are both {args.input_column}: "
                         "the fit needs the command and the HMD acceleration, two columns")
    from shakerdesign.fe_update.testdata import read_test_data

    rec = read_test_data(path, fs=args.fs, columns={
        "command": (args.input_column - 1, args.input_scale, "V"),
        "hmd": (args.output_column - 1, args.output_scale, "m/s^2"),
    })
    return rec.channel("command"), rec.channel("hmd"), rec.fs, dict(rec.source)


def handler(args: argparse.Namespace) -> int:
    from shakerdesign.model.actuator import ActuatorFitOptions, fit_actuator

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    target = out / "actuator.json"
    if target.exists() and not args.force:
        raise InputError(f"{target} exists; pass --force to overwrite")
    # another command's run folder (design, iterate, ...) is not fit-actuator's to add to unasked
    run = [n for n in ("summary.json", "frontier.json") if (out / n).exists()]
    if run and not args.force:
        raise InputError(f"--out {out}: holds another command's run ({run[0]}); give a folder "
                         "of its own, or --force to add the actuator to it")
    order = _pair(args.order, "--order")
    inv_order = _pair(args.inverse_order, "--inverse-order") if args.inverse_order else None
    band = _pair(args.band, "--band", float)
    if any(v < 0 for v in order + (inv_order or ())):
        raise InputError(f"--order {args.order}: degrees must be >= 0")
    for flag, pair in (("--order", order), ("--inverse-order", inv_order)):
        if pair is not None and pair[1] < 1:
            raise InputError(f"{flag} {pair[0]},{pair[1]}: the denominator degree must be >= 1 "
                             "(an actuator with dynamics; the thesis fits 5/5)")
    for flag, pair in (("--order", order), ("--inverse-order", inv_order)):
        if pair is not None and pair[0] > pair[1]:
            raise InputError(f"{flag} {pair[0]},{pair[1]}: a numerator degree above the "
                             "denominator's is an improper (non-causal) model with no filter")
    if args.nperseg < 16:
        raise InputError(f"--nperseg {args.nperseg}: expected at least 16 samples")
    command, accel, fs, source = _read(args)
    for what, x, col in (("command", command, 1 if args.preset else args.input_column),
                         ("HMD acceleration", accel, 2 if args.preset else args.output_column)):
        if not np.any(x):
            raise InputError(f"{args.data}: column {col} (the {what}) is zero in every sample: "
                             "nothing to fit")
    if args.nperseg > command.size:
        raise InputError(f"--nperseg {args.nperseg} exceeds the record's {command.size} samples")
    options = ActuatorFitOptions(order=order, inverse_order=inv_order, band_hz=band,
                                 nperseg=args.nperseg)
    model, frf = fit_actuator(command, accel, fs, options, source=source)
    fwd = model.forward
    if fwd.mag_err_db_max > FIT_MAG_DB_MAX or fwd.phase_err_deg_max > FIT_PHASE_DEG_MAX:
        raise InputError(f"--order {order[0]},{order[1]}: the forward fit misses the measured FRF "
                         f"by {fwd.mag_err_db_max:.3g} dB and {fwd.phase_err_deg_max:.3g} deg "
                         f"(largest in band; at most {FIT_MAG_DB_MAX:g} dB and "
                         f"{FIT_PHASE_DEG_MAX:g} deg are written): lower the orders; nothing "
                         "written")
    out.mkdir(parents=True, exist_ok=True)
    model.save_json(target)
    figure = plot_fit(model, frf, out / "actuator_fit.png")
    fwd, inv = model.forward, model.inverse_measured
    print(f"actuator fit {fs:g} Hz, band {band[0]:g}-{band[1]:g} Hz, "
          f"{model.frf['n_averages']} averages of {model.frf['nperseg']} samples")
    for label, fit in (("forward G", fwd), ("inverse 1/G (fitted)", inv)):
        if fit is None:
            continue
        print(f"  {label} orders {fit.order[0]}/{fit.order[1]}: magnitude error "
              f"{fit.mag_err_db_rms:.2f} dB rms / {fit.mag_err_db_max:.2f} dB max, phase "
              f"{fit.phase_err_deg_rms:.1f} deg rms / {fit.phase_err_deg_max:.1f} deg max, "
              f"{'stable' if fit.stable else 'UNSTABLE poles (applied non-causally)'}")
    prod = model.product_in_band()
    print(f"  G_fit x fitted inverse in band: within {prod['inverse_measured_mag_db_max']:.2f} dB,"
          f" {prod['inverse_measured_phase_deg_max']:.2f} deg of 1; compensator = exact inverse of"
          f" G_fit; lead/tail needed {model.settle_s:.1f} s")
    print(f"wrote {target} and {figure}")
    return 0


def plot_fit(model, frf, path) -> Path:
    """Measured vs fitted inverse FRF (magnitude, phase) and coherence, grey outside the band
    (:func:`shakerdesign.present.actuator_figure.actuator_fit_figure`)."""
    from shakerdesign.present.actuator_figure import actuator_fit_figure

    return actuator_fit_figure(model, frf, path)
