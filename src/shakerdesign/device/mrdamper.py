"""The MR damper: Spencer et al.'s (1997) modified Bouc–Wen model with current-dependent
parameters and first-order current dynamics, calibrated to the thesis's 1-ton damper (§3.3.2).

The model (force F the damper exerts, N; x the piston displacement, m; y an internal
displacement, m; z the evolutionary (hysteretic) variable, m; u the effective coil current, A)::

    F  = α(u) z + c0(u) (ẋ − ẏ) + k0 (x − y) + k1 x
    ẏ  = [α(u) z + c0(u) ẋ + k0 (x − y)] / [c0(u) + c1(u)]
    ż  = −γ |ẋ − ẏ| z |z|^(n−1) − β (ẋ − ẏ) |z|^n + A (ẋ − ẏ)
    u̇  = −η (u − i)            (i: the current the driver delivers)

with p(u) = p_a + p_b u for p = α, c0, c1 (linear in the current, as Spencer's in the voltage).
The accumulator offset x0 of Spencer's model is left out: its constant preload k1 x0 is balanced
when a damper is installed in a building. The internal states are stiff (the pre-yield rate
α A / (c0 + c1) is ~10³ s⁻¹), so :meth:`MRDamper.advance` takes linearly implicit
(Rosenbrock–Euler) sub-steps, stable at any sub-step.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.readers import read_toml

# Shape of Spencer et al. (1997)'s damper, SI: the calibration scales the force parameters.
SPENCER_1997 = {
    "alpha_a_N_m": 14000.0, "alpha_b_N_m_A": 69500.0, "c0a_Ns_m": 2100.0, "c0b_Ns_m_A": 350.0,
    "c1a_Ns_m": 28300.0, "c1b_Ns_m_A": 295.0, "k0_N_m": 4690.0, "k1_N_m": 500.0,
    "gamma_1_m2": 3.63e6, "beta_1_m2": 3.63e6, "A": 301.0, "n": 2.0, "eta_1_s": 190.0,
}
PARAM_KEYS = tuple(SPENCER_1997)
# The shape used for the thesis's damper: Spencer's, except that the series dashpot c1 grows
# with the current as α does (c1b/c1a = αb/αa). With Spencer's c1b (1 % of c1a per volt) the
# force below the yield velocity α z_ss / c1 (~3 mm/s) is c1 ẋ whatever the current, and the
# tower's 1st floor moves at 1–5 mm/s under records scaled to the HMD's profile: the current
# would then change nothing. MR fluid stiffens with the field also before it yields, which is
# what a current-dependent c1 models.
SHAPE_1T = {**SPENCER_1997,
            "c1b_Ns_m_A": SPENCER_1997["c1a_Ns_m"] * SPENCER_1997["alpha_b_N_m_A"]
            / SPENCER_1997["alpha_a_N_m"]}


@dataclass(frozen=True)
class MRDamperParams:
    """Parameters of one damper (SI; keys carry their units) and its current range."""

    alpha_a_N_m: float
    alpha_b_N_m_A: float
    c0a_Ns_m: float
    c0b_Ns_m_A: float
    c1a_Ns_m: float
    c1b_Ns_m_A: float
    k0_N_m: float
    k1_N_m: float
    gamma_1_m2: float
    beta_1_m2: float
    A: float
    n: float
    eta_1_s: float
    max_current_A: float = 3.0

    def __post_init__(self):
        for key, value in asdict(self).items():
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise InputError(f"damper.{key} = {value!r}: expected a finite number")
        for key in ("alpha_a_N_m", "c0a_Ns_m", "c1a_Ns_m", "eta_1_s", "max_current_A", "n",
                    "A"):
            if not getattr(self, key) > 0:
                raise InputError(f"damper.{key} = {getattr(self, key)}: expected > 0")
        for key in ("alpha_b_N_m_A", "c0b_Ns_m_A", "c1b_Ns_m_A", "k0_N_m", "k1_N_m"):
            if getattr(self, key) < 0:
                raise InputError(f"damper.{key} = {getattr(self, key)}: expected >= 0")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class MRDamper:
    """One damper's state (y, z, u) and its fixed-step integrator.

    ``substeps`` linearly implicit sub-steps per call of :meth:`advance`; the piston motion is
    interpolated linearly between the two ends of the step.
    """

    params: MRDamperParams
    substeps: int = 5
    y: float = 0.0
    z: float = 0.0
    u: float = 0.0
    _p: tuple = field(default=(), repr=False)
    _decay: float = field(default=1.0, repr=False)
    _decay_dt: float = field(default=-1.0, repr=False)
    _sens: tuple = field(default=(0.0, 0.0, 0.0, 0.0), repr=False)
    _dF: tuple = field(default=(0.0, 0.0), repr=False)

    def __post_init__(self):
        p = self.params
        self._p = (p.alpha_a_N_m, p.alpha_b_N_m_A, p.c0a_Ns_m, p.c0b_Ns_m_A, p.c1a_Ns_m,
                   p.c1b_Ns_m_A, p.k0_N_m, p.k1_N_m, p.gamma_1_m2, p.beta_1_m2, p.A, p.n,
                   p.eta_1_s)

    def reset(self) -> None:
        self.y = self.z = self.u = 0.0

    def force(self, x: float, v: float) -> float:
        """F at piston displacement x (m) and velocity v (m/s) in the present state, N."""
        aa, ab, c0a, c0b, c1a, c1b, k0, k1, *_ = self._p
        u = self.u
        alpha, c0, c1 = aa + ab * u, c0a + c0b * u, c1a + c1b * u
        ydot = (alpha * self.z + c0 * v + k0 * (x - self.y)) / (c0 + c1)
        return alpha * self.z + c0 * (v - ydot) + k0 * (x - self.y) + k1 * x

    def advance(self, x0: float, v0: float, x1: float, v1: float, current: float,
                dt: float) -> float:
        """Move the piston over one step and return the force at its end.

        Also keeps the sensitivities of the end state and force to the end motion (x1, v1)
        through the sub-steps (frozen Jacobian), for :meth:`tangent` and :meth:`correct`.

        Parameters
        ----------
        x0, v0 : float
            Piston displacement (m) and velocity (m/s) at the start of the step.
        x1, v1 : float
            The same at its end; the motion is linear in between.
        current : float
            Current the driver delivers over the step, A (the coil follows with η).
        dt : float
            Step, s.

        Returns
        -------
        float
            The force F at the end of the step, N.
        """
        aa, ab, c0a, c0b, c1a, c1b, k0, k1, gam, bet, a_bw, n, eta = self._p
        m = self.substeps
        h = dt / m
        if self._decay_dt != dt:
            self._decay, self._decay_dt = math.exp(-eta * h), dt
        decay = self._decay
        square = n == 2.0
        dx, dv = (x1 - x0) / m, (v1 - v0) / m
        y, z, u = self.y, self.z, self.u
        x, v = x0, v0
        syx = szx = syv = szv = 0.0  # d(y, z)/d(x1, v1)
        for j in range(1, m + 1):
            x += dx
            v += dv
            sj = j / m
            u = current + (u - current) * decay
            alpha, c0 = aa + ab * u, c0a + c0b * u
            inv_cs = 1.0 / (c0 + c1a + c1b * u)
            gy = (alpha * z + c0 * v + k0 * (x - y)) * inv_cs
            r = v - gy
            az = z if z >= 0 else -z
            ar = r if r >= 0 else -r
            zn1 = az if square else az ** (n - 1.0)
            gz = a_bw * r - (gam * ar * z + bet * r * az) * zn1
            # Jacobian of (gy, gz) in (y, z), then (I − h J) Δ = h g
            gyy, gyz = -k0 * inv_cs, alpha * inv_cs
            dgz_dr = a_bw - (gam * (z if r >= 0 else -z) + bet * az) * zn1
            dgz_dz = -(gam * ar + bet * (r if z >= 0 else -r)) * n * zn1
            m11, m12 = 1.0 - h * gyy, -h * gyz
            m21, m22 = h * dgz_dr * gyy, 1.0 - h * (dgz_dz - dgz_dr * gyz)
            inv_det = 1.0 / (m11 * m22 - m12 * m21)
            hdet = h * inv_det
            y += hdet * (m22 * gy - m12 * gz)
            z += hdet * (m11 * gz - m21 * gy)
            # σ_j = (I − h J)⁻¹ (σ_j−1 + h ∂g/∂p s_j), p = x1, v1
            gyx, gyv = k0 * inv_cs, c0 * inv_cs
            ry, rz = syx + h * gyx * sj, szx - h * dgz_dr * gyx * sj
            syx, szx = inv_det * (m22 * ry - m12 * rz), inv_det * (m11 * rz - m21 * ry)
            ry, rz = syv + h * gyv * sj, szv + h * dgz_dr * (1.0 - gyv) * sj
            syv, szv = inv_det * (m22 * ry - m12 * rz), inv_det * (m11 * rz - m21 * ry)
        self.y, self.z, self.u = y, z, u
        self._sens = (syx, szx, syv, szv)
        alpha, c0 = aa + ab * u, c0a + c0b * u
        c1 = c1a + c1b * u
        w = c1 / (c0 + c1)
        self._dF = (w * (alpha * szx - k0 * syx + k0) + k1, w * (alpha * szv - k0 * syv + c0))
        # F = c1/(c0 + c1) · [α z + c0 ẋ + k0 (x − y)] + k1 x
        return w * (alpha * z + c0 * v1 + k0 * (x1 - y)) + k1 * x1

    def tangent(self) -> tuple[float, float]:
        """(∂F/∂x1, ∂F/∂v1) of the last :meth:`advance` (N/m, N·s/m)."""
        return self._dF

    def correct(self, dx1: float, dv1: float) -> None:
        """Shift the state of the last :meth:`advance` to an end motion moved by (dx1, dv1),
        to first order."""
        syx, szx, syv, szv = self._sens
        self.y += syx * dx1 + syv * dv1
        self.z += szx * dx1 + szv * dv1


@dataclass
class Installation:
    """Where the dampers are: ``count`` identical dampers between the ground and ``floor``."""

    count: int = 2
    floor: int = 1

    def __post_init__(self):
        if int(self.count) != self.count or self.count < 1:
            raise InputError(f"installation.count = {self.count}: expected an integer >= 1")
        self.count = int(self.count)
        self.floor = int(self.floor)


@dataclass
class DeviceSpec:
    """A device file: the damper, its installation, the calibration record and controller
    defaults (tables ``[controller.*]``)."""

    params: MRDamperParams
    installation: Installation
    calibration: dict
    controller: dict
    source: str = ""

    def to_dict(self) -> dict:
        return {"damper": self.params.to_dict(), "installation": asdict(self.installation),
                "calibration": self.calibration, "source": self.source}


DEVICE_TABLES = {"name", "damper", "installation", "calibration", "controller"}


def device_from_dict(raw: dict, where: str = "device") -> DeviceSpec:
    """A :class:`DeviceSpec` from a parsed TOML dict; errors name ``where`` and the entry."""
    unknown = set(raw) - DEVICE_TABLES
    if unknown:
        raise InputError(f"{where}: unknown table(s) {', '.join(sorted(unknown))}; expected "
                         f"{', '.join(sorted(DEVICE_TABLES))}")
    damper = raw.get("damper")
    if not isinstance(damper, dict):
        raise InputError(f"{where}: missing [damper] table")
    allowed = set(PARAM_KEYS) | {"max_current_A"}
    bad = set(damper) - allowed
    if bad:
        raise InputError(f"{where} [damper]: unknown key(s) {', '.join(sorted(bad))}; expected "
                         f"{', '.join(sorted(allowed))}")
    missing = [k for k in PARAM_KEYS if k not in damper]
    if missing:
        raise InputError(f"{where} [damper]: missing {', '.join(missing)}")
    for key, value in damper.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{where} [damper].{key} = {value!r}: expected a number")
    try:
        params = MRDamperParams(**{k: float(v) for k, v in damper.items()})
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    inst = raw.get("installation", {})
    if not isinstance(inst, dict) or set(inst) - {"count", "floor"}:
        raise InputError(f"{where} [installation]: expected keys count, floor")
    try:
        installation = Installation(**inst)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    controller = raw.get("controller", {})
    if not isinstance(controller, dict):
        raise InputError(f"{where} [controller]: expected a table")
    return DeviceSpec(params, installation, dict(raw.get("calibration", {})), controller, where)


def load_device(path) -> DeviceSpec:
    """Read a device file (TOML, e.g. ``cli/mr-damper-1t.toml``).

    Examples
    --------
    Two of Spencer et al.'s (1997) dampers between the ground and floor 1, written and read
    back:

    >>> import pathlib, tempfile
    >>> import tomli_w
    >>> import shakerdesign as sd
    >>> from shakerdesign.device.mrdamper import SPENCER_1997
    >>> table = {"damper": {**SPENCER_1997, "max_current_A": 2.0},
    ...          "installation": {"count": 2, "floor": 1}}
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = pathlib.Path(folder) / "damper.toml"
    ...     _ = path.write_text(tomli_w.dumps(table))
    ...     device = sd.load_device(path)
    >>> device.installation, device.params.max_current_A, device.params.n
    (Installation(count=2, floor=1), 2.0, 2.0)
    """
    return device_from_dict(read_toml(path, "device file"), where=str(path))


# ---------------------------------------------------------------------------------------------
# Harmonic tests and calibration (§3.3.2, Fig. 3.33(c))
# ---------------------------------------------------------------------------------------------

@dataclass
class HysteresisLoop:
    """One steady cycle of a harmonic test: x = X sin(2π f t) at a constant current."""

    current_A: float
    freq_hz: float
    amplitude_m: float
    x_m: np.ndarray
    v_m_s: np.ndarray
    force_N: np.ndarray

    @property
    def force_at_peak_velocity_N(self) -> float:
        """F where ẋ = +X·2πf (the force at the design velocity read off the F–v loop)."""
        return float(self.force_N[int(np.argmax(self.v_m_s))])

    def to_dict(self) -> dict:
        return {"current_A": self.current_A, "freq_hz": self.freq_hz,
                "amplitude_m": self.amplitude_m,
                "peak_velocity_m_s": float(np.max(self.v_m_s)),
                "force_at_peak_velocity_N": self.force_at_peak_velocity_N,
                "peak_force_N": float(np.max(np.abs(self.force_N)))}


def harmonic_loop(params: MRDamperParams, current_A: float, *, velocity_m_s: float = 0.06,
                  freq_hz: float = 1.0, cycles: int = 3, fs: float = 2000.0) -> HysteresisLoop:
    """The damper under x = X sin(2π f t), X = velocity / (2π f), at a constant current held
    from the start (the current dynamics settled); the last of ``cycles`` cycles is returned.

    Parameters
    ----------
    params : MRDamperParams
    current_A : float
        The constant current, A.
    velocity_m_s : float
        Peak velocity X·2πf, m/s (the thesis's design velocity 0.06 m/s).
    freq_hz : float
        Test frequency, Hz.
    cycles : int
        Cycles simulated; the last one is kept (steady).
    fs : float
        Integration rate, Hz.

    Returns
    -------
    HysteresisLoop
    """
    w = 2 * np.pi * freq_hz
    amp = velocity_m_s / w
    n_cycle = int(round(fs / freq_hz))
    t = np.arange(cycles * n_cycle + 1) / fs
    x = amp * np.sin(w * t)
    v = amp * w * np.cos(w * t)
    damper = MRDamper(params, substeps=4)
    damper.u = float(current_A)
    f = np.empty_like(t)
    f[0] = damper.force(x[0], v[0])
    for k in range(t.size - 1):
        f[k + 1] = damper.advance(x[k], v[k], x[k + 1], v[k + 1], current_A, 1.0 / fs)
    last = slice(t.size - 1 - n_cycle, t.size)
    return HysteresisLoop(float(current_A), freq_hz, amp, x[last], v[last], f[last])


@dataclass
class Calibration:
    """The damper scaled to the thesis's three figures at the design velocity."""

    params: MRDamperParams
    force_0A_N: float
    force_max_N: float
    targets: dict

    @property
    def controllable_N(self) -> float:
        return self.force_max_N - self.force_0A_N

    def errors(self) -> dict:
        got = {"force_0A_N": self.force_0A_N, "force_max_N": self.force_max_N,
               "controllable_N": self.controllable_N}
        return {k: got[k] / self.targets[k] - 1.0 for k in got}

    def to_dict(self) -> dict:
        return {"targets": self.targets, "achieved": {
            "force_0A_N": self.force_0A_N, "force_max_N": self.force_max_N,
            "controllable_N": self.controllable_N}, "relative_error": self.errors()}


def calibrate(force_0A_N: float = 2000.0, force_max_N: float = 10000.0, *,
              max_current_A: float = 3.0, velocity_m_s: float = 0.06, freq_hz: float = 1.0,
              shape: dict | None = None) -> Calibration:
    """Scale a damper shape (default :data:`SHAPE_1T`) to F(design velocity, 0 A) and
    F(design velocity, I_max) (thesis §3.3.2: ~2 kN and ~10 kN at 60 mm/s and 3 A).

    The force parameters at zero current (α_a, c0a, c1a, k0, k1) are scaled by one factor and
    the current-dependent ones (α_b, c0b, c1b) by another, so the shape of the loops (γ, β, A,
    n, η) is Spencer's; the two factors are found one after the other by Brent's method on the
    force at the design velocity (it grows monotonically with each factor).

    Parameters
    ----------
    force_0A_N, force_max_N : float
        Target forces at the design velocity at 0 A and at ``max_current_A``, N.
    max_current_A : float
        The driver's largest current, A.
    velocity_m_s, freq_hz : float
        The harmonic test of the calibration (see :func:`harmonic_loop`).
    shape : dict, optional
        The parameter set whose shape is kept (default :data:`SHAPE_1T`).

    Returns
    -------
    Calibration
        The fitted parameters and the forces they give.
    """
    from scipy.optimize import brentq

    base = dict(SHAPE_1T if shape is None else shape)
    # Spencer's b-terms are per volt: only their ratios (the shape) are kept.
    per_amp = {k: base[k] for k in ("alpha_b_N_m_A", "c0b_Ns_m_A", "c1b_Ns_m_A")}

    def params(a: float, b: float) -> MRDamperParams:
        d = dict(base)
        for k in ("alpha_a_N_m", "c0a_Ns_m", "c1a_Ns_m", "k0_N_m", "k1_N_m"):
            d[k] = base[k] * a
        for k, v in per_amp.items():
            d[k] = v * b
        return MRDamperParams(**d, max_current_A=max_current_A)

    def f_at(p: MRDamperParams, current: float) -> float:
        return harmonic_loop(p, current, velocity_m_s=velocity_m_s,
                             freq_hz=freq_hz).force_at_peak_velocity_N

    a = brentq(lambda s: f_at(params(s, 0.0), 0.0) - force_0A_N, 0.1, 100.0, xtol=1e-6)
    b = brentq(lambda s: f_at(params(a, s), max_current_A) - force_max_N, 1e-3, 100.0,
               xtol=1e-6)
    p = params(a, b)
    targets = {"force_0A_N": force_0A_N, "force_max_N": force_max_N,
               "controllable_N": force_max_N - force_0A_N, "velocity_m_s": velocity_m_s,
               "freq_hz": freq_hz}
    return Calibration(p, f_at(p, 0.0), f_at(p, max_current_A), targets)


def check_calibration(params: MRDamperParams, calibration: dict, where: str = "device") -> dict:
    """The damper's forces at the design velocity against the device file's calibration
    targets: {name: (target, achieved, relative error)}.

    Examples
    --------
    Spencer et al.'s damper in a 5 Hz harmonic test at 60 mm/s, against targets of 200 N
    at 0 A and 1050 N at 2 A:

    >>> import shakerdesign as sd
    >>> from shakerdesign.device.mrdamper import SPENCER_1997, MRDamperParams
    >>> params = MRDamperParams(**SPENCER_1997, max_current_A=2.0)
    >>> targets = {"force_0A_N": 200.0, "force_max_N": 1050.0, "velocity_m_s": 0.06,
    ...            "freq_hz": 5.0}
    >>> check = sd.check_calibration(params, {"targets": targets})
    >>> {name: round(error, 2) for name, (target, achieved, error) in check.items()}
    {'force_0A_N': 0.01, 'force_max_N': 0.0}
    """
    targets = calibration.get("targets", {})
    v = float(targets.get("velocity_m_s", 0.06))
    f = float(targets.get("freq_hz", 1.0))
    got0 = harmonic_loop(params, 0.0, velocity_m_s=v, freq_hz=f).force_at_peak_velocity_N
    gotm = harmonic_loop(params, params.max_current_A, velocity_m_s=v,
                         freq_hz=f).force_at_peak_velocity_N
    got = {"force_0A_N": got0, "force_max_N": gotm, "controllable_N": gotm - got0}
    out = {}
    for key, value in got.items():
        if key in targets:
            out[key] = (float(targets[key]), value, value / float(targets[key]) - 1.0)
    return out


def with_current_range(params: MRDamperParams, max_current_A: float) -> MRDamperParams:
    return replace(params, max_current_A=float(max_current_A))


def loops_figure(params: MRDamperParams, path, currents=(0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0), *,
                 velocity_m_s: float = 0.06, freq_hz: float = 1.0,
                 targets: dict | None = None) -> Path:
    """Force–displacement and force–velocity loops by current (Fig. 3.33(c) analogue), with the
    calibration targets at the design velocity marked.

    Parameters
    ----------
    params : MRDamperParams
    path : path-like
        PNG file to write.
    currents : sequence of float
        One loop per current, A.
    velocity_m_s, freq_hz : float
        The harmonic test (see :func:`harmonic_loop`).
    targets : dict, optional
        ``force_0A_N`` / ``force_max_N`` to mark at the design velocity.

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    cmap = plt.get_cmap("viridis")
    for j, cur in enumerate(currents):
        loop = harmonic_loop(params, cur, velocity_m_s=velocity_m_s, freq_hz=freq_hz)
        color = cmap(j / max(1, len(currents) - 1))
        ax1.plot(loop.x_m * 1e3, loop.force_N / 1e3, color=color, label=f"{cur:.1f} A")
        ax2.plot(loop.v_m_s * 1e3, loop.force_N / 1e3, color=color)
    if targets:
        for key, label in (("force_0A_N", "target 0 A"), ("force_max_N", "target max current")):
            if key in targets:
                ax2.plot([velocity_m_s * 1e3], [targets[key] / 1e3], "rx", ms=10, mew=2)
                ax2.annotate(label, (velocity_m_s * 1e3, targets[key] / 1e3),
                             textcoords="offset points", xytext=(-80, 5), color="r")
    ax1.set_xlabel("piston displacement [mm]")
    ax1.set_ylabel("damper force [kN]")
    ax2.set_xlabel("piston velocity [mm/s]")
    ax2.set_ylabel("damper force [kN]")
    ax1.set_title(f"one damper, x = X sin(2π·{freq_hz:g} Hz·t), peak {velocity_m_s * 1e3:g} mm/s")
    ax2.set_title("force–velocity (x: the §3.3.2 figures)")
    ax1.legend(fontsize=8, ncol=2)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def device_file_text(cal: Calibration, count: int = 2, floor: int = 1) -> str:
    """The text of a device file for a calibrated damper (how ``cli/mr-damper-1t.toml`` was
    written: ``device_file_text(calibrate())``)."""
    p = cal.params.to_dict()
    t, err = cal.targets, cal.errors()
    lines = [
        "# The thesis's 1-ton MR damper (§3.3.2): Spencer et al. (1997)'s modified Bouc-Wen model",
        "# with parameters linear in the coil current and first-order current dynamics (eta).",
        "# Fit: Spencer's loop shape (gamma, beta, A, n, eta) kept; the zero-current parameters",
        "# (alpha_a, c0a, c1a, k0, k1) scaled by one factor and the per-ampere ones (alpha_b,",
        "# c0b, c1b) by another so that, in a harmonic test x = X sin(2 pi f t) with peak",
        f"# velocity {t['velocity_m_s'] * 1e3:g} mm/s (f = {t['freq_hz']:g} Hz), the force at the "
        "peak velocity is",
        f"# {t['force_0A_N'] / 1e3:g} kN at 0 A and {t['force_max_N'] / 1e3:g} kN at "
        f"{p['max_current_A']:g} A (shakerdesign.device.mrdamper.calibrate).",
        "# Regenerate: shakerdesign.device.mrdamper.device_file_text(calibrate()).",
        'name = "1-ton MR damper (thesis §3.3.2), two between the ground and floor 1"',
        "",
        "[damper]",
    ]
    units = {"alpha_a_N_m": "N/m", "alpha_b_N_m_A": "N/m per A", "c0a_Ns_m": "N*s/m",
             "c0b_Ns_m_A": "N*s/m per A", "c1a_Ns_m": "N*s/m", "c1b_Ns_m_A": "N*s/m per A",
             "k0_N_m": "N/m", "k1_N_m": "N/m", "gamma_1_m2": "1/m^2", "beta_1_m2": "1/m^2",
             "A": "-", "n": "-", "eta_1_s": "1/s", "max_current_A": "A"}
    for key, value in p.items():
        lines.append(f"{key} = {value!r:<24} # {units[key]}")
    lines += ["", "[installation]", f"count = {count}            # identical dampers side by side",
              f"floor = {floor}            # between the ground and this floor", "",
              "[calibration.targets]      # thesis §3.3.2, at the design velocity"]
    for key in ("force_0A_N", "force_max_N", "controllable_N", "velocity_m_s", "freq_hz"):
        lines.append(f"{key} = {t[key]!r}")
    lines += ["", "[calibration.achieved]     # this model in the same harmonic test",
              f"force_0A_N = {cal.force_0A_N!r}", f"force_max_N = {cal.force_max_N!r}",
              f"controllable_N = {cal.controllable_N!r}", "",
              "[calibration.relative_error]"]
    lines += [f"{k} = {v:.3e}" for k, v in err.items()]
    return "\n".join(lines) + "\n"
