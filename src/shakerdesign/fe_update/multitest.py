"""Several tests of one building: the same modes matched across tests, their spread.

Each test's counted modes (candidates left out) are matched to the modes of the others by
frequency (within :data:`FREQ_MATCH` relative) and shape (MAC at least :data:`MAC_MATCH` when
both shapes are trusted; a doubtful shape is matched by frequency alone). A matched mode's
spread is the standard deviation over the tests of its frequency and damping relative to
their mean; a mode found in one test only is flagged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from shakerdesign.fe_update.estimates import ModalIdentification
from shakerdesign.fe_update.shapes import mac

__all__ = ["MatchedMode", "match_tests", "FREQ_MATCH", "MAC_MATCH"]

FREQ_MATCH = 0.05
MAC_MATCH = 0.8


@dataclass
class MatchedMode:
    """One mode across tests: per test its frequency and damping (NaN where not found)."""

    natural_freq_hz: np.ndarray
    damping_ratio: np.ndarray
    tests: list[str]
    flags: list[str] = field(default_factory=list)

    @property
    def n_found(self) -> int:
        return int(np.count_nonzero(np.isfinite(self.natural_freq_hz)))

    @property
    def mean_freq_hz(self) -> float:
        return float(np.nanmean(self.natural_freq_hz))

    def spread(self) -> tuple[float, float]:
        """Relative standard deviation of frequency and damping over the tests that found it."""
        f = self.natural_freq_hz[np.isfinite(self.natural_freq_hz)]
        z = self.damping_ratio[np.isfinite(self.damping_ratio)]
        if f.size < 2:
            return float("nan"), float("nan")
        return float(np.std(f, ddof=1) / np.mean(f)), float(np.std(z, ddof=1) / np.mean(z))

    def to_dict(self) -> dict:
        fs, zs = self.spread()
        nan = (lambda v: None if not np.isfinite(v) else float(v))  # noqa: E731
        return {"natural_freq_hz": [nan(v) for v in self.natural_freq_hz],
                "damping_ratio": [nan(v) for v in self.damping_ratio],
                "tests": list(self.tests), "mean_freq_hz": self.mean_freq_hz,
                "freq_spread": nan(fs), "damping_spread": nan(zs), "n_found": self.n_found,
                "flags": list(self.flags)}


def _counted(ident: ModalIdentification) -> list[int]:
    q = ident.quality
    return [k for k in range(len(ident.modes)) if q is None or q.status[k] == "mode"]


def _trusted(ident: ModalIdentification, k: int) -> bool:
    q = ident.quality
    return q is None or not q.shape_doubts[k]


def match_tests(idents: Sequence[ModalIdentification], names: Sequence[str]
                ) -> list[MatchedMode]:
    """Match the counted modes of several identifications of one building.

    Examples
    --------
    >>> from shakerdesign.fe_update.identify import identify_modes
    >>> from shakerdesign.fe_update.multitest import match_tests
    >>> from shakerdesign.fe_update.simulated_test import modal_frf
    >>> a = identify_modes(modal_frf([1.0, 2.5], [0.02, 0.02], [[0.5, 1.0], [1.0, -0.5]]),
    ...                    method="peaks", f_range=(0.5, 4.0))
    >>> b = identify_modes(modal_frf([1.01], [0.02], [[0.5, 1.0]]), method="peaks",
    ...                    f_range=(0.5, 4.0))
    >>> [(round(m.mean_freq_hz, 3), m.n_found, m.flags) for m in match_tests([a, b], "AB")]
    [(1.005, 2, []), (2.5, 1, ['found in test A only'])]
    """
    names = list(names)
    n_t = len(idents)
    groups: list[dict] = []  # {"f": [..], "z": [..], "shape": ref shape, "trusted": bool}
    for t, ident in enumerate(idents):
        for k in _counted(ident):
            m = ident.modes[k]
            best, best_d = None, np.inf
            for g in groups:
                if np.isfinite(g["f"][t]):
                    continue
                d = abs(m.natural_freq_hz / np.nanmean(g["f"]) - 1)
                if d > FREQ_MATCH:
                    continue
                if g["trusted"] and _trusted(ident, k) and g["shape"].size == m.mode_shape.size:
                    if float(mac(g["shape"], m.mode_shape)[0, 0]) < MAC_MATCH:
                        continue
                if d < best_d:
                    best, best_d = g, d
            if best is None:
                best = {"f": np.full(n_t, np.nan), "z": np.full(n_t, np.nan),
                        "shape": np.asarray(m.mode_shape), "trusted": _trusted(ident, k)}
                groups.append(best)
            elif not best["trusted"] and _trusted(ident, k):
                best["shape"], best["trusted"] = np.asarray(m.mode_shape), True
            best["f"][t] = m.natural_freq_hz
            best["z"][t] = m.damping_ratio
    out = []
    for g in sorted(groups, key=lambda g: np.nanmean(g["f"])):
        mm = MatchedMode(natural_freq_hz=g["f"], damping_ratio=g["z"], tests=names)
        if n_t > 1 and mm.n_found == 1:
            only = names[int(np.flatnonzero(np.isfinite(g["f"]))[0])]
            mm.flags.append(f"found in test {only} only")
        out.append(mm)
    return out
