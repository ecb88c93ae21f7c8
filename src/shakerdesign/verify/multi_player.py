"""Commands of several exciters played on a building, time-stepped on the exact FOH model.

The independent check of :func:`~shakerdesign.drive.mimo.design_mimo`'s prediction (a product
on the design's DFT grid): the building with every exciter
(:func:`~shakerdesign.model.exciter_array.couple_exciters`), discretised with the first-order
hold, simulated from rest under all commands at once; the floors' responses, and each
exciter's stroke, stroke velocity, moving-mass acceleration and force with their peaks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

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
from shakerdesign.verify.player import DEVICE_PEAKS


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
    """

    outputs: tuple
    response: np.ndarray
    device: dict

    def peaks(self) -> dict[str, dict[str, float]]:
        """Label -> the peak |value| of each exciter output, keyed as
        :data:`~shakerdesign.verify.player.DEVICE_PEAKS` (``stroke_peak_m``...)."""
        return {label: {key: float(np.max(np.abs(signals[name]))) for name, key in DEVICE_PEAKS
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
    plant = couple_exciters(model, exciters, labels).discretize(1.0 / fs)
    device_names = [device_output(q, lb) for lb in labels for q, _ in DEVICE_OUTPUTS]
    y = plant.simulate(commands, outputs=[*outputs, *device_names])
    q = len(outputs)
    device: dict = {lb: {} for lb in labels}
    for k, name in enumerate(device_names):
        quantity, label = name.split(":")
        device[label][quantity] = y[q + k]
    return MultiPlay(tuple(outputs), y[:q], device)
