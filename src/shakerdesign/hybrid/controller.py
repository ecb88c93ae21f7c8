"""The integrated controller: interface-force computation, numerical substructure and
compensator as one discrete state-space model at the controller rate (Figs. 2.6, 4.5).

Inputs, each sample: the rig's measured channels and the prescribed ground acceleration.
Outputs: the command (first), the reference, the interface force, then every numerical
floor's displacement, velocity and absolute acceleration. The numerical substructure
(Eqs. 2.11–2.15 / 4.5–4.7) and an ITRF are discretised with the triangle-hold equivalent; the
feedforward's reference derivatives are rows of the same model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shakerdesign.hybrid.compensation import Compensator, discrete_compensator, foh_discretise
from shakerdesign.hybrid.substructure import Partition


@dataclass(frozen=True)
class IntegratedController:
    """x_{k+1} = A x_k + B w_k, y_k = C x_k + D w_k at ``fs`` (Ts = 1/fs), names and units."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    fs: float
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]

    @property
    def Ts(self) -> float:
        return 1.0 / self.fs

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def simulate(self, w: np.ndarray) -> np.ndarray:
        """Outputs for inputs ``w`` (n_inputs, N) from rest (the reference for exports)."""
        x = np.zeros(self.n_states)
        out = np.empty((self.C.shape[0], w.shape[1]))
        for k in range(w.shape[1]):
            out[:, k] = self.C @ x + self.D @ w[:, k]
            x = self.A @ x + self.B @ w[:, k]
        return out


def extrapolation_weights(steps: float) -> np.ndarray:
    """Weights of r_k, r_(k-1), r_(k-2) that extrapolate r to k + ``steps`` (a quadratic
    through the three samples; [1, 0, 0] for no lead).

    Examples
    --------
    >>> extrapolation_weights(1.0).tolist()  # r_(k+1) of a quadratic
    [3.0, -3.0, 1.0]
    """
    t = float(steps)
    return np.array([(t + 1) * (t + 2) / 2, -t * (t + 2), t * (t + 1) / 2])


def _derivative_rows(partition: Partition, A, B, C, D, count: int):
    """Continuous rows (R, S) of r, ṙ, r̈ ... on (z, u); beyond the model's own outputs the
    inputs are taken as held (d/dt (R z + S u) = R A z + R B u)."""
    exact = partition.reference_rows()
    lowest = partition.numerical.floors.index(partition.interface_floor) == 0
    rows = []
    for i in range(count):
        if i < exact.shape[0]:
            S = exact[i] @ D
            if i == 2 and lowest:  # the drift of the lowest storey: x1 relative to the ground
                S = S - np.array([0.0, 1.0])
            rows.append((exact[i] @ C, S))
        else:
            R, _ = rows[-1]
            rows.append((R @ A, R @ B))
    return rows


def build_controller(partition: Partition, force_weights: np.ndarray, measured_names,
                     measured_units, motion_channel: int, comp: Compensator,
                     fs: float) -> IntegratedController:
    """Assemble the integrated controller (see the module doc).

    Parameters
    ----------
    partition : Partition
        The numerical substructure and the reference.
    force_weights : ndarray
        Row turning the measured channels into the interface force (Eq. 2.10 or a load cell).
    measured_names, measured_units : sequence of str
        The rig's measured channels (the controller's inputs, before the ground motion).
    motion_channel : int
        Which measured channel is the transfer system's output (the feedback's).
    comp : Compensator
        The compensation.
    fs : float
        Controller rate, Hz.

    Returns
    -------
    IntegratedController
        The discrete state-space controller with its input and output names and units.
    """
    A, B, C, D = partition.numerical.state_space()
    T = 1.0 / fs
    Ad, Bd, Cd, Dd, G1 = foh_discretise(A, B, C, D, T)
    nz = Ad.shape[0]
    n_m = len(measured_names)
    # u = [f, ÿ_g] = Wu w, w = [measured..., ÿ_g]
    Wu = np.zeros((2, n_m + 1))
    Wu[0, :n_m] = force_weights
    Wu[1, n_m] = 1.0
    r_row = partition.reference_row
    r_C, r_D = r_row @ Cd, r_row @ Dd @ Wu
    Ac, Bc, Cc, Dc = discrete_compensator(comp, fs)
    # the ITRF's input: the reference extrapolated lead_s ahead through its last samples
    # (Lagrange through r_k, r_(k-1), r_(k-2)), held in two states
    a = extrapolation_weights(comp.lead_s * fs) if comp.kind == "itrf" else np.zeros(3)
    ne = 2 if comp.kind == "itrf" and comp.lead_s > 0 else 0
    nc = Ac.shape[0] + ne
    Ax = np.zeros((nz + nc, nz + nc))
    Bx = np.zeros((nz + nc, n_m + 1))
    Ax[:nz, :nz] = Ad
    Bx[:nz] = Bd @ Wu
    if comp.kind == "itrf":
        e0 = nz  # extrapolation states r_(k-1), r_(k-2)
        c0 = nz + ne
        # r~ = a0 r + a1 m1 + a2 m2 on the full state
        rt_C = np.zeros(nz + nc)
        rt_C[:nz] = a[0] * r_C if ne else r_C
        rt_D = a[0] * r_D if ne else r_D
        if ne:
            rt_C[e0] = a[1]
            rt_C[e0 + 1] = a[2]
            Ax[e0, :nz] = r_C
            Bx[e0] = r_D
            Ax[e0 + 1, e0] = 1.0
        Ax[c0:] += Bc @ rt_C[None, :]
        Ax[c0:, c0:] += Ac
        Bx[c0:] = Bc @ rt_D[None, :]
        cmd_C = Dc[0, 0] * rt_C
        cmd_C[c0:] += Cc[0]
        cmd_D = Dc[0, 0] * rt_D
    else:
        cmd_C = np.zeros(nz)
        cmd_D = np.zeros(n_m + 1)
        for g, (R, S) in zip(comp.gains, _derivative_rows(partition, A, B, C, D,
                                                          comp.n_derivatives), strict=True):
            cmd_C = cmd_C + g * R
            cmd_D = cmd_D + g * (R @ G1 + S) @ Wu
        k = comp.feedback_gain
        cmd_C = cmd_C + k * r_C
        cmd_D = cmd_D + k * r_D
        cmd_D[motion_channel] -= k
        cmd_C = np.concatenate([cmd_C, np.zeros(nc)])
    f_row_D = Wu[0]
    n_out = Cd.shape[0]
    Cx = np.zeros((3 + n_out, nz + nc))
    Dx = np.zeros((3 + n_out, n_m + 1))
    Cx[0], Dx[0] = cmd_C, cmd_D
    Cx[1, :nz], Dx[1] = r_C, r_D
    Dx[2] = f_row_D
    Cx[3:, :nz] = Cd
    Dx[3:] = Dd @ Wu
    ref_unit = "m/s^2" if partition.reference == "acceleration" else "m"
    floors = partition.numerical.floors
    out_names = (("command", "reference", "interface force")
                 + tuple(f"numerical displacement:{f}" for f in floors)
                 + tuple(f"numerical velocity:{f}" for f in floors)
                 + tuple(f"numerical acceleration:{f}" for f in floors))
    out_units = ((ref_unit, ref_unit, "N") + ("m",) * len(floors) + ("m/s",) * len(floors)
                 + ("m/s^2",) * len(floors))
    return IntegratedController(Ax, Bx, Cx, Dx, float(fs),
                                tuple(measured_names) + ("ground acceleration",),
                                tuple(measured_units) + ("m/s^2",), out_names, out_units)
