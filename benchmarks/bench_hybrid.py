"""Benchmark: a 60 s hybrid-test rehearsal at 1000 Hz (the five-story tower as the numerical
substructure, the Eq. 4.13 Bouc-Wen damper in the UTM under its first storey, the tool's
feedforward compensation) against the monolithic structure + damper integrated by
``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-8) in the same run (a script, not a test).

Ours: :func:`shakerdesign.hybrid.rehearsal.rehearse` — the closed loop as one discrete system
at 1000 Hz, the damper's hysteretic variable advanced along the UTM's displacement.
Baseline: what a conventional simulation of the whole structure with the damper gives, as one
continuous ODE (10 building states and z), the ground motion linear between its samples.
Printed: both times, their ratio, and the peaks of the first-storey drift and of the damper
force, which must agree within 1 %. Target: the rehearsal in <= 2 s.

Run: ``PYTHONPATH=src python benchmarks/bench_hybrid.py``. The machine is shared: timings are
noisy, run twice before believing a ratio.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from shakerdesign.hybrid.design import HybridOptions, design_hybrid
from shakerdesign.hybrid.rehearsal import DeviceCoupling, rehearse, resample_ground
from shakerdesign.hybrid.specimen import BoucWen
from shakerdesign.hybrid.substructure import drift_partition
from shakerdesign.hybrid.transfer import preset_transfer
from shakerdesign.model.tower5 import tower5_model

FS = 1000.0
DURATION_S = 60.0
TARGET_S = 2.0


def baseline(model, bw: BoucWen, ground: np.ndarray, fs: float):
    """Drift of storey 1 and the damper force of the monolithic structure by solve_ivp."""
    n = model.n_dofs
    Minv = np.linalg.inv(model.M)
    e1 = np.eye(n)[0]
    t = np.arange(ground.size) / fs

    def rhs(tt, s):
        x, v, z = s[:n], s[n:2 * n], s[-1]
        g = np.interp(tt, t, ground)
        f = bw.alpha_N_m * z + bw.c_Ns_m * v[0] + bw.k_N_m * x[0] + bw.f0_N
        a = Minv @ (-model.K @ x - model.C @ v - e1 * f) - g
        zd = (-bw.gamma_1_mn * abs(v[0]) * z * abs(z) ** (bw.n - 1)
              - bw.beta_1_mn * v[0] * abs(z) ** bw.n + bw.A * v[0])
        return np.concatenate([v, a, [zd]])

    sol = solve_ivp(rhs, (0.0, t[-1]), np.zeros(2 * n + 1), t_eval=t, method="LSODA",
                    rtol=1e-8, atol=1e-12, max_step=1e-3)
    x1, v1, z = sol.y[0], sol.y[n], sol.y[-1]
    force = bw.alpha_N_m * z + bw.c_Ns_m * v1 + bw.k_N_m * x1 + bw.f0_N
    return x1, force


def main() -> int:
    model = tower5_model()
    bw = BoucWen.eq_4_13()
    design = design_hybrid(drift_partition(model, 1), bw, preset_transfer("utm-servo"),
                           HybridOptions(fs=FS, controller="feedforward",
                                         band_hz=(0.1, 10.0)))
    t_rec = np.arange(int(DURATION_S * 100)) / 100.0
    # the ch. 4 sine at the tower's first mode (0.52 Hz), a tenth of §4.3.2's 5 m/s^2, with a
    # 5 s ramp
    accel = 0.5 * np.sin(2 * np.pi * 0.52 * t_rec) * np.minimum(t_rec / 5.0, 1.0)
    ground = resample_ground(accel, 100.0, FS)
    t0 = time.perf_counter()
    rec = rehearse(design.controller, design.rig, ground, design.loop_delay_s,
                   device=DeviceCoupling(bw.nonlinear(), 1), motion_channel=1)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    x_ref, f_ref = baseline(model, bw, ground, FS)
    t_base = time.perf_counter() - t0
    drift = rec.output("reference")
    force = rec.measured[0]
    peak_x, peak_xr = np.max(np.abs(drift)), np.max(np.abs(x_ref))
    peak_f, peak_fr = np.max(np.abs(force)), np.max(np.abs(f_ref))
    dx, df = abs(peak_x / peak_xr - 1), abs(peak_f / peak_fr - 1)
    print(f"rehearsal {DURATION_S:g} s at {FS:g} Hz ({ground.size} samples, "
          f"{design.controller.n_states}-state controller + Bouc-Wen): {t_ours:.2f} s "
          f"(target <= {TARGET_S:g} s)")
    print(f"solve_ivp monolithic reference (LSODA): {t_base:.2f} s; ratio "
          f"{t_base / t_ours:.1f}x")
    print(f"peak storey-1 drift {1e3 * peak_x:.4f} mm vs {1e3 * peak_xr:.4f} mm "
          f"({100 * dx:.3f} %); peak damper force {peak_f:.1f} N vs {peak_fr:.1f} N "
          f"({100 * df:.3f} %)")
    ok = t_ours <= TARGET_S and dx < 0.01 and df < 0.01
    print("peaks agree within 1 %" if dx < 0.01 and df < 0.01 else "PEAKS DISAGREE")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
