"""``identify`` and ``update`` subcommands: a white-noise test -> modes.json -> updated model.

Thin shell over :mod:`.identify` and :mod:`.update`: parse, call, print, exit.
"""

from __future__ import annotations

import contextlib
import math
import sys
from pathlib import Path

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.testdata import PRESETS

#: The most bootstrap resamples identify runs (about 17 ms each on the tower's 409.6 s test).
MAX_BOOTSTRAP = 2000

__all__ = ["register"]


def _check_out(out: str, names, force: bool) -> Path:
    """The output folder, refused if it is a file or holds outputs (without --force).

    It is created only when there is something to write, so a refused run leaves nothing.
    """
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise InputError(f"--out {path}: exists and is not a directory")
    clash = [n for n in names if (path / n).exists()]
    # another command's run folder (design, iterate, ...) is not identify's to add to unasked
    clash += [n for n in ("summary.json", "frontier.json") if (path / n).exists()]
    if clash and not force:
        raise InputError(f"--out {path}: {clash[0]} already exists; use --force to overwrite")
    return path


def _drop_stale(out: Path, names, written) -> None:
    """Remove outputs of an earlier run that this run did not write (after --force)."""
    keep = {Path(p).name for p in written}
    for name in names:
        if name not in keep and (out / name).exists():
            (out / name).unlink()


def _parse_column(text: str) -> tuple[str, tuple]:
    """``name:index[:scale[:unit]]`` -> (name, (index, scale, unit)).

    INDEX is a 0-based column number, or for an HDF5 group a dataset name; NAME (and a
    dataset's name) may be a floor channel ``FLOOR:QUANTITY`` (``5:acceleration:3``).
    """
    from shakerdesign.model.plant import QUANTITIES, QUANTITY_ALIASES

    words = set(QUANTITIES) | set(QUANTITY_ALIASES)
    parts: list[str] = []
    for token in text.split(":"):
        if parts and token in words and parts[-1].isdigit():
            parts[-1] = f"{parts[-1]}:{token}"  # FLOOR:QUANTITY is one name
        else:
            parts.append(token)
    if not 2 <= len(parts) <= 4 or not parts[0] or not parts[1]:
        raise InputError(f"--column {text!r}: expected NAME:INDEX[:SCALE[:UNIT]]")
    index: int | str = int(parts[1]) if parts[1].lstrip("-").isdigit() else parts[1]
    try:
        scale = float(parts[2]) if len(parts) > 2 and parts[2] else 1.0
    except ValueError:
        raise InputError(f"--column {text!r}: SCALE must be a number") from None
    unit = parts[3] if len(parts) > 3 else ""
    return parts[0], (index, scale, unit)


def _identify(args) -> int:
    if args.nperseg is not None and args.nperseg < 8:
        raise InputError(f"--nperseg {args.nperseg}: expected at least 8 samples")
    if args.n_modes is not None and args.n_modes < 1:
        raise InputError(f"--n-modes {args.n_modes}: expected at least 1 mode")
    if args.bootstrap < 0:
        raise InputError(f"--bootstrap {args.bootstrap}: expected 0 or more resamples")
    if args.bootstrap > MAX_BOOTSTRAP:  # ~17 ms each on the tower's test: refused, not run
        raise InputError(f"--bootstrap {args.bootstrap}: at most {MAX_BOOTSTRAP} resamples (the "
                         "COV settles within a few hundred)")
    if args.lowpass is not None and not (math.isfinite(args.lowpass) and args.lowpass >= 0):
        raise InputError(f"--lowpass {args.lowpass}: expected a cutoff > 0 Hz (0: none)")
    if args.preset is not None:
        given = [f for f, v in (("--fs", args.fs), ("--column", args.column),
                                ("--delimiter", args.delimiter),
                                ("--skip-header", args.skip_header or None)) if v is not None]
        if given:  # the preset sets the layout: a flag it would ignore is refused, not dropped
            raise InputError(f"{', '.join(given)}: the preset {args.preset} sets the file's "
                             "layout (rate, columns, header); give them without --preset")
    if args.skip_header < 0:
        raise InputError(f"--skip-header {args.skip_header}: expected a number of lines >= 0")
    columns = dict(_parse_column(c) for c in args.column) if args.column else None
    files = list(args.data)
    stems = [Path(f).stem for f in files]
    if len(set(stems)) != len(stems):
        raise InputError(f"DATA: two tests share the name {stems[0]!r}; each test's outputs go "
                         "to DIR/NAME (rename one)")
    with _figure_pool(args) as pool:
        return _identify_tests(args, files, stems, columns, pool)


