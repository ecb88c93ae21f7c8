"""Nonlinear simulation of the building with MR dampers and a controller, fixed step.

The linear part (the building, and under the pseudo-test the HMD coupled to it) is the exact
first-order-hold discretisation the verifier uses (:meth:`StateSpacePlant.discretize`), with
two inputs: the excitation (ground acceleration, m/s², or the HMD command, m/s²) and the total
damper force on the dampers' floor (N). The FOH needs the force at the end of each step, which
depends on the motion at that end: it is predicted by linear extrapolation, the dampers are
integrated over the step (:meth:`MRDamper.advance`) to the predicted motion, and the building
then takes the dampers' actual end force. The motion the dampers saw differs from the building's
by Γ·Δf (Γ the FOH state offset, O(dt²/m) in displacement), far below the dampers' pre-yield
displacement; ``tests/test_device_simulate.py`` checks the scheme against the exact linear
answer for a viscous damper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.device.mrdamper import Installation, MRDamper, MRDamperParams
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.exciters import Exciter
from shakerdesign.model.plant import DiscretePlant, StateSpacePlant, building_plant

FORCE_INPUT = "damper_force"
# Damper sub-steps per 10 ms sample: 3 keep the loops within 0.1 % of a 2 kHz integration.
DEFAULT_SUBSTEPS = 3


def dampered_plant(model: BuildingModel, exciter: Exciter | None = None,
                   floor: int = 1) -> StateSpacePlant:
    """The building (bare under ground motion, or coupled to ``exciter``) with a second input,
    ``"damper_force"``: a force (N) on ``floor``, positive in the floor's positive direction.

    Inputs ``["ground", "damper_force"]`` without an exciter, ``["command", "damper_force"]``
    with one. The exciter's mass matrix is block-diagonal (its DOF is its own), so the force
    column is the bare building's M⁻¹ e_floor, padded with zeros for the exciter DOF.
    """
    force = building_plant(model, "force", [floor])
    n = model.n_dofs
    if exciter is None:
        base = building_plant(model, "ground")
        B = np.hstack([base.B, force.B])
        D = np.hstack([base.D, force.D])
        return StateSpacePlant(base.A, B, base.C, D, ["ground", FORCE_INPUT], base.outputs,
                               {"ground": "m/s^2", FORCE_INPUT: "N"}, base.output_units)
    base = exciter.couple(model)
    na = n + 1
    b = np.zeros((2 * na, 1))
    b[na : na + n] = force.B[n:]
    d = np.zeros((len(base.outputs), 1))
    for i, name in enumerate(base.outputs):
        if name in force.outputs:
            d[i] = force.D[force.outputs.index(name)]
    return StateSpacePlant(base.A, np.hstack([base.B, b]), base.C, np.hstack([base.D, d]),
                           [base.inputs[0], FORCE_INPUT], base.outputs,
                           {**base.input_units, FORCE_INPUT: "N"}, base.output_units)


@dataclass
class DeviceResponse:
    """Responses of one simulation: floor outputs, damper force and current over time."""

    fs: float
    t0: float
    outputs: dict  # name -> (N,) array: "displacement:k", "acceleration:k" ...
    force_N: np.ndarray  # total damper force on the floor (N), (N,)
    current_A: np.ndarray  # current delivered to the dampers, (N,)
    command_A: np.ndarray  # current the controller asked for, (N,)
    label: str = ""
    info: dict = field(default_factory=dict)

    @property
    def time(self) -> np.ndarray:
        return self.t0 + np.arange(self.force_N.size) / self.fs

    def peak(self, name: str) -> float:
        return float(np.max(np.abs(self.outputs[name])))

    def peak_acceleration(self, floors) -> float:
        return max(self.peak(f"acceleration:{f}") for f in floors)

    def to_dict(self, floors) -> dict:
        return {"label": self.label, "fs_hz": self.fs, "t0_s": self.t0,
                "duration_s": self.force_N.size / self.fs,
                "peak_displacement_m": {str(f): self.peak(f"displacement:{f}") for f in floors},
                "peak_acceleration_m_s2": {str(f): self.peak(f"acceleration:{f}")
                                           for f in floors},
                "peak_damper_force_N": float(np.max(np.abs(self.force_N))),
                "mean_current_A": float(np.mean(self.current_A)), **self.info}


@dataclass
class Sensors:
    """Measurement noise (RMS, white, seeded) and the current driver's first-order lag."""

    accel_noise_m_s2: float = 0.0
    disp_noise_m: float = 0.0
    force_noise_N: float = 0.0
    driver_lag_s: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for key in ("accel_noise_m_s2", "disp_noise_m", "force_noise_N", "driver_lag_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"sensors.{key} = {value!r}: expected a number >= 0")


class DeviceSimulator:
    """Building + dampers + controller on one excitation channel, at the plant's fixed step.

    Build it once per (model, exciter, installation) and call :meth:`run` for every
    excitation and controller: the discretisation is done here, once.

    Parameters
    ----------
    model : BuildingModel
        The test building (M, C, K).
    params : MRDamperParams or None
        One damper; None for a building without dampers.
    installation : Installation
        How many dampers, between the ground and which floor.
    exciter : HMD, LMS, ATMD or None
        The exciter the pseudo-test command is played through; None: the ground shakes.
    fs : float
        Sample rate of the excitation and of the controller, Hz.
    substeps : int
        Damper sub-steps per sample.

    Examples
    --------
    A two-storey building shaken for 2 s at its first natural frequency (3.85 Hz), bare and
    with one damper held at 2 A between the ground and floor 1:

    >>> import dataclasses
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> from shakerdesign.device.controllers import Passive
    >>> from shakerdesign.device.mrdamper import SPENCER_1997, Installation, MRDamperParams
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> params = MRDamperParams(**SPENCER_1997, max_current_A=2.0)
    >>> sim = sd.DeviceSimulator(model, params, Installation(count=1, floor=1), None, fs=100.0)
    >>> ground = np.sin(2 * np.pi * 3.85 * np.arange(200) / 100.0)          # m/s^2
    >>> bare, damped = sim.run(ground), sim.run(ground, Passive(2.0, 2.0))
    >>> round(damped.peak("displacement:1") / bare.peak("displacement:1"), 2)
    0.58
    >>> round(float(np.max(np.abs(damped.force_N))) / 1e3, 1)             # kN
    1.4
    """

    def __init__(self, model: BuildingModel, params: MRDamperParams | None,
                 installation: Installation, exciter: Exciter | None, fs: float,
                 substeps: int = DEFAULT_SUBSTEPS):
        self.model = model
        self.params = params
        self.installation = installation
        self.exciter = exciter
        self.fs = float(fs)
        self.substeps = int(substeps)
        floor = installation.floor
        plant = dampered_plant(model, exciter, floor)
        self.plant: DiscretePlant = plant.discretize(1.0 / self.fs)
        self.floors = list(model.dofs)
        self.measured = [f"acceleration:{f}" for f in self.floors] + [f"displacement:{floor}"]
        self.recorded = ([f"displacement:{f}" for f in self.floors]
                         + [f"velocity:{floor}"]
                         + [f"acceleration:{f}" for f in self.floors])
        d = self.plant
        self._rows_meas = d.rows(self.measured)
        self._rows_rec = d.rows(self.recorded)
        i_d, i_v = d.outputs.index(f"displacement:{floor}"), d.outputs.index(f"velocity:{floor}")
        self._cd, self._cv = d.Cd[i_d].copy(), d.Cd[i_v].copy()
        self._gd, self._gv = d.Dd[i_d].copy(), d.Dd[i_v].copy()

    def run(self, excitation: np.ndarray, controller=None, *, sensors: Sensors | None = None,
            t0: float = 0.0, label: str = "", fast: bool = True) -> DeviceResponse:
        """Simulate from rest under ``excitation`` (m/s², one sample per step).

        ``controller`` has ``reset()`` and ``step(measured, force_N) -> current_A`` (measured:
        the floor accelerations and the dampers' displacement, in :attr:`measured` order);
        ``None`` means no dampers at all (the uncontrolled building). A controller on a Kalman
        estimate (with ``Lx``, ``Lm`` and ``decide``) runs, with ``fast``, folded into the linear
        recursion: one state [building; estimator prediction], its functionals from one matvec
        a step — the same currents as its ``step`` (``fast=False``), in half the time.

        Parameters
        ----------
        excitation : (N,) array
            Ground acceleration (m/s²) or HMD command, one sample per step.
        controller : optional
            The semi-active controller, or None for the building without dampers.
        sensors : Sensors, optional
            Measurement noise of the controller's channels.
        t0 : float
            Time of the first sample, s.
        label : str
            A name for the response.
        fast : bool
            Fold a Kalman-estimate controller into the linear recursion.

        Returns
        -------
        DeviceResponse
            Floor responses, damper forces and currents over the record.
        """
        e = np.asarray(excitation, dtype=float)
        n = e.size
        d = self.plant
        Xi = np.empty((d.n_states, n))
        f_hist = np.zeros(n)
        cur = np.zeros(n)
        cmd = np.zeros(n)
        assert d.gamma is not None  # discretize() keeps the FOH offset
        xi = -d.gamma @ np.array([e[0], 0.0])
        if controller is None or self.params is None:
            Ad, drive = d.Ad, np.outer(d.Bd[:, 0], e)
            for k in range(n):
                Xi[:, k] = xi
                xi = Ad @ xi + drive[:, k]
        else:
            folded = fast and hasattr(controller, "Lx") and not getattr(controller, "training",
                                                                        False)
            self._run_folded(e, controller if folded else _StepAdapter(controller,
                                                                       len(self.measured)),
                             sensors or Sensors(), xi, Xi, f_hist, cur, cmd)
        U = np.vstack([e, f_hist])
        Y = d.Cd[self._rows_rec] @ Xi + d.Dd[self._rows_rec] @ U
        outputs = dict(zip(self.recorded, Y, strict=True))
        return DeviceResponse(self.fs, t0, outputs, f_hist, cur, cmd, label)

    def _noise(self, sensors: Sensors, n: int):
        """(scale per measured channel, force noise RMS, noise (n, channels + 1) or None)."""
        scale = np.array([sensors.accel_noise_m_s2] * len(self.floors) + [sensors.disp_noise_m])
        noisy = bool(np.any(scale > 0) or sensors.force_noise_N > 0)
        rng = np.random.default_rng(sensors.seed)
        noise = rng.standard_normal((n, scale.size + 1)) if noisy else None
        return scale, sensors.force_noise_N, noise

    def _run_folded(self, e, controller, sensors: Sensors, xi, Xi, f_hist, cur, cmd) -> None:
        """The damped run with the estimator and the controller's functionals in the linear
        recursion (see :meth:`run`); a controller seen through :class:`_StepAdapter` has no
        estimator here and gets all the measured channels."""
        d = self.plant
        n_x = d.n_states
        A1, M, m_f, phi, g_f = controller.estimator.matrices()
        n_e = phi.shape[0]
        Cm = d.Cd[self._rows_meas]
        dme, dmf = d.Dd[self._rows_meas, 0], d.Dd[self._rows_meas, 1]
        Lx, Lm = controller.Lx, controller.Lm
        # x̂ = [M Cm, A1] s + M dme e + M n + (M dmf + m_f) f + m_f n_f, s = [ξ; x̂⁻]
        X_s = np.hstack([M @ Cm, A1])
        S = np.block([[d.Ad, np.zeros((n_x, n_e))], [phi @ X_s]])
        b_e = np.concatenate([d.Bd[:, 0], phi @ M @ dme])
        b_f = np.concatenate([d.Bd[:, 1], phi @ (M @ dmf + m_f) + g_f])
        # y = [Lx x̂; Lm y_meas], each linear in s, e, f and the noise
        Gy = np.vstack([Lx @ X_s, Lm @ np.hstack([Cm, np.zeros((Cm.shape[0], n_e))])])
        gy_e = np.concatenate([Lx @ M @ dme, Lm @ dme])
        gy_f = np.concatenate([Lx @ (M @ dmf + m_f), Lm @ dmf])
        R = np.vstack([np.concatenate([self._cd, np.zeros(n_e)]),
                       np.concatenate([self._cv, np.zeros(n_e)]), Gy])
        drive_s = np.outer(b_e, e)
        drive_r = np.vstack([self._gd[0] * e, self._gv[0] * e, np.outer(gy_e, e)])
        n = e.size
        scale, f_noise, noise = self._noise(sensors, n)
        nf = np.zeros(n)
        if noise is not None:
            nm = (noise[:, :-1] * scale).T  # (channels, n)
            nf = f_noise * noise[:, -1]
            drive_s[n_x:] += phi @ M @ nm + np.outer(phi @ m_f + g_f, nf)
            drive_r[2:] += np.vstack([Lx @ M, Lm]) @ nm + np.outer(
                np.concatenate([Lx @ m_f, np.zeros(Lm.shape[0])]), nf)
        decide = controller.decide
        controller.reset()
        dt = 1.0 / self.fs
        count = self.installation.count
        assert self.params is not None
        damper = MRDamper(self.params, substeps=self.substeps)
        i_max = self.params.max_current_A
        gdf, gvf = self._gd[1], self._gv[1]
        lag = math.exp(-dt / sensors.driver_lag_s) if sensors.driver_lag_s > 0 else 0.0
        s_vec = np.concatenate([xi, np.zeros(n_e)])
        f = f_prev = 0.0
        vals = R @ s_vec + drive_r[:, 0]
        x_k, v_k = float(vals[0]), float(vals[1])
        i_drv = 0.0
        coupling = _Coupling(damper, count, gdf, gvf, dt)
        for k in range(n):
            Xi[:, k] = s_vec[:n_x]
            f_hist[k] = f
            i_cmd = min(max(float(decide(vals[2:] + gy_f * f, f + nf[k])), 0.0), i_max)
            cmd[k] = i_cmd
            i_drv = i_cmd + (i_drv - i_cmd) * lag
            cur[k] = i_drv
            if k == n - 1:
                break
            s_vec = S @ s_vec + drive_s[:, k] + b_f * f
            vals = R @ s_vec + drive_r[:, k + 1]
            f_hat = 2.0 * f - f_prev
            x1 = float(vals[0]) + gdf * f_hat
            v1 = float(vals[1]) + gvf * f_hat
            f_new, x_k, v_k = coupling.step(x_k, v_k, x1, v1, f_hat, i_drv)
            f_prev, f = f, f_new


class _StepAdapter:
    """Any controller with ``reset()`` and ``step(measured, force)`` in the shape the folded
    recursion takes: no estimator states, the functionals are the measured channels."""

    def __init__(self, controller, n_meas: int):
        self.controller = controller
        self.measures = getattr(controller, "needs_measurements", True)
        self.Lx = np.zeros((0, 0))
        self.Lm = np.eye(n_meas) if self.measures else np.zeros((0, n_meas))
        self.estimator = self

    def matrices(self):
        n_meas = self.Lm.shape[1]
        return (np.zeros((0, 0)), np.zeros((0, n_meas)), np.zeros(0), np.zeros((0, 0)),
                np.zeros(0))

    def reset(self) -> None:
        self.controller.reset()

    def decide(self, y, force) -> float:
        return self.controller.step(y if self.measures else None, force)


class _Coupling:
    """The dampers over one step: (force on the floor at its end, N; the end displacement and
    velocity it corresponds to).

    The dampers resist the floor's motion relative to the ground. With the building's end
    motion x1 + Γ_x f, v1 + Γ_v f predicted for f = f̂, one Newton step on
    f = −count·F(x1(f), v1(f)) with the damper's tangent; an explicit coupling is unstable once
    count·∂F/∂v·Γ_v > 1 (the dampers' series dashpot at 3 A). ``gdf``, ``gvf`` are Γ_x, Γ_v.
    """

    __slots__ = ("damper", "count", "gdf", "gvf", "dt")

    def __init__(self, damper: MRDamper, count: int, gdf: float, gvf: float, dt: float):
        self.damper, self.count, self.gdf, self.gvf, self.dt = damper, count, gdf, gvf, dt

    def step(self, x_k, v_k, x1, v1, f_hat, current):
        damper, count, gdf, gvf = self.damper, self.count, self.gdf, self.gvf
        f_a = -count * damper.advance(x_k, v_k, x1, v1, current, self.dt)
        tx, tv = damper.tangent()
        slope = -count * (tx * gdf + tv * gvf)
        f_new = (f_a - slope * f_hat) / (1.0 - slope)
        dfc = f_new - f_hat
        damper.correct(gdf * dfc, gvf * dfc)
        return f_new, x1 + gdf * dfc, v1 + gvf * dfc


def indices(resp: DeviceResponse, uncontrolled: DeviceResponse, floor: int, floors) -> dict:
    """The thesis's two indices (Figs. 3.37–3.40): the peak displacement of the dampers' floor
    and the peak absolute acceleration over all floors, each over the uncontrolled building's
    under the same excitation."""
    j1 = resp.peak(f"displacement:{floor}") / uncontrolled.peak(f"displacement:{floor}")
    j2 = resp.peak_acceleration(floors) / uncontrolled.peak_acceleration(floors)
    return {"J_disp": float(j1), "J_acc": float(j2)}
