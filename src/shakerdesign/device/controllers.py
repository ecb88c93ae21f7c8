"""Semi-active controllers of the MR dampers (§3.3.3): passive, CO, LYAP, MEDA and SNC.

Every controller sees what the thesis's rig measured (§3.3.5): the absolute accelerations of all
floors, the dampers' displacement (the dampers' floor relative to the ground) and the damper
force, and returns the current (A) for the driver, between 0 and the damper's maximum. Those
needing the state use a Kalman filter (Eqs. 3.24–3.25) built on the *design model*: the bare
building under ground motion with the damper force as a known input; the ground acceleration is
the process noise. Under the pseudo-test the same filter runs on a building that is really shaken
by the HMD on the 5th floor: the controller does not know how the building is excited.

* ``passive:I`` — a constant current I (A).
* ``co`` — clipped-optimal (Dyke et al. 1996): the desired force f_c = −K x̂ of an LQR on the
  dampers' floor displacement and all floor accelerations; current max when (f_c − f) f > 0.
* ``lyap`` — Lyapunov (Jansen & Dyke 2000): current max when x̂ᵀ P B_f f < 0, P from
  Aᵀ P + P A = −Q.
* ``meda`` — maximum energy dissipation: current max when the force opposes the dampers'
  (estimated) velocity, v̂ f < 0.
* ``snc`` — cost-function-based semi-active neuro-control: a small network (features → tanh
  hidden layer → sigmoid current) trained offline on the model by gradient descent of the
  one-step cost ½ (zᵀ W z + r f²), the sensitivity of z to the current taken through the design
  model and the damper's controllable force per ampere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from shakerdesign.core.errors import InputError
from shakerdesign.device.mrdamper import DeviceSpec
from shakerdesign.device.nonlinear import dampered_plant
from shakerdesign.model.building import BuildingModel

CONTROLLER_KINDS = ("passive", "co", "lyap", "meda", "snc")

# Weights: each term of the cost over its typical peak in the study (records scaled to the
# HMD profile): 0.5 mm at the dampers, 0.03 m/s² on the floors, 1 kN of damper force.
# Estimator: accelerometer + DAQ noise 2 mm/s² RMS, displacement sensor 2 µm, ground
# acceleration (the process noise) 0.05 m/s² RMS.
DEFAULTS = {
    "estimator": {"ground_accel_m_s2": 0.05, "accel_noise_m_s2": 0.002, "disp_noise_m": 2e-6},
    "co": {"weight_disp_1_m2": 4e6, "weight_acc_s4_m2": 1.1e3, "weight_force_1_N2": 1e-6},
    "lyap": {"weight_disp_1_m2": 1.0, "weight_vel_s2_m2": 1.0},
    "snc": {"hidden": 6, "epochs": 4, "learning_rate": 0.02, "seed": 0, "train_records": 2,
            "train_duration_s": 30.0, "train_pga_m_s2": 0.15, "weight_disp_1_m2": 4e6,
            "weight_acc_s4_m2": 1.1e3, "weight_force_1_N2": 1e-6},
    "sensors": {"accel_noise_m_s2": 0.0, "disp_noise_m": 0.0, "force_noise_N": 0.0,
                "driver_lag_s": 0.0, "seed": 0},
}


def controller_settings(device: DeviceSpec, override: dict | None = None,
                        where: str = "controller") -> dict:
    """The defaults, then the device file's ``[controller.*]`` tables, then ``override``; an
    unknown table or key is an error naming where it came from."""
    out = {k: dict(v) for k, v in DEFAULTS.items()}
    for source, table in ((device.source + " [controller]", device.controller),
                          (where, override or {})):
        for name, values in table.items():
            if name in ("type", "current_A"):
                continue
            if name not in out or not isinstance(values, dict):
                raise InputError(f"{source}: unknown table {name!r}; expected "
                                 f"{', '.join(out)}")
            for key, value in values.items():
                if key not in out[name]:
                    raise InputError(f"{source}.{name}: unknown key {key!r}; expected "
                                     f"{', '.join(out[name])}")
                if isinstance(value, bool) or not isinstance(value, int | float) \
                        or not math.isfinite(value) or value < 0:
                    raise InputError(f"{source}.{name}.{key} = {value!r}: expected a number "
                                     ">= 0")
                out[name][key] = value
    return out


@dataclass
class DesignModel:
    """The controllers' model: continuous (A, B_f), measured outputs (C_m, D_m), and the ZOH
    discretisation the estimator runs on."""

    A: np.ndarray
    B_ground: np.ndarray
    B_force: np.ndarray
    C_meas: np.ndarray
    D_meas: np.ndarray
    C_acc: np.ndarray
    D_acc: np.ndarray
    disp_index: int
    vel_index: int
    dt: float

    @classmethod
    def build(cls, model: BuildingModel, floor: int, fs: float) -> DesignModel:
        plant = dampered_plant(model, None, floor)
        meas = [f"acceleration:{f}" for f in model.dofs] + [f"displacement:{floor}"]
        acc = [f"acceleration:{f}" for f in model.dofs]
        m = plant.select(meas)
        a = plant.select(acc)
        n = model.n_dofs
        i = model.index(floor)
        return cls(plant.A, plant.B[:, :1], plant.B[:, 1:], m.C, m.D[:, 1:], a.C, a.D[:, 1:],
                   i, n + i, 1.0 / fs)

    def zoh(self):
        """(Φ, Γ_ground, Γ_force) of the zero-order-hold discretisation at dt."""
        n = self.A.shape[0]
        B = np.hstack([self.B_ground, self.B_force])
        block = np.zeros((n + 2, n + 2))
        block[:n, :n] = self.A * self.dt
        block[:n, n:] = B * self.dt
        em = sla.expm(block)
        return em[:n, :n], em[:n, n : n + 1], em[:n, n + 1 :]


class KalmanEstimator:
    """Steady-state Kalman filter (Eqs. 3.24–3.25, discrete, filtered form) of the design
    model's state from the measured floor accelerations, the dampers' displacement and the
    measured damper force (a known input); the ground acceleration is the process noise."""

    def __init__(self, dm: DesignModel, settings: dict):
        phi, g_w, g_f = dm.zoh()
        n_acc = dm.C_acc.shape[0]
        s = settings
        r = np.array([s["accel_noise_m_s2"] ** 2] * n_acc + [s["disp_noise_m"] ** 2])
        if np.any(r <= 0) or s["ground_accel_m_s2"] <= 0:
            raise InputError("controller.estimator: noise levels must be > 0 for the filter")
        q = (s["ground_accel_m_s2"] ** 2) * (g_w @ g_w.T)
        P = sla.solve_discrete_are(phi.T, dm.C_meas.T, q + 1e-30 * np.eye(phi.shape[0]),
                                   np.diag(r))
        S = dm.C_meas @ P @ dm.C_meas.T + np.diag(r)
        self.gain = np.linalg.solve(S, dm.C_meas @ P).T  # M = P Cᵀ S⁻¹
        self.phi, self.g_f = phi, g_f[:, 0]
        self.C, self.D = dm.C_meas, dm.D_meas[:, 0]
        self.x_pred = np.zeros(phi.shape[0])
        self.x = np.zeros(phi.shape[0])

    def matrices(self):
        """(A1, M, m_f, Φ, Γ_f): x̂ = A1 x̂⁻ + M y + m_f f and x̂⁻_next = Φ x̂ + Γ_f f."""
        n = self.phi.shape[0]
        return (np.eye(n) - self.gain @ self.C, self.gain, -self.gain @ self.D, self.phi,
                self.g_f)

    def reset(self) -> None:
        self.x_pred = np.zeros_like(self.x_pred)
        self.x = np.zeros_like(self.x)

    def update(self, meas: np.ndarray, force: float) -> np.ndarray:
        """x̂_k|k from y_k and f_k; then the prediction x̂_k+1|k with f held over the step."""
        innov = meas - self.C @ self.x_pred - self.D * force
        self.x = self.x_pred + self.gain @ innov
        self.x_pred = self.phi @ self.x + self.g_f * force
        return self.x


class Passive:
    """A constant current (A)."""

    kind = "passive"
    needs_measurements = False

    def __init__(self, current_A: float, max_current_A: float):
        if not (math.isfinite(current_A) and 0 <= current_A <= max_current_A):
            raise InputError(f"passive current {current_A!r} A: expected 0 ... "
                             f"{max_current_A:g} A")
        self.current = float(current_A)
        self.label = f"passive {self.current:.1f} A"

    def reset(self) -> None:
        pass

    def step(self, meas, force) -> float:
        return self.current


class _Estimating:
    """A controller on the Kalman estimate. It needs only a few linear functionals of the
    estimate x̂ (rows ``Lx``) and of the measured channels (rows ``Lm``), and decides the current
    from them and the measured force: :meth:`decide`. :meth:`step` is that on one sample; the
    simulator folds the estimator and the functionals into its own linear recursion instead
    (:meth:`DeviceSimulator.run`), which gives the same currents faster."""

    kind = ""
    label = ""

    def __init__(self, dm: DesignModel, settings: dict, max_current_A: float):
        self.dm = dm
        self.estimator = KalmanEstimator(dm, settings["estimator"])
        self.i_max = float(max_current_A)
        n = dm.A.shape[0]
        self.Lx = np.zeros((0, n))
        self.Lm = np.zeros((0, dm.C_meas.shape[0]))

    def reset(self) -> None:
        self.estimator.reset()

    def step(self, meas, force) -> float:
        x = self.estimator.update(meas, force)
        return self.decide(np.concatenate([self.Lx @ x, self.Lm @ meas]), force)

    def decide(self, y, force) -> float:
        raise NotImplementedError


def _output_weights(dm: DesignModel, table: dict):
    """(Q, R, N) of the cost ∫ w_d d² + w_a Σ a_j² + w_f f² on the design model."""
    n = dm.A.shape[0]
    c_d = np.zeros((1, n))
    c_d[0, dm.disp_index] = 1.0
    Cz = np.vstack([c_d, dm.C_acc])
    Dz = np.vstack([np.zeros((1, 1)), dm.D_acc])
    W = np.diag([table["weight_disp_1_m2"]] + [table["weight_acc_s4_m2"]] * dm.C_acc.shape[0])
    Q = Cz.T @ W @ Cz
    Q = 0.5 * (Q + Q.T)  # exactly symmetric for the Riccati solver
    N = Cz.T @ W @ Dz
    R = Dz.T @ W @ Dz + table["weight_force_1_N2"]
    return Q, R, N, Cz, Dz, W


class ClippedOptimal(_Estimating):
    """CO: LQR desired force from the Kalman estimate, current switched by the clipping rule."""

    kind, label = "co", "CO"

    def __init__(self, dm, settings, max_current_A):
        import control

        super().__init__(dm, settings, max_current_A)
        Q, R, N, *_ = _output_weights(dm, settings["co"])
        K, _, _ = control.lqr(dm.A, dm.B_force, Q, R, N)
        self.K = np.asarray(K)[0]
        self.Lx = -self.K[None, :]  # the desired force f_c = −K x̂

    def decide(self, y, force) -> float:
        return self.i_max if (y[0] - force) * force > 0 else 0.0


class Lyapunov(_Estimating):
    """LYAP: current max when x̂ᵀ P B_f f < 0 (the Lyapunov function decreases fastest)."""

    kind, label = "lyap", "LYAP"

    def __init__(self, dm, settings, max_current_A):
        super().__init__(dm, settings, max_current_A)
        t = settings["lyap"]
        n = dm.A.shape[0] // 2
        Q = np.diag([t["weight_disp_1_m2"]] * n + [t["weight_vel_s2_m2"]] * n)
        P = sla.solve_continuous_lyapunov(dm.A.T, -Q)
        self.pb = P @ dm.B_force[:, 0]
        self.Lx = self.pb[None, :]

    def decide(self, y, force) -> float:
        return self.i_max if y[0] * force < 0 else 0.0


class MaxEnergy(_Estimating):
    """MEDA: current max while the damper force dissipates energy (opposes the velocity)."""

    kind, label = "meda", "MEDA"

    def __init__(self, dm, settings, max_current_A):
        super().__init__(dm, settings, max_current_A)
        self.Lx = np.zeros((1, dm.A.shape[0]))
        self.Lx[0, dm.vel_index] = 1.0

    def decide(self, y, force) -> float:
        return self.i_max if y[0] * force < 0 else 0.0


class NeuroSNC(_Estimating):
    """SNC: features (dampers' displacement and estimated velocity, 1st- and top-floor
    accelerations, damper force; each over a reference scale) → tanh hidden layer → sigmoid
    current. Trained by :func:`shakerdesign.device.fidelity.train_snc`; numpy only."""

    kind, label = "snc", "SNC"
    REFS = (1e-3, 1e-2, 0.3, 0.3, 1e4)  # m, m/s, m/s², m/s², N

    def __init__(self, dm, settings, max_current_A, kappa_N_A: float):
        super().__init__(dm, settings, max_current_A)
        t = settings["snc"]
        rng = np.random.default_rng(int(t["seed"]))
        h = int(t["hidden"])
        if h < 1:
            raise InputError("controller.snc.hidden: expected an integer >= 1")
        self.W1 = rng.normal(0.0, 0.5, (h, len(self.REFS)))
        self.b1 = np.zeros(h)
        self.w2 = rng.normal(0.0, 0.5, h)
        self.b2 = 0.0
        self.kappa = float(kappa_N_A)  # controllable force per ampere, all dampers, N/A
        self.lr = float(t["learning_rate"])
        self.training = False
        self.refs = np.array(self.REFS)
        import control

        Q, R, N, Cz, Dz, W = _output_weights(dm, t)
        _, S, _ = control.lqr(dm.A, dm.B_force, Q, R, N)
        phi, _, g_f = dm.zoh()
        self.S, self.g_f = np.asarray(S), g_f[:, 0]
        self.Cz, self.Dz, self.W = Cz, Dz[:, 0], W
        self.dz_df = (Cz @ g_f + Dz)[:, 0]  # sensitivity of z_k+1 to f_k held over the step
        self.r_f = float(t["weight_force_1_N2"])
        self.n_acc = dm.C_acc.shape[0]
        self.dt = dm.dt
        # y = [v̂ (estimated velocity), d (measured displacement), a_1, a_top (measured)]
        self.Lx = np.zeros((1, dm.A.shape[0]))
        self.Lx[0, dm.vel_index] = 1.0
        self.Lm = np.zeros((3, dm.C_meas.shape[0]))
        self.Lm[0, -1] = self.Lm[1, 0] = self.Lm[2, self.n_acc - 1] = 1.0

    def decide(self, y, force) -> float:
        s = np.array([y[1], y[0], y[2], y[3], force]) / self.refs
        hid = np.tanh(self.W1 @ s + self.b1)
        o = 1.0 / (1.0 + math.exp(-float(self.w2 @ hid + self.b2)))
        if self.training:
            self._learn(s, hid, o, self.estimator.x, force)
        return self.i_max * o

    def _learn(self, s, hid, o, x, force) -> None:
        # The cost of the step plus the cost-to-go V(x) = xᵀ S x of the LQR with the same
        # weights (its Riccati solution): J = ½ (zᵀ W z + r f²) dt + V(x_k+1); its derivative
        # in the force through the design model, times the force's in the current (more
        # current, more force against the dampers' velocity).
        x_next = self.estimator.x_pred
        z_next = self.Cz @ x_next + self.Dz * force
        dJ_df = (float((self.W @ z_next) @ self.dz_df) + self.r_f * force) * self.dt \
            + 2.0 * float((self.S @ x_next) @ self.g_f)
        df_di = -math.copysign(self.kappa, x[self.dm.vel_index])
        g = dJ_df * df_di * self.i_max * o * (1.0 - o)  # ∂J/∂(pre-sigmoid)
        g = max(-1.0, min(1.0, g))
        grad_h = g * self.w2 * (1.0 - hid**2)
        self.w2 -= self.lr * g * hid
        self.b2 -= self.lr * g
        self.W1 -= self.lr * np.outer(grad_h, s)
        self.b1 -= self.lr * grad_h

    def to_dict(self) -> dict:
        return {"W1": self.W1.tolist(), "b1": self.b1.tolist(), "w2": self.w2.tolist(),
                "b2": self.b2, "feature_refs": list(self.REFS)}


def controllable_force(device: DeviceSpec) -> float:
    """One damper's controllable force at the design velocity (N), from its calibration record
    or, without one, from a harmonic test of the parameters."""
    achieved = device.calibration.get("achieved", {})
    if "controllable_N" in achieved:
        return float(achieved["controllable_N"])
    from shakerdesign.device.mrdamper import harmonic_loop

    p = device.params
    return (harmonic_loop(p, p.max_current_A).force_at_peak_velocity_N
            - harmonic_loop(p, 0.0).force_at_peak_velocity_N)


def parse_controller(controller: str) -> tuple[str, float | None]:
    """``"passive:1.0"`` → ("passive", 1.0); ``"co"`` → ("co", None)."""
    spec = controller
    text = str(spec).strip().lower()
    kind, _, arg = text.partition(":")
    if kind not in CONTROLLER_KINDS:
        raise InputError(f"`controller` {spec!r}: expected passive:CURRENT_A, co, lyap, meda, "
                         "snc, or a controller TOML file")
    if kind == "passive":
        try:
            return kind, float(arg)
        except ValueError:
            raise InputError(f"`controller` {spec!r}: expected passive:CURRENT_A, e.g. "
                             "passive:1.0") from None
    if arg:
        raise InputError(f"`controller` {spec!r}: {kind} takes no argument")
    return kind, None


def make_controller(kind: str, device: DeviceSpec, model: BuildingModel, fs: float, *,
                    current_A: float | None = None, settings: dict | None = None,
                    trainer=None):
    """One controller for ``device`` installed in ``model`` at sample rate ``fs`` (Hz).

    Parameters
    ----------
    kind : {"passive", "co", "lyap", "meda", "snc"}
    device : DeviceSpec
        The dampers (current range, installation floor, controllable force).
    model : BuildingModel
        The design model of the estimator and of the CO/LYAP/SNC gains.
    fs : float
        The controller's sample rate, Hz.
    current_A : float, optional
        The passive current, A.
    settings : dict, optional
        :func:`controller_settings` (defaults ← the device file's ``[controller.*]``).
    trainer : callable, optional
        ``trainer(controller)`` trains an SNC (:func:`shakerdesign.device.fidelity.train_snc`).

    Returns
    -------
    Passive | ClippedOptimal | Lyapunov | MaxEnergy | NeuroSNC

    Examples
    --------
    The maximum-energy-dissipation controller of one damper on floor 1 of a two-storey
    building, run by the simulator: it switches the current between the damper's 0 and 2 A:

    >>> import dataclasses
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> from shakerdesign.device.mrdamper import (SPENCER_1997, DeviceSpec, Installation,
    ...                                          MRDamperParams)
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> device = DeviceSpec(MRDamperParams(**SPENCER_1997, max_current_A=2.0),
    ...                     Installation(count=1, floor=1), calibration={}, controller={})
    >>> meda = sd.make_controller("meda", device, model, fs=100.0)
    >>> meda.kind, meda.label
    ('meda', 'MEDA')
    >>> sim = sd.DeviceSimulator(model, device.params, device.installation, None, fs=100.0)
    >>> response = sim.run(np.sin(2 * np.pi * 3.85 * np.arange(200) / 100.0), meda)
    >>> sorted({float(current) for current in response.current_A})
    [0.0, 2.0]
    >>> sd.make_controller("passive", device, model, fs=100.0, current_A=1.0).label
    'passive 1.0 A'
    """
    settings = settings or controller_settings(device)
    i_max = device.params.max_current_A
    if kind == "passive":
        return Passive(float(current_A if current_A is not None else 0.0), i_max)
    dm = DesignModel.build(model, device.installation.floor, fs)
    if kind == "co":
        return ClippedOptimal(dm, settings, i_max)
    if kind == "lyap":
        return Lyapunov(dm, settings, i_max)
    if kind == "meda":
        return MaxEnergy(dm, settings, i_max)
    if kind == "snc":
        kappa = device.installation.count * controllable_force(device) / i_max
        ctrl = NeuroSNC(dm, settings, i_max, kappa)
        if trainer is not None:
            trainer(ctrl)
        return ctrl
    raise InputError(f"controller {kind!r}: expected one of {', '.join(CONTROLLER_KINDS)}")
