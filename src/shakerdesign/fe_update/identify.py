"""From a test file to identified modes on disk: the library side of ``shakerdesign identify``.

:func:`load_test` reads a record (text/CSV with a column map, HDF5, a preset layout, or UFF58
time records / FRFs); :func:`identify_test` low-passes, builds the Welch segment spectra and
identifies the modes (:func:`.modal_id.identify_modes`); :func:`save_identification` writes
``modes.json``, ``stabilisation.json``, the figures and, on request, UFF58/55 files.

The column map of a DAQ CSV: one ``NAME:INDEX[:SCALE[:UNIT]]`` per channel (``INDEX`` 0-based,
``SCALE`` the factor from the stored value, e.g. volts, to ``UNIT`` in SI), e.g. ``hmd:1:9.8:
m/s^2``; see :func:`.testdata.read_test_data`.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.frf import FRFEstimate, lowpass
from shakerdesign.fe_update.modal_id import (
    ModalIdentification,
    SegmentSpectra,
    identify_modes,
    segment_spectra,
)
from shakerdesign.fe_update.testdata import PRESETS, TestRecord, read_test_data

__all__ = ["PRESET_SETTINGS", "IDENTIFY_OUTPUTS", "IdentifyRun", "load_test", "identify_test",
           "save_identification"]

# Defaults of the tower preset: HMD absolute acceleration in, floor accelerations out
# (Fig. 3.20), low-passed at 8 Hz, modes searched between 0.15 and 8 Hz.
PRESET_SETTINGS: dict[str, dict] = {
    "tower5-whitenoise": {
        "input": "hmd",
        "outputs": ["floor1", "floor2", "floor3", "floor4", "floor5"],
        "lowpass_hz": 8.0,
        "f_range": (0.15, 8.0),
    }
}
IDENTIFY_OUTPUTS = ("modes.json", "stabilisation.json", "frf_coherence.png",
                    "stabilisation.png", "frf_fit.png", "mode_shapes.png", "frf.uff",
                    "modes.uff")
UFF_SUFFIXES = (".uff", ".unv")


def load_test(path, *, preset: str | None = None, fs: float | None = None,
              columns: Mapping | None = None, delimiter: str | None = None,
              skip_header: int = 0) -> tuple[TestRecord | FRFEstimate, dict]:
    """The test in ``path`` and the preset's defaults (input, outputs, low-pass, band).

    UFF files (``.uff``/``.unv``) hold their own channel names and rate; a text or HDF5 table
    needs ``preset``, or ``fs`` and ``columns`` (HDF5 may carry ``fs`` as an attribute).

    Parameters
    ----------
    path : str or Path
        Text/CSV table, ``FILE.h5:/group``, or a UFF file.
    preset : str, optional
        A known layout (:data:`.testdata.PRESETS`).
    fs : float, optional
        Sampling rate, Hz (tables without a preset).
    columns : mapping, optional
        ``{name: (index or dataset, scale to SI, unit)}``.
    delimiter : str, optional
        Text delimiter (whitespace; "," for .csv).
    skip_header : int
        Text lines to skip.

    Returns
    -------
    (TestRecord or FRFEstimate, dict)
        The test and the preset's defaults (empty without a preset).
    """
    path_s = str(path)
    if Path(path_s).suffix.lower() in UFF_SUFFIXES:
        from shakerdesign.fe_update.uff import read_uff58

        return read_uff58(path_s), {}
    if preset:
        if preset not in PRESETS:
            raise InputError(f"--preset {preset!r}; expected one of {', '.join(PRESETS)}")
        return PRESETS[preset](path_s), dict(PRESET_SETTINGS.get(preset, {}))
    if not columns:
        raise InputError(f"{path_s}: give a preset, or the sampling rate and one column per "
                         "channel (NAME:INDEX[:SCALE[:UNIT]])")
    rec = read_test_data(path_s, fs=fs, columns=columns, delimiter=delimiter,
                         skip_header=skip_header)
    return rec, {}


@dataclass
class IdentifyRun:
    """One identification: the modes, the FRF they came from and how it was made."""

    ident: ModalIdentification
    frf: FRFEstimate
    spectra: SegmentSpectra | None
    lowpass_hz: float | None
    source: dict
    seconds: float

    def to_dict(self) -> dict:
        doc = self.ident.to_dict()
        doc["source"] = dict(self.source)
        doc["lowpass_hz"] = self.lowpass_hz
        doc["seconds"] = self.seconds
        return doc


def _dofs(names: Sequence[str]) -> list[int]:
    out = []
    for i, n in enumerate(names):
        digits = "".join(ch for ch in n if ch.isdigit())
        out.append(int(digits) if n.startswith("floor") and digits else i + 1)
    return out


def identify_test(
    test: TestRecord | FRFEstimate,
    *,
    input_name: str | None = None,
    outputs: Sequence[str] | None = None,
    lowpass_hz: float | None = None,
    f_range: tuple[float, float] | None = None,
    nperseg: int = 8192,
    method: str = "lscf",
    n_bootstrap: int = 50,
    n_modes: int | None = None,
    bands: Sequence[tuple[float, float]] | None = None,
    seed: int = 0,
    progress: bool = False,
    settings=None,
) -> IdentifyRun:
    """Identify the modes of one test (see the module docstring).

    Parameters
    ----------
    test : TestRecord or FRFEstimate
        A time record (input and output channels) or measured FRFs (no bootstrap then).
    input_name, outputs : str, sequence of str
        The input channel and the output channels in DOF order (records only).
    lowpass_hz : float, optional
        Zero-phase low-pass of every channel first, Hz.
    f_range : (f1, f2), optional
        Band searched, Hz (default 0 to fs/2).
    nperseg : int
        Welch segment length, samples.
    method : {"lscf", "peaks"}
        Identification method (:func:`.modal_id.identify_modes`).
    n_bootstrap : int
        Bootstrap resamples for the COV.
    n_modes : int, optional
        Most modes to keep.
    bands : list of (f1, f2), optional
        One mode per band (peaks method).
    seed : int
        Bootstrap seed.
    progress : bool
        Progress lines on stderr.
    settings : LSCFSettings, optional
        LSCF orders, tolerances and plausibility bounds.

    Returns
    -------
    IdentifyRun
    """
    t0 = time.perf_counter()
    opts = {"settings": settings} if settings is not None and method == "lscf" else {}
    if isinstance(test, FRFEstimate):
        band = f_range or (0.0, float(test.freq[-1]))
        ident = identify_modes(test, method=method, n_modes=n_modes, bands=bands,
                               f_range=band, n_bootstrap=0, seed=seed,
                               dofs=_dofs(test.output_names), progress=progress, **opts)
        return IdentifyRun(ident=ident, frf=test, spectra=None, lowpass_hz=None,
                           source={"kind": "frf"}, seconds=time.perf_counter() - t0)
    if not input_name or not outputs:
        raise InputError("identify: give the input channel and the output channels "
                         f"(the record has {', '.join(test.channels)})")
    x = test.channel(input_name)
    y = np.vstack([test.channel(n) for n in outputs])
    if lowpass_hz:
        x, y = lowpass(x, test.fs, lowpass_hz), lowpass(y, test.fs, lowpass_hz)
    spectra = segment_spectra(x, y, test.fs, nperseg=nperseg, input_name=input_name,
                              output_names=list(outputs))
    if progress:
        print(f"identify: {spectra.n_segments} Welch segments of {nperseg} samples "
              f"({time.perf_counter() - t0:.2f} s)", file=sys.stderr)
    band = f_range or (0.0, test.fs / 2)
    ident = identify_modes(spectra, method=method, n_modes=n_modes, bands=bands, f_range=band,
                           n_bootstrap=n_bootstrap, seed=seed, dofs=_dofs(outputs),
                           progress=progress, **opts)
    return IdentifyRun(ident=ident, frf=spectra.frf(), spectra=spectra, lowpass_hz=lowpass_hz,
                       source=test.to_dict()["source"], seconds=time.perf_counter() - t0)


def _write_text(path: Path, text: str) -> Path:
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def save_identification(run: IdentifyRun, out: Path, *, uff: bool = False,
                        figures: bool = True) -> list[Path]:
    """Write ``modes.json`` (+ ``stabilisation.json``), the figures and the UFF files."""
    from shakerdesign.fe_update import figures as fig

    ident = run.ident
    paths = [_write_text(out / "modes.json", json.dumps(run.to_dict(), indent=2) + "\n")]
    if ident.diagram is not None:
        paths.append(_write_text(out / "stabilisation.json",
                                 json.dumps(ident.diagram.to_dict(), indent=1) + "\n"))
    if figures:
        source = run.spectra if run.spectra is not None else run.frf
        paths.append(fig.plot_identification(source, ident, out / "frf_coherence.png"))
        if ident.diagram is not None and ident.modes:
            paths.append(fig.plot_stabilisation(ident, run.frf, out / "stabilisation.png"))
            paths.append(fig.plot_fit(ident, run.frf, out / "frf_fit.png"))
        if ident.modes:
            paths.append(fig.plot_mode_shapes(ident, out / "mode_shapes.png"))
    if uff:
        from shakerdesign.fe_update.uff import write_uff55_modes, write_uff58_frf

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
