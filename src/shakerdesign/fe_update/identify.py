"""Modal identification: the method dispatcher, the LSCF method, and a test file end to end.

:func:`identify_modes` chooses the method: ``"lscf"`` (:func:`identify_modes_lscf`) or
``"peaks"`` (:func:`.peaks.identify_modes_peaks`). The LSCF method, step by step:

1. channel check (:func:`.frf.check_channels`): a channel whose FRF has no coherence anywhere in
   the band is *dead* and is left out (reported by name); one with a coherence far below the
   others' is *noisy* (kept, its weight is already small);
2. the stabilisation diagram, the automatic selection of its stable poles, the plausibility
   checks and the LSFD residues (:func:`.stabilisation.select_modes`);
3. COV of frequency and damping over a bootstrap of the Welch segments, vectorised
   (:func:`.bootstrap.bootstrap_poles`);
4. the peak-picking estimate as a cross-check; where the two disagree it is reported, and a
   resonance the peaks see (with coherence) but no stable pole explains is added, flagged as
   ``peaks`` only; shapes from the residues (Eqs. 3.17-3.18, :mod:`.shapes`).

From a file: :func:`load_test` reads a record (text/CSV with a column map, HDF5, a preset
layout, or UFF58 time records / FRFs); :func:`identify_test` low-passes, builds the Welch
segment spectra and identifies the modes; :func:`save_identification` writes ``modes.json``,
``stabilisation.json``, the figures and, on request, UFF58/55 files.

The column map of a DAQ CSV: one ``NAME:INDEX[:SCALE[:UNIT]]`` per channel (``INDEX`` 0-based,
``SCALE`` the factor from the stored value, e.g. volts, to ``UNIT`` in SI), e.g. ``hmd:1:9.8:
m/s^2``; see :func:`.testdata.read_test_data`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.progress import Progress
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.fe_update.bootstrap import bootstrap_poles, cov_of_found
from shakerdesign.fe_update.estimates import ModalIdentification, ModeEstimate
from shakerdesign.fe_update.frf import (
    FRFEstimate,
    SegmentSpectra,
    check_channels,
    lowest_resonance_hz,
    lowpass,
    segment_spectra,
    subset_outputs,
    welch_settings,
)
from shakerdesign.fe_update.lscf import LSFDFit, frf_weights, lsfd_residues
from shakerdesign.fe_update.peaks import PeakPicking, identify_modes_peaks
from shakerdesign.fe_update.quality import (
    assess_against_model,
    assess_modes_of,
    merge_twins,
    shape_cov_bootstrap,
)
from shakerdesign.fe_update.shapes import mode_complexity, mode_shape_from_residues
from shakerdesign.fe_update.stabilisation import Candidate, LSCFSettings, pole_from, select_modes
from shakerdesign.fe_update.testdata import PRESETS, TestRecord, floor_channel, read_test_data
from shakerdesign.model.building import BuildingModel

__all__ = ["identify_modes", "identify_modes_lscf", "assess_against_model", "PRESET_SETTINGS",
           "IDENTIFY_OUTPUTS", "IdentifyRun", "IdentifyOptions", "load_test", "identify_test",
           "save_identification"]


def identify_modes(
    spectra: SegmentSpectra | FRFEstimate,
    *,
    method: str = "lscf",
    n_modes: int | None = None,
    bands: Sequence[tuple[float, float]] | None = None,
    f_range: tuple[float, float] = (0.15, 8.0),
    n_bootstrap: int = 50,
    seed: int = 0,
    dofs: Sequence | None = None,
    progress: Progress | None = None,
    **options,
) -> ModalIdentification:
    """Identify natural frequencies, damping ratios and mode shapes from measured FRFs.

    Parameters
    ----------
    spectra : SegmentSpectra or FRFEstimate
        Segment spectra (enables the bootstrap COV) or an already averaged FRF.
    method : {"lscf", "peaks"}
        ``"lscf"`` (default): the stabilisation-diagram method (:func:`identify_modes_lscf`)
        with the peak picking as a cross-check; ``"peaks"``: peak picking with band fits
        alone (:func:`.peaks.identify_modes_peaks`; with ``bands`` always this one).
    n_modes : int, optional
        Most modes to keep (default: one per live output).
    bands : list of (f1, f2), optional
        One mode per band (Hz), peak-picking method.
    f_range : (f1, f2)
        Band searched, Hz (the thesis used 0.15-8 Hz).
    n_bootstrap : int
        Bootstrap resamples of the segments for the COV (0 to skip).
    seed : int
        Seed of the bootstrap.
    dofs : sequence, optional
        Floor label of every output.
    progress : Progress, optional
        Where the progress lines go (:mod:`shakerdesign.core.progress`; None: silent).
    **options
        ``settings`` (:class:`.stabilisation.LSCFSettings`) and ``model`` (a
        :class:`~shakerdesign.model.building.BuildingModel` to compare the shapes with,
        :func:`assess_against_model`) for ``"lscf"``; ``half_width``,
        ``fit`` and ``solver`` (:class:`.peaks.PeakPicking`) for ``"peaks"``.

    Returns
    -------
    ModalIdentification

    Notes
    -----
    The front door of the identification: the one function of :mod:`shakerdesign.fe_update`
    with more than eight parameters, every one of them documented here.

    Examples
    --------
    Two modes (1 and 2.5 Hz, 2 % damping) of noise-free FRFs, by peak picking:

    >>> from shakerdesign.fe_update.identify import identify_modes
    >>> from shakerdesign.fe_update.simulated_test import modal_frf
    >>> frf = modal_frf([1.0, 2.5], [0.02, 0.02], [[0.5, 1.0], [1.0, -0.5]])
    >>> ident = identify_modes(frf, method="peaks", f_range=(0.5, 4.0))
    >>> ident.natural_freq_hz.round(3), ident.damping_ratio.round(3)
    (array([1. , 2.5]), array([0.02, 0.02]))
    >>> ident.mode_shapes.round(3)
    array([[ 0.5,  1. ],
           [ 1. , -0.5]])
    """
    if method == "peaks" or bands:
        picking = PeakPicking(n_modes=n_modes, bands=bands, f_range=f_range, **options)
        return identify_modes_peaks(spectra, picking, n_bootstrap=n_bootstrap, seed=seed,
                                    dofs=dofs)
    if method != "lscf":
        raise InputError(f"identification method {method!r}; expected 'lscf' or 'peaks'")
    model = options.pop("model", None)
    ident = identify_modes_lscf(spectra, n_modes=n_modes, f_range=f_range,
                                n_bootstrap=n_bootstrap, seed=seed, dofs=dofs,
                                progress=progress, **options)
    if model is not None:
        assess_against_model(ident, model)
    return ident



def identify_modes_lscf(
    spectra: SegmentSpectra | FRFEstimate,
    *,
    n_modes: int | None = None,
    f_range: tuple[float, float] = (0.15, 8.0),
    n_bootstrap: int = 50,
    seed: int = 0,
    dofs: Sequence | None = None,
    progress: Progress | None = None,
    settings: LSCFSettings | None = None,
) -> ModalIdentification:
    """Identify modes by LSCF with automatic selection, checks and the peaks cross-check.

    Parameters
    ----------
    spectra : SegmentSpectra or FRFEstimate
        Segment spectra (the bootstrap COV needs them) or an averaged FRF.
    n_modes : int, optional
        Most modes to keep (default one per output, dead ones included: a 5-floor
        building has 5 modes whether or not every floor was recorded).
    f_range : (f1, f2)
        Band of the fit, Hz.
    n_bootstrap : int
        Bootstrap resamples of the Welch segments for the COV (0 to skip).
    seed : int
        Bootstrap seed.
    dofs : sequence, optional
        Floor label of every output (default 1..n).
    progress : Progress, optional
        Where the progress lines go (:mod:`shakerdesign.core.progress`; None: silent).
    settings : LSCFSettings, optional
        Orders, tolerances and plausibility bounds.

    Returns
    -------
    ModalIdentification
        Modes in increasing frequency, with their ``quality`` (:mod:`.quality`: status,
        MPC, MPD, auto-MAC; twins merged; against a model:
        :func:`.quality.assess_against_model`), ``diagram``, ``fit`` (LSFD over the band),
        ``channels``, ``rejected`` candidates, ``cross_check`` notes and ``warnings``.
    """
    t0 = time.perf_counter()
    segs = spectra if isinstance(spectra, SegmentSpectra) else None
    frf_all = spectra.frf() if isinstance(spectra, SegmentSpectra) else spectra
    if segs is None:
        n_bootstrap = 0
    n_out = frf_all.h1.shape[0]
    dofs_all = list(dofs) if dofs is not None else list(range(1, n_out + 1))
    if len(dofs_all) != n_out:
        raise InputError(f"identify: {len(dofs_all)} DOF labels for {n_out} outputs")
    df = frf_all.df
    lo = max(float(f_range[0]), 2 * df)
    hi = min(float(f_range[1]), float(frf_all.freq[-1]))
    if not lo < hi:
        raise InputError(f"identify: frequency range {f_range} Hz is empty at df = {df:.4g} Hz")
    band = (lo, hi)
    power = None
    if segs is not None:
        sel = frf_all.band(*band)
        power = np.mean(np.abs(segs.y[:, :, sel]) ** 2, axis=(0, 2))
    channels = check_channels(frf_all, band, power=power)
    warnings = []
    keep = np.array([ch.status != "dead" for ch in channels])
    for ch in channels:
        if ch.status == "dead":
            warnings.append(f"channel {ch.name} is dead ({ch.why}); left out of the fit")
        elif ch.status == "noisy":
            warnings.append(f"channel {ch.name} is noisy ({ch.why}); kept with its low weight")
    if np.count_nonzero(keep) == 0:
        raise InputError("identify: every output channel is dead (no coherence with the input)")
    frf = subset_outputs(frf_all, keep)
    dofs_live = [d for d, k in zip(dofs_all, keep, strict=True) if k]
    settings = settings or LSCFSettings()
    if settings.max_modes is None or n_modes is not None:
        settings = replace(settings, max_modes=n_modes or n_out)
    final, rejected, diagram, fit = select_modes(frf, band, settings, progress=progress)
    # Cross-check: peak picking with band fits, one peak per selected mode (or output).
    n_pk = max(len(final), settings.max_modes or 0)
    try:
        peaks = identify_modes_peaks(frf, PeakPicking(n_modes=n_pk, f_range=band),
                                     n_bootstrap=0, dofs=dofs_live)
        peak_modes = list(peaks.modes)
    except InputError as exc:
        peak_modes = []
        warnings.append(f"peak-picking cross-check failed: {exc}")
    cross, added = _cross_check(final, peak_modes, frf, df, settings)
    peaks_boot = None
    if added and segs is not None and n_bootstrap > 0:
        if progress is not None:
            progress.say(f"identify: bootstrap of the peaks for {len(added)} mode(s) without "
                         "a stable pole")
        # The COV of the modes the peaks supply: the peaks' own bootstrap, those modes only,
        # in a thread beside the poles' bootstrap below (numpy's kernels release the GIL; each
        # bootstrap draws from its own seeded generator, so the numbers do not depend on it).
        seg_live = SegmentSpectra(freq=segs.freq, x=segs.x, y=segs.y[:, keep], fs=segs.fs,
                                  nperseg=segs.nperseg, input_name=segs.input_name,
                                  output_names=list(frf.output_names))
        peaks_boot = _in_thread(identify_modes_peaks, seg_live,
                                PeakPicking(n_modes=n_pk, f_range=band),
                                n_bootstrap=n_bootstrap, seed=seed, dofs=dofs_live,
                                bootstrap_modes=[j for j, _, _ in added])
    t1 = time.perf_counter()
    samples = None
    if final and n_bootstrap > 0 and segs is not None:
        samples = bootstrap_poles(segs, band, final, n_bootstrap, seed, settings, keep=keep)
        if progress is not None:
            progress.say(f"identify: bootstrap of {n_bootstrap} resamples of {segs.n_segments} "
                         f"segments ({time.perf_counter() - t1:.2f} s)")
    if peaks_boot is not None:
        boot = peaks_boot.result()
        for k, (j, p, vis) in enumerate(added):
            q = boot.modes[j] if j < len(boot.modes) else p
            added[k] = (j, q, vis)
    if added:
        # One LSFD over the band with every kept pole, so that the fitted model and all the
        # shapes come from the same fit.
        sel = frf.band(*band) & (frf.freq > 0)
        poles = [c.pole for c in final] + [pole_from(p.natural_freq_hz, p.damping_ratio)
                                           for _, p, _ in added]
        fit = lsfd_residues(frf.freq[sel], frf.h1[:, sel],
                            frf_weights(np.nan_to_num(frf.coherence[:, sel]), frf.h1[:, sel],
                                        frf.n_averages), np.array(poles))
    if not final:
        warnings.append("no pole of the stabilisation diagram is stable over enough orders: "
                        "check that the input channel is the excitation and the outputs "
                        "respond to it; any modes listed come from the peaks alone")
    modes = []
    for k, c in enumerate(final):
        assert fit is not None
        res = fit.residues[:, k]
        fcov, zcov = cov_of_found(samples[:, k]) if samples is not None else (np.nan, np.nan)
        pk = next((p for p in peak_modes
                   if abs(p.natural_freq_hz - c.freq_hz) <= 0.03 * c.freq_hz), None)
        modes.append(ModeEstimate(
            natural_freq_hz=c.freq_hz, damping_ratio=c.damping_ratio,
            mode_shape=mode_shape_from_residues(res), band_hz=band,
            peak_freq_hz=pk.peak_freq_hz if pk else float("nan"),
            halfpower_freq_hz=pk.halfpower_freq_hz if pk else float("nan"),
            halfpower_damping_ratio=pk.halfpower_damping_ratio if pk else float("nan"),
            freq_cov=fcov, damping_cov=zcov, fit_residual=_residual(frf, band, fit),
            complexity=mode_complexity(res), method="lscf", fit_band_hz=band,
            n_stable=c.n_stable, coherence=c.coherence, residues=np.asarray(res),
        ))
    for k, (_, p, vis) in enumerate(added, start=len(final)):
        p.flags = ["peaks only: no stable LSCF pole"]
        p.coherence = vis
        if fit is not None:
            p.mode_shape = mode_shape_from_residues(fit.residues[:, k])
            p.complexity = mode_complexity(fit.residues[:, k])
            p.fit_residual = _residual(frf, band, fit)
            p.residues = np.asarray(fit.residues[:, k])
        modes.append(p)
    modes.sort(key=lambda m: m.natural_freq_hz)
    modes, merged = merge_twins(modes, df)
    if segs is not None and n_bootstrap >= 3 and modes:
        poles = [pole_from(m.natural_freq_hz, m.damping_ratio) for m in modes]
        for m, cov in zip(modes, shape_cov_bootstrap(segs, band, poles, n_bootstrap, seed,
                                                     keep=keep), strict=True):
            m.shape_cov = float(cov)
    quality = assess_modes_of(modes, None, dofs_live)
    quality.merged = merged
    if progress is not None:
        progress.say(f"identify: {len(modes)} modes ({len(added)} from the peaks), "
                     f"{len(rejected)} pole groups rejected, {time.perf_counter() - t0:.2f} s")
    return ModalIdentification(
        modes=modes, dofs=dofs_live, output_names=list(frf.output_names),
        input_name=frf.input_name, nperseg=frf.nperseg, n_averages=frf.n_averages,
        n_bootstrap=int(n_bootstrap), method="lscf", band_hz=band, channels=channels,
        rejected=rejected, cross_check=cross, warnings=warnings, diagram=diagram, fit=fit,
        quality=quality,
    )


def _in_thread(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` started in a thread; its future (``.result()`` re-raises)."""
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(1)
    future = pool.submit(fn, *args, **kwargs)
    pool.shutdown(wait=False)  # returns at once: the thread runs on, then ends
    return future


