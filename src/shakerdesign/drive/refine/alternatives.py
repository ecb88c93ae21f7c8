"""What refinement is compared with: the inverse-TF command clipped, or scaled, to the limits."""

from __future__ import annotations

import numpy as np

from shakerdesign.core.errors import InputError


def clip_command(u, u_max: float) -> np.ndarray:
    """The command clipped to ``|u| <= u_max``.

    Clipping only bounds the command itself. A stroke limit cannot be met by clipping: stroke is
    the double integral of the command through the plant, so clipping the stroke would need a
    different command, which is what refinement computes; clipping the force does nothing to the
    stroke (it usually lowers it a little).
    """
    if not u_max > 0:
        raise InputError(f"clip_command: u_max = {u_max!r}; expected a positive limit")
    return np.clip(np.asarray(u, dtype=float), -u_max, u_max)


def scale_command(u, factor: float) -> np.ndarray:
    """The command multiplied by ``factor`` (the response of a linear plant scales with it)."""
    return float(factor) * np.asarray(u, dtype=float)


def scale_to_limits(u, peaks: dict, limits: dict) -> float:
    """The largest factor <= 1 that brings every predicted peak within its limit.

    Parameters
    ----------
    u : (N,) array_like
        The command (its own peak is used for a limit named "u" absent from ``peaks``).
    peaks : dict
        Name -> predicted peak |signal| under ``u`` (e.g. {"force": ..., "stroke": ...}).
    limits : dict
        Name -> limit; only names present in both are used, plus "u" if given.

    Notes
    -----
    The plant is linear and starts at rest, so every response of ``factor * u`` is ``factor``
    times the response of ``u``: ``factor = min(1, min_j limit_j / peak_j)``.
    """
    peaks = dict(peaks)
    if "u" in limits and "u" not in peaks:
        peaks["u"] = float(np.max(np.abs(np.asarray(u, dtype=float)), initial=0.0))
    factor = 1.0
    for name, lim in limits.items():
        if name not in peaks:
            continue
        if not lim > 0:
            raise InputError(f"scale_to_limits: limit {name!r} = {lim!r}; expected > 0")
        pk = abs(float(peaks[name]))
        if pk > 0:
            factor = min(factor, float(lim) / pk)
    return factor
