"""The simple Bouc–Wen model of the thesis's 1-ton MR damper (ch. 4, Eqs. 4.10–4.16).

f = α z + c ẋ + k x + f0, ż = −γ |ẋ| z |z|^(n−1) − β ẋ |z|^n + A ẋ (Eqs. 4.10–4.11), with the
parameters identified at 0 A (Eq. 4.13, :data:`EQ_4_13`) and the current laws of α, c and A
(Eqs. 4.14–4.16, :func:`at_current`). :func:`fit_bouc_wen` refits Eqs. 4.10–4.12 to a
force–displacement record through :func:`scipy.optimize.least_squares` (§4.3.2 used
``fmincon``).

Relation to :mod:`shakerdesign.device.mrdamper`: that module is Spencer et al.'s *modified*
Bouc–Wen model (an internal displacement y behind a dashpot c1, a second spring k1, and
current-dependent α, c0, c1), fitted to the 1-t damper of ch. 3. This one is the simple
Bouc–Wen model of ch. 4 (no internal displacement: the modified model with c1 → ∞, y → x),
identified on the UTM by the thesis itself; it is the specimen of the ch. 4 hybrid tests.

Validity: Eq. 4.13 and Eqs. 4.14–4.16 were identified from sine tests at 0–3 A
(:data:`CURRENT_RANGE_A`); outside that range the laws are not used (InputError).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from shakerdesign.core.errors import InputError

#: Eq. 4.13: the simple Bouc–Wen model of the thesis's MR damper at 0 A (N, m, s)
EQ_4_13 = {"alpha_N_m": 13288.130, "c_Ns_m": 81418.582, "k_N_m": 16647.456, "f0_N": 6.10,
           "n": 3.0581, "gamma_1_mn": 471409.377, "beta_1_mn": 335518.804, "A": 497.295}


@dataclass(frozen=True)
class BoucWen:
    """The simple Bouc–Wen damper of Eqs. 4.10–4.11 (N, m, s; γ, β in m⁻ⁿ).

    Examples
    --------
    >>> bw = BoucWen.eq_4_13()
    >>> round(bw.z_max, 4)  # the hysteretic variable's bound (A / (β + γ))^(1/n)
    0.0892
    """

    alpha_N_m: float
    c_Ns_m: float
    k_N_m: float
    f0_N: float
    n: float
    gamma_1_mn: float
    beta_1_mn: float
    A: float

    def __post_init__(self):
        for key, value in self.__dict__.items():
            if not math.isfinite(value):
                raise InputError(f"[hybrid.device].{key} = {value}: expected a finite number")
        if not (self.n >= 1 and self.A > 0 and self.beta_1_mn + self.gamma_1_mn > 0):
            raise InputError("[hybrid.device]: expected n >= 1, A > 0 and beta + gamma > 0")

    @classmethod
    def eq_4_13(cls) -> BoucWen:
        """The parameters the thesis identified at 0 A (Eq. 4.13)."""
        return cls(**EQ_4_13)

    @property
    def z_max(self) -> float:
        return (self.A / (self.beta_1_mn + self.gamma_1_mn)) ** (1.0 / self.n)

    @property
    def linear_kc(self) -> tuple[float, float]:
        return self.k_N_m, self.c_Ns_m

    def nonlinear(self) -> BoucWenState:
        return BoucWenState(self)


@dataclass
class BoucWenState:
    """The hysteretic variable z and its integration along the imposed displacement.

    Eq. 4.11 is rate-independent: dz/dx = A − β |z|ⁿ − γ sgn(ẋ) z |z|^(n−1), integrated in x
    by the trapezoidal rule (A-stable: the pre-yield slope n (β + γ) |z|^(n−1) is stiff).
    :meth:`force` is the part α z + f0 that the linear rig does not carry.
    """

    model: BoucWen
    z: float = 0.0
    _p: tuple = field(default=(), repr=False)

    def __post_init__(self):
        m = self.model
        self._p = (m.A, m.beta_1_mn, m.gamma_1_mn, m.n, m.alpha_N_m, m.f0_N)
        self._zmax = m.z_max
        self._set: tuple | None = None  # what set_current last put the state on
        self._terms = (m.alpha_N_m, m.c_Ns_m, m.k_N_m, m.f0_N)

    def reset(self) -> None:
        self.z = 0.0

    def set_current(self, current_A: float, base: BoucWen) -> tuple[float, float, float, float]:
        """Put the state on ``base`` at ``current_A`` (the parameters of :func:`at_current`,
        without building the model: a controller changes the current every sample) and return
        that damper's (α, c, k, f0); :attr:`model` stays ``base``.

        Examples
        --------
        >>> st = BoucWenState(BoucWen.eq_4_13())
        >>> st.set_current(3.0, st.model)[0] == at_current(3.0).alpha_N_m
        True
        """
        key = (current_A, id(base))
        if key == self._set:  # a held current (passive, or the driver settled)
            return self._terms
        lo, hi = CURRENT_RANGE_A
        if not (math.isfinite(current_A) and lo <= current_A <= hi):
            raise InputError(f"`current_A` {current_A:g}: outside the calibrated range "
                             f"{lo:g}-{hi:g} A of Eqs. 4.14-4.16")
        now, zero = _laws(float(current_A)), _ZERO_LAWS
        alpha = base.alpha_N_m * now[0] / zero[0]
        c = base.c_Ns_m * now[1] / zero[1]
        a = base.A * now[2] / zero[2]
        self._p = (a, base.beta_1_mn, base.gamma_1_mn, base.n, alpha, base.f0_N)
        self._zmax = (a / (base.beta_1_mn + base.gamma_1_mn)) ** (1.0 / base.n)
        self._set, self._terms = key, (alpha, c, base.k_N_m, base.f0_N)
        return self._terms

    def force(self, x: float, v: float) -> float:  # noqa: ARG002 - the device protocol
        """The force the linear rig does not carry, α z + f0 (N)."""
        return self._p[4] * self.z + self._p[5]

    def advance(self, x0: float, v0: float, x1: float, v1: float,  # noqa: ARG002
                dt: float) -> None:  # noqa: ARG002 - Eq. 4.11 is rate-independent
        """Advance z along the imposed motion (an explicit predictor and one Newton
        correction of the trapezoidal rule, accurate while the step is small against the
        yield displacement z_max / A).

        Parameters
        ----------
        x0, v0, x1, v1 : float
            Imposed displacement (m) and velocity (m/s) at the sub-step's ends; only the
            displacement matters (Eq. 4.11 is rate-independent).
        dt : float
            The sub-step, s (unused, for the same reason).

        Returns
        -------
        None
        """
        dx = x1 - x0
        if dx == 0.0:
            return
        A, beta, gamma, n, _, _ = self._p
        s = 1.0 if dx > 0 else -1.0
        z0 = self.z
        a0 = abs(z0)
        p0 = a0 ** (n - 1.0)
        g0 = A - (beta * a0 + gamma * s * z0) * p0
        z = z0 + dx * g0
        h = 0.5 * dx
        a = abs(z)
        p = a ** (n - 1.0)
        g = A - (beta * a + gamma * s * z) * p
        dg = -n * p * (beta * (1.0 if z >= 0 else -1.0) + gamma * s)
        z = z - (z - z0 - h * (g0 + g)) / (1.0 - h * dg)
        # a step long against the yield displacement z_max / A overshoots: |z| <= z_max
        zm = self._zmax
        self.z = z if -zm <= z <= zm else math.copysign(zm, z)


#: the currents the laws of Eqs. 4.14–4.16 were identified over (A)
CURRENT_RANGE_A = (0.0, 3.0)


def current_laws(current_A: float) -> dict:
    """α (N/m), c (N s/m) and A of Eqs. 4.14–4.16 at ``current_A`` as printed.

    Examples
    --------
    >>> {k: round(v, 1) for k, v in current_laws(0.0).items()}
    {'alpha_N_m': 30201.4, 'c_Ns_m': 15763.8, 'A': 1077.2}
    """
    alpha, c, a = _laws(float(current_A))
    return {"alpha_N_m": alpha, "c_Ns_m": c, "A": a}


def _laws(x: float) -> tuple[float, float, float]:
    return (-324576.03 * math.exp(-0.85 * x) + 354777.40,
            -44567.17 * math.exp(-1.4 * x) + 60330.96,
            854.7 * math.exp(-5.476 * x) + 222.5 * math.exp(-0.3321 * x))


_ZERO_LAWS = _laws(0.0)


def at_current(current_A: float, base: BoucWen | None = None) -> BoucWen:
    """The damper at ``current_A``: ``base`` (Eq. 4.13 by default) with α, c and A scaled by
    the ratio of Eqs. 4.14–4.16 at that current to their value at 0 A.

    The printed laws at 0 A (α 30,201 N/m, c 15,764 N s/m, A 1,077) do not reproduce Eq. 4.13
    (13,288 N/m, 81,419 N s/m, 497): they were fitted separately (§4.3.3, Fig. 4.11). Taking
    their *ratios* keeps Eq. 4.13 at 0 A and the laws' growth with current.

    Examples
    --------
    >>> round(at_current(0.0).alpha_N_m, 3), round(at_current(3.0).alpha_N_m / 13288.130, 2)
    (13288.13, 10.91)
    """
    lo, hi = CURRENT_RANGE_A
    if not (math.isfinite(current_A) and lo <= current_A <= hi):
        raise InputError(f"`current_A` {current_A:g}: outside the calibrated range "
                         f"{lo:g}-{hi:g} A of Eqs. 4.14-4.16")
    base = base or BoucWen.eq_4_13()
    now, zero = current_laws(current_A), current_laws(0.0)
    return replace(base, **{k: getattr(base, k) * now[k] / zero[k] for k in now})


def simulate_force(model: BoucWen, x: np.ndarray, fs: float, substeps: int = 4) -> np.ndarray:
    """Eq. 4.10's force along an imposed displacement ``x`` (m) sampled at ``fs`` (Hz),
    linear between samples, z from rest.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(200) / 100.0
    >>> f = simulate_force(BoucWen.eq_4_13(), 0.01 * np.sin(2 * np.pi * t), 100.0)
    >>> f.shape, bool(np.max(f) > 1000)
    ((200,), True)
    """
    x = np.asarray(x, float)
    v = np.gradient(x, 1.0 / fs)
    st = BoucWenState(model)
    z = np.zeros(x.size)
    for k in range(x.size):
        z[k] = st.z
        if k + 1 < x.size:
            for j in range(substeps):
                xa = x[k] + (x[k + 1] - x[k]) * j / substeps
                xb = x[k] + (x[k + 1] - x[k]) * (j + 1) / substeps
                st.advance(xa, 0.0, xb, 0.0, 0.0)
    return model.alpha_N_m * z + model.c_Ns_m * v + model.k_N_m * x + model.f0_N


FIT_KEYS = ("alpha_N_m", "c_Ns_m", "k_N_m", "f0_N", "n", "gamma_1_mn", "beta_1_mn", "A")


@dataclass(frozen=True)
class BoucWenFit:
    """A refit of Eqs. 4.10–4.12: the model, the force nRMS (Eq. 4.12's objective, %) and
    each parameter's relative error against ``truth`` where given (%)."""

    model: BoucWen
    nrms_pct: float
    parameter_error_pct: dict = field(default_factory=dict)


def fit_bouc_wen(x, force, fs: float, start: BoucWen, *, truth: BoucWen | None = None,
                 fixed: tuple = ("A",)) -> BoucWenFit:
    """Identify Eqs. 4.10–4.11 from a measured force–displacement record (Eq. 4.12: the
    least-squares error of the force), from ``start``, in log-parameters (positive).

    The eight parameters are redundant: z -> s z with (α, A, β, γ) -> (α / s, s A, β s⁻ⁿ,
    γ s⁻ⁿ) gives the same force for any s > 0, so one of them is ``fixed`` at its ``start``
    value (A by default) and the other seven identified.

    Parameters
    ----------
    x, force : array_like
        Imposed displacement (m) and measured force (N) at ``fs``.
    fs : float
        Sample rate, Hz.
    start : BoucWen
        Starting parameters (and the fixed ones).
    truth : BoucWen, optional
        The true parameters, for the errors.
    fixed : tuple of str
        Parameters held at ``start``.

    Returns
    -------
    BoucWenFit
        The model, the force nRMS (%) and the parameter errors (%).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(400) / 100.0
    >>> x = 0.01 * np.sin(2 * np.pi * 0.52 * t)
    >>> true = BoucWen.eq_4_13()
    >>> f = simulate_force(true, x, 100.0)
    >>> fit = fit_bouc_wen(x, f, 100.0, replace(true, alpha_N_m=1.1 * true.alpha_N_m))
    >>> fit.nrms_pct < 0.5
    True
    """
    from scipy.optimize import least_squares

    x = np.asarray(x, float)
    force = np.asarray(force, float)
    p0 = np.array([getattr(start, k) for k in FIT_KEYS], float)
    sign = np.where(p0 < 0, -1.0, 1.0)
    scale = np.maximum(np.abs(p0), 1e-6)
    f_scale = float(np.sqrt(np.mean(force ** 2))) or 1.0

    free = [i for i, k in enumerate(FIT_KEYS) if k not in fixed]
    q0 = np.log(np.abs(p0) / scale)
    q0[3] = p0[3] / scale[3]

    def model_of(qf):
        q = q0.copy()
        q[free] = qf
        vals = dict(zip(FIT_KEYS, sign * np.exp(q) * scale, strict=True))
        vals["f0_N"] = float(q[3]) * scale[3]
        vals["n"] = max(vals["n"], 1.0)
        return BoucWen(**vals)

    def resid(q):
        try:
            return (simulate_force(model_of(q), x, fs) - force) / f_scale
        except InputError:
            return np.full(force.size, 1e3)

    q0 = np.log(np.abs(p0) / scale)
    q0[3] = p0[3] / scale[3]
    sol = least_squares(resid, q0[free], method="trf", x_scale=1.0, max_nfev=400)
    m = model_of(sol.x)
    pred = simulate_force(m, x, fs)
    nrms = 100.0 * float(np.sqrt(np.mean((pred - force) ** 2)) / f_scale)
    err = ({k: 100.0 * abs(getattr(m, k) / getattr(truth, k) - 1.0) for k in FIT_KEYS
            if k not in fixed}
           if truth is not None else {})
    return BoucWenFit(m, nrms, err)
