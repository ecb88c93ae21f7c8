"""Universal File Format (UFF) input and output through pyuff (the optional extra ``uff``).

- dataset 58 (ASCII) and 58b (binary): time records (function type 1) are read as a
  :class:`.testdata.TestRecord`; FRFs (type 4), with coherence sets (type 6) when the file has
  them, as an :class:`.frf.FRFEstimate`;
- measured and fitted FRFs are written as dataset 58 (type 4) and coherence as type 6, one set
  per output, the input as the reference;
- identified modes are written as dataset 55 (modal data: real normal modes, one set per mode,
  frequency and damping in the header, the shape as the x-component of each floor's node; 6
  significant digits, E13.5).

Precision of the format: ASCII 58 as pyuff writes it has ordinates with 12 significant digits
(E20.11) and the abscissa minimum and increment of an even spacing with 6 (E13.5), so an ASCII
round trip is exact to 5e-12 relative in the values and about 5e-6 relative in the frequency
grid. Files are
written in ASCII: pyuff 2.5's binary (58b) writer produces files its own reader does not read
back, so 58b is supported for reading (files from acquisition systems) only.
Nodes are the floor numbers; direction 1 (x) is the tested direction.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.export.atomic import write_atomic
from shakerdesign.fe_update.frf import FRFEstimate
from shakerdesign.fe_update.testdata import TestRecord, floor_channel

__all__ = ["read_uff58", "write_uff58_frf", "write_uff58_records", "write_uff55_modes",
           "write_identification_uff"]

# UFF specific data types (record 8-11, field 1) -> SI unit of our channels.
_SPEC_UNITS = {0: "", 1: "", 2: "m", 3: "N", 8: "m", 9: "N", 11: "m/s", 12: "m/s^2", 13: "N"}
_UNIT_SPEC = {"m": 8, "m/s": 11, "m/s^2": 12, "N": 13}
_FUNC_TIME, _FUNC_FRF, _FUNC_COH = 1, 4, 6


def _pyuff():
    try:
        import pyuff
    except ImportError:
        raise InputError("UFF files need pyuff: pip install 'shakerdesign[uff]'") from None
    return pyuff


def _read_sets(path: Path) -> list[dict]:
    pyuff = _pyuff()
    if not path.exists():
        raise InputError(f"{path}: file not found")
    try:
        uff = pyuff.UFF(str(path))
        types = list(uff.get_set_types())
        sets = [uff.read_sets(i) for i, t in enumerate(types) if int(t) == 58]
    except Exception as exc:  # pyuff raises bare Exceptions on malformed files
        raise InputError(f"{path}: not a readable UFF file ({exc})") from None
    if not sets:
        raise InputError(f"{path}: no dataset 58 (function at a node) in the file")
    return sets


def _name(s: dict) -> str:
    name = str(s.get("rsp_ent_name", "")).strip()
    if name and name.upper() != "NONE":
        return floor_channel(name)  # the field keeps 10 characters: 5:accelera
    return f"node{int(s.get('rsp_node', 0))}:{int(s.get('rsp_dir', 0))}"


def read_uff58(path) -> TestRecord | FRFEstimate:
    """Read the dataset-58 functions of a UFF file (ASCII or binary 58b).

    All time records (function type 1) -> a :class:`TestRecord` (one channel per set, named
    by the response entity name, or ``node<N>:<dir>``; evenly sampled, common rate and length
    required). Otherwise all FRFs (type 4) with one reference -> an :class:`FRFEstimate`
    (coherence from the type-6 sets of the same response, else 1, noted in ``input_name``).
    """
    path = Path(path)
    sets = _read_sets(path)
    kinds = {int(s.get("func_type", 0)) for s in sets}
    if _FUNC_TIME in kinds:
        rows, names, units, rates, lengths = [], [], [], set(), set()
        for k, s in enumerate(sets):
            if int(s["func_type"]) != _FUNC_TIME:
                continue
            x = np.asarray(s["x"], dtype=float)
            if x.size < 2 or not np.allclose(np.diff(x), x[1] - x[0], rtol=1e-4):
                raise InputError(f"{path}: set {k + 1} ({_name(s)}): time record is not evenly "
                                 "sampled")
            rates.add(round(1.0 / (x[1] - x[0]), 6))
            lengths.add(x.size)
            rows.append(np.real(np.asarray(s["data"])))
            names.append(_name(s))
            units.append(_SPEC_UNITS.get(int(s.get("ordinate_spec_data_type", 0)), ""))
        if len(rates) != 1 or len(lengths) != 1:
            raise InputError(f"{path}: time records with different rates {sorted(rates)} Hz or "
                             f"lengths {sorted(lengths)}; expected one common sampling")
        if len(set(names)) != len(names):
            raise InputError(f"{path}: duplicate channel names {names}")
        return TestRecord(data=np.vstack(rows), fs=float(rates.pop()), channels=names,
                          units=units, source={"path": str(path), "format": "uff58",
                                               "channels": names})
    frfs = [s for s in sets if int(s.get("func_type", 0)) == _FUNC_FRF]
    if not frfs:
        raise InputError(f"{path}: no time records (type 1) or FRFs (type 4) among the "
                         f"dataset-58 sets (types {sorted(kinds)})")
    refs = {(int(s["ref_node"]), int(s["ref_dir"])) for s in frfs}
    if len(refs) != 1:
        raise InputError(f"{path}: FRFs from {len(refs)} references {sorted(refs)}; expected "
                         "one input")
    freq = np.asarray(frfs[0]["x"], dtype=float)
    for s in frfs[1:]:
        if np.asarray(s["x"]).shape != freq.shape or not np.allclose(s["x"], freq, rtol=1e-9):
            raise InputError(f"{path}: FRF {_name(s)} has another frequency grid than "
                             f"{_name(frfs[0])}")
    names = [_name(s) for s in frfs]
    h = np.vstack([np.asarray(s["data"], dtype=complex) for s in frfs])
    coh_sets = {(int(s["rsp_node"]), int(s["rsp_dir"])): np.real(np.asarray(s["data"]))
                for s in sets if int(s.get("func_type", 0)) == _FUNC_COH}
    keys = [(int(s["rsp_node"]), int(s["rsp_dir"])) for s in frfs]
    have = all(k in coh_sets and coh_sets[k].shape == freq.shape for k in keys)
    coh = np.vstack([coh_sets[k] for k in keys]) if have else np.ones(h.shape)
    ref = str(frfs[0].get("ref_ent_name", "")).strip() or "input"
    # Written by us, id3 says "nperseg N, K averages"; otherwise the averaging is unknown (1).
    words = str(frfs[0].get("id3", "")).replace(",", " ").split()
    n_avg = int(words[words.index("averages") - 1]) if "averages" in words and \
        words[words.index("averages") - 1].isdigit() else 1
    df = float(freq[1] - freq[0]) if freq.size > 1 else float("nan")
    return FRFEstimate(freq=freq, h1=h, h2=h.copy(), coherence=np.clip(coh, 0.0, 1.0),
                       nperseg=int(round(2 * (freq.size - 1))) if freq.size > 1 else 0,
                       n_averages=n_avg,
                       input_name=ref if have else f"{ref} (no coherence in file)",
                       output_names=names, fs=2 * float(freq[-1]) if np.isfinite(df) else
                       float("nan"))


def _node(name: str, default: int) -> int:
    digits = "".join(ch for ch in name if ch.isdigit())
    return int(digits) if digits else default


def _atomic_write(path: Path, sets: list[dict]) -> Path:
    pyuff = _pyuff()

    def write(tmp: Path) -> None:
        tmp.unlink()  # a new file for pyuff, which would otherwise parse the empty one first
        pyuff.UFF(str(tmp)).write_sets(sets, mode="overwrite")

    return write_atomic(path, write, force=True)


def write_uff58_frf(path, frf: FRFEstimate, *,
                    fitted: np.ndarray | None = None, input_node: int = 0) -> Path:
    """FRFs (type 4) and coherence (type 6) of every output as ASCII dataset 58.

    ``fitted`` (n_out, n_f), optional: the fitted model's FRFs, written as more type-4 sets
    with ``id2 = "fitted"`` (the measured ones have ``id2 = "measured"``). Nodes are the floor
    numbers found in the output names; ``input_node`` the reference's node.
    """
    pyuff = _pyuff()
    freq = np.asarray(frf.freq, dtype=float)
    sets = []
    common = dict(binary=0, ref_node=int(input_node), ref_dir=1,
                  ref_ent_name=str(frf.input_name)[:10], x=freq, abscissa_spacing=1,
                  abscissa_spec_data_type=18, id1="shakerdesign FRF",
                  id3=f"nperseg {frf.nperseg}, {frf.n_averages} averages")
    for i, name in enumerate(frf.output_names):
        node = _node(name, i + 1)
        base = dict(common, rsp_node=node, rsp_dir=1, rsp_ent_name=str(name)[:10])
        sets.append(pyuff.prepare_58(func_type=_FUNC_FRF, data=np.asarray(frf.h1[i], complex),
                                     id2="measured", ordinate_spec_data_type=12,
                                     orddenom_spec_data_type=12, **base))
        sets.append(pyuff.prepare_58(func_type=_FUNC_COH,
                                     data=np.asarray(frf.coherence[i], float), id2="coherence",
                                     ordinate_spec_data_type=0, orddenom_spec_data_type=0,
                                     **base))
        if fitted is not None:
            sets.append(pyuff.prepare_58(func_type=_FUNC_FRF,
                                         data=np.asarray(fitted[i], complex), id2="fitted",
                                         ordinate_spec_data_type=12,
                                         orddenom_spec_data_type=12, **base))
    return _atomic_write(Path(path), sets)


def write_uff58_records(path, record: TestRecord) -> Path:
    """Every channel of a test record as an ASCII dataset-58 time response (type 1)."""
    pyuff = _pyuff()
    t = record.time
    sets = []
    for i, (name, unit) in enumerate(zip(record.channels, record.units, strict=True)):
        sets.append(pyuff.prepare_58(
            binary=0, func_type=_FUNC_TIME, rsp_node=_node(name, i + 1),
            rsp_dir=1, rsp_ent_name=str(name)[:10], ref_node=0, ref_dir=0,
            ref_ent_name="NONE", data=np.asarray(record.data[i], float), x=t,
            abscissa_spacing=1, abscissa_spec_data_type=17,
            ordinate_spec_data_type=_UNIT_SPEC.get(unit, 0), orddenom_spec_data_type=0,
            id1="shakerdesign record"))
    return _atomic_write(Path(path), sets)


def write_uff55_modes(path, ident) -> Path:
    """Identified modes as dataset 55 (real normal modes; node = floor, x = the shape): the
    counted modes, as ``modes.json`` numbers them (candidates are no modes)."""
    pyuff = _pyuff()
    nodes = np.asarray([int(d) for d in ident.dofs], dtype=int)
    sets = []
    for k, m in enumerate(ident.counted_modes):
        shape = np.asarray(m.mode_shape, dtype=float)
        sets.append(pyuff.prepare_55(
            id1="shakerdesign identified modes", id2=f"mode {k + 1}",
            id3=f"damping ratio {m.damping_ratio:.6g}", id4=f"method {m.method}"[:80],
            id5="NONE", model_type=1, analysis_type=2, data_ch=2, spec_data_type=12,
            data_type=2, n_data_per_node=3, r1=shape, r2=np.zeros_like(shape),
            r3=np.zeros_like(shape), load_case=0, mode_n=k + 1, freq=float(m.natural_freq_hz),
            modal_m=0.0, modal_damp_vis=float(m.damping_ratio), modal_damp_his=0.0,
            node_nums=nodes))
    return _atomic_write(Path(path), sets)


def write_identification_uff(run, out: Path) -> list[Path]:
    """An identification's ``frf.uff`` (measured and fitted FRFs, coherence) and
    ``modes.uff`` in the folder ``out`` (``run``: an ``IdentifyRun``)."""
    ident = run.ident
    paths = []
    fitted = None
    if ident.fit is not None:
        fitted = np.full((len(run.frf.output_names), run.frf.freq.size), np.nan + 0j)
        rows = [run.frf.output_names.index(n) for n in ident.output_names]
        lo, hi = ident.band_hz or (0.0, float(run.frf.freq[-1]))
        ok = (run.frf.freq > 0) & (run.frf.freq >= lo) & (run.frf.freq <= hi)
        grid = np.ix_(np.asarray(rows, dtype=int), np.flatnonzero(ok))
        fitted[grid] = ident.fit.evaluate(run.frf.freq[ok])
        fitted = np.nan_to_num(fitted)
    # The fitted sets are zero outside the fit band (the model is not extrapolated).
    paths.append(write_uff58_frf(out / "frf.uff", run.frf, fitted=fitted))
    if ident.modes:
        paths.append(write_uff55_modes(out / "modes.uff", ident))
    return paths
