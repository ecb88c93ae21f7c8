"""Several exciters on one building: one coupled plant with a command input per exciter.

Each exciter adds its own degree of freedom x_d,i (its moving mass, absolute displacement) on
its floor, exactly as :meth:`~shakerdesign.model.exciters.Exciter.couple` does for one; the
devices do not touch each other, so the augmented M, C, K are the building's bordered by one
row and column per exciter (its mass, and its spring and damper to its floor, Eq. 3.11), and
each command enters through that exciter's own influence vector (force on floor and mass, or
the HMD's inertial reaction, Eq. 3.19).

Inputs are ``"command:<label>"``; outputs every floor's ``"<quantity>:<floor>"`` and, per
exciter, ``"stroke:<label>"``, ``"stroke_velocity:<label>"``, ``"device_acceleration:<label>"``
and ``"force:<label>"`` (``"effective_force:<label>"`` for a tuned device), with the label
:func:`exciter_labels` gives (``lms50``, ``hmd5``...).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.exciters import MIN_MASS_RATIO, Exciter
from shakerdesign.model.plant import QUANTITY_UNITS, StateSpacePlant, _require_damping, output_name

#: Per-exciter outputs of the coupled plant, in order, with their units.
DEVICE_OUTPUTS = (("stroke", "m"), ("stroke_velocity", "m/s"), ("device_acceleration", "m/s^2"),
                  ("force", "N"))

#: What an exciter's label may be: a channel name every command-file format keeps.
LABEL_RE = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,31}")


def exciter_labels(exciters: Sequence[Exciter]) -> list[str]:
    """One label per exciter, its type and floor (``lms50``); a repeated one gets ``-2``, ...

    Examples
    --------
    >>> from shakerdesign.model.exciters import HMD, LMS
    >>> exciter_labels([LMS(500e3, 50), LMS(500e3, 76), HMD(1500.0, 76), LMS(1e3, 50)])
    ['lms50', 'lms76', 'hmd76', 'lms50-2']
    """
    labels: list[str] = []
    for ex in exciters:
        base = f"{ex.type}{ex.floor}"
        label, k = base, 1
        while label in labels:
            k += 1
            label = f"{base}-{k}"
        labels.append(label)
    return labels


def command_input(label: str) -> str:
    """The coupled plant's input of exciter ``label``."""
    return f"command:{label}"


def device_output(quantity: str, label: str) -> str:
    """The coupled plant's output ``quantity`` (``"stroke"``...) of exciter ``label``."""
    return f"{quantity}:{label}"


def checked_labels(exciters: Sequence[Exciter], labels: Sequence[str] | None) -> list[str]:
    """``labels`` checked (one per exciter, distinct, short names of letters, digits, ``_`` and
    ``-``), or :func:`exciter_labels` when None.

    Examples
    --------
    >>> from shakerdesign.model.exciters import LMS
    >>> checked_labels([LMS(500e3, 50), LMS(500e3, 76)], ["mid", "roof"])
    ['mid', 'roof']
    """
    if labels is None or not len(labels):
        return exciter_labels(exciters)
    labels = [str(lb) for lb in labels]
    if len(labels) != len(exciters):
        raise InputError(f"`labels`: {len(labels)} given for {len(exciters)} exciters; give one "
                         "per exciter")
    for lb in labels:
        if not LABEL_RE.fullmatch(lb):
            raise InputError(f"`labels`: {lb!r}: expected 1-32 letters, digits, '_' or '-', "
                             "starting with a letter")
    if len(set(labels)) != len(labels):
        raise InputError(f"`labels` {labels}: each exciter needs its own label")
    return labels


