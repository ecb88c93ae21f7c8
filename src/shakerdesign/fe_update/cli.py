"""``identify`` and ``update`` subcommands: a white-noise test -> modes.json -> updated model.

Thin shell over :mod:`.testdata`, :mod:`.modal_id` and :mod:`.baruch`: parse, call, write, exit.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from .baruch import UpdateResult, update_model
from .frf import lowpass
from .modal_id import ModalIdentification, identify_modes, parse_band, segment_spectra
from .testdata import PRESETS, read_test_data

__all__ = ["register", "read_modes_file", "plot_identification", "plot_update"]

# Defaults of the tower preset (SOURCE.md): HMD absolute acceleration in, floor accelerations
# out (Fig. 3.20), low-passed at 8 Hz, modes searched between 0.15 and 8 Hz.
PRESET_SETTINGS = {
    "tower5-whitenoise": {
        "input": "hmd",
        "outputs": ["floor1", "floor2", "floor3", "floor4", "floor5"],
        "lowpass_hz": 8.0,
        "f_range": (0.15, 8.0),
    }
}

OUTPUTS_IDENTIFY = ("modes.json", "frf_coherence.png")
OUTPUTS_UPDATE = ("updated_model.npz", "updated_M.txt", "updated_K.txt", "update.json",
                  "mode_shapes.png")


def _prepare_out(out: str, names, force: bool) -> Path:
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise InputError(f"--out {path}: exists and is not a directory")
    clash = [n for n in names if (path / n).exists()]
    if clash and not force:
        raise InputError(f"--out {path}: {clash[0]} already exists; use --force to overwrite")
    path.mkdir(parents=True, exist_ok=True)
    return path


def _parse_column(text: str) -> tuple[str, tuple]:
    """``name:index[:scale[:unit]]`` (0-based index) -> (name, (index, scale, unit))."""
    parts = text.split(":")
    if not 2 <= len(parts) <= 4 or not parts[0]:
        raise InputError(f"--column {text!r}: expected NAME:INDEX[:SCALE[:UNIT]]")
    try:
        index = int(parts[1])
        scale = float(parts[2]) if len(parts) > 2 and parts[2] else 1.0
    except ValueError:
        msg = f"--column {text!r}: INDEX must be an integer and SCALE a number"
        raise InputError(msg) from None
    unit = parts[3] if len(parts) > 3 else ""
    return parts[0], (index, scale, unit)


# --------------------------------------------------------------------------------------------
# identify
# --------------------------------------------------------------------------------------------
def plot_identification(spectra, ident: ModalIdentification, path: Path) -> None:
    """|H1|, phase and coherence of every output with the identified frequencies marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frf = spectra.frf()
    fmax = max(m.band_hz[1] for m in ident.modes) * 1.1
    sel = (frf.freq > 0) & (frf.freq <= fmax)
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for i, name in enumerate(frf.output_names):
        ax[0].semilogy(frf.freq[sel], np.abs(frf.h1[i, sel]), lw=0.9, label=name)
        ax[1].plot(frf.freq[sel], np.degrees(np.angle(frf.h1[i, sel])), lw=0.7)
        ax[2].plot(frf.freq[sel], frf.coherence[i, sel], lw=0.7)
    for k, m in enumerate(ident.modes, start=1):
        for a in ax:
            a.axvline(m.natural_freq_hz, color="k", ls=":", lw=0.8)
        ax[0].annotate(f"{k}: {m.natural_freq_hz:.3f} Hz\nζ={100 * m.damping_ratio:.2f}%",
                       (m.natural_freq_hz, 1.0), xycoords=("data", "axes fraction"),
                       fontsize=7, va="top", ha="left")
    ax[0].set_ylabel(f"|H1| ({frf.input_name} → floor)")
    ax[0].legend(fontsize=7, loc="lower right")
    ax[1].set_ylabel("phase (deg)")
    ax[2].set_ylabel("coherence")
    ax[2].set_xlabel("frequency (Hz)")
    ax[2].set_ylim(0, 1.02)
    fig.suptitle(f"H1 FRFs, nperseg={frf.nperseg}, {frf.n_averages} averages")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _identify(args) -> int:
    if args.preset:
        if args.preset not in PRESETS:
            raise InputError(f"--preset {args.preset!r}; expected one of {', '.join(PRESETS)}")
        record = PRESETS[args.preset](args.data)
        settings = dict(PRESET_SETTINGS.get(args.preset, {}))
    else:
        if not args.column or args.fs is None:
            raise InputError("identify: give --preset, or --fs and one --column per channel")
        columns = dict(_parse_column(c) for c in args.column)
        record = read_test_data(args.data, fs=args.fs, columns=columns,
                                delimiter=args.delimiter, skip_header=args.skip_header)
        settings = {"lowpass_hz": None, "f_range": (0.0, record.fs / 2)}
    input_name = args.input or settings.get("input")
    outputs = args.outputs.split(",") if args.outputs else settings.get("outputs")
    if not input_name or not outputs:
        raise InputError("identify: give --input NAME and --outputs NAME,NAME,... channels")
    lowpass_hz = args.lowpass if args.lowpass is not None else settings.get("lowpass_hz")
    f_range = settings.get("f_range", (0.0, record.fs / 2))
    if args.range:
        f_range = parse_band(args.range)
    x = record.channel(input_name)
    y = np.vstack([record.channel(n) for n in outputs])
    if lowpass_hz:
        x, y = lowpass(x, record.fs, lowpass_hz), lowpass(y, record.fs, lowpass_hz)
    bands = [parse_band(b) for b in args.band] if args.band else None
    spectra = segment_spectra(x, y, record.fs, nperseg=args.nperseg, input_name=input_name,
                              output_names=outputs)
    dofs = [int(n[5:]) if n.startswith("floor") and n[5:].isdigit() else i + 1
            for i, n in enumerate(outputs)]
    ident = identify_modes(spectra, n_modes=args.n_modes, bands=bands, f_range=f_range,
                           fit=args.fit, n_bootstrap=args.bootstrap, dofs=dofs)
    out = _prepare_out(args.out, OUTPUTS_IDENTIFY, args.force)
    doc = ident.to_dict()
    doc["source"] = record.to_dict()["source"]
    doc["lowpass_hz"] = lowpass_hz
    (out / "modes.json").write_text(json.dumps(doc, indent=2) + "\n")
    plot_identification(spectra, ident, out / "frf_coherence.png")
    for k, m in enumerate(ident.modes, start=1):
        print(f"mode {k}: {m.natural_freq_hz:.4f} Hz (COV {100 * m.freq_cov:.2f} %), "
              f"damping {100 * m.damping_ratio:.2f} % (COV {100 * m.damping_cov:.1f} %), "
              f"fit residual {m.fit_residual:.3f}")
    print(f"wrote {out / 'modes.json'}")
    return 0


