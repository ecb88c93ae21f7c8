"""A command played on a building: the exciter coupled to it, simulated exactly or on one DFT grid.

:func:`played_response` is the time-stepped simulation of a played command (the exact
first-order-hold discrete model of the coupled building, the one the verifier simulates).
:class:`FrequencyPlayer` gives the same responses without a time loop, for many buildings and
commands at once: the discrete model is evaluated on one DFT grid, the DFT gives the periodic
response, and the difference to the response from rest is the free response A^k (ξ₀ − ξ_p,0),
added exactly, so the result equals the time-stepped simulation to rounding.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

from shakerdesign.core.errors import InputError
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.plant import DiscretePlant, building_plant, observed_states, schur_freqresp

#: Exciter outputs a played command reports, with the key of their peak.
DEVICE_PEAKS = (("stroke", "stroke_peak_m"), ("stroke_velocity", "stroke_velocity_peak_m_s"),
                ("device_acceleration", "device_acceleration_peak_m_s2"),
                ("force", "force_peak_N"))
QUANTITIES = ("acceleration", "displacement")


def coupled_plant(exciter, model: BuildingModel, fs: float) -> DiscretePlant:
    """``exciter`` coupled to ``model``, discretised (first-order hold) at ``fs`` Hz."""
    return exciter.couple(model).discretize(1.0 / fs)


#: Points per sample interval at which the response between samples is measured: the rig's
#: check of a command file and the design's limit loop measure on this one grid.
OVERSAMPLE = 8


def held_response(fine: DiscretePlant, command, outputs, oversample: int = OVERSAMPLE) \
        -> np.ndarray:
    """The outputs of ``fine`` under ``command`` held linearly between its samples.

    ``fine`` is the plant discretised (first-order hold) at ``1 / (oversample fs)``; the command
    is interpolated linearly between its samples (the first-order hold a DAC plays), so the
    rows are exact points of the continuous response, ``oversample`` per sample interval: row
    ``k * oversample`` is sample ``k``.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.model.exciters import LMS
    >>> from shakerdesign.model.building import shear_building
    >>> model = shear_building([1e4], [4e6]).with_damping([[2e3]])
    >>> fine = coupled_plant(LMS(100.0, 1), model, 4 * 50.0)
    >>> held_response(fine, [0.0, 1.0, 0.0], ["force"], oversample=4).round(2)
    array([[0.  , 0.25, 0.5 , 0.75, 1.  , 0.75, 0.5 , 0.25, 0.  ]])
    """
    u = np.asarray(command, dtype=float).reshape(-1)
    L = max(1, int(oversample))
    if u.size == 0:
        return np.zeros((len(outputs), 0))
    fine_u = np.interp(np.arange((u.size - 1) * L + 1) / L, np.arange(u.size), u)
    return fine.simulate(fine_u[None, :], outputs=list(outputs))


def played_response(exciter, model: BuildingModel, command: np.ndarray, fs: float,
                    outputs: list[str]) -> np.ndarray:
    """The responses of ``model`` to ``command`` played by ``exciter``, time-stepped from rest
    on the exact FOH model.

    Parameters
    ----------
    exciter : Exciter
        The exciter that plays the command.
    model : BuildingModel
        The building it stands on.
    command : (N,) ndarray
        The exciter's input (N, or m/s² for an HMD).
    fs : float
        Sample rate, Hz.
    outputs : list of str
        The outputs recorded (``"acceleration:5"``, ``"stroke"``...).

    Returns
    -------
    (len(outputs), N) ndarray

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.model.exciters import HMD
    >>> from shakerdesign.model.tower5 import tower5_model
    >>> y = played_response(HMD(1500.0, 5), tower5_model(), np.ones(50), 100.0,
    ...                     ["acceleration:5", "stroke"])
    >>> y.shape
    (2, 50)
    """
    plant = coupled_plant(exciter, model, fs)
    return plant.simulate(np.asarray(command, dtype=float)[None, :])[plant.rows(outputs)]


def _powers_times(A: np.ndarray, x0: np.ndarray, n: int) -> np.ndarray:
    """[x0, A x0, A² x0, ...] (n columns) by doubling: log2(n) products, no eigenvectors."""
    out = np.empty((A.shape[0], n))
    out[:, 0] = x0
    filled, Ap = 1, A
    while filled < n:
        m = min(filled, n - filled)
        out[:, filled : filled + m] = Ap @ out[:, :m]
        filled += m
        Ap = Ap @ Ap
    return out


class DFTResponse:
    """Responses from rest of a discrete plant's ``outputs`` for inputs of up to ``n_fft`` samples.

    y = C ξ + D u with ξ the FOH state (ξ₀ = −Γ u₀: the physical state starts at zero). The
    periodic state ξ_p = IDFT((zI − A)⁻¹ B U) is corrected by the free response A^k (ξ₀ − ξ_p,0),
    exact for k = 0 … n_fft − 1. Only the states the outputs see are kept (an exciter mass that
    no floor output sees is a pole at z = 1 with no effect on them).
    """

    def __init__(self, plant: DiscretePlant, outputs: list[str], n_fft: int):
        rows = plant.rows(outputs)
        C = plant.Cd[rows]
        keep = observed_states(plant.Ad, C)
        self.A = plant.Ad[np.ix_(keep, keep)]
        lam, V = np.linalg.eig(self.A)
        if keep.size and np.max(np.abs(lam)) >= 1 - 1e-12:
            raise InputError(f"outputs {outputs}: they see a state that does not decay (a free "
                             "rigid-body motion); their response from rest has no DFT form")
        B = plant.Bd[keep]
        self.C, self.D = C[:, keep], plant.Dd[rows]
        self.gamma = plant.gamma[keep] if plant.gamma is not None else np.zeros_like(B)
        self.n_fft = int(n_fft)
        z = np.exp(2j * np.pi * sfft.rfftfreq(self.n_fft))
        if np.linalg.cond(V) < 1e8:
            # (zI − A)⁻¹ B = V diag(1/(z − λ)) V⁻¹ B: one product per frequency instead of a
            # back-substitution (distinct, well-separated poles: a damped building).
            VB = np.linalg.solve(V, B.astype(complex))
            R = 1.0 / (z[None, :] - lam[:, None])
            self.X = np.stack([V @ (VB[:, [i]] * R) for i in range(B.shape[1])], axis=1)
        else:  # (nearly) defective: the Schur form is exact there
            self.X = schur_freqresp(self.A, B, np.eye(keep.size), np.zeros_like(B), z)
        self.outputs = list(outputs)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """(p, n_fft) outputs for inputs ``u`` (m, N ≤ n_fft), zero after N."""
        u = np.atleast_2d(u)
        if u.shape[1] > self.n_fft:
            raise InputError(f"input of {u.shape[1]} samples: longer than the DFT grid "
                             f"({self.n_fft})")
        U = sfft.rfft(u, n=self.n_fft, axis=-1)
        Xi = self.X[:, 0, :] * U[0]
        for i in range(1, U.shape[0]):
            Xi += self.X[:, i, :] * U[i]
        xi = sfft.irfft(Xi, n=self.n_fft, axis=-1)
        xi += _powers_times(self.A, -self.gamma @ u[:, 0] - xi[:, 0], self.n_fft)
        u_pad = np.zeros((u.shape[0], self.n_fft))
        u_pad[:, : u.shape[1]] = u
        return self.C @ xi + self.D @ u_pad


def rigid_device(exciter) -> bool:
    """Whether the exciter's mass moves freely (no spring, no damper to its floor: LMS, HMD)."""
    k_t, c_t, _, _ = exciter._device_matrices()
    return k_t == 0 and c_t == 0