def _cross_check(final: Sequence[Candidate], peak_modes: Sequence[ModeEstimate],
                 frf: FRFEstimate, df: float, settings: LSCFSettings
                 ) -> tuple[list[str], list[tuple[int, Any, float]]]:
    """Compare the selected poles with the peaks; a coherent, plausible peak no stable pole
    explains is added (within the mode limit). Returns the notes and the added peaks
    ``(index among the peaks, mode, coherence)``."""
    cross: list[str] = []
    matched: set[int] = set()
    for c in final:
        bw = _half_power_band(c.freq_hz, c.damping_ratio, df)
        close = [(abs(p.natural_freq_hz - c.freq_hz), j) for j, p in enumerate(peak_modes)
                 if abs(p.natural_freq_hz - c.freq_hz) <= max(3 * bw, 0.03 * c.freq_hz)]
        if not close:
            cross.append(f"{c.freq_hz:.4f} Hz: no peak of the composite FRF near this pole")
            continue
        j = min(close)[1]
        matched.add(j)
        p = peak_modes[j]
        dfr = (p.natural_freq_hz - c.freq_hz) / c.freq_hz
        dz = (p.damping_ratio - c.damping_ratio) / c.damping_ratio
        if abs(dfr) > 0.01 or not abs(dz) <= 0.5:
            cross.append(f"{c.freq_hz:.4f} Hz: peaks give {p.natural_freq_hz:.4f} Hz "
                         f"({100 * dfr:+.1f} %), damping {100 * p.damping_ratio:.2f} % vs "
                         f"{100 * c.damping_ratio:.2f} %")
    coh = np.nan_to_num(frf.coherence)
    added: list[tuple[int, Any, float]] = []
    for j, p in enumerate(peak_modes):
        if j in matched:
            continue
        near = np.abs(frf.freq - p.natural_freq_hz) <= _half_power_band(
            p.natural_freq_hz, max(p.damping_ratio, 0.0), df)
        vis = float(np.max(np.mean(coh[:, near], axis=1))) if near.any() else 0.0
        # Physical: positive damping below the bound, and a half-power band the frequency
        # resolution can see (a narrower "resonance" is a noise spike or a harmonic).
        plausible = (0 < p.damping_ratio < settings.max_damping
                     and 2 * p.damping_ratio * p.natural_freq_hz >= df)
        if vis >= settings.min_coherence and plausible and (
                settings.max_modes is None or len(final) + len(added) < settings.max_modes):
            added.append((j, p, vis))
            cross.append(f"{p.natural_freq_hz:.4f} Hz: a resonance of the peaks (coherence "
                         f"{vis:.2f}) with no stable LSCF pole; kept from the peaks, flagged")
        else:
            why = f"coherence {vis:.2f}" if vis < settings.min_coherence else (
                f"damping {100 * p.damping_ratio:.2f} %, half-power band "
                f"{2 * p.damping_ratio * p.natural_freq_hz:.3g} Hz at df {df:.3g} Hz"
                if not plausible else "mode limit")
            cross.append(f"{p.natural_freq_hz:.4f} Hz: a peak with no stable LSCF pole, "
                         f"not kept ({why})")
    return cross, added



