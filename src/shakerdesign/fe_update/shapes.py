"""Mode shapes: real shapes from complex residues (Eqs. 3.17-3.18), their complexity, and MAC.

Near resonance each floor's FRF is the mode's resonant term scaled by the floor's modal
amplitude, so the ratio of two floors' FRFs at the resonance is the ratio of their modal
amplitudes, and the sign comes from the relative phase (in phase: same sign; in anti-phase:
opposite). The resonant term is taken from a fit (its residue), which removes the other modes'
background. The modal assurance criterion compares two shapes; it is the one MAC of the
package (the stabilisation diagram's shape check, the twin merge, the update's checks).
"""

from __future__ import annotations

import numpy as np

from shakerdesign.core.errors import InputError

__all__ = ["mac", "mode_shape_from_residues", "mode_complexity"]


def mac(phi_a, phi_b) -> np.ndarray:
    """Modal assurance criterion matrix MAC[i, j] between columns phi_a[:, i] and phi_b[:, j].

    MAC = |phi_a^H phi_b|^2 / ((phi_a^H phi_a)(phi_b^H phi_b)), 1 for parallel shapes, 0 for
    orthogonal ones (and where a shape is zero). A 1-D argument is one shape; complex shapes
    are allowed.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.fe_update.shapes import mac
    >>> mac([1.0, 2.0, 3.0], [2.0, 4.0, 6.0]).round(12)
    array([[1.]])
    >>> mac(np.eye(2), np.array([[1.0], [1.0]])).round(12)
    array([[0.5],
           [0.5]])
    """
    a = np.asarray(phi_a)
    b = np.asarray(phi_b)
    a = a[:, None] if a.ndim == 1 else a
    b = b[:, None] if b.ndim == 1 else b
    if a.shape[0] != b.shape[0]:
        raise InputError(f"MAC: shapes have {a.shape[0]} and {b.shape[0]} DOFs; expected equal")
    num = np.abs(np.conj(a).T @ b) ** 2
    den = np.real(np.sum(np.conj(a) * a, axis=0))[:, None] * np.real(
        np.sum(np.conj(b) * b, axis=0)
    )[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / den, 0.0)


def mode_shape_from_residues(residues: np.ndarray, ref: int | None = None) -> np.ndarray:
    """Real mode shape from complex resonant amplitudes (Eqs. 3.17-3.18).

    phi_i / phi_ref = |R_i| / |R_ref| with the sign of cos(angle R_i - angle R_ref): in phase
    with the reference floor -> same sign, in anti-phase -> opposite. Normalised to a largest
    component of +1. ``ref`` defaults to the largest residue.

    Examples
    --------
    >>> from shakerdesign.fe_update.shapes import mode_shape_from_residues
    >>> mode_shape_from_residues([0.5j, 1.0j, -0.25j])
    array([ 0.5 ,  1.  , -0.25])
    """
    r = np.asarray(residues, dtype=complex)
    if ref is None:
        ref = int(np.argmax(np.abs(r)))
    rel = r * np.exp(-1j * np.angle(r[ref]))
    phi = np.abs(r) * np.sign(np.cos(np.angle(rel)))
    phi[phi == 0] = 0.0
    big = phi[np.argmax(np.abs(phi))]
    return phi / big if big != 0 else phi


def mode_complexity(residues: np.ndarray) -> float:
    """Mode complexity 0 (all components in or out of phase) .. 1 (90 deg apart).

    1 - MPC, MPC being the modal phase collinearity of the complex shape.

    Examples
    --------
    >>> from shakerdesign.fe_update.shapes import mode_complexity
    >>> round(mode_complexity([1 + 1j, -2 - 2j]), 12), round(mode_complexity([1.0, 1j]), 12)
    (0.0, 1.0)
    """
    r = np.asarray(residues, dtype=complex)
    sxx = np.sum(r.real**2)
    syy = np.sum(r.imag**2)
    sxy = np.sum(r.real * r.imag)
    if sxx + syy == 0:
        return float("nan")
    ev = np.linalg.eigvalsh(np.array([[sxx, sxy], [sxy, syy]]))
    return float(1.0 - ((ev[1] - ev[0]) / (ev[1] + ev[0])) ** 2)