# --------------------------------------------------------------------------------------------
# modes.json
# --------------------------------------------------------------------------------------------
def read_modes_file(path, n_dofs: int | None = None, use_modes=None) -> dict:
    """Read and validate a ``modes.json`` (as written by ``identify`` or by hand).

    Required keys: ``natural_freq_hz`` (list of positive numbers) and ``mode_shapes`` (one list
    per mode, ``n_dofs`` finite values each, DOF order); optional ``dofs`` (floor labels) and
    ``damping_ratio``. ``use_modes`` (1-based) selects a subset. Returns ``{"freq_hz": (m,),
    "shapes": (n, m), "dofs": [...], "damping_ratio": (m,) or None}``.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: modes file not found")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: expected a JSON object with natural_freq_hz and mode_shapes")
    for key in ("natural_freq_hz", "mode_shapes"):
        if key not in doc:
            raise InputError(f"{path}: missing key {key!r}")
    try:
        freq = np.asarray(doc["natural_freq_hz"], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{path}: 'natural_freq_hz' must be a list of numbers") from None
    if freq.ndim != 1 or freq.size == 0:
        raise InputError(f"{path}: 'natural_freq_hz' must be a non-empty list of numbers")
    for k, f in enumerate(freq):
        if not np.isfinite(f) or f <= 0:
            raise InputError(f"{path}: 'natural_freq_hz'[{k}] is {f}; expected a finite "
                             "frequency > 0 Hz")
    shapes = doc["mode_shapes"]
    if not isinstance(shapes, list) or len(shapes) != freq.size:
        n = len(shapes) if isinstance(shapes, list) else "no"
        raise InputError(f"{path}: 'mode_shapes' has {n} modes but 'natural_freq_hz' has "
                         f"{freq.size}; expected one shape list per frequency")
    rows = []
    for k, shape in enumerate(shapes):
        try:
            arr = np.asarray(shape, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{path}: 'mode_shapes'[{k}] must be a list of numbers") from None
        if arr.ndim != 1:
            raise InputError(f"{path}: 'mode_shapes'[{k}] must be a flat list (one value a DOF)")
        if n_dofs is not None and arr.size != n_dofs:
            raise InputError(f"{path}: 'mode_shapes'[{k}] has {arr.size} values; the model has "
                             f"{n_dofs} DOFs")
        if rows and arr.size != rows[0].size:
            raise InputError(f"{path}: 'mode_shapes'[{k}] has {arr.size} values, mode 1 has "
                             f"{rows[0].size}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{path}: 'mode_shapes'[{k}] has a non-finite value")
        if not np.any(arr):
            raise InputError(f"{path}: 'mode_shapes'[{k}] is all zeros")
        rows.append(arr)
    dofs = doc.get("dofs", list(range(1, rows[0].size + 1)))
    if not isinstance(dofs, list) or len(dofs) != rows[0].size:
        raise InputError(f"{path}: 'dofs' must list {rows[0].size} floor labels, one per value")
    zeta = doc.get("damping_ratio")
    if zeta is not None:
        zeta = np.asarray(zeta, dtype=float)
        if zeta.shape != freq.shape or not np.all(np.isfinite(zeta)):
            raise InputError(f"{path}: 'damping_ratio' must have one finite value per mode")
    order = np.arange(freq.size)
    if use_modes is not None:
        order = np.asarray(use_modes, dtype=int) - 1
        if order.size == 0 or np.any(order < 0) or np.any(order >= freq.size):
            raise InputError(f"{path}: modes {list(use_modes)} requested; the file has "
                             f"modes 1..{freq.size}")
    return {
        "freq_hz": freq[order],
        "shapes": np.column_stack(rows)[:, order],
        "dofs": dofs,
        "damping_ratio": None if zeta is None else zeta[order],
        "modes_used": (order + 1).tolist(),
    }


# --------------------------------------------------------------------------------------------
# update
# --------------------------------------------------------------------------------------------
def plot_update(result: UpdateResult, path: Path) -> None:
    """Mode shapes of the initial, measured and updated models (the thesis's Fig. 3.21)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = result.modes_used
    n = result.M.shape[0]
    levels = np.arange(0, n + 1)

    def prep(phi):
        return np.concatenate([[0.0], phi / np.max(np.abs(phi))])

    fig, axes = plt.subplots(1, m, figsize=(2.4 * m + 1, 4.2), sharey=True, squeeze=False)
    for k, ax in enumerate(axes[0]):
        ax.plot(prep(result.mode_shapes_initial[:, k]), levels, "b--o", ms=3, label="initial")
        ax.plot(prep(result.mode_shapes_measured[:, k]), levels, "ko", ms=5, mfc="none",
                label="measured")
        ax.plot(prep(result.mode_shapes_updated[:, k]), levels, "r-x", ms=4, label="updated")
        ax.axvline(0, color="0.7", lw=0.6)
        ax.set_title(f"mode {k + 1}\n{result.natural_freq_hz_updated[k]:.3f} Hz, "
                     f"MAC {result.mac[k, k]:.3f}", fontsize=8)
        ax.set_xlim(-1.15, 1.15)
    axes[0][0].set_ylabel("floor")
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _load_model(args):
    try:
        from ..model import read_matrix
    except ImportError:  # the model module is the lead's; fall back to a plain text reader
        read_matrix = None
    if read_matrix is not None:
        M = read_matrix(args.mass, quantity="mass", unit=args.mass_unit)
        K = read_matrix(args.stiffness, quantity="stiffness", unit=args.stiffness_unit)
    else:  # pragma: no cover
        from ..units import to_si

        M = np.loadtxt(args.mass) * to_si("mass", args.mass_unit, "--mass-unit")
        K = np.loadtxt(args.stiffness) * to_si("stiffness", args.stiffness_unit,
                                               "--stiffness-unit")
    if M.shape != K.shape or M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise InputError(f"{args.stiffness}: shape {K.shape} does not match the mass matrix "
                         f"{M.shape}; expected both square and equal")
    return M, K


def _update(args) -> int:
    M_a, K_a = _load_model(args)
    use = None
    if args.use_modes:
        try:
            use = [int(t) for t in args.use_modes.split(",")]
        except ValueError:
            raise InputError(f"--use-modes {args.use_modes!r}: expected e.g. 1,2,3") from None
    modes = read_modes_file(args.modes, n_dofs=M_a.shape[0], use_modes=use)
    result = update_model(K_a, M_a, modes["shapes"], modes["freq_hz"], method=args.method,
                          dofs=modes["dofs"])
    out = _prepare_out(args.out, OUTPUTS_UPDATE, args.force)
    np.savez(out / "updated_model.npz", M=result.M, K=result.K, dofs=np.asarray(result.dofs))
    np.savetxt(out / "updated_M.txt", result.M, fmt="%.10e", header="updated mass matrix, kg")
    np.savetxt(out / "updated_K.txt", result.K, fmt="%.10e",
               header="updated stiffness matrix, N/m")
    doc = result.to_dict()
    doc["modes_used"] = modes["modes_used"]
    doc["modes_file"] = str(args.modes)
    (out / "update.json").write_text(json.dumps(doc, indent=2) + "\n")
    plot_update(result, out / "mode_shapes.png")
    for k in range(result.M.shape[0]):
        meas = (f"{result.natural_freq_hz_measured[k]:.4f}" if k < result.modes_used
                else "   -  ")
        mac_k = f"{result.mac[k, k]:.3f}" if k < result.modes_used else "  -  "
        print(f"mode {k + 1}: initial {result.natural_freq_hz_initial[k]:.4f} Hz, measured "
              f"{meas}, updated {result.natural_freq_hz_updated[k]:.4f} Hz, MAC {mac_k}")
    print(f"wrote {out / 'updated_model.npz'}")
    return 0


def register(subparsers) -> None:
    """Add the ``identify`` and ``update`` subcommands."""
    p = subparsers.add_parser(
        "identify",
        help="identify modes (frequencies, damping, shapes) from a white-noise test",
        description="Estimate H1 FRFs from one input channel to the floor channels, pick the "
        "resonances, fit them (rational fraction) and write DIR/modes.json and FRF/coherence "
        "figures.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("data", metavar="DATA", help="test record (text/CSV, or FILE.h5:/group)")
    p.add_argument("--preset", choices=sorted(PRESETS), help="a known file layout")
    p.add_argument("--fs", type=float, help="sampling rate, Hz (without --preset)")
    p.add_argument("--column", action="append", metavar="NAME:INDEX[:SCALE[:UNIT]]",
                   help="a channel: 0-based column, factor to SI, unit (repeat)")
    p.add_argument("--delimiter", default=None, help="text delimiter (default whitespace)")
    p.add_argument("--skip-header", type=int, default=0, help="header lines to skip")
    p.add_argument("--input", help="input channel name (preset: hmd)")
    p.add_argument("--outputs", help="comma-separated output channels in DOF order")
    p.add_argument("--band", action="append", metavar="F1-F2",
                   help="one mode per band, Hz (repeat); default: automatic peak picking")
    p.add_argument("--range", metavar="F1-F2", help="automatic search range, Hz "
                   "(preset: 0.15-8)")
    p.add_argument("--n-modes", type=int, default=None,
                   help="modes to pick automatically (default: one per output)")
    p.add_argument("--nperseg", type=int, default=8192, help="Welch segment length")
    p.add_argument("--lowpass", type=float, default=None, help="low-pass cutoff, Hz "
                   "(preset: 8)")
    p.add_argument("--fit", choices=["mdof", "sdof"], default="mdof",
                   help="fit each mode with its neighbours (mdof) or alone (sdof)")
    p.add_argument("--bootstrap", type=int, default=50,
                   help="bootstrap resamples of the segments for the COV")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=_identify)

    q = subparsers.add_parser(
        "update",
        help="update a model's stiffness (Baruch) or mass (Berman-Nagy) from measured modes",
        description="Baruch & Bar-Itzhack's optimal update (thesis Eqs. 3.15-3.16): the "
        "stiffness closest to the initial one that reproduces the measured modes exactly.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    q.add_argument("--mass", required=True, metavar="F", help="initial mass matrix file")
    q.add_argument("--stiffness", required=True, metavar="F", help="initial stiffness file")
    q.add_argument("--mass-unit", default="kg", help="unit of the mass file (kg, t)")
    q.add_argument("--stiffness-unit", default="N/m", help="unit of the stiffness file")
    q.add_argument("--modes", required=True, metavar="modes.json")
    q.add_argument("--use-modes", metavar="1,2,3", help="measured modes to use (default all)")
    q.add_argument("--method", choices=["baruch", "berman-nagy"], default="baruch")
    q.add_argument("--out", required=True, metavar="DIR")
    q.add_argument("--force", action="store_true", help="overwrite existing outputs")
    q.set_defaults(func=_update)
