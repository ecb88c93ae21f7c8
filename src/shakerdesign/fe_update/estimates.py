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

    ``mode_shapes`` has one column per mode, rows in ``dofs`` order (each column's largest
    component is +1).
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
    def natural_freq_hz(self) -> np.ndarray:
        return np.array([m.natural_freq_hz for m in self.modes])

    @property
    def damping_ratio(self) -> np.ndarray:
        return np.array([m.damping_ratio for m in self.modes])

    @property
    def mode_shapes(self) -> np.ndarray:
        return np.column_stack([m.mode_shape for m in self.modes])

    def to_dict(self) -> dict:
        """The ``modes.json`` format (plus per-mode uncertainty and fit details)."""
        ms = self.modes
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
            **(self.quality.to_dict() if self.quality is not None else {}),
        }