def _half_power_band(f: float, zeta: float, df: float) -> float:
    return max(2.0 * zeta * f, df)



def _residual(frf: FRFEstimate, band, fit: LSFDFit | None) -> float:
    """Coherence-weighted relative RMS misfit of the LSFD model over the band."""
    if fit is None:
        return float("nan")
    sel = frf.band(*band) & (frf.freq > 0)
    h = frf.h1[:, sel]
    w = np.nan_to_num(frf.coherence[:, sel])
    err = np.abs(h - fit.evaluate(frf.freq[sel])) ** 2
    return float(np.sqrt(np.sum(w * err) / max(np.sum(w * np.abs(h) ** 2), 1e-300)))


# Defaults of the tower preset: HMD absolute acceleration in, floor accelerations out
# (Fig. 3.20), low-passed at 8 Hz, modes searched between 0.15 and 8 Hz.
PRESET_SETTINGS: dict[str, dict] = {
    "tower5-whitenoise": {
        "input": "hmd",
        "outputs": [f"{f}:acceleration" for f in range(1, 6)],
        "lowpass_hz": 8.0,
        "f_range": (0.15, 8.0),
    }
}
#: Where a figure worker finds the identification's figures (:mod:`.figures`).
FIGURE_RENDER = "shakerdesign.fe_update.figures:render_identification_figures"
IDENTIFY_OUTPUTS = ("modes.json", "stabilisation.json", "frf_coherence.png",
                    "stabilisation.png", "frf_fit.png", "mode_shapes.png", "quality.png",
                    "frf.uff",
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
            raise InputError(f"`preset` {preset!r}; expected one of {', '.join(PRESETS)}")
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
    """The floor of each output (its position, 1-based, for a channel that names none)."""
    out = []
    for i, n in enumerate(names):
        floor, _, quantity = floor_channel(n).partition(":")
        out.append(int(floor) if floor.isdigit() and quantity else i + 1)
    return out


@dataclass(frozen=True)
class IdentifyOptions:
    """How :func:`identify_test` turns a test into modes.

    Attributes
    ----------
    input_name : str, optional
        The input channel (records only).
    outputs : sequence of str, optional
        The output channels in DOF order (records only).
    lowpass_hz : float, optional
        Zero-phase low-pass of every channel first, Hz.
    f_range : (f1, f2), optional
        Band searched, Hz (default 0 to fs/2).
    nperseg : int, optional
        Welch segment length, samples (default: :func:`.frf.welch_settings` from the record
        length and the lowest resonance).
    method : {"lscf", "peaks"}
        Identification method (:func:`identify_modes`).
    n_bootstrap : int
        Bootstrap resamples for the COV.
    n_modes : int, optional
        Most modes to keep.
    bands : sequence of (f1, f2), optional
        One mode per band (peaks method).
    seed : int
        Bootstrap seed.
    settings : LSCFSettings, optional
        LSCF orders, tolerances and plausibility bounds.
    model : BuildingModel, optional
        A model to compare every identified shape with (MAC).

    Examples
    --------
    >>> from shakerdesign.fe_update.identify import IdentifyOptions
    >>> IdentifyOptions(input_name="hmd", outputs=("floor1", "floor2"), lowpass_hz=8.0).nperseg
    """

    input_name: str | None = None
    outputs: Sequence[str] | None = None
    lowpass_hz: float | None = None
    f_range: tuple[float, float] | None = None
    nperseg: int | None = None
    method: str = "lscf"
    n_bootstrap: int = 50
    n_modes: int | None = None
    bands: Sequence[tuple[float, float]] | None = None
    seed: int = 0
    settings: LSCFSettings | None = None
    model: BuildingModel | None = None


def identify_test(
    test: TestRecord | FRFEstimate,
    options: IdentifyOptions | None = None,
    *,
    progress: Progress | None = None,
) -> IdentifyRun:
    """Identify the modes of one test (see the module docstring).

    Parameters
    ----------
    test : TestRecord or FRFEstimate
        A time record (input and output channels) or measured FRFs (no bootstrap then).
    options : IdentifyOptions, optional
        Channels, low-pass, band, segments, method and bootstrap (default
        :class:`IdentifyOptions`).
    progress : Progress, optional
        Where the progress lines go (:mod:`shakerdesign.core.progress`; None: silent).

    Returns
    -------
    IdentifyRun

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> from shakerdesign.fe_update.identify import IdentifyOptions, identify_test
    >>> from shakerdesign.fe_update.testdata import TestRecord
    >>> fs, rng = 20.0, np.random.default_rng(0)
    >>> u = rng.standard_normal(8192)
    >>> b, a = signal.iirpeak(1.0, 20.0, fs=fs)  # a resonance at 1 Hz
    >>> rec = TestRecord(data=np.vstack([u, signal.lfilter(b, a, u)]), fs=fs,
    ...                  channels=["hmd", "floor1"], units=["m/s^2"] * 2, source={})
    >>> opts = IdentifyOptions(input_name="hmd", outputs=["floor1"], f_range=(0.3, 3.0),
    ...                        nperseg=1024, method="peaks", n_bootstrap=0)
    >>> run = identify_test(rec, opts)
    >>> [round(float(f), 2) for f in run.ident.natural_freq_hz]
    [1.0]
    """
    o = options or IdentifyOptions()
    input_name, outputs, lowpass_hz, f_range = o.input_name, o.outputs, o.lowpass_hz, o.f_range
    nperseg, method, n_bootstrap, n_modes = o.nperseg, o.method, o.n_bootstrap, o.n_modes
    bands, seed, settings = o.bands, o.seed, o.settings
    t0 = time.perf_counter()
    opts: dict[str, Any] = {}
    if method == "lscf" and not bands:
        opts = {"model": o.model} | ({"settings": settings} if settings is not None else {})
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
    band = f_range or (0.0, test.fs / 2)
    welch = None
    if nperseg is None:
        welch = welch_settings(x.size, test.fs, lowest_resonance_hz(x, y, test.fs, band))
        nperseg = welch.nperseg
    elif nperseg > x.size:
        raise InputError(f"`nperseg` {nperseg}: longer than the record ({x.size} samples)")
    spectra = segment_spectra(x, y, test.fs, nperseg=nperseg, input_name=input_name,
                              output_names=[floor_channel(n) for n in outputs])
    if progress is not None:
        progress.say(f"identify: {spectra.n_segments} Welch segments of {nperseg} samples "
                     f"({time.perf_counter() - t0:.2f} s)")
        if welch is not None:
            progress.say(f"identify: {welch.describe(test.fs)}")
    ident = identify_modes(spectra, method=method, n_modes=n_modes, bands=bands, f_range=band,
                           n_bootstrap=n_bootstrap, seed=seed, dofs=_dofs(outputs),
                           progress=progress, **opts)
    ident.welch = (welch.to_dict() if welch is not None else
                   {"nperseg": nperseg, "overlap": 0.5, "n_averages": spectra.n_segments,
                    "df_hz": test.fs / nperseg, "chosen": "given"})
    return IdentifyRun(ident=ident, frf=spectra.frf(), spectra=spectra, lowpass_hz=lowpass_hz,
                       source=test.to_dict()["source"], seconds=time.perf_counter() - t0)


def save_identification(run: IdentifyRun, out: Path, *, uff: bool = False,
                        figures: bool = True, pool=None) -> list[Path]:
    """Write ``modes.json`` (+ ``stabilisation.json``), the figures and the UFF files.

    Parameters
    ----------
    run : IdentifyRun
        The identification (:func:`identify_test`).
    out : Path
        The folder (it exists).
    uff : bool
        Also ``frf.uff`` (measured and fitted FRFs, coherence) and ``modes.uff``.
    figures : bool
        The PNG figures (:func:`.figures.render_identification_figures`).
    pool : FigurePool, optional
        A figure pool (:class:`shakerdesign.present.pool.FigurePool`) whose workers draw the
        figures while the files are written; default: drawn here, one after the other.

    Returns
    -------
    list of Path
        The files written: the JSON, the figures, then the UFF files.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from shakerdesign.fe_update.identify import IdentifyOptions, identify_test
    >>> from shakerdesign.fe_update.simulated_test import modal_frf
    >>> frf = modal_frf([1.0], [0.02], [[1.0]])
    >>> run = identify_test(frf, IdentifyOptions(f_range=(0.5, 4.0), method="peaks"))
    >>> [p.name for p in save_identification(run, Path(tempfile.mkdtemp()), figures=False)]
    ['modes.json']
    """
    from shakerdesign.fe_update import figures as fig
    from shakerdesign.fe_update.uff import write_identification_uff

    ident = run.ident
    names = fig.identification_figure_names(run) if figures else []
    pending = (pool.submit(run, out, names, render=FIGURE_RENDER)
               if names and pool is not None else None)
    paths = [write_text_atomic(out / "modes.json", json.dumps(run.to_dict(), indent=2) + "\n",
                               force=True)]
    if ident.diagram is not None:
        paths.append(write_text_atomic(out / "stabilisation.json",
                                       json.dumps(ident.diagram.to_dict(), indent=1) + "\n",
                                       force=True))
    uff_paths = write_identification_uff(run, out) if uff else []
    if names:
        paths += (pending.result() if pending is not None
                  else fig.render_identification_figures(run, out, names))
    return paths + uff_paths
