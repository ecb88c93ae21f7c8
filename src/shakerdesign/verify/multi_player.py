"""Commands of several exciters played on a building, time-stepped on the exact FOH model.

The independent check of :func:`~shakerdesign.drive.mimo.design_mimo`'s prediction (a product
on the design's DFT grid): the building with every exciter
(:func:`~shakerdesign.model.exciter_array.couple_exciters`), discretised with the first-order
hold, simulated from rest under all commands at once; the floors' responses, and each
exciter's stroke, stroke velocity, moving-mass acceleration and force with their peaks. The
peaks are taken between the samples too, as the rig plays the commands (first-order hold:
:func:`~shakerdesign.verify.player.held_response`'s ``OVERSAMPLE`` exact points per interval),
as the single exciter's checks and ``inspect`` take them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.exciter_array import (
    DEVICE_OUTPUTS,
    checked_labels,
    couple_exciters,
    device_output,
)
from shakerdesign.model.exciters import Exciter
from shakerdesign.verify.player import DEVICE_PEAKS, OVERSAMPLE


@dataclass(frozen=True)
class MultiPlay:
    """Floor outputs and exciter outputs of one play of several commands.

    Attributes
    ----------
    outputs : tuple of str
        The floor outputs, one per row of ``response``.
    response : (q, N) array
        Their responses over the commands' samples.
    device : dict
        Label -> {``"stroke"``, ``"stroke_velocity"``, ``"device_acceleration"``,
        ``"force"``: (N,) array}.
    held : dict
        The same outputs as the rig plays the commands: ``oversample`` exact points per sample
        interval, point ``k * oversample`` being sample ``k`` (empty: at the samples only).
    oversample : int
        Points per sample interval of ``held``.
    """

    outputs: tuple
    response: np.ndarray
    device: dict
    held: dict = field(default_factory=dict)
    oversample: int = 1

    def between(self, label: str, quantity: str) -> np.ndarray:
        """An exciter output between the samples too (its samples when not held)."""
        held = self.held.get(label, {})
        return held[quantity] if quantity in held else self.device[label][quantity]

    def peak(self, label: str, quantity: str) -> tuple[float, float]:
        """(peak |value|, where: in samples, fractional between them) of an exciter output."""
        y = np.abs(self.between(label, quantity))
        k = int(np.argmax(y))
        step = self.oversample if quantity in self.held.get(label, {}) else 1
        return float(y[k]), k / step

    def peaks(self) -> dict[str, dict[str, float]]:
        """Label -> the peak |value| of each exciter output between the samples too, keyed
        as :data:`~shakerdesign.verify.player.DEVICE_PEAKS` (``stroke_peak_m``...)."""
        return {label: {key: self.peak(label, name)[0] for name, key in DEVICE_PEAKS
                        if name in signals}
                for label, signals in self.device.items()}


def played_responses(model: BuildingModel, exciters: Sequence[Exciter], commands: np.ndarray,
                     fs: float, outputs: Sequence[str],
                     labels: Sequence[str] | None = None) -> MultiPlay:
    """Every exciter's command played at once on ``model``, time-stepped from rest.

    Parameters
    ----------
    model : BuildingModel
        The building played on (the design model, or a test building).
    exciters : sequence of Exciter
        One per row of ``commands``.
    commands : (n_e, N) array
        Each exciter's command in its command unit.
    fs : float
        Sample rate, Hz.
    outputs : sequence of str
        Floor outputs recorded (``"acceleration:5"``...).
    labels : sequence of str, optional
        The exciters' labels (default :func:`~shakerdesign.model.exciter_array.exciter_labels`).

    Returns
    -------
    MultiPlay

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.model.exciters import HMD
    >>> from shakerdesign.model.tower5 import tower5_model
    >>> play = played_responses(tower5_model(), [HMD(750.0, 3), HMD(750.0, 5)],
    ...                         np.ones((2, 50)), 100.0, ["acceleration:5"])
    >>> play.response.shape, sorted(play.device)
    ((1, 50), ['hmd3', 'hmd5'])
    """
    commands = np.atleast_2d(np.asarray(commands, dtype=float))
    if commands.shape[0] != len(exciters):
        raise InputError(f"`commands`: {commands.shape[0]} rows for {len(exciters)} exciters")
    labels = checked_labels(exciters, labels)
    coupled = couple_exciters(model, exciters, labels)
    device_names = [device_output(q, lb) for lb in labels for q, _ in DEVICE_OUTPUTS]
    y = coupled.discretize(1.0 / fs).simulate(commands, outputs=[*outputs, *device_names])
    q = len(outputs)
    device = _by_label(device_names, y[q:], labels)
    held: dict = {}
    if commands.shape[1] > 1:
        L = OVERSAMPLE
        t = np.arange((commands.shape[1] - 1) * L + 1) / L
        fine_u = np.array([np.interp(t, np.arange(commands.shape[1]), u) for u in commands])
        held = _by_label(device_names,
                         coupled.discretize(1.0 / (L * fs)).simulate(fine_u, outputs=device_names),
                         labels)
    return MultiPlay(tuple(outputs), y[:q], device, held, OVERSAMPLE if held else 1)


def _by_label(names, rows, labels) -> dict:
    """Label -> quantity -> row, for rows named ``quantity:label``."""
    out: dict = {lb: {} for lb in labels}
    for name, row in zip(names, rows, strict=True):
        quantity, label = name.split(":")
        out[label][quantity] = row
    return out
