"""What an identification gives: the modes with their uncertainty, and how they were found.

:class:`ModeEstimate` is one mode (frequency, damping ratio, real shape, COV, fit details and
flags); :class:`ModalIdentification` the set, with the channel checks, the rejected pole groups,
the cross-check notes and, for the LSCF method, the stabilisation diagram and the LSFD fit. Its
:meth:`~ModalIdentification.to_dict` is the ``modes.json`` format.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shakerdesign.fe_update.lscf import LSFDFit
from shakerdesign.fe_update.quality import ModesAssessment
from shakerdesign.fe_update.stabilisation import StabilisationDiagram

__all__ = ["ModeEstimate", "ModalIdentification"]


@dataclass
class ModeEstimate:
    """One identified mode (frequencies Hz, damping as a ratio, not %)."""

    natural_freq_hz: float
    damping_ratio: float
    mode_shape: np.ndarray
    band_hz: tuple[float, float]
    peak_freq_hz: float
    halfpower_freq_hz: float
    halfpower_damping_ratio: float
    freq_cov: float = float("nan")
    damping_cov: float = float("nan")
    fit_residual: float = float("nan")
    complexity: float = float("nan")
    method: str = "rational-fraction"
    fit_band_hz: tuple[float, float] | None = None
    flags: list[str] = field(default_factory=list)
    n_stable: int = 0
    coherence: float = float("nan")
    residues: np.ndarray | None = None
    shape_cov: float = float("nan")

    def to_dict(self) -> dict:
        return {
            "flags": list(self.flags),
            "n_stable": self.n_stable,
            "coherence": self.coherence,
            "natural_freq_hz": self.natural_freq_hz,
            "damping_ratio": self.damping_ratio,
            "mode_shape": self.mode_shape.tolist(),
            "band_hz": list(self.band_hz),
            "peak_freq_hz": self.peak_freq_hz,
            "halfpower_freq_hz": self.halfpower_freq_hz,
            "halfpower_damping_ratio": self.halfpower_damping_ratio,
            "freq_cov": self.freq_cov,
            "damping_cov": self.damping_cov,
            "fit_residual": self.fit_residual,
            "complexity": self.complexity,
            "method": self.method,
            "fit_band_hz": None if self.fit_band_hz is None else list(self.fit_band_hz),
        }


@dataclass
class ModalIdentification:
    """Identified modes of a structure from one FRF set.

    ``modes`` lists every resonance found, in frequency order, the candidates among them (a
    peak without a stable pole: ``quality.status`` "candidate"); ``counted_modes`` are the
    modes the data support, ``candidate_modes`` the rest. ``natural_freq_hz``,
    ``damping_ratio`` and ``mode_shapes`` (one column per mode, rows in ``dofs`` order, each
    column's largest component +1) are the counted modes', as are the per-mode lists of
    :meth:`to_dict` (``modes.json``); the candidates are listed apart under ``candidates``.
    """

    modes: list[ModeEstimate]
    dofs: list
    output_names: list[str]
    input_name: str
    nperseg: int
    n_averages: int
    n_bootstrap: int
    method: str = "peaks"
    band_hz: tuple[float, float] | None = None
    channels: list = field(default_factory=list)
    rejected: list = field(default_factory=list)
    cross_check: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    diagram: StabilisationDiagram | None = None
    fit: LSFDFit | None = None
    quality: ModesAssessment | None = None
    welch: dict | None = None

    @property
    def counted(self) -> list[int]:
        """0-based places in ``modes`` of the counted modes (all without a quality check)."""
        q = self.quality
        return [k for k in range(len(self.modes))
                if q is None or k >= len(q.status) or q.status[k] == "mode"]

    @property
    def counted_modes(self) -> list[ModeEstimate]:
        return [self.modes[k] for k in self.counted]

    @property
    def candidate_modes(self) -> list[ModeEstimate]:
        keep = set(self.counted)
        return [m for k, m in enumerate(self.modes) if k not in keep]

    @property
    def natural_freq_hz(self) -> np.ndarray:
        """The counted modes' natural frequencies, Hz."""
        return np.array([m.natural_freq_hz for m in self.counted_modes])

    @property
    def damping_ratio(self) -> np.ndarray:
        """The counted modes' damping ratios."""
        return np.array([m.damping_ratio for m in self.counted_modes])

    @property
    def mode_shapes(self) -> np.ndarray:
        """The counted modes' shapes, one column each."""
        ms = self.counted_modes
        return (np.column_stack([m.mode_shape for m in ms]) if ms
                else np.zeros((len(self.dofs), 0)))

    def to_dict(self) -> dict:
        """The ``modes.json`` format (plus per-mode uncertainty and fit details): the counted
        modes' lists, the candidates apart."""
        ms = self.counted_modes
        counted = self.counted
        quality = self.quality
        return {
            "natural_freq_hz": [m.natural_freq_hz for m in ms],
            "damping_ratio": [m.damping_ratio for m in ms],
            "mode_shapes": [m.mode_shape.tolist() for m in ms],
            "dofs": list(self.dofs),
            "natural_freq_cov": [m.freq_cov for m in ms],
            "damping_ratio_cov": [m.damping_cov for m in ms],
            "fit_residual": [m.fit_residual for m in ms],
            "mode_complexity": [m.complexity for m in ms],
            "halfpower_freq_hz": [m.halfpower_freq_hz for m in ms],
            "halfpower_damping_ratio": [m.halfpower_damping_ratio for m in ms],
            "bands_hz": [list(m.band_hz) for m in ms],
            "fit_bands_hz": [list(m.fit_band_hz or m.band_hz) for m in ms],
            "method": [m.method for m in ms],
            "output_names": list(self.output_names),
            "input_name": self.input_name,
            "nperseg": self.nperseg,
            "n_averages": self.n_averages,
            "n_bootstrap": self.n_bootstrap,
            "uncertainty": "COV = std/mean over a bootstrap of the Welch segments",
            "identification_method": self.method,
            "band_hz": None if self.band_hz is None else list(self.band_hz),
            "mode_flags": [list(m.flags) for m in ms],
            "n_stable_orders": [m.n_stable for m in ms],
            "mode_coherence": [m.coherence for m in ms],
            "channels": [c.to_dict() for c in self.channels],
            "rejected_poles": [c.to_dict() for c in self.rejected],
            "cross_check": list(self.cross_check),
            "warnings": list(self.warnings),
            "mode_shape_cov": [m.shape_cov for m in ms],
            "welch": self.welch,
            **(quality.to_dict(counted) if quality is not None else {}),
            "candidates": [self._candidate(k) for k in range(len(self.modes))
                           if k not in set(counted)],
        }

    def _candidate(self, k: int) -> dict:
        """A candidate's entry of ``modes.json``: the mode's own, and its quality figures."""
        m, q = self.modes[k], self.quality
        out = m.to_dict() | {"mode_shape_cov": m.shape_cov}
        if q is not None:
            out |= {"mpc": float(q.mpc[k]), "mpd_deg": float(q.mpd_deg[k]),
                    "shape_doubts": list(q.shape_doubts[k]) if q.shape_doubts else []}
            if q.model_mac is not None and q.model_mode is not None:
                out |= {"model_mode": q.model_mode[k],
                        "model_mac": float(q.model_mac[k, q.model_mode[k] - 1])}
        return out

