"""Identification by LSCF with automatic pole selection, checks and a peak-picking cross-check.

The steps (see :mod:`.lscf` for the estimator):

1. channel check: a channel whose FRF has no coherence anywhere in the band is *dead* and is
   left out (reported by name); one with a coherence far below the others' is *noisy* (kept, its
   weight is already small);
2. the stabilisation diagram over model orders, with the poles labelled stable in frequency,
   damping and shape (residue vector MAC) against the previous order;
3. automatic selection: the stable poles are grouped by frequency and shape; a group present
   over a large share of the orders is a candidate mode (its median frequency and damping);
4. plausibility: damping positive and below a bound; the mode visible in the coherence; two
   candidates with MAC > 0.9 within a few half-power bandwidths are merged (the more stable
   kept); a candidate whose term carries a negligible part of the FRF at its own frequency is
   rejected; at most one mode per measured output is kept (the strongest);
5. residues by LSFD with the selected poles (mode shapes, Eqs. 3.17-3.18) and the fitted model;
6. COV of frequency and damping over a bootstrap of the Welch segments, vectorised: all
   resampled FRFs and their normal equations at once, one small solve per resample;
7. the peak-picking estimate (:func:`.modal_id.identify_modes` with ``method="peaks"``) as a
   cross-check; where the two disagree it is reported, and a resonance the peaks see (with
   coherence) but no stable pole explains is added, flagged as ``peaks`` only.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.frf import FRFEstimate
from shakerdesign.fe_update.lscf import (
    LSCFNormalEquations,
    LSFDFit,
    StabilisationDiagram,
    _mac_vec,
    _pole_props,
    frf_weights,
    lscf_normal_equations,
    lsfd_residues,
    physical_poles,
    stabilisation_diagram,
)

__all__ = [
    "ChannelCheck",
    "check_channels",
    "LSCFSettings",
    "Candidate",
    "select_modes",
    "merge_twins",
    "bootstrap_poles",
    "identify_modes_lscf",
]


@dataclass
class ChannelCheck:
    """Per-output health: median coherence in the band, the verdict and why."""

    name: str
    median_coherence: float
    status: str  # "ok" | "noisy" | "dead"
    why: str = ""

    def to_dict(self) -> dict:
        return {"name": self.name, "median_coherence": self.median_coherence,
                "status": self.status, "why": self.why}


def check_channels(frf: FRFEstimate, band_hz: tuple[float, float], *,
                   power: np.ndarray | None = None, noisy_ratio: float = 0.35,
                   dead_power: float = 1e-6) -> list[ChannelCheck]:
    """Dead and noisy outputs.

    Dead: a power in the band below ``dead_power`` times the median of the outputs' (a cable
    off reads a constant), no finite FRF, or a median coherence below 1.5 / n_averages (noise
    alone gives about 1 / n_averages; not applied when the averaging is unknown). Noisy: a
    median coherence below ``noisy_ratio`` times the best channel's.

    Parameters
    ----------
    frf : FRFEstimate
        The measured FRFs and coherence.
    band_hz : (f_lo, f_hi)
        Band of the check, Hz.
    power : ndarray (n_out,), optional
        Mean output power in the band (from the segment spectra).
    noisy_ratio : float
        Share of the best channel's median coherence below which a channel is noisy.
    dead_power : float
        Share of the median channel power below which a channel is dead.

    Returns
    -------
    list of ChannelCheck
    """
    sel = frf.band(*band_hz)
    coh = np.nan_to_num(frf.coherence[:, sel])
    med = np.median(coh, axis=1)
    h = frf.h1[:, sel]
    flat = ~np.all(np.isfinite(h), axis=1) | np.all(np.abs(np.nan_to_num(h)) == 0, axis=1)
    floor = 1.5 / max(frf.n_averages, 1)
    ref_power = float(np.median(power)) if power is not None else 0.0
    best = float(np.max(med)) if med.size else 0.0
    out = []
    for i, name in enumerate(frf.output_names):
        status, why = "ok", ""
        if power is not None and power[i] < dead_power * ref_power:
            status, why = "dead", (f"power {power[i] / ref_power:.1e} of the median channel's "
                                   "in the band")
        elif flat[i]:
            status, why = "dead", "no finite, non-zero FRF value in the band"
        elif frf.n_averages > 1 and med[i] < floor:
            status, why = "dead", (f"median coherence {med[i]:.3f}, at the level of noise "
                                   f"({floor:.3f} for {frf.n_averages} averages)")
        elif med[i] < noisy_ratio * best:
            status, why = "noisy", (f"median coherence {med[i]:.2f} against {best:.2f} for the "
                                    "best channel")
        out.append(ChannelCheck(name=name, median_coherence=float(med[i]), status=status,
                                why=why))
    return out


@dataclass
class LSCFSettings:
    """Settings of the LSCF identification (frequencies in Hz, ratios not %).

    ``orders``: model orders of the diagram; ``tol_*``: stability tolerances between orders;
    ``max_damping``: plausibility bound; ``min_share``: share of the orders a pole group must
    be stable in to be a mode; ``merge_bandwidths``: two groups with MAC > ``merge_mac`` closer
    than this many half-power bandwidths are one mode; ``min_coherence``: the largest
    coherence over the outputs, averaged over the half-power band, a mode needs to be visible;
    ``min_contribution``: the share of |H| at the mode's frequency its own term must carry.
    """

    orders: Sequence[int] = tuple(range(4, 61, 2))
    tol_freq: float = 0.01
    tol_damping: float = 0.05
    tol_mac: float = 0.98
    max_damping: float = 0.15
    min_share: float = 0.25
    merge_bandwidths: float = 3.0
    merge_mac: float = 0.9
    min_coherence: float = 0.3
    min_contribution: float = 0.25
    max_modes: int | None = None

    def to_dict(self) -> dict:
        return {"orders": [int(n) for n in self.orders], "tol_freq": self.tol_freq,
                "tol_damping": self.tol_damping, "tol_mac": self.tol_mac,
                "max_damping": self.max_damping, "min_share": self.min_share,
                "merge_bandwidths": self.merge_bandwidths, "merge_mac": self.merge_mac,
                "min_coherence": self.min_coherence, "min_contribution": self.min_contribution,
                "max_modes": self.max_modes}


@dataclass
class Candidate:
    """A group of stable poles across orders (one physical mode, if it passes the checks)."""

    freq_hz: float
    damping_ratio: float
    pole: complex
    order: int
    n_stable: int
    shape: np.ndarray
    members: list[tuple[int, int]] = field(default_factory=list)  # (order, index)
    coherence: float = float("nan")
    contribution: float = float("nan")
    reason: str = ""

    def to_dict(self) -> dict:
        return {"freq_hz": self.freq_hz, "damping_ratio": self.damping_ratio,
                "n_stable": self.n_stable, "coherence": self.coherence,
                "contribution": self.contribution, "reason": self.reason}


def _group_stable(diagram: StabilisationDiagram, tol_freq: float, tol_mac: float
                  ) -> list[list[tuple[int, int]]]:
    """Group the "s" poles: sorted by frequency, a pole joins the group whose running median
    frequency is within ``2 tol_freq`` and whose last shape has MAC >= ``tol_mac`` with it."""
    n, f, _, idx = diagram.stable_points()
    order = np.argsort(f)
    groups: list[list[tuple[int, int]]] = []
    centres: list[float] = []
    pos = {nn: k for k, nn in enumerate(diagram.orders)}
    for j in order:
        k = pos[int(n[j])]
        shape = diagram.shapes[k][idx[j]]
        placed = False
        for g, centre in enumerate(centres):
            if abs(f[j] - centre) <= 2 * tol_freq * centre:
                last_k, last_i = pos[groups[g][-1][0]], groups[g][-1][1]
                if _mac_vec(diagram.shapes[last_k][last_i], shape) >= tol_mac - 0.1:
                    groups[g].append((int(n[j]), int(idx[j])))
                    fs = [diagram.freq_hz[pos[a]][b] for a, b in groups[g]]
                    centres[g] = float(np.median(fs))
                    placed = True
                    break
        if not placed:
            groups.append([(int(n[j]), int(idx[j]))])
            centres.append(float(f[j]))
    return groups


def _candidate(diagram: StabilisationDiagram, members) -> Candidate:
    pos = {nn: k for k, nn in enumerate(diagram.orders)}
    fs = np.array([diagram.freq_hz[pos[a]][b] for a, b in members])
    zs = np.array([diagram.damping_ratio[pos[a]][b] for a, b in members])
    # Representative: the member closest to the group's median frequency and damping.
    f_med, z_med = float(np.median(fs)), float(np.median(zs))
    score = np.abs(fs - f_med) / f_med + np.abs(zs - z_med) / max(z_med, 1e-6)
    a, b = members[int(np.argmin(score))]
    k = pos[a]
    return Candidate(freq_hz=f_med, damping_ratio=z_med, pole=complex(diagram.poles[k][b]),
                     order=int(a), n_stable=len(members), shape=diagram.shapes[k][b],
                     members=list(members))


def merge_twins(candidates: Sequence[Candidate], settings: LSCFSettings
                ) -> tuple[list[Candidate], list[Candidate]]:
    """One mode where two candidates are one: shapes with MAC > ``merge_mac`` and frequencies
    within ``merge_bandwidths`` half-power bandwidths (2 zeta f) of each other.

    The candidate stable over more orders is kept; the other is returned with its ``reason``.
    Returns (kept, merged).
    """
    kept: list[Candidate] = []
    merged: list[Candidate] = []
    for c in sorted(candidates, key=lambda c: -c.n_stable):
        twin = next((k for k in kept if abs(k.freq_hz - c.freq_hz)
                     <= settings.merge_bandwidths * 2 * max(k.damping_ratio, c.damping_ratio)
                     * k.freq_hz and _mac_vec(k.shape, c.shape) > settings.merge_mac), None)
        if twin is None:
            kept.append(c)
            continue
        c.reason = (f"merged into {twin.freq_hz:.4f} Hz (MAC {_mac_vec(twin.shape, c.shape):.2f}"
                    f", within {settings.merge_bandwidths:g} half-power bandwidths)")
        merged.append(c)
    return kept, merged


def _pole(freq_hz: float, zeta: float) -> complex:
    wn = 2 * np.pi * freq_hz
    return complex(-zeta * wn, wn * np.sqrt(max(1.0 - zeta**2, 0.0)))


def select_modes(
    frf: FRFEstimate,
    band_hz: tuple[float, float],
    settings: LSCFSettings,
    *,
    weight: np.ndarray | None = None,
    progress: bool = False,
) -> tuple[list[Candidate], list[Candidate], StabilisationDiagram, LSFDFit | None]:
    """Stabilisation diagram and automatic selection (steps 2-5 of the module docstring).

    Parameters
    ----------
    frf : FRFEstimate
        Measured FRFs (dead channels already left out).
    band_hz : (f_lo, f_hi)
        Fitted band, Hz.
    settings : LSCFSettings
        Orders, tolerances and plausibility bounds.
    weight : ndarray (n_out, n_freq), optional
        Weights over the whole grid (default :func:`.lscf.frf_weights`).
    progress : bool
        A progress line on stderr.

    Returns
    -------
    (accepted, rejected, diagram, fit)
        The accepted candidates (increasing frequency), the rejected ones (with their
        ``reason``), the diagram and the LSFD fit of the accepted poles over the band.
    """
    sel = frf.band(*band_hz) & (frf.freq > 0)
    if np.count_nonzero(sel) < 8:
        raise InputError(f"band {band_hz[0]}-{band_hz[1]} Hz holds {np.count_nonzero(sel)} "
                         "frequency bins; widen it or raise nperseg")
    freq = frf.freq[sel]
    h = frf.h1[:, sel]
    coh = np.nan_to_num(frf.coherence[:, sel])
    w = frf_weights(coh, h, frf.n_averages) if weight is None else weight[:, sel]
    t0 = time.perf_counter()
    diagram = stabilisation_diagram(freq, h, w, orders=settings.orders, band_hz=band_hz,
                                    tol_freq=settings.tol_freq,
                                    tol_damping=settings.tol_damping, tol_mac=settings.tol_mac,
                                    max_damping=settings.max_damping)
    if progress:
        print(f"identify: stabilisation diagram, orders {diagram.orders[0]}-"
              f"{diagram.orders[-1]}, {freq.size} bins x {h.shape[0]} outputs "
              f"({time.perf_counter() - t0:.2f} s)", file=sys.stderr)
    groups = _group_stable(diagram, settings.tol_freq, settings.tol_mac)
    need = max(3, int(np.ceil(settings.min_share * len(diagram.orders))))
    cands = [_candidate(diagram, g) for g in groups]
    accepted = [c for c in cands if c.n_stable >= need]
    rejected = []
    for c in cands:
        if c.n_stable < need:
            c.reason = f"stable in {c.n_stable} of {len(diagram.orders)} orders (< {need})"
    kept, merged = merge_twins(accepted, settings)
    rejected += merged
    # Plausibility on the fitted model: coherence and contribution at the mode's frequency.
    fit = lsfd_residues(freq, h, w, np.array([c.pole for c in kept])) if kept else None
    final: list[Candidate] = []
    for k, c in enumerate(kept):
        bw = max(c.damping_ratio * c.freq_hz, freq[1] - freq[0])
        near = np.abs(freq - c.freq_hz) <= bw
        c.coherence = float(np.max(np.mean(coh[:, near], axis=1))) if near.any() else 0.0
        assert fit is not None
        term = np.abs(fit.mode_term(k, [c.freq_hz]))[:, 0]
        total = np.abs(fit.evaluate([c.freq_hz]))[:, 0]
        c.contribution = float(np.max(term / np.maximum(total, 1e-300)))
        if not 0 < c.damping_ratio < settings.max_damping:
            c.reason = (f"damping {100 * c.damping_ratio:.2f} % outside "
                        f"0..{100 * settings.max_damping:g} %")
        elif c.coherence < settings.min_coherence:
            c.reason = (f"not visible in the coherence (mean {c.coherence:.2f} over the "
                        f"half-power band < {settings.min_coherence:g})")
        elif c.contribution < settings.min_contribution:
            c.reason = (f"its term carries {100 * c.contribution:.0f} % of |H| at its frequency "
                        f"(< {100 * settings.min_contribution:g} %)")
        if c.reason:
            rejected.append(c)
        else:
            final.append(c)
    limit = settings.max_modes
    if limit is not None and len(final) > limit:
        final.sort(key=lambda c: -c.contribution * c.n_stable)
        for c in final[limit:]:
            c.reason = f"more than {limit} modes (one per output); weakest dropped"
            rejected.append(c)
        final = final[:limit]
    final.sort(key=lambda c: c.freq_hz)
    rejected += [c for c in cands if c.n_stable < need]
    rejected.sort(key=lambda c: c.freq_hz)
    fit = lsfd_residues(freq, h, w, np.array([c.pole for c in final])) if final else None
    return final, rejected, diagram, fit


def bootstrap_poles(spectra, band_hz: tuple[float, float], modes: Sequence[Candidate],
                    n_bootstrap: int, seed: int, settings: LSCFSettings, *,
                    keep: np.ndarray | None = None) -> np.ndarray:
    """Frequency and damping of every mode over a bootstrap of the Welch segments.

    All resampled FRFs and normal equations are built at once; each resample then needs one
    small solve per model order used.

    Parameters
    ----------
    spectra : SegmentSpectra
        The Welch segments.
    band_hz : (f_lo, f_hi)
        Fitted band, Hz.
    modes : sequence of Candidate
        The selected modes (their ``order`` is refitted).
    n_bootstrap : int
        Resamples (segments drawn with replacement).
    seed : int
        Random seed.
    settings : LSCFSettings
        ``tol_freq`` sets the matching distance (2 tol_freq).
    keep : ndarray of bool, optional
        Outputs to use (dead ones left out).

    Returns
    -------
    ndarray (n_bootstrap, n_modes, 2)
        Frequency (Hz) and damping ratio per resample and mode, NaN where none matched.
    """
    rng = np.random.default_rng(seed)
    n_seg = spectra.n_segments
    counts = np.zeros((n_bootstrap, n_seg))
    for b in range(n_bootstrap):
        np.add.at(counts[b], rng.integers(0, n_seg, n_seg), 1.0)
    sel = (spectra.freq >= band_hz[0]) & (spectra.freq <= band_hz[1]) & (spectra.freq > 0)
    x = spectra.x[:, sel]
    y = spectra.y[:, :, sel] if keep is None else spectra.y[:, keep][:, :, sel]
    sxx = counts @ np.abs(x) ** 2  # (B, f)
    syy = np.einsum("bs,sof->bof", counts, np.abs(y) ** 2)
    sxy = np.einsum("bs,sof->bof", counts, np.conj(x)[:, None, :] * y)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = sxy / sxx[:, None, :]
        coh = np.abs(sxy) ** 2 / (sxx[:, None, :] * syy)
    w = frf_weights(coh, h, n_seg)
    freq = spectra.freq[sel]
    out = np.full((n_bootstrap, len(modes), 2), np.nan)
    orders = sorted({m.order for m in modes})
    eq = lscf_normal_equations(freq, np.nan_to_num(h), w, max(orders))
    for b in range(n_bootstrap):
        eq_b = LSCFNormalEquations(r=eq.r[b], s=eq.s[b], t=eq.t[b], dt=eq.dt,
                                   max_order=eq.max_order)
        for n in orders:
            lam = eq_b.solve(n)[0]
            lam = lam[physical_poles(lam, band_hz, 1.0)]
            f, z = _pole_props(lam)
            for k, m in enumerate(modes):
                if m.order != n or f.size == 0:
                    continue
                j = int(np.argmin(np.abs(f - m.freq_hz)))
                if abs(f[j] - m.freq_hz) <= 2 * settings.tol_freq * m.freq_hz:
                    out[b, k] = (f[j], z[j])
    return out


def _cov(samples: np.ndarray) -> tuple[float, float]:
    """COV (std / mean) of frequency and damping over the resamples that found the mode."""
    ok = np.all(np.isfinite(samples), axis=1)
    if np.count_nonzero(ok) < 3:
        return float("nan"), float("nan")
    arr = samples[ok]
    cov = np.std(arr, axis=0, ddof=1) / np.mean(arr, axis=0)
    return float(cov[0]), float(cov[1])


def _half_power_band(f: float, zeta: float, df: float) -> float:
    return max(2.0 * zeta * f, df)


def identify_modes_lscf(
    spectra,
    *,
    n_modes: int | None = None,
    f_range: tuple[float, float] = (0.15, 8.0),
    n_bootstrap: int = 50,
    seed: int = 0,
    dofs: Sequence | None = None,
    progress: bool = False,
    settings: LSCFSettings | None = None,
):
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
    progress : bool
        Progress lines on stderr.
    settings : LSCFSettings, optional
        Orders, tolerances and plausibility bounds.

    Returns
    -------
    ModalIdentification
        Modes in increasing frequency, with ``diagram``, ``fit`` (LSFD over the band),
        ``channels``, ``rejected`` candidates, ``cross_check`` notes and ``warnings``.
    """
    from shakerdesign.fe_update.modal_id import (
        ModalIdentification,
        ModeEstimate,
        SegmentSpectra,
        _complexity,
        identify_modes_peaks,
        mode_shape_from_residues,
    )

    t0 = time.perf_counter()
    segs = spectra if isinstance(spectra, SegmentSpectra) else None
    frf_all = segs.frf() if segs is not None else spectra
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
    frf = _subset(frf_all, keep)
    dofs_live = [d for d, k in zip(dofs_all, keep, strict=True) if k]
    settings = settings or LSCFSettings()
    if settings.max_modes is None or n_modes is not None:
        settings = replace(settings, max_modes=n_modes or n_out)
    final, rejected, diagram, fit = select_modes(frf, band, settings, progress=progress)
    # Cross-check: peak picking with band fits, one peak per selected mode (or output).
    n_pk = max(len(final), settings.max_modes or 0)
    try:
        peaks = identify_modes_peaks(frf, n_modes=n_pk, f_range=band, n_bootstrap=0,
                                     dofs=dofs_live)
        peak_modes = list(peaks.modes)
    except InputError as exc:
        peak_modes = []
        warnings.append(f"peak-picking cross-check failed: {exc}")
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
    if added and segs is not None and n_bootstrap > 0:
        if progress:
            print(f"identify: bootstrap of the peaks for {len(added)} mode(s) without a stable "
                  "pole", file=sys.stderr)
        # The COV of the modes the peaks supply: the peaks' own bootstrap, those modes only.
        seg_live = SegmentSpectra(freq=segs.freq, x=segs.x, y=segs.y[:, keep], fs=segs.fs,
                                  nperseg=segs.nperseg, input_name=segs.input_name,
                                  output_names=list(frf.output_names))
        boot = identify_modes_peaks(seg_live, n_modes=n_pk, f_range=band,
                                    n_bootstrap=n_bootstrap, seed=seed, dofs=dofs_live,
                                    bootstrap_modes=[j for j, _, _ in added])
        for k, (j, p, vis) in enumerate(added):
            q = boot.modes[j] if j < len(boot.modes) else p
            added[k] = (j, q, vis)
    if added:
        # One LSFD over the band with every kept pole, so that the fitted model and all the
        # shapes come from the same fit.
        sel = frf.band(*band) & (frf.freq > 0)
        poles = [c.pole for c in final] + [_pole(p.natural_freq_hz, p.damping_ratio)
                                           for _, p, _ in added]
        fit = lsfd_residues(frf.freq[sel], frf.h1[:, sel],
                            frf_weights(np.nan_to_num(frf.coherence[:, sel]), frf.h1[:, sel],
                                        frf.n_averages), np.array(poles))
    if not final:
        warnings.append("no pole of the stabilisation diagram is stable over enough orders: "
                        "check that the input channel is the excitation and the outputs "
                        "respond to it; any modes listed come from the peaks alone")
    t1 = time.perf_counter()
    samples = None
    if final and n_bootstrap > 0 and segs is not None:
        samples = bootstrap_poles(segs, band, final, n_bootstrap, seed, settings, keep=keep)
        if progress:
            print(f"identify: bootstrap of {n_bootstrap} resamples of {segs.n_segments} "
                  f"segments ({time.perf_counter() - t1:.2f} s)", file=sys.stderr)
    modes = []
    for k, c in enumerate(final):
        assert fit is not None
        res = fit.residues[:, k]
        fcov, zcov = _cov(samples[:, k]) if samples is not None else (np.nan, np.nan)
        pk = next((p for p in peak_modes
                   if abs(p.natural_freq_hz - c.freq_hz) <= 0.03 * c.freq_hz), None)
        modes.append(ModeEstimate(
            natural_freq_hz=c.freq_hz, damping_ratio=c.damping_ratio,
            mode_shape=mode_shape_from_residues(res), band_hz=band,
            peak_freq_hz=pk.peak_freq_hz if pk else float("nan"),
            halfpower_freq_hz=pk.halfpower_freq_hz if pk else float("nan"),
            halfpower_damping_ratio=pk.halfpower_damping_ratio if pk else float("nan"),
            freq_cov=fcov, damping_cov=zcov, fit_residual=_residual(frf, band, fit),
            complexity=_complexity(res), method="lscf", fit_band_hz=band,
            n_stable=c.n_stable, coherence=c.coherence,
        ))
    for k, (_, p, vis) in enumerate(added, start=len(final)):
        p.flags = ["peaks only: no stable LSCF pole"]
        p.coherence = vis
        if fit is not None:
            p.mode_shape = mode_shape_from_residues(fit.residues[:, k])
            p.complexity = _complexity(fit.residues[:, k])
            p.fit_residual = _residual(frf, band, fit)
        modes.append(p)
    modes.sort(key=lambda m: m.natural_freq_hz)
    if progress:
        print(f"identify: {len(modes)} modes ({len(added)} from the peaks), "
              f"{len(rejected)} pole groups rejected, {time.perf_counter() - t0:.2f} s",
              file=sys.stderr)
    return ModalIdentification(
        modes=modes, dofs=dofs_live, output_names=list(frf.output_names),
        input_name=frf.input_name, nperseg=frf.nperseg, n_averages=frf.n_averages,
        n_bootstrap=int(n_bootstrap), method="lscf", band_hz=band, channels=channels,
        rejected=rejected, cross_check=cross, warnings=warnings, diagram=diagram, fit=fit,
    )


def _residual(frf: FRFEstimate, band, fit: LSFDFit | None) -> float:
    """Coherence-weighted relative RMS misfit of the LSFD model over the band."""
    if fit is None:
        return float("nan")
    sel = frf.band(*band) & (frf.freq > 0)
    h = frf.h1[:, sel]
    w = np.nan_to_num(frf.coherence[:, sel])
    err = np.abs(h - fit.evaluate(frf.freq[sel])) ** 2
    return float(np.sqrt(np.sum(w * err) / max(np.sum(w * np.abs(h) ** 2), 1e-300)))


def _subset(frf: FRFEstimate, keep: np.ndarray) -> FRFEstimate:
    return FRFEstimate(freq=frf.freq, h1=frf.h1[keep], h2=frf.h2[keep],
                       coherence=frf.coherence[keep], nperseg=frf.nperseg,
                       n_averages=frf.n_averages, input_name=frf.input_name,
                       output_names=[n for n, k in zip(frf.output_names, keep, strict=True)
                                     if k],
                       fs=frf.fs, window=frf.window, overlap=frf.overlap)