def _figure_pool(args):
    """Workers for the figures, started now so that they import matplotlib while the tests are
    read and identified (:mod:`shakerdesign.present.pool`); nothing with ``--no-figures``."""
    import os

    if args.no_figures:
        return contextlib.nullcontext(None)
    # The server imports numpy, scipy and matplotlib a second time (about 1.5 s of CPU): that
    # pays only on a core left idle. On a busy machine the figures are drawn here.
    if hasattr(os, "getloadavg") and os.getloadavg()[0] > (os.cpu_count() or 1) - 1:
        return contextlib.nullcontext(None)
    from shakerdesign.present.pool import FigurePool

    return FigurePool(preload="shakerdesign.present._identify_worker")


def _identify_tests(args, files, stems, columns, pool) -> int:
    from shakerdesign.core.progress import Progress
    from shakerdesign.fe_update.identify import (
        IDENTIFY_OUTPUTS,
        IdentifyOptions,
        identify_test,
        load_test,
        save_identification,
    )
    from shakerdesign.fe_update.peaks import parse_band

    tests = [load_test(f, preset=args.preset, fs=args.fs, columns=columns,
                       delimiter=args.delimiter, skip_header=args.skip_header) for f in files]
    model = _reference_model(args.model) if args.model else None
    root = Path(args.out)
    several = len(files) > 1
    outs = [_check_out(str(root / st) if several else args.out, IDENTIFY_OUTPUTS, args.force)
            for st in stems]
    if several:
        _check_out(args.out, ("tests.json",), args.force)
    idents = []
    for (test, settings), out, stem in zip(tests, outs, stems, strict=True):
        f_range = parse_band(args.range) if args.range else settings.get("f_range")
        options = IdentifyOptions(
            input_name=args.input or settings.get("input"),
            outputs=args.outputs.split(",") if args.outputs else settings.get("outputs"),
            lowpass_hz=args.lowpass if args.lowpass is not None else settings.get("lowpass_hz"),
            f_range=f_range, nperseg=args.nperseg, method=args.method,
            n_bootstrap=args.bootstrap, n_modes=args.n_modes,
            bands=[parse_band(b) for b in args.band] if args.band else None, model=model)
        run = identify_test(test, options, progress=Progress(quiet=args.quiet))
        out.mkdir(parents=True, exist_ok=True)
        paths = save_identification(run, out, uff=args.uff, figures=not args.no_figures,
                                    pool=pool)
        _drop_stale(out, IDENTIFY_OUTPUTS, paths)
        ident = run.ident
        if several:
            print(f"test {stem}:")
        _print_modes(ident)
        for line in ident.warnings:
            print(f"warning: {line}", file=sys.stderr)
        for line in ident.cross_check:
            print(f"cross-check: {line}")
        print(f"wrote {', '.join(p.name for p in paths)} in {out} ({run.seconds:.1f} s)")
        idents.append(ident)
    if several:
        _print_matched(idents, stems, root)
    return 0


def _print_matched(idents, names, root: Path) -> None:
    """Several tests: the modes matched across them, their spread, written to tests.json."""
    import json

    from shakerdesign.export.atomic import write_text_atomic
    from shakerdesign.fe_update.multitest import match_tests

    matched = match_tests(idents, names)
    print(f"modes across {len(names)} tests ({', '.join(names)}):")
    for k, m in enumerate(matched, start=1):
        fs, zs = m.spread()
        spread = (f", spread {100 * fs:.2f} % (frequency), {100 * zs:.0f} % (damping)"
                  if m.n_found > 1 else "")
        flag = f"  [{'; '.join(m.flags)}]" if m.flags else ""
        print(f"  mode {k}: {m.mean_freq_hz:.4f} Hz, found in {m.n_found} of {len(names)}"
              f"{spread}{flag}")
    doc = {"tests": list(names), "modes": [m.to_dict() for m in matched]}
    write_text_atomic(root / "tests.json", json.dumps(doc, indent=2) + "\n", force=True)
    print(f"wrote tests.json in {root}")