@dataclass(frozen=True)
class PlayGrid:
    """The samples of a played command: its rate, pre-roll, the record and the whole command."""

    fs: float
    n_preroll: int
    n_record: int
    n_command: int

    @property
    def n_postroll(self) -> int:
        return self.n_command - self.n_preroll - self.n_record


@dataclass
class PlayedResponse:
    """One building under a command and under the load (record window)."""

    command: np.ndarray  # (q, N_rec) floor outputs under the command
    load: np.ndarray  # (q, N_rec) floor outputs under the load
    load_decay: np.ndarray  # (q, n_post) free decay after the record
    device: dict  # name -> (N_cmd,) exciter outputs over the whole command


class FrequencyPlayer:
    """Plays commands of one grid on any building in the frequency domain (no time loop).

    Parameters
    ----------
    exciter : Exciter
        The exciter that plays the commands.
    load : Load
        The load whose response each building's own response is (``kind``, ``floors``,
        ``data`` of ``grid.n_record`` samples).
    design_plant : DiscretePlant
        The exciter coupled to the design model: a free exciter mass (LMS, HMD) moves with the
        command alone, so its motion is simulated once there.
    grid : PlayGrid
        The commands' samples.
    floor_outputs : list of str
        The floor outputs compared (``"acceleration:5"``, ...).
    """

    def __init__(self, exciter, load, design_plant: DiscretePlant, grid: PlayGrid,
                 floor_outputs: list[str]):
        self.exciter, self.load, self.design_plant = exciter, load, design_plant
        self.grid = grid
        self.fs, self.dt = grid.fs, 1.0 / grid.fs
        self.n_pre, self.n_rec, self.n_cmd = grid.n_preroll, grid.n_record, grid.n_command
        self.n_post = grid.n_postroll
        self.n_fft = sfft.next_fast_len(self.n_cmd)
        self.outputs = list(floor_outputs)
        self.rigid = rigid_device(exciter)
        floor = exciter.floor
        self.motion = [f"displacement:{floor}", f"velocity:{floor}"]
        self.device_names = [n for n, _ in DEVICE_PEAKS if n in design_plant.outputs]
        self._free_motion: dict = {}

    def free_mass_motion(self, command: np.ndarray) -> tuple[np.ndarray, dict]:
        """A free exciter mass (LMS, HMD) moves with the command alone, on any building: its
        absolute displacement and velocity (x_d = stroke + x_floor, v_d likewise), and the
        device acceleration and force, from one time-stepped run on the design model."""
        key = hashlib.sha1(command.tobytes()).hexdigest()
        if key not in self._free_motion:
            plant = self.design_plant
            y = plant.simulate(command[None, :])
            motion = y[plant.rows(["stroke", "stroke_velocity"])] + y[plant.rows(self.motion)]
            fixed = {n: y[plant.rows([n])[0]] for n in ("device_acceleration", "force")
                     if n in plant.outputs}
            self._free_motion[key] = (motion, fixed)
        return self._free_motion[key]

    def plants(self, model: BuildingModel) -> tuple[DiscretePlant, DiscretePlant]:
        """(exciter coupled to ``model``, ``model`` under the load at the floor outputs)."""
        coupled = coupled_plant(self.exciter, model, self.fs)
        target = building_plant(model, self.load.kind, self.load.floors).select(self.outputs)
        return coupled, target.discretize(self.dt)

    def play(self, model: BuildingModel, commands: list[np.ndarray]) -> list[PlayedResponse]:
        """Each command (N_cmd,) on ``model``; the load response is shared by all."""
        coupled, target = self.plants(model)
        extra = self.motion if self.rigid else self.device_names
        cmd = DFTResponse(coupled, self.outputs + extra, self.n_fft)
        ld = DFTResponse(target, self.outputs, self.n_fft)(self.load.data)
        q = len(self.outputs)
        window = slice(self.n_pre, self.n_pre + self.n_rec)
        out = []
        for u in commands:
            y = cmd(u[None, :])
            if self.rigid:
                motion, fixed = self.free_mass_motion(u)
                stroke = motion - y[q:, : self.n_cmd]
                device = {"stroke": stroke[0], "stroke_velocity": stroke[1], **fixed}
            else:
                device = dict(zip(extra, y[q:, : self.n_cmd], strict=True))
            out.append(PlayedResponse(y[:q, window], ld[:, : self.n_rec],
                                      ld[:, self.n_rec : self.n_rec + self.n_post], device))
        return out

    def own_response(self, model: BuildingModel, outputs: list[str]) -> np.ndarray:
        """(len(outputs), n_fft) response of ``model`` to the load from rest at ``outputs``
        (the record, then its free decay)."""
        _, target = self.plants(model)
        return DFTResponse(target, outputs, self.n_fft)(self.load.data)


def device_peaks(device: dict) -> dict:
    """Peak |value| of each exciter output of a played command, keyed as in
    :data:`DEVICE_PEAKS`."""
    return {key: float(np.max(np.abs(device[name]))) for name, key in DEVICE_PEAKS
            if name in device}
