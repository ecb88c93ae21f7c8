"""The exciter's limits checked on the samples a command file holds, between samples too.

A command file records the design model (``metadata["plant"]``: M, C, K and the floors, SI) and
the exciter (``metadata["exciter"]``) it was designed for (:func:`plant_record`). The rig check
re-simulates the exciter on that model from the file's own samples, at the rate they are written,
and measures force, stroke, stroke velocity and the moving mass's acceleration
(:func:`~.rig.exciter_checks`); nothing the file's header claims about its peaks is trusted when the
samples can be re-simulated.

Interpolation between samples
-----------------------------
A rig's DAC plays the samples with a first-order hold: the command is the straight line between
two samples (the hold of the design's own discrete model, :meth:`StateSpacePlant.discretize`).
The peaks between samples are measured on the response to that piecewise-linear input, simulated
exactly at ``OVERSAMPLE`` points per sample interval (:func:`peak_between_samples`); the command
itself, being linear between samples, peaks at a sample. What is left between the fine points is
below ``(pi f / (OVERSAMPLE fs))^2 / 2`` of the peak for a response at ``f`` Hz: 2e-5 for 2 Hz
sampled at 100 Hz. The design measures its own peaks on the same grid
(:func:`~shakerdesign.verify.player.held_response`: the refinement's limit loop and the
summary's limit checks), so a design whose summary says every limit holds passes this check.

Without a recorded model the stroke and velocity cannot be computed from the samples; the check
says so (``value`` NaN, ``detail`` "not checked") and falls back on the header's predicted peaks
when the file has them. The acceleration of an HMD command is its samples, and the force of an
LMS / ATMD command is its samples (the actuator force), whether or not a model is recorded.
"""

from __future__ import annotations

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.verify.player import OVERSAMPLE

__all__ = ["OVERSAMPLE", "peak_between_samples", "plant_record", "recorded_plant"]

#: Key of the design model in a command file's metadata.
PLANT_KEY = "plant"


def plant_record(model) -> dict:
    """The design model as a command file records it (JSON-ready, SI units).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> record = plant_record(sd.shear_building([1e3, 1e3], [1e6, 1e6]).with_damping(
    ...     [[10.0, 0.0], [0.0, 10.0]]))
    >>> sorted(record), record["dofs"]
    (['C', 'K', 'M', 'dofs', 'units'], [1, 2])
    """
    return {"dofs": [int(d) for d in model.dofs], "units": {"M": "kg", "C": "N s/m",
                                                              "K": "N/m"},
            "M": np.asarray(model.M, float).tolist(),
            "C": None if model.C is None else np.asarray(model.C, float).tolist(),
            "K": np.asarray(model.K, float).tolist()}


def recorded_plant(metadata: dict):
    """``(exciter, model)`` from a command file's metadata, or None when it records none.

    InputError when a recorded model or exciter is malformed (a file that claims a model it does
    not hold is not checked against a model it guesses).
    """
    record = metadata.get(PLANT_KEY)
    spec = metadata.get("exciter")
    if not isinstance(record, dict) or not isinstance(spec, dict):
        return None
    from shakerdesign.model.building import BuildingModel
    from shakerdesign.model.exciters import make_exciter

    try:
        M, K = (np.asarray(record[k], dtype=float) for k in ("M", "K"))
        C = None if record.get("C") is None else np.asarray(record["C"], dtype=float)
        model = BuildingModel(M, K, C, [int(d) for d in record["dofs"]], "recorded")
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"command metadata {PLANT_KEY}: not a model ({exc})") from None
    if model.C is None:
        return None
    return make_exciter(spec, "command metadata exciter"), model


def peak_between_samples(exciter, model, command, fs: float, outputs,
                         oversample: int = OVERSAMPLE) -> dict:
    """The peak of each exciter output under the first-order hold the rig plays.

    The command is interpolated linearly between its samples (``oversample`` points per
    interval) and the coupled model is simulated from rest at ``oversample * fs`` (exact FOH
    discretisation, so the fine samples are exact points of the continuous response).

    Parameters
    ----------
    exciter : Exciter
        The exciter that plays the command.
    model : BuildingModel
        The building it stands on (with damping).
    command : (N,) array_like
        The samples as written (N, or m/s^2 for an HMD).
    fs : float
        The rate they are played at, Hz.
    outputs : sequence of str
        Outputs of the coupled model (``"stroke"``, ``"stroke_velocity"``, ``"force"``...).
    oversample : int
        Points per sample interval.

    Returns
    -------
    dict
        ``{output: (peak, t)}``: the largest ``|y|`` and its time in s from the first sample.

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1e4], [4e6]).with_damping([[2e3]])
    >>> u = np.sin(2 * np.pi * np.arange(200) / 200.0) * 1e3
    >>> peaks = peak_between_samples(sd.LMS(100.0, 1), model, u, 50.0, ["force", "stroke"])
    >>> round(peaks["force"][0], 3)
    1000.0
    """
    from shakerdesign.verify.player import coupled_plant, held_response

    u = np.asarray(command, dtype=float)
    if u.size == 0:
        return {o: (0.0, 0.0) for o in outputs}
    L = max(1, int(oversample))
    y = held_response(coupled_plant(exciter, model, L * float(fs)), u, list(outputs), L)
    out = {}
    for name, row in zip(outputs, y, strict=True):
        k = int(np.argmax(np.abs(row)))
        out[name] = (float(abs(row[k])), float(k / L / fs))
    return out