def couple_exciters(model: BuildingModel, exciters: Sequence[Exciter],
                    labels: Sequence[str] | None = None) -> StateSpacePlant:
    """The building with every exciter of ``exciters`` on it, one command input each.

    Parameters
    ----------
    model : BuildingModel
        The building (with its damping matrix).
    exciters : sequence of Exciter
        LMS, ATMD and HMD in any mix, each on its floor (two may share a floor).
    labels : sequence of str, optional
        One name per exciter (default :func:`exciter_labels`): the inputs' and outputs' suffix.

    Returns
    -------
    StateSpacePlant
        Inputs ``command:<label>`` (in each exciter's command unit), outputs as the module doc
        says. With one exciter its matrices equal those of ``exciter.couple(model)``.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([2.0e4, 1.0e4], [4.0e7, 1.5e7])
    >>> model = model.with_damping(sd.rayleigh_damping(model, 0.02))
    >>> plant = couple_exciters(model, [sd.LMS(200.0, 1), sd.HMD(100.0, 2)])
    >>> plant.inputs, plant.n_states
    (['command:lms1', 'command:hmd2'], 8)
    """
    _require_damping(model)
    if not exciters:
        raise InputError("`exciters`: none given; expected at least one exciter")
    labels = checked_labels(exciters, labels)
    n, n_e = model.n_dofs, len(exciters)
    na = n + n_e
    Ma = np.zeros((na, na))
    Ma[:n, :n] = model.M
    Ka, Ca = np.zeros_like(Ma), np.zeros_like(Ma)
    Ka[:n, :n], Ca[:n, :n] = model.K, model.C
    b = np.zeros((na, n_e))
    rel = np.zeros((n_e, na))  # relative motion device − floor, one row per exciter
    tuned = []
    for i, ex in enumerate(exciters):
        f = model.index(ex.floor)
        floor_mass = float(model.M[f, f])
        if ex.mass_kg < MIN_MASS_RATIO * floor_mass:
            raise InputError(f"exciter {labels[i]}: mass_kg = {ex.mass_kg:g} is "
                             f"{ex.mass_kg / floor_mass:.3g} of floor {ex.floor}'s mass; "
                             f"expected at least {MIN_MASS_RATIO:g} of it")
        k_t, c_t, b_floor, b_dev = ex._device_matrices()
        rel[i, f], rel[i, n + i] = -1.0, 1.0
        Ma[n + i, n + i] = ex.mass_kg
        Ka += k_t * np.outer(rel[i], rel[i])
        Ca += c_t * np.outer(rel[i], rel[i])
        b[f, i] += b_floor
        b[n + i, i] = b_dev
        tuned.append((k_t, c_t))
    Ma_inv = np.linalg.inv(Ma)
    A = np.block([[np.zeros((na, na)), np.eye(na)], [-Ma_inv @ Ka, -Ma_inv @ Ca]])
    B = np.vstack([np.zeros((na, n_e)), Ma_inv @ b])
    acc_C = np.hstack([-Ma_inv @ Ka, -Ma_inv @ Ca])
    acc_D = Ma_inv @ b
    names: list[str] = []
    rows: list[np.ndarray] = []
    feed: list[np.ndarray] = []
    zero_row, zero_feed = np.zeros(2 * na), np.zeros(n_e)
    # no ground motion on the test building: its relative and absolute accelerations agree
    for q in ("displacement", "velocity", "acceleration", "relative_acceleration"):
        for i, floor in enumerate(model.dofs):
            names.append(output_name(floor, q))
            if q.endswith("acceleration"):
                rows.append(acc_C[i])
                feed.append(acc_D[i])
            else:
                row = zero_row.copy()
                row[i + (na if q == "velocity" else 0)] = 1.0
                rows.append(row)
                feed.append(zero_feed)
    units = {nm: QUANTITY_UNITS[nm.split(":")[0]] for nm in names}
    for i, (ex, label) in enumerate(zip(exciters, labels, strict=True)):
        stroke = np.concatenate([rel[i], np.zeros(na)])
        stroke_vel = np.concatenate([np.zeros(na), rel[i]])
        force = zero_feed.copy()
        force[i] = ex.mass_kg if ex.command_unit == "m/s^2" else 1.0
        device = ((stroke, zero_feed), (stroke_vel, zero_feed), (acc_C[n + i], acc_D[n + i]),
                  (zero_row, force))
        for (quantity, unit), (row, d) in zip(DEVICE_OUTPUTS, device, strict=True):
            names.append(device_output(quantity, label))
            rows.append(row)
            feed.append(d)
            units[names[-1]] = unit
        k_t, c_t = tuned[i]
        if k_t or c_t:
            effective = zero_feed.copy()
            effective[i] = -1.0
            names.append(device_output("effective_force", label))
            rows.append(k_t * stroke + c_t * stroke_vel)
            feed.append(effective)
            units[names[-1]] = "N"
    inputs = [command_input(label) for label in labels]
    return StateSpacePlant(A, B, np.array(rows), np.array(feed), inputs, names,
                           {command_input(lb): ex.command_unit
                            for lb, ex in zip(labels, exciters, strict=True)}, units)
