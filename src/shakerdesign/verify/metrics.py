"""Verification: compare the exciter-induced response with the load-induced one, floor by floor.

All metrics compare z_a (response to the command) with z_f (response to the full, unfiltered
load) over the record's samples t = 0 … T:

* e_t (Eq. 3.8): mean |z_a − z_f| / max |z_f| — time-domain tracking error.
* e_f (Eq. 3.9): mean over the DFT bins i = 1 … N/2 (the one-sided spectrum without the mean)
  of |Z_a − Z_f| / max |Z_f|.
* nrms_eq323 (Eq. 3.23, as printed): (Σ|z_f| − Σ|z_a|) / Σ|z_f|. It compares sums of magnitudes,
  not the error itself, so a waveform far off can still score a few percent: read it with
* rel_rms: rms(z_a − z_f) / rms(z_f), the plain relative RMS error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft


def error_metrics(za: np.ndarray, zf: np.ndarray) -> dict:
    """e_t, e_f, nrms_eq323 and rel_rms of ``za`` against ``zf`` along the last axis.

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> e = sd.error_metrics(np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 3.3]))
    >>> {k: round(float(v), 4) for k, v in e.items()}
    {'e_t': 0.0303, 'e_f': 0.1502, 'nrms_eq323': 0.0476, 'rel_rms': 0.0753}
    """
    return error_metrics_each(za, [zf])[0]


def error_metrics_each(za: np.ndarray, references) -> list[dict]:
    """:func:`error_metrics` of ``za`` against each array of ``references`` (e.g. the response
    to the full load and the band-limited target): the DFT and Σ|z_a| of ``za`` are computed
    once, so n references take n + 1 real FFTs, and each array is passed over once per quantity
    it enters."""
    za = np.asarray(za, dtype=float)
    Za = sfft.rfft(za, axis=-1)[..., 1:]
    sum_a = np.sum(np.abs(za), axis=-1)
    out = []
    for zf in references:
        zf = np.asarray(zf, dtype=float)
        diff = za - zf
        abs_f = np.abs(zf)
        peak = np.max(abs_f, axis=-1)
        sum_f = np.sum(abs_f, axis=-1)
        Zf = sfft.rfft(zf, axis=-1)[..., 1:]
        with np.errstate(divide="ignore", invalid="ignore"):
            e_t = np.mean(np.abs(diff), axis=-1) / peak
            e_f = np.mean(np.abs(Za - Zf), axis=-1) / np.max(np.abs(Zf), axis=-1)
            nrms = (sum_f - sum_a) / sum_f
            rel = np.sqrt(np.einsum("...i,...i->...", diff, diff)
                          / np.einsum("...i,...i->...", zf, zf))
        out.append({"e_t": e_t, "e_f": e_f, "nrms_eq323": nrms, "rel_rms": rel})
    return out


def peak_rms(x: np.ndarray) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))), float(np.sqrt(np.mean(x**2)))


@dataclass
class FloorErrors:
    """Errors per floor and quantity: rows {floor, quantity, e_t, e_f, nrms_eq323, rel_rms}.

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> errors = sd.FloorErrors.compare(["acceleration:1"], np.array([[1.0, 2.0, 3.3]]),
    ...                                 np.array([[1.0, 2.0, 3.0]]))
    >>> round(errors.get(1, "acceleration")["rel_rms"], 4)
    0.0802
    """

    rows: list[dict]

    @classmethod
    def compare(cls, names: list[str], za: np.ndarray, zf: np.ndarray) -> FloorErrors:
        """Errors of the outputs ``za`` (rows named ``names``, ``"quantity:floor"``) against
        ``zf``."""
        return cls.compare_each(names, za, [zf])[0]

    @classmethod
    def compare_each(cls, names: list[str], za: np.ndarray, references) -> list[FloorErrors]:
        """:meth:`compare` against each of ``references``, ``za``'s DFT computed once."""
        out = []
        for m in error_metrics_each(za, references):
            rows = []
            for i, name in enumerate(names):
                quantity, floor = name.split(":")
                rows.append({"floor": int(floor), "quantity": quantity,
                             **{k: _finite(v[i]) for k, v in m.items()}})
            out.append(cls(rows))
        return out

    def get(self, floor: int, quantity: str) -> dict:
        for row in self.rows:
            if row["floor"] == int(floor) and row["quantity"] == quantity:
                return row
        raise KeyError((floor, quantity))

    def to_list(self) -> list[dict]:
        return [dict(r) for r in self.rows]


def _finite(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None
