"""Hybrid tests of the thesis's control devices (§2.2–2.6, ch. 4), rehearsed beside the
conventional test (the whole system with the same device model, simulated monolithically).

Two interfaces:

* a floor device on a load cell on the table (:func:`rehearse_floor_device`, Eqs. 2.19–2.32):
  the numerical substructure (the building, Eqs. 2.21–2.25) takes the measured device force
  and the ground motion; the table must impose the device floor's absolute acceleration; the
  device (:mod:`shakerdesign.device.tld`, ``tlcd``, ``liquid.TMD``) rides on the table;
* the MR damper in a UTM (:func:`rehearse_drift_device`, ch. 4): the numerical substructure
  takes the measured damper force; the UTM imposes the storey drift; the simple Bouc–Wen damper
  (:mod:`shakerdesign.device.boucwen`) at the current a controller of
  :mod:`shakerdesign.device.semiactive` sets from the numerical state (known, §4.3.3).

The loop runs as the lab's: the controller at ``fs`` with one sample of computation delay (the
command is held over the next sample), plus ``extra_delay_samples``; the rig integrated exactly
between sub-steps, the device's nonlinear part explicit. Compensation (:class:`LoopOptions`):
``"none"`` (the reference is the command), ``"itrf"`` (the thesis's inverse transfer function,
Eq. 2.35 or 4.8, discretised) and ``"feedforward"`` (the tool's: the transfer system's exact
inverse applied to the reference predicted over the loop's delay from the numerical
substructure's own derivatives).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.device.boucwen import BoucWen, BoucWenState
from shakerdesign.device.liquid import ForcedExcitation
from shakerdesign.device.semiactive import ControllerChoice, make_semiactive
from shakerdesign.model.modal import foh_step_matrices

COMPENSATIONS = ("none", "itrf", "feedforward")
#: the current driver and coil's first-order lag (1/s): the damper follows the commanded current
#: with a 10 ms time constant in both the hybrid and the conventional test
DRIVER_RATE_1_S = 100.0


@dataclass(frozen=True)
class LoopOptions:
    """Controller rate (Hz), compensation, extra delay (samples), sub-steps per sample."""

    fs: float = 1000.0
    compensation: str = "feedforward"
    extra_delay_samples: int = 0
    substeps: int = 2

    def __post_init__(self):
        if self.compensation not in COMPENSATIONS:
            raise InputError(f"`compensation` {self.compensation!r}: expected one of "
                             f"{', '.join(COMPENSATIONS)}")
        if not (self.fs > 0 and self.substeps >= 1 and self.extra_delay_samples >= 0):
            raise InputError("`fs`, `substeps`, `extra_delay_samples`: expected a rate > 0, "
                             "at least one sub-step and a delay >= 0")


def _zoh(A, B, T):
    from scipy.linalg import expm

    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A * T
    big[:n, n:] = B * T
    e = expm(big)
    return e[:n, :n], e[:n, n:]


def _itrf_filter(transfer, preset: str | None, fs: float):
    from shakerdesign.hybrid.compensation import discrete_compensator, itrf_compensator

    comp = itrf_compensator(transfer, preset=preset)
    return discrete_compensator(comp, fs)


class _Filter:
    def __init__(self, mats):
        self.A, self.B, self.C, self.D = mats
        self.x = np.zeros(self.A.shape[0])

    def __call__(self, u: float) -> float:
        y = float(self.D[0, 0]) * u
        if self.x.size:
            y += float((self.C @ self.x)[0])
            self.x = self.A @ self.x + self.B[:, 0] * u
        return y


@dataclass
class LoopRecord:
    """The rehearsal: every floor's displacement (m) and absolute acceleration (m/s²), the
    measured device force (N), the reference and the imposed motion, at ``fs``; for the MR
    damper the driver's current (A) and the controller's command each sample (A)."""

    fs: float
    displacement: np.ndarray
    acceleration: np.ndarray
    force: np.ndarray
    reference: np.ndarray
    imposed: np.ndarray
    diverged: bool = False
    current: np.ndarray | None = None
    validity: dict | None = None
    command: np.ndarray | None = None


def utm_checks(rig, drift, force, fs: float, who: str = "the UTM's") -> list:
    """The UTM's stroke (the drift it plays, m), velocity (its rate) and force (N, the load
    cell's) against the limits ``rig`` (a :class:`~shakerdesign.core.limits.RigProfile`) sets,
    less its margin: one :class:`~shakerdesign.export.rig.LimitCheck` per limit, at the worst
    sample (``excess > 0``: beyond).

    Parameters
    ----------
    rig : RigProfile
        The UTM's limits (:func:`~shakerdesign.hybrid.device_studies.utm_rig`).
    drift : array_like
        The drift the UTM plays (its command), m, at ``fs``.
    force : array_like or None
        The force on the load cell, N, at ``fs`` (None: not checked).
    fs : float
        Sample rate, Hz.
    who : str
        How the messages name the machine.

    Returns
    -------
    list of LimitCheck
        Stroke, velocity, force, for the limits the rig sets.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.hybrid.device_studies import utm_rig
    >>> t = np.arange(500) / 100.0
    >>> drift = 0.01 * t * np.sin(2 * np.pi * 0.2 * t)   # a growing drift, m
    >>> stroke, velocity, force = utm_checks(utm_rig(), drift, 0 * t, 100.0)
    >>> stroke.passed, round(1e3 * stroke.value, 1), stroke.time_s   # 38.3 mm at 3.91 s
    (False, 38.3, 3.91)
    >>> velocity.passed, force.passed
    (True, True)
    """
    from shakerdesign.core.limits import FORCE, STROKE, VELOCITY
    from shakerdesign.export.rig import LimitCheck

    drift = np.asarray(drift, float)
    signals = {STROKE: drift, VELOCITY: np.gradient(drift) * fs if drift.size > 1 else
               0.0 * drift}
    if force is not None:
        signals[FORCE] = np.asarray(force, float)
    checks = []
    for lim, x in signals.items():
        allowed = rig.allowed(lim)
        if allowed is None or not x.size:
            continue
        k = int(np.argmax(np.abs(x)))
        peak = float(abs(x[k]))
        checks.append(LimitCheck(lim.name, peak, allowed, peak - allowed, who, lim.unit,
                                 k / fs, k))
    return checks


def _numerical(M, C, K, h):
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    B = np.zeros((2 * n, 2))
    B[n:, 0] = -1.0
    B[n:, 1] = Mi @ h
    return A, B, Mi


def rehearse_floor_device(M, C, K, floor_index: int, device, ground, transfer,
                          options: LoopOptions = LoopOptions()) -> LoopRecord:
    """The hybrid test of a floor device on the table (see the module doc).

    ``transfer`` imposes an acceleration (e.g. ``preset_transfer("table-eq-2.35")``); its ITRF
    is Eq. 2.35 for that preset, a fit otherwise.

    Parameters
    ----------
    M, C, K : ndarray
        The structure.
    floor_index : int
        The device's floor row.
    device : TLD, TLCD or TMD
        The device on the table.
    ground : ndarray
        Ground acceleration (m/s²) at ``options.fs``.
    transfer : TransferSystem
        The table.
    options : LoopOptions
        Rate, compensation, delay, sub-steps.

    Returns
    -------
    LoopRecord
        The rehearsal.
    """
    if transfer.quantity != "acceleration":
        raise InputError("`transfer`: a floor device's table must impose an acceleration")
    M, C, K = (np.atleast_2d(np.asarray(a, float)) for a in (M, C, K))
    n = M.shape[0]
    e = np.zeros(n)
    e[floor_index] = 1.0
    fs, T, ns = options.fs, 1.0 / options.fs, options.substeps
    AN, BN, Mi = _numerical(M, C, K, e)
    PhiN, G0, G1 = foh_step_matrices(AN, BN, T)
    gN0, gN1, gF = G0[:, 0], G1[:, 0], G0[:, 1] + G1[:, 1]
    acc_rows = np.hstack([-Mi @ K, -Mi @ C])
    r_row, r_d = acc_rows[floor_index], Mi[floor_index] @ e
    # the rig: [table state, u, u̇], inputs [command, f_nl]
    d = device.masses
    At, Bt, Ct, Dt = transfer.A, transfer.B, transfer.C, transfer.D
    nt = At.shape[0]
    nr = nt + 2
    Ar = np.zeros((nr, nr))
    Br = np.zeros((nr, 2))
    Ar[:nt, :nt] = At
    Br[:nt, 0] = Bt[:, 0]
    Ar[nt, nt + 1] = 1.0
    Ar[nt + 1, :nt] = -d.m_c * Ct[0] / d.m_d
    Ar[nt + 1, nt] = -d.k_lin / d.m_d
    Ar[nt + 1, nt + 1] = -d.c_lin / d.m_d
    Br[nt + 1, 0] = -d.m_c * Dt[0, 0] / d.m_d
    Br[nt + 1, 1] = -1.0 / d.m_d
    Phr, Gr = _zoh(Ar, Br, T / ns)
    comp = options.compensation
    filt = None
    if comp != "none":
        preset = "eq-2.35" if transfer.name == "table-eq-2.35" else None
        filt = _Filter(_itrf_filter(transfer, preset, fs))
    lead = (1.5 + options.extra_delay_samples) * T
    st = device.state()
    N = len(ground)
    zN = np.zeros(2 * n)
    xr = np.zeros(nr)
    buf = [0.0] * (options.extra_delay_samples + 1)
    F = 0.0
    disp = np.zeros((n, N))
    acc = np.zeros((n, N))
    force = np.zeros(N)
    ref = np.zeros(N)
    imp = np.zeros(N)
    bound = 1e3 * max(float(np.max(np.abs(ground))), 1e-9) * 1e3
    diverged = False
    for k in range(N):
        g = ground[k]
        c_now = buf[-1]
        a_t = float(Ct[0] @ xr[:nt]) + float(Dt[0, 0]) * c_now
        fnl = st.force(xr[nt], xr[nt + 1])
        udd = (-d.c_lin * xr[nt + 1] - d.k_lin * xr[nt] - fnl - d.m_c * a_t) / d.m_d
        F = -(d.m_tot * a_t + d.m_c * udd)
        r = float(r_row @ zN) + r_d * F
        disp[:, k] = zN[:n]
        acc[:, k] = acc_rows[:n] @ zN + Mi @ e * F
        force[k], ref[k], imp[k] = F, r, a_t
        rp = r
        if comp == "feedforward":
            jerk = float(r_row @ (AN @ zN + BN[:, 0] * g + BN[:, 1] * F))
            rp = r + lead * jerk
        c = filt(rp) if filt is not None else rp
        if not (abs(r) < bound and math.isfinite(c)):
            diverged = True
            break
        buf.insert(0, c)
        buf.pop()
        g1 = ground[k + 1] if k + 1 < N else g
        zN = PhiN @ zN + gN0 * g + gN1 * g1 + gF * F
        c_apply = buf[-1]
        for _ in range(ns):
            fnl = st.force(xr[nt], xr[nt + 1])
            xr = Phr @ xr + Gr[:, 0] * c_apply + Gr[:, 1] * fnl
            st.update(xr[nt], xr[nt + 1], T / ns)
    return LoopRecord(fs, disp, acc, force, ref, imp, diverged,
                      validity=device.validity(st))


def _utm_inverse(transfer):
    """Coefficients (a0, a1, a2)/b0 of the exact inverse of a second-order, zero-free
    displacement servo b0 / (s² + a1 s + a0)."""
    import scipy.signal as ss

    num, den = ss.ss2tf(transfer.A, transfer.B, transfer.C, transfer.D)
    num = np.trim_zeros(np.round(num[0], 12), "f")
    if den.size != 3 or num.size != 1:
        raise InputError("`compensation` feedforward: the drift interface's exact inverse "
                         "needs a second-order, zero-free servo (e.g. utm-servo)")
    b0 = num[0]
    return den[2] / b0, den[1] / b0, den[0] / b0


def rehearse_drift_device(structure, floor_index: int, choice: ControllerChoice, ground,
                          transfer, options: LoopOptions = LoopOptions(),
                          base: BoucWen | None = None) -> LoopRecord:
    """The hybrid test of the MR damper between ``floor_index`` and the one below, in a UTM
    (``transfer`` imposes a displacement, e.g. ``preset_transfer("utm-servo")``; its ITRF is
    Eq. 4.8); ``structure`` is (M, C, K).

    Parameters
    ----------
    structure : tuple of ndarray
        (M, C, K).
    floor_index : int
        The damper's floor row.
    choice : ControllerChoice
        The controller.
    ground : ndarray
        Ground acceleration (m/s²) at ``options.fs``.
    transfer : TransferSystem
        The UTM.
    options : LoopOptions
        Rate, compensation, delay, sub-steps.
    base : BoucWen, optional
        The damper at 0 A (Eq. 4.13).

    Returns
    -------
    LoopRecord
        The rehearsal, with the current.
    """
    if transfer.quantity != "displacement":
        raise InputError("`transfer`: the UTM must impose a displacement")
    M, C, K = (np.atleast_2d(np.asarray(a, float)) for a in structure)
    n = M.shape[0]
    h = np.zeros(n)
    h[floor_index] = -1.0
    if floor_index > 0:
        h[floor_index - 1] = 1.0
    H = -h
    fs, T, ns = options.fs, 1.0 / options.fs, options.substeps
    AN, BN, Mi = _numerical(M, C, K, h)
    PhiN, G0, G1 = foh_step_matrices(AN, BN, T)
    gN0, gN1, gF = G0[:, 0], G1[:, 0], G0[:, 1] + G1[:, 1]
    acc_rows = np.hstack([-Mi @ K, -Mi @ C])
    At, Bt, Ct = transfer.A, transfer.B, transfer.C
    nt = At.shape[0]
    Pht, Gt = _zoh(At, Bt, T / ns)
    vrow = Ct[0] @ At
    comp = options.compensation
    filt = _Filter(_itrf_filter(transfer, "eq-4.8", fs)) if comp == "itrf" else None
    inv = _utm_inverse(transfer) if comp == "feedforward" else (0.0, 0.0, 0.0)
    lead = (1.5 + options.extra_delay_samples) * T
    ctrl = make_semiactive(choice, M, C, K, h)
    base = base or BoucWen.eq_4_13()
    lag = 1.0 - math.exp(-DRIVER_RATE_1_S / fs)
    st = BoucWenState(base)
    N = len(ground)
    zN = np.zeros(2 * n)
    xt = np.zeros(nt)
    buf = [0.0] * (options.extra_delay_samples + 1)
    # the loop needs only scalar functionals of the numerical state: the drift, its rate and
    # (from the equation of motion) its acceleration; the floors' histories follow from the
    # stored states after the loop
    Z = np.zeros((N, 2 * n))
    r_row = np.concatenate([H, np.zeros(n)])
    rd_row = np.concatenate([np.zeros(n), H])
    rdd_row, rdd_g, rdd_f = H @ AN[n:], float(H @ BN[n:, 0]), float(H @ BN[n:, 1])
    c_row, pt, gt = Ct[0], Pht, Gt[:, 0]
    # one sample in one product: [z⁺; r⁺; ṙ⁺; (r̈ of the state)⁺] = step @ [z; g; g⁺; f]
    m2 = 2 * n
    trans = np.hstack([PhiN, gN0[:, None], gN1[:, None], gF[:, None]])
    step = np.vstack([trans, r_row @ trans, rd_row @ trans, rdd_row @ trans])
    w = np.zeros(m2 + 3)
    r = rd = rdd_z = 0.0
    # the UTM's sub-step likewise: [x_t⁺; x⁺; ẋ⁺] = step_t @ [x_t; command]
    trans_t = np.hstack([pt, gt[:, None]])
    step_t = np.vstack([trans_t, c_row @ trans_t, vrow @ trans_t])
    wt = np.zeros(nt + 1)
    x_a = v_a = 0.0
    force = np.zeros(N)
    imp = np.zeros(N)
    cur = np.zeros(N)
    cmd = np.zeros(N)
    a0, a1, a2 = inv
    hs = T / ns
    i_now = 0.0
    diverged = False
    for k in range(N):
        g = ground[k]
        alpha, c_d, k_d, f0 = st.set_current(i_now, base)
        f = alpha * st.z + c_d * v_a + k_d * x_a + f0
        Z[k] = zN
        force[k], imp[k], cur[k] = f, x_a, i_now
        cmd[k] = ctrl.current(zN, x_a, f)
        i_now += (cmd[k] - i_now) * lag
        if comp == "feedforward":
            rdd = rdd_z + rdd_g * g + rdd_f * f
            c = a0 * (r + lead * rd + 0.5 * lead ** 2 * rdd) + a1 * (rd + lead * rdd) + a2 * rdd
        elif comp == "itrf":
            c = filt(r) if filt is not None else r
        else:
            c = r
        if not (abs(r) < 10.0 and math.isfinite(c)):
            diverged = True
            break
        buf.insert(0, c)
        buf.pop()
        w[:m2] = zN
        w[m2], w[m2 + 1], w[m2 + 2] = g, ground[k + 1] if k + 1 < N else g, f
        out = step @ w
        zN = out[:m2]
        r, rd, rdd_z = float(out[m2]), float(out[m2 + 1]), float(out[m2 + 2])
        c_apply = buf[-1]
        st.set_current(i_now, base)
        x0 = x_a
        wt[nt] = c_apply
        for _ in range(ns):
            wt[:nt] = xt
            out_t = step_t @ wt
            xt = out_t[:nt]
            x1 = float(out_t[nt])
            st.advance(x0, 0.0, x1, 0.0, hs)
            x0 = x1
        x_a, v_a = x0, float(out_t[nt + 1])
    disp = np.ascontiguousarray(Z[:, :n].T)
    acc = acc_rows[:n] @ Z.T + np.outer(Mi @ h, force)
    ref = Z @ r_row
    return LoopRecord(fs, disp, acc, force, ref, imp, diverged, cur, command=cmd)


def monolithic_drift_device(structure, floor_index: int, choice: ControllerChoice, ground,
                            fs: float, substeps: int = 4, base: BoucWen | None = None
                            ) -> LoopRecord:
    """The conventional test: the whole structure with the damper and the same controller at
    ``fs`` (the current updated each sample), the damper force explicit over sub-steps;
    ``structure`` is (M, C, K).

    Parameters
    ----------
    structure : tuple of ndarray
        (M, C, K).
    floor_index : int
        The damper's floor row.
    choice : ControllerChoice
        The controller.
    ground : ndarray or ForcedExcitation
        Ground acceleration (m/s²) at ``fs``; or a force load on a fixed base (the
        pseudo-test's command), the accelerations then absolute all the same.
    fs : float
        Controller rate, Hz.
    substeps : int
        Sub-steps per sample.
    base : BoucWen, optional
        The damper at 0 A.

    Returns
    -------
    LoopRecord
        The conventional test.
    """
    M, C, K = (np.atleast_2d(np.asarray(a, float)) for a in structure)
    n = M.shape[0]
    h = np.zeros(n)
    h[floor_index] = -1.0
    if floor_index > 0:
        h[floor_index - 1] = 1.0
    H = -h
    AN, BN, Mi = _numerical(M, C, K, h)
    feed = np.zeros(n)  # the excitation's direct share of the absolute accelerations
    if isinstance(ground, ForcedExcitation):
        feed = Mi @ np.asarray(ground.pattern, float)
        BN[n:, 0] = feed
        ground = ground.samples
    hs = 1.0 / (fs * substeps)
    Phi, G0, G1 = foh_step_matrices(AN, BN, hs)
    acc_rows = np.hstack([-Mi @ K, -Mi @ C])
    ctrl = make_semiactive(choice, M, C, K, h)
    base = base or BoucWen.eq_4_13()
    lag = 1.0 - math.exp(-DRIVER_RATE_1_S / fs)
    st = BoucWenState(base)
    N = len(ground)
    z = np.zeros(2 * n)
    Z = np.zeros((N, 2 * n))
    force = np.zeros(N)
    cur = np.zeros(N)
    cmd = np.zeros(N)
    i_now = 0.0
    x_row = np.concatenate([H, np.zeros(n)])
    v_row = np.concatenate([np.zeros(n), H])
    # one sub-step in one product: [z⁺; x⁺; v⁺] = step @ [z; a0; a1; f], the damper's
    # deformation and its rate read off with the state
    m2 = 2 * n
    trans = np.hstack([Phi, G0[:, :1], G1[:, :1], (G0[:, 1] + G1[:, 1])[:, None]])
    step = np.vstack([trans, x_row @ trans, v_row @ trans])
    w = np.zeros(m2 + 3)
    x, v = 0.0, 0.0

    for k in range(N):
        alpha, c_d, k_d, f0 = st.set_current(i_now, base)
        f = alpha * st.z + c_d * v + k_d * x + f0
        Z[k] = z
        force[k], cur[k] = f, i_now
        cmd[k] = ctrl.current(z, x, f)
        i_now += (cmd[k] - i_now) * lag
        alpha, c_d, k_d, f0 = st.set_current(i_now, base)
        ga = ground[k]
        gb = ground[k + 1] if k + 1 < N else ga
        for j in range(substeps):
            w[:m2] = z
            w[m2] = ga + (gb - ga) * j / substeps
            w[m2 + 1] = ga + (gb - ga) * (j + 1) / substeps
            w[m2 + 2] = alpha * st.z + c_d * v + k_d * x + f0
            out = step @ w
            z = out[:m2]
            x1, v = float(out[m2]), float(out[m2 + 1])
            st.advance(x, 0.0, x1, 0.0, hs)
            x = x1
    disp = np.ascontiguousarray(Z[:, :n].T)
    acc = acc_rows[:n] @ Z.T + np.outer(Mi @ h, force) + np.outer(feed, ground)
    r = Z @ x_row
    return LoopRecord(fs, disp, acc, force, r, r, False, cur, command=cmd)
