"""The stabilisation diagram of the LSCF estimator and the automatic selection of its poles.

1. the diagram over model orders (:func:`stabilisation_diagram`), with the poles labelled stable
   in frequency, damping and shape (residue vector MAC) against the previous order;
2. automatic selection: the stable poles are grouped by frequency and shape; a group present
   over a large share of the orders is a candidate mode (its median frequency and damping);
3. plausibility: damping positive and below a bound; the mode visible in the coherence; two
   candidates with MAC > 0.9 within a few half-power bandwidths are merged (the more stable
   kept, :func:`merge_twins`); a candidate whose term carries a negligible part of the FRF at
   its own frequency is rejected; at most ``max_modes`` are kept (the strongest);
4. residues by LSFD with the selected poles (:func:`.lscf.lsfd_residues`; mode shapes,
   Eqs. 3.17-3.18) and the fitted model.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.progress import Progress
from shakerdesign.fe_update.frf import FRFEstimate
from shakerdesign.fe_update.lscf import (
    LSCFNormalEquations,
    LSFDFit,
    frf_weights,
    lscf_normal_equations,
    lsfd_residues,
    pole_freq_damping,
)
from shakerdesign.fe_update.shapes import mac

__all__ = [
    "StabilisationDiagram",
    "StabilityTolerances",
    "stabilisation_diagram",
    "physical_poles",
    "LSCFSettings",
    "Candidate",
    "select_modes",
    "merge_twins",
    "pole_from",
]


def _mac1(a: np.ndarray, b: np.ndarray) -> float:
    """MAC of two shape vectors (:func:`.shapes.mac`), a number."""
    return float(mac(a, b)[0, 0])


@dataclass(frozen=True)
class StabilityTolerances:
    """When a pole is stable between consecutive orders, and which poles are drawn.

    ``freq`` and ``damping``: relative change allowed in frequency and damping ratio; ``mac``:
    the least MAC of the pole's residue vector with the previous order's; ``max_damping``: poles
    with a larger damping ratio are not drawn.
    """

    freq: float = 0.01
    damping: float = 0.05
    mac: float = 0.98
    max_damping: float = 0.2


@dataclass
class StabilisationDiagram:
    """Poles of every model order with their stability labels.

    For each order, ``freq_hz``, ``damping_ratio``, ``shapes`` (complex, n_out per pole) and
    ``label`` (``"o"`` new, ``"f"`` stable frequency, ``"d"`` frequency and damping, ``"v"``
    frequency and shape, ``"s"`` all three), compared with the previous order.
    """

    orders: list[int]
    freq_hz: list[np.ndarray]
    damping_ratio: list[np.ndarray]
    shapes: list[np.ndarray]
    label: list[list[str]]
    band_hz: tuple[float, float]
    tol_freq: float
    tol_damping: float
    tol_mac: float
    poles: list[np.ndarray] = field(default_factory=list)

    def stable_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(order, frequency Hz, damping ratio, index within its order) of every "s" pole."""
        out_n, out_f, out_z, out_i = [], [], [], []
        for n, f, z, lab in zip(self.orders, self.freq_hz, self.damping_ratio, self.label,
                                strict=True):
            for i, code in enumerate(lab):
                if code == "s":
                    out_n.append(n)
                    out_f.append(f[i])
                    out_z.append(z[i])
                    out_i.append(i)
        return (np.array(out_n, dtype=int), np.array(out_f), np.array(out_z),
                np.array(out_i, dtype=int))

    def to_dict(self) -> dict:
        return {
            "orders": list(self.orders),
            "band_hz": list(self.band_hz),
            "tolerances": {"freq_rel": self.tol_freq, "damping_rel": self.tol_damping,
                           "mac_min": self.tol_mac},
            "poles": [
                {"order": n, "freq_hz": f.tolist(), "damping_ratio": z.tolist(), "label": lab}
                for n, f, z, lab in zip(self.orders, self.freq_hz, self.damping_ratio,
                                        self.label, strict=True)
            ],
        }



def physical_poles(lam: np.ndarray, band_hz: tuple[float, float], max_damping: float):
    """Indices of the upper-half-plane, stable, under-damped poles inside ``band_hz``."""
    f, z = pole_freq_damping(lam)
    ok = (lam.imag > 0) & (lam.real < 0) & (z < max_damping)
    ok &= (f >= band_hz[0]) & (f <= band_hz[1]) & np.isfinite(f)
    return np.flatnonzero(ok)