def _reference_model(spec: str):
    """``--model``: a built-in model name, or an .npz with M and K (as ``update`` writes)."""
    from shakerdesign.model.building import BuildingModel

    if spec == "tower5":
        from shakerdesign.model.tower5 import tower5_model

        return tower5_model()
    path = Path(spec)
    if path.suffix != ".npz" or not path.is_file():
        raise InputError(f"--model {spec}: expected tower5 or an .npz file with M and K")
    import numpy as np

    with np.load(path) as z:
        if "M" not in z or "K" not in z:
            raise InputError(f"--model {spec}: the file has no M and K arrays")
        dofs = z["dofs"].tolist() if "dofs" in z else list(range(1, z["M"].shape[0] + 1))
        return BuildingModel(z["M"], z["K"], None, dofs, name=path.stem)


def _print_modes(ident) -> None:
    """One line per resonance with its status and quality figures (the counted modes numbered
    as modes.json numbers them, a candidate named so), then the counted modes' auto-MAC."""
    import numpy as np

    q = ident.quality
    counted = ident.counted
    for k, m in enumerate(ident.modes):
        name = f"mode {counted.index(k) + 1}" if k in counted else "candidate"
        extra = ""
        if q is not None:
            extra = f", MPC {q.mpc[k]:.2f}, MPD {q.mpd_deg[k]:.0f} deg"
            if q.model_mac is not None and q.model_mode is not None:
                j = q.model_mode[k]
                extra += f", MAC {q.model_mac[k, j - 1]:.2f} vs model mode {j}"
        flag = f"  [{'; '.join(m.flags)}]" if m.flags else ""
        print(f"{name}: {m.natural_freq_hz:.4f} Hz (COV {100 * m.freq_cov:.2f} %), "
              f"damping {100 * m.damping_ratio:.2f} % (COV {100 * m.damping_cov:.1f} %), "
              f"coherence {m.coherence:.2f}, shape COV {m.shape_cov:.3f}{extra}, "
              f"{m.method}{flag}")
    if q is None:
        return
    n_cand = len(ident.modes) - len(counted)
    doubtful = [str(i + 1) for i, k in enumerate(counted) if q.shape_doubts[k]]
    print(f"{q.n_counted} modes counted" + (f", {n_cand} candidate(s) not counted (listed "
                                            "apart in modes.json)" if n_cand else "")
          + (f"; shapes doubtful (not used to update): mode {', '.join(doubtful)}"
             if doubtful else ""))
    for note in q.merged:
        print(f"merged: {note}")
    print("auto-MAC of the counted modes:")
    for row in q.auto_mac[np.ix_(counted, counted)]:
        print("  " + " ".join(f"{v:5.2f}" for v in row))


def _update(args) -> int:
    from shakerdesign.fe_update.changes import MatrixChanges
    from shakerdesign.fe_update.modes_file import read_modes_file
    from shakerdesign.fe_update.update import (
        UPDATE_OUTPUTS,
        CheckedUpdate,
        checked_update,
        counted_modes,
        default_modes,
        save_update,
        select_modes_subset,
    )
    from shakerdesign.model.building import read_model

    initial = read_model(args.mass, args.stiffness, mass_unit=args.mass_unit,
                         stiffness_unit=args.stiffness_unit, name="initial model")
    modes = read_modes_file(args.modes)
    from shakerdesign.fe_update.parametric import (
        ParametricOptions,
        ParametricUpdate,
        parametric_update,
    )

    parametric = args.method == "parametric"
    if args.use_modes:
        try:
            use = [int(t) for t in args.use_modes.split(",")]
        except ValueError:
            raise InputError(f"--use-modes {args.use_modes!r}: expected e.g. 1,2,3") from None
    else:
        use = counted_modes(modes) if parametric else default_modes(modes)
    modes = select_modes_subset(modes, use)
    upd: ParametricUpdate | CheckedUpdate
    if parametric:
        if not args.stiffness_bound > 1:
            raise InputError(f"--stiffness-bound {args.stiffness_bound}: expected a factor > 1")
        if not 0 < args.mass_bound < 1:
            raise InputError(f"--mass-bound {args.mass_bound}: expected 0 < change < 1")
        opts = ParametricOptions(masses=args.masses, damping=args.damping,
                                 stiffness_bound=args.stiffness_bound,
                                 mass_bound=args.mass_bound)
        upd = parametric_update(initial, modes, opts, where=str(args.modes))
    else:
        upd = checked_update(initial, modes, method=args.method, where=str(args.modes))
    out = _check_out(args.out, UPDATE_OUTPUTS, args.force)
    out.mkdir(parents=True, exist_ok=True)
    paths = save_update(upd, out, modes_file=str(args.modes), figure=not args.no_figures)
    _drop_stale(out, UPDATE_OUTPUTS, paths)
    print(f"modes used: {', '.join(map(str, upd.modes_used))}"
          + ("" if args.use_modes else " (chosen from the data: " + (
              "the counted modes; doubtful shapes enter by their frequency only)" if parametric
              else "unflagged, coherent, real)")))
    changes: MatrixChanges | None
    if isinstance(upd, ParametricUpdate):
        print(upd.storey_table())
        print(upd.modes_table())
        for line in upd.notes:
            print(f"note: {line}")
        changes = upd.stiffness_changes
    else:
        _print_baruch(upd)
        changes = upd.changes
    assert changes is not None
    print(changes.table())
    for line in changes.flags:
        print(f"non-physical: {line}")
    print(f"updated frequencies (Hz): "
          f"{', '.join(f'{f:.4f}' for f in upd.natural_freq_hz)}")
    print(f"wrote {out / 'updated_model.npz'}")
    return 0


