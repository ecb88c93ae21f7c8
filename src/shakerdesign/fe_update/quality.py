"""What a reviewer checks on identified modes: shape quality, twins, the model's view, counts.

Per mode: the modal phase collinearity (MPC, Pappa et al.: 1 for a real mode) and the mean
phase deviation (MPD, degrees from the best straight line through the complex components,
weighted by their magnitude) of the complex shape (the LSFD residues); the auto-MAC between
identified modes; the MAC against a model's modes when one is given; the bootstrap COV of the
shape (:func:`shape_cov_bootstrap`). :func:`assess_modes` turns them into the mode's status:

- ``"mode"``: a stable pole of the stabilisation diagram; counted;
- ``"candidate"``: a resonance of the peaks no stable pole explains; listed, never counted;
- a counted mode whose shape fails a check keeps its frequency and damping (the pole is
  stable) but carries the flag ``shape doubtful: ...`` and its shape is not used to update.

Twins (two modes within :data:`TWIN_BANDWIDTHS` half-power bandwidths with MAC above
:data:`TWIN_MAC`: one resonance split by a slightly time-varying or amplitude-dependent
stiffness) are merged into the one of more stable orders (then higher coherence).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.shapes import mac, mode_complexity
from shakerdesign.model.building import BuildingModel, modal_analysis

__all__ = ["modal_phase_collinearity", "mean_phase_deviation", "auto_mac", "QualityLimits",
           "ModesAssessment", "assess_modes", "shape_cov_bootstrap", "TWIN_MAC",
           "TWIN_BANDWIDTHS", "merge_twins", "assess_modes_of", "assess_against_model"]

TWIN_MAC = 0.9
TWIN_BANDWIDTHS = 3.0


def modal_phase_collinearity(psi) -> float:
    """MPC of a complex shape: 1 when all components are in phase or anti-phase, 0 at worst.

    Examples
    --------
    >>> from shakerdesign.fe_update.quality import modal_phase_collinearity
    >>> modal_phase_collinearity([1 + 1j, -2 - 2j]), modal_phase_collinearity([1.0, 1j])
    (1.0, 0.0)
    """
    c = mode_complexity(np.asarray(psi, dtype=complex))
    return float(round(1.0 - c, 12)) if np.isfinite(c) else float("nan")


def mean_phase_deviation(psi) -> float:
    """MPD, degrees: magnitude-weighted mean angle of the components from their best line.

    The line through the origin of the complex plane that best fits the components (the first
    right singular vector of [Re, Im]); a real mode has MPD 0, the worst 90.

    Examples
    --------
    >>> from shakerdesign.fe_update.quality import mean_phase_deviation
    >>> round(mean_phase_deviation([1 + 1j, -2 - 2j]), 3), round(mean_phase_deviation([1, 1j]), 3)
    (0.0, 45.0)
    """
    r = np.asarray(psi, dtype=complex)
    mag = np.abs(r)
    if not np.any(mag):
        return float("nan")
    u = np.column_stack([r.real, r.imag])
    _, _, vt = np.linalg.svd(u, full_matrices=False)
    d = vt[0]
    cos = np.abs(u @ d) / np.where(mag > 0, mag, 1.0)
    ang = np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))
    return float(np.sum(mag * ang) / np.sum(mag))


def auto_mac(shapes) -> np.ndarray:
    """MAC of every identified shape with every other (1 on the diagonal).

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.fe_update.quality import auto_mac
    >>> auto_mac(np.array([[1.0, 1.0], [1.0, -1.0]]))
    array([[1., 0.],
           [0., 1.]])
    """
    phi = np.asarray(shapes)
    return mac(phi, phi)


@dataclass(frozen=True)
class QualityLimits:
    """Bounds of a trustworthy shape.

    Attributes
    ----------
    min_mpc : float
        Least modal phase collinearity.
    max_mpd_deg : float
        Largest mean phase deviation, degrees.
    max_auto_mac : float
        Largest MAC with another identified mode (above: one of the two is the other's echo).
    min_model_mac : float
        Least MAC with the model mode nearest in frequency (when a model is given).

    Examples
    --------
    >>> from shakerdesign.fe_update.quality import QualityLimits
    >>> QualityLimits().max_auto_mac
    0.8
    """

    min_mpc: float = 0.7
    max_mpd_deg: float = 25.0
    max_auto_mac: float = 0.8
    min_model_mac: float = 0.5


@dataclass
class ModesAssessment:
    """Quality figures of a set of identified modes (one entry per mode, in its order)."""

    status: list[str]
    mpc: np.ndarray
    mpd_deg: np.ndarray
    auto_mac: np.ndarray
    model_mac: np.ndarray | None = None
    model_mode: list[int] | None = None
    shape_doubts: list[list[str]] = field(default_factory=list)
    merged: list[str] = field(default_factory=list)

    @property
    def n_counted(self) -> int:
        return sum(s == "mode" for s in self.status)

    def to_dict(self, keep: Sequence[int] | None = None) -> dict:
        """The ``modes.json`` entries, of the modes ``keep`` (0-based; default all)."""
        k = list(range(len(self.status))) if keep is None else list(keep)
        doubts = [self.shape_doubts[i] for i in k] if self.shape_doubts else []
        return {
            "mode_status": [self.status[i] for i in k],
            "n_modes_counted": self.n_counted,
            "mode_mpc": self.mpc[k].tolist(),
            "mode_mpd_deg": self.mpd_deg[k].tolist(),
            "auto_mac": self.auto_mac[np.ix_(k, k)].tolist(),
            "model_mac": None if self.model_mac is None else self.model_mac[k].tolist(),
            "model_mode_of_mode": (None if self.model_mode is None
                                   else [self.model_mode[i] for i in k]),
            "shape_doubtful": [bool(d) for d in doubts],
            "shape_doubts": [list(d) for d in doubts],
            "merged_twins": list(self.merged),
        }


def merge_twins(modes: list, df: float) -> tuple[list, list[str]]:
    """Merge twins (see the module docstring); returns the kept modes and one note per merge.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace as M
    >>> from shakerdesign.fe_update.quality import merge_twins
    >>> a = M(natural_freq_hz=1.00, damping_ratio=0.02, mode_shape=np.array([1.0, 0.5]),
    ...       n_stable=9, coherence=0.9)
    >>> b = M(natural_freq_hz=1.02, damping_ratio=0.02, mode_shape=np.array([1.0, 0.52]),
    ...       n_stable=3, coherence=0.8)
    >>> kept, notes = merge_twins([a, b], df=0.01)
    >>> len(kept), notes[0][:35]
    (1, '1.0200 Hz merged into 1.0000 Hz: tw')
    """
    kept = list(modes)
    notes = []
    changed = True
    while changed:
        changed = False
        for i in range(len(kept)):
            for j in range(i + 1, len(kept)):
                a, b = kept[i], kept[j]
                bw = max(2 * max(a.damping_ratio, b.damping_ratio) *
                         max(a.natural_freq_hz, b.natural_freq_hz), df)
                dist = abs(a.natural_freq_hz - b.natural_freq_hz)
                m = float(mac(a.mode_shape, b.mode_shape)[0, 0])
                if dist <= TWIN_BANDWIDTHS * bw and m >= TWIN_MAC:
                    keep, drop = (a, b) if _rank(a) >= _rank(b) else (b, a)
                    notes.append(f"{drop.natural_freq_hz:.4f} Hz merged into "
                                 f"{keep.natural_freq_hz:.4f} Hz: twins {dist:.4f} Hz apart "
                                 f"({dist / bw:.1f} half-power bandwidths), MAC {m:.2f}")
                    kept.remove(drop)
                    changed = True
                    break
            if changed:
                break
    return kept, notes


def _rank(mode) -> tuple:
    """Which of two twins to keep: more stable orders, then higher coherence."""
    return (mode.n_stable, float(np.nan_to_num(mode.coherence)))


def assess_modes(modes: Sequence, residues: Sequence, *, model_freq=None, model_shapes=None,
                 limits: QualityLimits | None = None) -> ModesAssessment:
    """Status, MPC, MPD, auto-MAC and MAC against a model of identified modes.

    Parameters
    ----------
    modes : sequence of ModeEstimate
        The modes (``flags`` containing ``peaks only`` marks a candidate).
    residues : sequence of complex arrays or None
        The complex shape of every mode (None: the real shape, MPC 1 and MPD 0 then).
    model_freq, model_shapes : arrays, optional
        A model's natural frequencies (Hz) and shapes (columns, the modes' DOF order).
    limits : QualityLimits, optional

    Returns
    -------
    ModesAssessment

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace as M
    >>> from shakerdesign.fe_update.quality import assess_modes
    >>> a = M(natural_freq_hz=1.0, mode_shape=np.array([0.5, 1.0]), flags=[])
    >>> b = M(natural_freq_hz=3.0, mode_shape=np.array([0.52, 1.0]), flags=[])
    >>> q = assess_modes([a, b], [None, None])
    >>> q.status, q.shape_doubts[1][0][:30]
    (['mode', 'mode'], 'auto-MAC 1.00 with mode 1 at 1')
    """
    lim = limits or QualityLimits()
    n = len(modes)
    status = ["candidate" if any("peaks only" in f for f in m.flags) else "mode" for m in modes]
    # how the notes name a mode: by its place among the counted ones (as modes.json lists them)
    label = [f"mode {status[:k + 1].count('mode')}" if st == "mode" else "the candidate"
             for k, st in enumerate(status)]
    mpc = np.ones(n)
    mpd = np.zeros(n)
    for k, r in enumerate(residues):
        if r is not None:
            mpc[k] = modal_phase_collinearity(r)
            mpd[k] = mean_phase_deviation(r)
    shapes = np.column_stack([m.mode_shape for m in modes]) if n else np.zeros((0, 0))
    amac = auto_mac(shapes) if n else np.zeros((0, 0))
    doubts: list[list[str]] = [[] for _ in range(n)]
    for k in range(n):
        if mpc[k] < lim.min_mpc:
            doubts[k].append(f"MPC {mpc[k]:.2f} < {lim.min_mpc:g} (complex shape)")
        if mpd[k] > lim.max_mpd_deg:
            doubts[k].append(f"MPD {mpd[k]:.0f} deg > {lim.max_mpd_deg:g} deg")
    model_mac = None
    model_mode = None
    if model_freq is not None and model_shapes is not None and n:
        f_model = np.asarray(model_freq, dtype=float)
        model_mac = mac(shapes, np.asarray(model_shapes, dtype=float))
        model_mode = []
        for k, m in enumerate(modes):
            j = int(np.argmin(np.abs(f_model - m.natural_freq_hz)))
            model_mode.append(j + 1)
            if model_mac[k, j] < lim.min_model_mac:
                best = int(np.argmax(model_mac[k]))
                doubts[k].append(
                    f"MAC {model_mac[k, j]:.2f} with the model's mode {j + 1} "
                    f"({f_model[j]:.3f} Hz, nearest in frequency); the shape looks like model "
                    f"mode {best + 1} (MAC {model_mac[k, best]:.2f})")
    for k in range(n):
        for j in range(n):
            if j == k or amac[k, j] <= lim.max_auto_mac:
                continue
            # Of two look-alike shapes, the one that also disagrees with the model (or, without
            # a model, the higher mode: a lower mode's shape leaks into its FRFs) is the echo.
            if model_mac is not None:
                own = lambda i: model_mac[i, model_mode[i] - 1]  # noqa: E731
                echo = own(k) < own(j)
            else:
                echo = modes[k].natural_freq_hz > modes[j].natural_freq_hz
            if echo:
                doubts[k].append(f"auto-MAC {amac[k, j]:.2f} with {label[j]} at "
                                 f"{modes[j].natural_freq_hz:.3f} Hz (the same shape twice)")
    return ModesAssessment(status=status, mpc=mpc, mpd_deg=mpd, auto_mac=amac,
                           model_mac=model_mac, model_mode=model_mode, shape_doubts=doubts)


def shape_cov_bootstrap(spectra, band_hz, poles, n_bootstrap: int, seed: int, *,
                        keep=None) -> np.ndarray:
    """Per mode, the bootstrap COV of its shape: the RMS over floors of the standard deviation
    of each component (shape scaled to a largest component of 1), the Welch segments resampled
    and the residues refitted at the identified poles (the LSFD of :func:`.lscf.lsfd_residues`,
    its weighted normal equations built for all resamples and outputs at once).

    Parameters
    ----------
    spectra : SegmentSpectra
        The Welch segments.
    band_hz : (f_lo, f_hi)
        Fitted band, Hz.
    poles : array_like of complex
        The identified poles (rad/s), one per mode.
    n_bootstrap : int
        Resamples (segments drawn with replacement).
    seed : int
        Random seed.
    keep : ndarray of bool, optional
        Outputs to use (dead ones left out).

    Returns
    -------
    ndarray
        One value per pole (NaN with fewer than 3 resamples).
    """
    from shakerdesign.fe_update.bootstrap import resampled_band_spectra
    from shakerdesign.fe_update.lscf import frf_weights
    from shakerdesign.fe_update.shapes import mode_shape_from_residues

    poles = np.asarray(poles, dtype=complex)
    if n_bootstrap < 3 or poles.size == 0:
        return np.full(poles.size, np.nan)
    n_seg = spectra.n_segments
    # other resamples than the poles' bootstrap (seed + 1)
    sel, h, coh = resampled_band_spectra(spectra, band_hz, keep, n_bootstrap, seed + 1)
    h, coh = np.nan_to_num(h), np.nan_to_num(coh)
    w2 = frf_weights(coh, h, n_seg) ** 2  # (B, O, F)
    s = 2j * np.pi * spectra.freq[sel]
    p1 = 1.0 / (s[:, None] - poles[None, :])
    p2 = 1.0 / (s[:, None] - np.conj(poles)[None, :])
    basis = np.hstack([p1 + p2, 1j * (p1 - p2), (1.0 / s**2)[:, None],
                       np.ones((s.size, 1)), s[:, None]])
    scale = np.sqrt(np.sum(np.abs(basis) ** 2, axis=0))
    basis = basis / scale
    # Real and imaginary parts stacked: N = Re(B^H W B), rhs = Re(B^H W h).
    normal = np.einsum("fp,bof,fq->bopq", np.conj(basis), w2, basis).real
    rhs = np.einsum("fp,bof->bop", np.conj(basis), w2 * h).real
    theta = np.linalg.solve(normal + 1e-12 * np.eye(basis.shape[1]) * np.trace(
        normal, axis1=-2, axis2=-1)[..., None, None] / basis.shape[1], rhs[..., None])[..., 0]
    theta = theta / scale
    n_m = poles.size
    res = theta[..., :n_m] + 1j * theta[..., n_m:2 * n_m]  # (B, O, modes)
    arr = np.array([[mode_shape_from_residues(res[b, :, k]) for k in range(n_m)]
                    for b in range(n_bootstrap)]).transpose(0, 2, 1)  # (B, O, modes)
    ref = arr.mean(axis=0)
    sign = np.sign(np.einsum("bok,ok->bk", arr, ref))
    sign[sign == 0] = 1.0
    arr = arr * sign[:, None, :]
    return np.sqrt(np.mean(np.std(arr, axis=0, ddof=1) ** 2, axis=0))


def assess_modes_of(modes: list, model: BuildingModel | None, dofs: Sequence):
    """Quality of ``modes`` (against ``model`` when given); their shape flags renewed.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace as M
    >>> from shakerdesign.fe_update.quality import assess_modes_of
    >>> m = M(natural_freq_hz=1.0, mode_shape=np.array([1.0, 0.5]), flags=[], residues=None)
    >>> assess_modes_of([m], None, [1, 2]).status
    ['mode']
    """
    quality = assess_modes(modes, [m.residues for m in modes], **_model_modes(model, dofs))
    for m, doubts in zip(modes, quality.shape_doubts, strict=True):
        m.flags = [f for f in m.flags if not f.startswith("shape doubtful")]
        if doubts:
            m.flags.append("shape doubtful: " + "; ".join(doubts))
    return quality


def assess_against_model(ident, model: BuildingModel) -> None:
    """Compare every identified shape with ``model``'s modes (MAC) and renew the quality
    (:func:`.quality.assess_modes`) and the modes' shape flags in place.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.fe_update.identify import assess_against_model, identify_modes
    >>> from shakerdesign.fe_update.simulated_test import modal_frf
    >>> from shakerdesign.model.building import BuildingModel
    >>> frf = modal_frf([1.0], [0.02], [[1.0, 1.0]])
    >>> ident = identify_modes(frf, f_range=(0.5, 2.0), n_bootstrap=0)
    >>> K = np.array([[2.0, -1.0], [-1.0, 2.0]]) * (2 * np.pi) ** 2
    >>> assess_against_model(ident, BuildingModel(np.eye(2), K, None, [1, 2]))
    >>> ident.quality.model_mode, ident.quality.model_mac.round(2).tolist()
    ([1], [[1.0, 0.0]])
    """
    merged = ident.quality.merged if ident.quality is not None else []
    ident.quality = assess_modes_of(ident.modes, model, ident.dofs)
    ident.quality.merged = merged


def _model_modes(model: BuildingModel | None, dofs: Sequence) -> dict:
    """The model's frequencies and shapes at the measured floors (``assess_modes`` keywords)."""
    if model is None:
        return {}
    labels = [str(d) for d in model.dofs]
    missing = [d for d in dofs if str(d) not in labels]
    if missing:
        raise InputError(f"`model` has no floor {missing[0]} (floors {', '.join(labels)})")
    res = modal_analysis(model)
    rows = [labels.index(str(d)) for d in dofs]
    return {"model_freq": res.natural_freq_hz, "model_shapes": res.mode_shapes[rows]}