def stabilisation_diagram(
    freq_hz: np.ndarray,
    h: np.ndarray,
    weight: np.ndarray,
    *,
    orders: Sequence[int],
    band_hz: tuple[float, float] | None = None,
    tolerances: StabilityTolerances | None = None,
    equations: LSCFNormalEquations | None = None,
) -> StabilisationDiagram:
    """LSCF poles for every order in ``orders`` and their stability labels.

    Parameters
    ----------
    freq_hz : ndarray (n_f,)
        Frequencies of the fitted band, Hz.
    h : ndarray, complex (n_out, n_f)
        Measured FRFs.
    weight : ndarray (n_out, n_f)
        Non-negative weights (see :func:`frf_weights`).
    orders : sequence of int
        Model orders (degree of the common denominator), increasing.
    band_hz : (f_lo, f_hi), optional
        Keep poles in this band (default the data's band).
    tolerances : StabilityTolerances, optional
        Stability tolerances between orders and the largest damping drawn (default
        1 %, 5 %, MAC 0.98, 20 %).
    equations : LSCFNormalEquations, optional
        Precomputed normal equations (of at least ``max(orders)``).

    Returns
    -------
    StabilisationDiagram
    """
    tol = tolerances or StabilityTolerances()
    tol_freq, tol_damping, tol_mac = tol.freq, tol.damping, tol.mac
    orders = sorted(int(n) for n in orders)
    freq = np.asarray(freq_hz, dtype=float)
    band = (float(freq.min()), float(freq.max())) if band_hz is None else band_hz
    eq = equations or lscf_normal_equations(freq, h, weight, max(orders))
    out_f, out_z, out_v, out_l, out_p = [], [], [], [], []
    prev = None
    for n in orders:
        lam, beta, alpha = eq.solve(n)
        keep = physical_poles(lam, band, tol.max_damping)
        lam = lam[keep]
        f, z = pole_freq_damping(lam)
        order_idx = np.argsort(f)
        lam, f, z = lam[order_idx], f[order_idx], z[order_idx]
        zr = np.exp(lam * eq.dt)
        dalpha = np.polyval(np.polyder(alpha[::-1]), zr)
        shapes = np.array([np.polyval(b[::-1], zr) for b in beta]).T / dalpha[:, None]
        labels = []
        for i in range(lam.size):
            code = "o"
            if prev is not None and prev[0].size:
                j = int(np.argmin(np.abs(prev[0] - f[i])))
                if abs(prev[0][j] - f[i]) <= tol_freq * f[i]:
                    stable_z = abs(prev[1][j] - z[i]) <= tol_damping * z[i]
                    stable_v = _mac1(prev[2][j], shapes[i]) >= tol_mac
                    code = "s" if stable_z and stable_v else "d" if stable_z else (
                        "v" if stable_v else "f")
            labels.append(code)
        out_f.append(f)
        out_z.append(z)
        out_v.append(shapes)
        out_l.append(labels)
        out_p.append(lam)
        prev = (f, z, shapes)
    return StabilisationDiagram(orders=orders, freq_hz=out_f, damping_ratio=out_z,
                                shapes=out_v, label=out_l, band_hz=band, tol_freq=tol_freq,
                                tol_damping=tol_damping, tol_mac=tol_mac, poles=out_p)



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
                if _mac1(diagram.shapes[last_k][last_i], shape) >= tol_mac - 0.1:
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
                     * k.freq_hz and _mac1(k.shape, c.shape) > settings.merge_mac), None)
        if twin is None:
            kept.append(c)
            continue
        c.reason = (f"merged into {twin.freq_hz:.4f} Hz (MAC {_mac1(twin.shape, c.shape):.2f}"
                    f", within {settings.merge_bandwidths:g} half-power bandwidths)")
        merged.append(c)
    return kept, merged



def pole_from(freq_hz: float, zeta: float) -> complex:
    """The upper-half-plane pole (rad/s) of a mode of ``freq_hz`` (Hz) and ratio ``zeta``."""
    wn = 2 * np.pi * freq_hz
    return complex(-zeta * wn, wn * np.sqrt(max(1.0 - zeta**2, 0.0)))



def select_modes(
    frf: FRFEstimate,
    band_hz: tuple[float, float],
    settings: LSCFSettings,
    *,
    weight: np.ndarray | None = None,
    progress: Progress | None = None,
) -> tuple[list[Candidate], list[Candidate], StabilisationDiagram, LSFDFit | None]:
    """Stabilisation diagram and automatic selection (steps 1-4 of the module docstring).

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
    progress : Progress, optional
        Where the progress lines go (:mod:`shakerdesign.core.progress`; None: silent).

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
    tolerances = StabilityTolerances(freq=settings.tol_freq, damping=settings.tol_damping,
                                     mac=settings.tol_mac, max_damping=settings.max_damping)
    diagram = stabilisation_diagram(freq, h, w, orders=settings.orders, band_hz=band_hz,
                                    tolerances=tolerances)
    if progress is not None:
        progress.say(f"identify: stabilisation diagram, orders {diagram.orders[0]}-"
                     f"{diagram.orders[-1]}, {freq.size} bins x {h.shape[0]} outputs "
                     f"({time.perf_counter() - t0:.2f} s)")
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

