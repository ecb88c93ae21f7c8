"""Every exciter of a multi-exciter drive back at rest: one joint post-roll correction.

The commands end at zero (their envelope), but the exciters need not: each stroke and stroke
velocity at the last sample is linear in every command (the exciters share the building), so
the corrections δ_e of the post-rolls that zero all of them together on the discrete model are
the minimum-norm solution of

    minimise Σ_e ||W^-1 δ_e / s_e||^2   subject to   Σ_e G_e δ_e = -y_end,

``y_end`` the 2 n_e end values (each exciter's stroke and stroke velocity), ``G_e[i, j]`` the
effect of sample j of command e on end value i (the Markov parameters of input e, computed
backwards from the end), ``W`` the Hann window over the post-roll of
:mod:`shakerdesign.drive.refine.rest` (the single-exciter correction, which this is for
n_e = 1), ``s_e`` the RMS of command e (so that a force and an acceleration command are
corrected in proportion to their own size): every correction starts and ends at zero and is
largest mid post-roll. With G = [G_1 s_1 ... G_n s_n] and W repeated per exciter,
δ_e = s_e (W² Gᵀ (G W² Gᵀ)⁻¹ (−y_end))_e.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.model.exciter_array import device_output
from shakerdesign.model.plant import DiscretePlant

#: Per exciter, the outputs brought to zero at the last sample.
REST_OUTPUTS = ("stroke", "stroke_velocity")


@dataclass(frozen=True)
class MultiRest:
    """The corrected commands and what the correction did.

    Attributes
    ----------
    commands : (n_e, N) array
        The commands with their post-rolls corrected.
    correction : (n_e, N) array
        What was added (zero outside the post-roll).
    outputs : tuple of str
        The plant outputs brought to zero (``stroke:<label>``, ``stroke_velocity:<label>``).
    end_before, end_after : dict
        Output -> its value at the last sample before and after (after: the discrete model's
        simulation of the corrected commands, not the linear prediction).
    tail : (len(outputs), n_post) array
        The correction's own response over the post-roll (zero before it).
    """

    commands: np.ndarray
    correction: np.ndarray
    outputs: tuple
    end_before: dict
    end_after: dict
    tail: np.ndarray

    def to_dict(self) -> dict:
        return {"outputs": list(self.outputs),
                "correction_peak": [float(v) for v in np.max(np.abs(self.correction), axis=1)],
                "end_before": {k: float(v) for k, v in self.end_before.items()},
                "end_after": {k: float(v) for k, v in self.end_after.items()}}


def end_gains_multi(plant: DiscretePlant, outputs: Sequence[str], n_last: int) -> np.ndarray:
    """``(len(outputs), n_inputs, n_last)``: the effect of each of the last ``n_last`` samples
    of every input on each output at the last sample.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> from shakerdesign.model.exciter_array import couple_exciters
    >>> model = sd.shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    >>> plant = couple_exciters(model, [sd.LMS(200.0, 1), sd.LMS(200.0, 2)]).discretize(0.01)
    >>> end_gains_multi(plant, ["stroke:lms1", "stroke:lms2"], 20).shape
    (2, 2, 20)
    """
    rows = plant.rows(list(outputs))
    h = plant.Cd[rows].copy()
    G = np.empty((len(rows), plant.Bd.shape[1], n_last))
    G[:, :, -1] = plant.Dd[rows]
    for j in range(n_last - 2, -1, -1):
        G[:, :, j] = h @ plant.Bd
        h = h @ plant.Ad
    return G


def rest_commands(plant: DiscretePlant, commands, n_post: int,
                  labels: Sequence[str]) -> MultiRest:
    """Correct the last ``n_post`` samples of every command so every exciter ends at rest.

    Parameters
    ----------
    plant : DiscretePlant
        The building with every exciter (:func:`~shakerdesign.model.exciter_array.\
couple_exciters`), discretised at the commands' rate.
    commands : (n_e, N) array_like
        The commands, at rest before their first sample.
    n_post : int
        Post-roll samples that may change (>= 6, at most N).
    labels : sequence of str
        The exciters' labels, in the order of the plant's inputs and of ``commands``.

    Returns
    -------
    MultiRest

    Examples
    --------
    Two LMS pushed for a second, then brought back to rest within a one-second post-roll:

    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> from shakerdesign.model.exciter_array import couple_exciters
    >>> model = sd.shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    >>> plant = couple_exciters(model, [sd.LMS(200.0, 1), sd.LMS(200.0, 2)]).discretize(0.01)
    >>> u = np.zeros((2, 200))
    >>> u[:, :100] = np.sin(np.linspace(0, np.pi, 100)) * [[300.0], [-200.0]]
    >>> rest = rest_commands(plant, u, 100, ["lms1", "lms2"])
    >>> max(abs(v) for v in rest.end_after.values()) < 1e-9
    True
    """
    u = np.atleast_2d(np.asarray(commands, dtype=float)).copy()
    n_e, n = u.shape
    if n_e != len(labels) or n_e != plant.Bd.shape[1]:
        raise InputError(f"`commands`: {n_e} rows for {len(labels)} labels and "
                         f"{plant.Bd.shape[1]} plant inputs")
    if not (6 <= n_post <= n):
        raise InputError(f"rest correction: post-roll of {n_post} samples; expected 6 ... {n} "
                         "(lengthen the post-roll)")
    outputs = tuple(device_output(q, lb) for lb in labels for q in REST_OUTPUTS)
    y_end = plant.simulate(u, outputs=list(outputs))[:, -1]
    G = end_gains_multi(plant, outputs, n_post)
    win = np.sin(np.pi * np.arange(n_post) / (n_post - 1)) ** 2
    win[0] = win[-1] = 0.0  # exactly: each corrected command joins and ends without a step
    # each exciter's correction in units of its own command's RMS (N and m/s^2 weigh alike),
    # each end condition in units of its row's size (conditioning)
    size = np.sqrt(np.mean(u**2, axis=1))
    size[~(size > 0)] = 1.0
    Gs = G * size[None, :, None]
    row = np.sqrt(np.sum(Gs**2, axis=(1, 2)))
    row[~(row > 0)] = 1.0
    Gs /= row[:, None, None]
    GW = Gs * (win**2)[None, None, :]
    A = np.einsum("iej,kej->ik", GW, Gs)
    # lstsq: two exciters on one floor make the end values dependent; min-norm there
    lam = np.linalg.lstsq(A, -y_end / row, rcond=1e-12)[0]
    delta = np.einsum("iej,i->ej", GW, lam) * size[:, None]
    correction = np.zeros_like(u)
    correction[:, -n_post:] = delta
    # the correction's response from rest over the post-roll (linear; it starts at zero)
    tail = plant.simulate(delta, outputs=list(outputs))
    after = y_end + tail[:, -1]
    return MultiRest(u + correction, correction, outputs,
                     dict(zip(outputs, map(float, y_end), strict=True)),
                     dict(zip(outputs, map(float, after), strict=True)), tail)
