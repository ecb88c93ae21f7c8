"""The rehearsal (virtual hybrid test) and the monolithic reference beside it.

The rehearsal runs the loop as the lab will: the integrated controller in discrete time at its
rate, the command held and delayed (one computation sample, the transfer system's delay, any
extra delay), the rig's linear part integrated exactly over each interval (the held command
switching inside it), a nonlinear device integrated on sub-steps along the imposed motion,
and the measured channels sampled with seeded sensor noise and DAQ quantisation. The
reference is the whole structure with the same specimen simulated monolithically (what a
conventional test of the whole building would give), on the same ground motion, linear between
its samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.hybrid.controller import IntegratedController
from shakerdesign.hybrid.specimen import LinearRig
from shakerdesign.hybrid.stability import delay_matrices
from shakerdesign.model.modal import foh_step_matrices

#: a rehearsal whose reference exceeds this many times the monolithic one's peak has diverged
DIVERGENCE_FACTOR = 1e3


@dataclass(frozen=True)
class Sensors:
    """Seeded sensor noise (RMS, in each channel's unit: ``noise`` by unit string) and DAQ
    quantisation (``adc_bits`` over ± ``ranges`` by unit); ``command_limit`` saturates the
    command (the rig's limit in the command's unit)."""

    noise: dict = field(default_factory=dict)
    adc_bits: int | None = None
    ranges: dict = field(default_factory=dict)
    seed: int = 0
    command_limit: float | None = None

    def scaled(self, factor: float) -> Sensors:
        return Sensors({k: v * factor for k, v in self.noise.items()}, self.adc_bits,
                       dict(self.ranges), self.seed, self.command_limit)


@dataclass
class RehearsalRecord:
    """Everything the rehearsal recorded at the controller rate (SI, names with units)."""

    fs: float
    ground: np.ndarray
    controller_outputs: np.ndarray
    controller_output_names: tuple[str, ...]
    measured: np.ndarray
    measured_names: tuple[str, ...]
    true_motion: np.ndarray
    extra: np.ndarray
    extra_names: tuple[str, ...]
    diverged_at_s: float | None = None
    saturated_samples: int = 0

    @property
    def time(self) -> np.ndarray:
        return np.arange(self.ground.size) / self.fs

    def output(self, name: str) -> np.ndarray:
        return self.controller_outputs[self.controller_output_names.index(name)]


@dataclass(frozen=True)
class DeviceCoupling:
    """A nonlinear device on the rig: its state object, sub-steps per sample, and the rig's
    rows of the imposed displacement."""

    state: Any
    substeps: int = 4


def _quantise(y, sensors: Sensors, units) -> np.ndarray:
    if sensors.adc_bits is None:
        return y
    out = y.copy()
    for i, u in enumerate(units):
        r = sensors.ranges.get(u)
        if r:
            q = 2.0 * r / 2 ** sensors.adc_bits
            out[i] = np.clip(np.round(y[i] / q) * q, -r, r)
    return out


def rehearse(ctrl: IntegratedController, rig: LinearRig, ground: np.ndarray, delay_s: float,
             *, device: DeviceCoupling | None = None, sensors: Sensors | None = None,
             motion_channel: int = -1, divergence_bound: float | None = None
             ) -> RehearsalRecord:
    """Run the loop as the lab will.

    Parameters
    ----------
    ctrl : IntegratedController
        The discrete controller.
    rig : LinearRig
        The transfer system and the specimen's linear part.
    ground : ndarray
        Ground acceleration, m/s², sampled at the controller rate.
    delay_s : float
        The total command delay, s (at least one sample: the computation).
    device : DeviceCoupling, optional
        A nonlinear device on the rig.
    sensors : Sensors, optional
        Noise, quantisation, saturation.
    motion_channel : int
        The measured channel that is the transfer system's output.
    divergence_bound : float, optional
        Stop as diverged when the reference exceeds it (its unit).

    Returns
    -------
    RehearsalRecord
        Controller outputs, measured channels, the true interface motion, the rig's extra
        outputs, where it diverged and how many samples were saturated.
    """
    sensors = sensors or Sensors()
    T = ctrl.Ts
    if delay_s < T * (1 - 1e-9):
        raise InputError(f"`delay_s` {delay_s:g}: below the one sample of computation "
                         f"({T:g} s)")
    Phi, g_old, g_new, d, phi = delay_matrices(rig.A, rig.B, T, delay_s)
    nr = rig.A.shape[0]
    N = ground.size
    n_m = rig.C.shape[0]
    rng = np.random.default_rng(sensors.seed)
    sig = np.array([sensors.noise.get(u, 0.0) for u in rig.units])
    noise = rng.standard_normal((N, n_m)) * sig if np.any(sig > 0) else None
    if sensors.adc_bits is None and sensors.command_limit is None:
        return _rehearse_linear(ctrl, rig, ground, delay_s, device, noise, motion_channel,
                                divergence_bound)
    # sub-steps for a device: matrices of each piece [j h, (j+1) h) with the switch at φT
    subs = []
    new_at_end: list[bool] = []
    xd = vd = 0.0  # the device's imposed displacement and velocity now
    h = T
    if device is not None:
        ns = device.substeps
        h = T / ns
        for j in range(ns):
            a = j * h
            sw = phi * T
            old_len = min(max(sw - a, 0.0), h)
            P_o, g_o = _piece(rig.A, rig.B, old_len)
            P_n, g_n = _piece(rig.A, rig.B, h - old_len)
            # first the old command for old_len, then the new one
            subs.append((P_n @ P_o, P_n @ g_o[:, 0], g_n[:, 0]))
            new_at_end.append((j + 1) * h > sw)
        assert rig.motion_C is not None and rig.motion_D is not None, \
            "a device rides on a displacement actuator"
        mC, mC1 = rig.motion_C[0], rig.motion_C[1]
        mD1 = float(rig.motion_D[1, 0])
        fch = rig.force_channel
    M_ctrl = np.vstack([np.hstack([ctrl.A, ctrl.B]), np.hstack([ctrl.C, ctrl.D])])
    nc = ctrl.n_states
    n_out = ctrl.C.shape[0]
    # one vector [controller state, measured, ground] for one product a sample
    v = np.zeros(nc + n_m + 1)
    sv = np.zeros(nr + 2)  # [rig state, c_old, c_new]
    M_rig = np.hstack([Phi, g_old, g_new])
    buf = [0.0] * (d + 2)  # c_k, c_{k-1}, ..., c_{k-d-1}
    outs = np.full((N, n_out), np.nan)
    meas = np.full((N, n_m), np.nan)
    true_motion = np.full(N, np.nan)
    n_extra = 0 if rig.extra_C is None else rig.extra_C.shape[0]
    extra = np.full((N, n_extra), np.nan)
    Cm, Dm = rig.C, rig.D[:, 0]
    has_D = bool(np.any(Dm != 0))
    live = d if phi > 0 else d - 1  # index in buf (before this step's push) of c(t_k+)
    limit = sensors.command_limit
    quantise = sensors.adc_bits is not None
    sat = 0
    diverged = None
    bound = math.inf if divergence_bound is None else divergence_bound
    state: Any = device.state if device is not None else None
    s = sv[:nr]
    for k in range(N):
        y = Cm @ s
        if has_D:
            y += Dm * buf[live]
        if state is not None and fch is not None:
            y[fch] += state.force(xd, vd)
        true_motion[k] = y[motion_channel]
        if n_extra:
            extra[k] = rig.extra_C @ s
        if noise is not None:
            y += noise[k]
        if quantise:
            y = _quantise(y, sensors, rig.units)
        meas[k] = y
        v[nc:nc + n_m] = y
        v[-1] = ground[k]
        res = M_ctrl @ v
        v[:nc] = res[:nc]
        outs[k] = res[nc:]
        c = float(res[nc])
        r_now = res[nc + 1]
        if limit is not None and abs(c) > limit:
            c = math.copysign(limit, c)
            sat += 1
        buf.insert(0, c)
        buf.pop()
        if device is None:
            sv[nr] = buf[d + 1]
            sv[nr + 1] = buf[d]
            sv[:nr] = M_rig @ sv
        else:
            c_new, c_old = buf[d], buf[d + 1]
            for (P, go, gn), late in zip(subs, new_at_end, strict=True):
                sv[:nr] = P @ s + go * c_old + gn * c_new
                x1 = float(mC @ s)
                v1 = float(mC1 @ s) + mD1 * (c_new if late else c_old)
                state.advance(xd, vd, x1, v1, h)
                xd, vd = x1, v1
        if not abs(r_now) <= bound or not math.isfinite(c):
            diverged = k / ctrl.fs
            break
    return RehearsalRecord(ctrl.fs, ground, outs.T, ctrl.output_names, meas.T,
                           tuple(rig.channels), true_motion, extra.T, rig.extra_names,
                           diverged, sat)


def _rehearse_linear(ctrl, rig, ground, delay_s, device, noise, motion_channel,
                     divergence_bound) -> RehearsalRecord:
    """The rehearsal as one closed-loop system (no quantisation, no saturation): one product
    a sample, the device's hysteretic force entering as an additive term on its channel."""
    from shakerdesign.hybrid.stability import loop_system

    ns = device.substeps if device is not None else 0
    sysl = loop_system(ctrl, rig, delay_s, substeps=ns)
    N = ground.size
    n_m = rig.C.shape[0]
    nZ = sysl.A.shape[0]
    e = np.zeros((N, 1 + n_m))
    e[:, 0] = ground
    if noise is not None:
        e[:, 1:] = noise
    F = e @ sysl.B.T
    A = sysl.A
    Zs = np.full((N, nZ), np.nan)
    Z = np.zeros(nZ)
    diverged = None
    bound = math.inf if divergence_bound is None else divergence_bound
    ref_row = sysl.C[1]
    if device is not None:
        state = device.state
        fch = rig.force_channel
        bf = sysl.B[:, 1 + fch] if fch is not None else None
        R = sysl.substep_motion
        assert R is not None, "a device rides on a displacement actuator"
        hsub = ctrl.Ts / ns
        fh = np.zeros(N)
        x0 = v0 = 0.0
        for k in range(N):
            Zs[k] = Z
            f = state.force(x0, v0)
            fh[k] = f
            Zn = A @ Z + F[k]
            if bf is not None:
                Zn += bf * f
            xv = R @ Z  # the imposed displacements, then velocities, at the sub-steps' ends
            for j in range(ns):
                x1, v1 = xv[j], xv[ns + j]
                state.advance(x0, v0, x1, v1, hsub)
                x0, v0 = x1, v1
            Z = Zn
            if k % 256 == 255 and not abs(ref_row @ Z) <= bound:
                diverged = k / ctrl.fs
                break
        if fch is not None:
            e[:, 1 + fch] += fh
    else:
        for k in range(N):
            Zs[k] = Z
            Z = A @ Z + F[k]
            if k % 256 == 255 and not abs(ref_row @ Z) <= bound:
                diverged = k / ctrl.fs
                break
    outs = Zs @ sysl.C.T + e @ sysl.D.T
    meas_true = Zs @ sysl.Y.T
    meas = meas_true + e[:, 1:]
    X = sysl.X
    extra = Zs @ X.T if X is not None else np.zeros((N, 0))
    if diverged is not None:
        stop = int(round(diverged * ctrl.fs)) + 1
        for arr in (outs, meas, meas_true, extra):
            arr[stop:] = np.nan
    return RehearsalRecord(ctrl.fs, ground, outs.T, ctrl.output_names, meas.T,
                           tuple(rig.channels), meas_true[:, motion_channel], extra.T,
                           rig.extra_names, diverged, 0)


def _piece(A, B, t):
    from scipy.linalg import expm

    n = A.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = A * t
    big[:n, n:] = B * t
    e = expm(big)
    return e[:n, :n], e[:n, n:]


@dataclass
class ReferenceResponse:
    """The monolithic simulation: every floor's displacement (relative to the ground, m) and
    absolute acceleration (m/s²) at the controller rate, and the device force (N)."""

    fs: float
    floors: tuple[int, ...]
    displacement: np.ndarray
    acceleration: np.ndarray
    device_force: np.ndarray | None = None


def monolithic_reference(model, ground: np.ndarray, fs: float, *, device=None,
                         device_floor_index: int | None = None,
                         substeps: int = 8) -> ReferenceResponse:
    """The whole structure under ``ground``, with the device where the hybrid test has it.

    Parameters
    ----------
    model : BuildingModel
        The whole structure (M, C, K, floor labels).
    ground : ndarray
        Ground acceleration (m/s²) at ``fs``, taken linear between samples.
    fs : float
        Sample rate of ``ground`` and of the response, Hz.
    device : BoucWen or LinearDevice, optional
        A device between row ``device_floor_index`` and the row below (the ground for row 0):
        its linear terms c ẋ + k x are part of the structure, its hysteretic force α z + f0
        is advanced on ``substeps`` sub-steps per sample and held over each.
    device_floor_index : int, optional
        The device's row.
    substeps : int
        Sub-steps per sample for a nonlinear device.

    Returns
    -------
    ReferenceResponse
        Every floor's displacement and absolute acceleration, and the device force.
    """
    M, C, K, floors = model.M, model.C, model.K, model.dofs
    n = M.shape[0]
    H = np.zeros(n)
    Ceff, Keff = C.copy(), K.copy()
    nonlin = None
    if device is not None:
        if device_floor_index is None:
            raise InputError("`device_floor_index`: give the device's row")
        H[device_floor_index] = 1.0
        if device_floor_index > 0:
            H[device_floor_index - 1] = -1.0
        k, c = device.linear_kc
        Keff = Keff + k * np.outer(H, H)
        Ceff = Ceff + c * np.outer(H, H)
        nonlin = device.nonlinear() if hasattr(device, "nonlinear") else None
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Keff, -Minv @ Ceff]])
    B = np.zeros((2 * n, 2))
    B[n:, 0] = -Minv @ H
    B[n:, 1] = -1.0
    ns = substeps if nonlin is not None else 1
    h = 1.0 / (fs * ns)
    Phi, G0, G1 = foh_step_matrices(A, B, h)
    N = ground.size
    disp = np.zeros((n, N))
    acc = np.zeros((n, N))
    force = np.zeros(N) if device is not None else None
    xs = np.zeros(2 * n)
    Ca = np.hstack([-Minv @ Keff, -Minv @ Ceff])
    da = -Minv @ H
    gf = G0[:, 0] + G1[:, 0]  # the hysteretic force, held over a sub-step
    g0c, g1c = G0[:, 1].copy(), G1[:, 1].copy()
    kc = device.linear_kc if device is not None else (0.0, 0.0)
    h_sub = 1.0 / (fs * ns)
    for kk in range(N):
        fh = nonlin.force(H @ xs[:n], H @ xs[n:]) if nonlin is not None else 0.0
        disp[:, kk] = xs[:n]
        acc[:, kk] = Ca @ xs + da * fh
        if force is not None:
            force[kk] = kc[0] * (H @ xs[:n]) + kc[1] * (H @ xs[n:]) + fh
        if kk == N - 1:
            break
        g0, g1 = ground[kk], ground[kk + 1]
        if nonlin is None:
            xs = Phi @ xs + g0c * g0 + g1c * g1
            continue
        x_before, v_before = H @ xs[:n], H @ xs[n:]
        for j in range(ns):
            ga = g0 + (g1 - g0) * j / ns
            gb = g0 + (g1 - g0) * (j + 1) / ns
            xs = Phi @ xs + gf * nonlin.force(x_before, v_before) + g0c * ga + g1c * gb
            x_after, v_after = H @ xs[:n], H @ xs[n:]
            nonlin.advance(x_before, v_before, x_after, v_after, h_sub)
            x_before, v_before = x_after, v_after
    return ReferenceResponse(fs, tuple(floors), disp, acc, force)


def resample_ground(accel: np.ndarray, fs_record: float, fs: float) -> np.ndarray:
    """The ground motion linear between its samples, sampled at the controller rate."""
    t_rec = np.arange(accel.size) / fs_record
    n = int(math.floor(t_rec[-1] * fs + 1e-9)) + 1
    return np.interp(np.arange(n) / fs, t_rec, accel)