def _print_baruch(upd) -> None:
    """Baruch / Berman-Nagy: each used mode's match, then the unused modes' predictions."""
    res = upd.result
    for k in range(res.modes_used):
        i0, i1 = res.matched_initial[k], res.matched_updated[k]
        print(f"measured {res.natural_freq_hz_measured[k]:.4f} Hz: initial mode {i0 + 1} "
              f"{res.natural_freq_hz_initial[i0]:.4f} Hz, updated "
              f"{res.natural_freq_hz_updated[i1]:.4f} Hz, MAC {upd.mac_measured[k]:.3f}")
    for r in upd.unused:
        print(f"unused mode {r['mode']} {r['freq_measured_hz']:.4f} Hz: updated model mode "
              f"{r['model_mode']} {r['freq_model_hz']:.4f} Hz "
              f"({100 * r['freq_error']:+.1f} %), MAC {r['mac']:.2f}")


def register(subparsers) -> None:
    """Add the ``identify`` and ``update`` subcommands."""
    p = subparsers.add_parser(
        "identify",
        help="identify modes (frequencies, damping, shapes) from a white-noise test",
        description="Estimate H1 FRFs from one input channel to the floor channels, identify "
        "the modes (LSCF stabilisation diagram with automatic selection, peak picking as a "
        "cross-check) and write DIR/modes.json, DIR/stabilisation.json and figures. DATA: a "
        "text/CSV table with a column map, FILE.h5:/group, a preset layout, or a UFF58 file "
        "(.uff/.unv: time records or FRFs).",
    )
    p.add_argument("data", metavar="DATA", nargs="+", help="test record(s): text/CSV, "
                   "FILE.h5:/group, or UFF58 (.uff/.unv); several tests of one building: each "
                   "to DIR/NAME, the modes matched across them in DIR/tests.json")
    p.add_argument("--preset", choices=sorted(PRESETS), help="a known file layout "
                   "(tower5-whitenoise: 100 Hz, the author's volt factors)")
    p.add_argument("--fs", type=float, metavar="HZ", help="sampling rate, Hz (text tables "
                   "without --preset)")
    p.add_argument("--column", action="append", metavar="NAME:INDEX[:SCALE[:UNIT]]",
                   help="a channel of a DAQ table: 0-based column (or an HDF5 dataset name), "
                   "factor from the stored value (e.g. V) to UNIT, the SI unit (repeat per "
                   "channel)")
    p.add_argument("--delimiter", default=None, help="text delimiter (whitespace if not "
                   "given; ',' for .csv)")
    p.add_argument("--skip-header", type=int, default=0, metavar="N",
                   help="text lines to skip at the top (default 0)")
    p.add_argument("--input", help="input channel name (preset: hmd)")
    p.add_argument("--outputs", help="comma-separated output channels in floor order "
                   "(preset: 1:acceleration..5:acceleration; floorN reads as N:acceleration)")
    p.add_argument("--method", choices=["lscf", "peaks"], default="lscf",
                   help="lscf: stabilisation diagram with automatic selection (default); "
                   "peaks: peak picking with band fits")
    p.add_argument("--band", action="append", metavar="F1-F2",
                   help="one mode per band, Hz (repeat; implies --method peaks)")
    p.add_argument("--range", metavar="F1-F2", help="band searched, Hz (preset: 0.15-8; "
                   "otherwise 0 to fs/2)")
    p.add_argument("--n-modes", type=int, default=None, metavar="N",
                   help="most modes to keep (if not given: one per output channel)")
    p.add_argument("--nperseg", type=int, default=None, metavar="N",
                   help="Welch segment length, samples (default: from the record length and "
                   "the lowest resonance's half-power band, reported)")
    p.add_argument("--model", metavar="tower5|MODEL.npz",
                   help="compare every identified shape with this model's modes (MAC)")
    p.add_argument("--lowpass", type=float, default=None, metavar="HZ",
                   help="zero-phase low-pass cutoff, Hz (preset: 8; 0: none)")
    p.add_argument("--bootstrap", type=int, default=50, metavar="N",
                   help="bootstrap resamples of the Welch segments for the COV (default 50; "
                   "0 skips)")
    p.add_argument("--uff", action="store_true", help="also write DIR/frf.uff (measured and "
                   "fitted FRFs, coherence: UFF58) and DIR/modes.uff (UFF55)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=_identify)

    q = subparsers.add_parser(
        "update",
        help="update a model from measured modes (Baruch, Berman-Nagy, or parametric)",
        description="Baruch & Bar-Itzhack's optimal update (thesis Eqs. 3.15-3.16): the "
        "stiffness closest to the initial one that reproduces the measured modes exactly. "
        "Refused (exit 2, nothing written) when the models fail their checks, the measured "
        "set has duplicate modes or DOFs that are not floors, the units look wrong, or the "
        "updated model does not reproduce the measured modes (MAC < 0.8), moves a floor's "
        "mass by more than 50 %% or a diagonal stiffness by more than 2x. Couplings that "
        "change sign or grow tenfold are flagged. --method parametric fits storey stiffness "
        "factors instead (the model's matrices in storey-drift coordinates, every storey and "
        "its couplings scaled; no coupling changes sign) and reports every mode, used or not.",
    )
    q.add_argument("--mass", required=True, metavar="FILE", help="initial mass matrix file")
    q.add_argument("--stiffness", required=True, metavar="FILE",
                   help="initial stiffness matrix file")
    q.add_argument("--mass-unit", default="kg", help="unit of the mass file: kg or t "
                   "(default kg)")
    q.add_argument("--stiffness-unit", default="N/m", help="unit of the stiffness file: N/m, "
                   "kN/m or MN/m (default N/m)")
    q.add_argument("--modes", required=True, metavar="modes.json",
                   help="measured modes (as identify writes them)")
    q.add_argument("--use-modes", metavar="1,2,3", help="1-based measured modes to use (if "
                   "not given: the unflagged modes with coherence >= 0.3 and real shapes)")
    q.add_argument("--method", choices=["baruch", "berman-nagy", "parametric"],
                   default="baruch",
                   help="baruch: minimum-change stiffness (default); berman-nagy: mass, then "
                   "stiffness; parametric: per-storey stiffness factors (and --masses) fitted "
                   "to the frequencies and MACs within bounds")
    q.add_argument("--masses", action="store_true", help="parametric: also fit floor masses")
    q.add_argument("--damping", action="store_true", help="parametric: give the updated "
                   "model the measured modal damping (written as C in updated_model.npz)")
    q.add_argument("--stiffness-bound", type=float, default=2.0, metavar="FACTOR",
                   help="parametric: accepted storey stiffness factor 1/F..F (default 2)")
    q.add_argument("--mass-bound", type=float, default=0.2, metavar="REL",
                   help="parametric: accepted floor-mass change (default 0.2: +-20 %%)")
    q.add_argument("--no-figures", action="store_true", help="skip DIR/mode_shapes.png")
    q.add_argument("--out", required=True, metavar="DIR", help="output folder")
    q.add_argument("--force", action="store_true", help="overwrite existing outputs")
    q.set_defaults(func=_update)
