"""The exciter back at rest: the smallest smooth post-roll correction that ends it there.

The inverse-TF command ends at zero (its envelope), but the exciter need not: the stroke of the
thesis's El Centro command ends 1.2 m off centre, still moving. The end values of the chosen
outputs (stroke and stroke velocity) are linear in the command, so a correction ``delta`` of the
post-roll that zeroes them exactly on the discrete model is the minimum-norm solution of

    minimise ||W^-1 delta||^2   subject to   G delta = -y_end,

``G[i, j]`` the effect of command sample j on output i at the last sample (the discrete
model's Markov parameters, computed backwards from the end), ``W`` a Hann window over the
post-roll, so the correction starts and ends at zero and is largest mid post-roll (gentle). The
solution is ``delta = W^2 G^T (G W^2 G^T)^-1 (-y_end)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shakerdesign.core.errors import InputError


@dataclass
class RestCorrection:
    """The corrected command and what the correction did.

    Attributes
    ----------
    command : (N,) ndarray
        The command with the post-roll corrected.
    correction : (N,) ndarray
        What was added (zero outside the post-roll).
    outputs : list of str
        The outputs brought to zero at the last sample.
    end_before, end_after : dict
        Name -> value at the last sample before and after (after: the discrete model's
        simulation of the corrected command, not the linear prediction).
    signals : dict
        Name -> (N,) each of ``outputs`` under the corrected command.
    """

    command: np.ndarray
    correction: np.ndarray
    outputs: list
    end_before: dict
    end_after: dict
    signals: dict

    def to_dict(self) -> dict:
        return {"outputs": list(self.outputs),
                "correction_peak": float(np.max(np.abs(self.correction))),
                "end_before": {k: float(v) for k, v in self.end_before.items()},
                "end_after": {k: float(v) for k, v in self.end_after.items()}}


def end_gains(plant, outputs, n_last: int) -> np.ndarray:
    """``(len(outputs), n_last)``: the effect of each of the last ``n_last`` command samples on
    each output at the last sample, for a :class:`~shakerdesign.model.plant.DiscretePlant`."""
    rows = plant.rows(list(outputs))
    C = plant.Cd[rows]
    G = np.empty((len(rows), n_last))
    G[:, -1] = plant.Dd[rows, 0]
    h = C.copy()
    for j in range(n_last - 2, -1, -1):
        G[:, j] = h @ plant.Bd[:, 0]
        h = h @ plant.Ad
    return G


def rest_correction(plant, command, n_post: int,
                    outputs=("stroke", "stroke_velocity")) -> RestCorrection:
    """Correct the last ``n_post`` samples of ``command`` so ``outputs`` end at zero.

    Parameters
    ----------
    plant : DiscretePlant
        The coupled building + exciter model the command is played on (its sample time).
    command : (N,) array_like
        The command, at rest before its first sample.
    n_post : int
        Post-roll samples that may change (>= 2 * len(outputs) + 2).
    outputs : sequence of str
        Outputs to bring to zero at the last sample.

    Returns
    -------
    RestCorrection
    """
    u = np.asarray(command, dtype=float).reshape(-1).copy()
    outputs = list(outputs)
    if not (2 * len(outputs) + 2 <= n_post <= u.size):
        raise InputError(f"rest correction: post-roll of {n_post} samples; expected "
                         f"{2 * len(outputs) + 2} ... {u.size} (lengthen the post-roll)")
    rows = plant.rows(outputs)
    y = plant.simulate(u[None, :])
    before = {nm: float(y[r, -1]) for nm, r in zip(outputs, rows, strict=True)}
    G = end_gains(plant, outputs, n_post)
    win = np.sin(np.pi * np.arange(n_post) / (n_post - 1)) ** 2
    win[0] = win[-1] = 0.0  # exactly: the corrected command joins and ends without a step
    GW = G * win[None, :] ** 2
    y_end = np.array([before[nm] for nm in outputs])
    delta = GW.T @ np.linalg.solve(GW @ G.T, -y_end)
    correction = np.zeros_like(u)
    correction[-n_post:] = delta
    u = u + correction
    # the corrected response: the original plus the correction's, simulated from rest over
    # the post-roll only (the plant is linear; the correction starts at zero)
    y2 = y[rows].copy()
    tail = plant.simulate(delta[None, :], x0=np.zeros(plant.n_states))
    y2[:, -n_post:] += tail[rows]
    after = {nm: float(y2[i, -1]) for i, nm in enumerate(outputs)}
    signals = {nm: y2[i] for i, nm in enumerate(outputs)}
    return RestCorrection(u, correction, outputs, before, after, signals)


def rest_correction_through(plant, through, command, n_post: int,
                            outputs=("stroke", "stroke_velocity")) -> RestCorrection:
    """:func:`rest_correction` of a command the plant receives through a filter.

    The plant's input is ``through(command)``: an HMD's voltage command reaches the coupled
    model as the acceleration its actuator model plays (thesis §3.2.5). ``through`` is a linear,
    time-invariant filter along the last axis (a convolution), so its transpose is the filter of
    the time-reversed signal, reversed; the end gains of the command samples are the plant's
    end gains (:func:`end_gains`) passed back through it. The correction is then the same
    minimum-norm, Hann-weighted post-roll change, and ``signals`` / ``end_after`` are simulated
    on ``through`` of the corrected command.

    Parameters
    ----------
    plant : DiscretePlant
        The coupled building + exciter model at the command's sample time.
    through : callable
        ``(..., N) array -> (..., N) array``: what the plant receives for a command.
    command : (N,) array_like
        The command (e.g. volts), at rest before its first sample.
    n_post : int
        Post-roll samples that may change (>= 2 * len(outputs) + 2).
    outputs : sequence of str
        Outputs to bring to zero at the last sample.

    Returns
    -------
    RestCorrection
        ``command`` and ``correction`` in the command's unit.

    Examples
    --------
    A force command through a two-sample moving average, on a one-storey LMS model:

    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1e4], [4e6]).with_damping([[2e3]])
    >>> plant = sd.LMS(100.0, 1).couple(model).discretize(0.02)
    >>> average = lambda x: 0.5 * (x + np.concatenate([np.zeros(x.shape[:-1] + (1,)),
    ...                                                x[..., :-1]], axis=-1))
    >>> u = np.sin(np.linspace(0.0, 3.0, 200)) * np.hanning(200) * 100.0
    >>> rest = rest_correction_through(plant, average, u, 100)
    >>> max(abs(v) for v in rest.end_after.values()) < 1e-9
    True
    """
    v = np.asarray(command, dtype=float).reshape(-1).copy()
    outputs = list(outputs)
    if not (2 * len(outputs) + 2 <= n_post <= v.size):
        raise InputError(f"rest correction: post-roll of {n_post} samples; expected "
                         f"{2 * len(outputs) + 2} ... {v.size} (lengthen the post-roll)")
    rows = plant.rows(outputs)
    y = plant.simulate(np.asarray(through(v), dtype=float)[None, :])
    before = {nm: float(y[r, -1]) for nm, r in zip(outputs, rows, strict=True)}
    g_input = end_gains(plant, outputs, v.size)
    G = np.asarray(through(g_input[:, ::-1]), dtype=float)[:, ::-1][:, -n_post:]
    win = np.sin(np.pi * np.arange(n_post) / (n_post - 1)) ** 2
    win[0] = win[-1] = 0.0
    GW = G * win[None, :] ** 2
    y_end = np.array([before[nm] for nm in outputs])
    delta = GW.T @ np.linalg.solve(GW @ G.T, -y_end)
    correction = np.zeros_like(v)
    correction[-n_post:] = delta
    v = v + correction
    y2 = plant.simulate(np.asarray(through(v), dtype=float)[None, :])[rows]
    after = {nm: float(y2[i, -1]) for i, nm in enumerate(outputs)}
    return RestCorrection(v, correction, outputs, before, after,
                          {nm: y2[i] for i, nm in enumerate(outputs)})
