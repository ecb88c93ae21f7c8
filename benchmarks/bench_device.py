"""Benchmark: the MR-damper device study (5 records × 8 cases × 2 excitations), and one case
against a stiff ODE solver (a script, not a test).

Ours: :func:`shakerdesign.device.fidelity.run_study` — the pseudo-test commands designed and the
records scaled to the HMD profile, then every case simulated at the record's 100 Hz with the
exact FOH building and the dampers' linearly implicit sub-steps (``DeviceSimulator``).
Baseline: the same building + two dampers as one continuous ODE (10 building states, the
damper's y, z and current) integrated by ``scipy.integrate.solve_ivp`` (Radau, rtol 1e-6), the
ground acceleration interpolated linearly; run on one case (El Centro, passive 1.0 A, ground)
and compared with ours on the same case in time and in the indices' peaks.

Run: ``PYTHONPATH=src SHAKERDESIGN_DATA=... python benchmarks/bench_device.py [--no-baseline]``.
The machine is shared: timings are noisy, run twice before believing a ratio.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from shakerdesign.device.controllers import Passive
from shakerdesign.device.fidelity import (
    CASES,
    TARGETS,
    FidelityOptions,
    run_study,
    scale_records,
    thesis_records,
)
from shakerdesign.device.mrdamper import load_device
from shakerdesign.device.nonlinear import DeviceSimulator, dampered_plant
from shakerdesign.model.exciters import HMD
from shakerdesign.model.tower5 import tower5_model

DEVICE = Path(__file__).resolve().parents[1] / "cli" / "mr-damper-1t.toml"


def baseline_case(model, device, accel, fs, current):
    """Peaks of the floor-1 displacement and of the total damper force by solve_ivp (Radau)."""
    from scipy.integrate import solve_ivp

    plant = dampered_plant(model, None, device.installation.floor)
    A, bg, bf = plant.A, plant.B[:, 0], plant.B[:, 1]
    p = device.params
    count = device.installation.count
    n = A.shape[0]
    i1, iv = 0, n // 2
    t_rec = np.arange(accel.size) / fs

    def rhs(t, s):
        x, (y, z, u) = s[:n], s[n:]
        d, v = x[i1], x[iv]
        alpha, c0 = p.alpha_a_N_m + p.alpha_b_N_m_A * u, p.c0a_Ns_m + p.c0b_Ns_m_A * u
        c1 = p.c1a_Ns_m + p.c1b_Ns_m_A * u
        ydot = (alpha * z + c0 * v + p.k0_N_m * (d - y)) / (c0 + c1)
        r = v - ydot
        zdot = (-p.gamma_1_m2 * abs(r) * z * abs(z) ** (p.n - 1) - p.beta_1_m2 * r * abs(z) ** p.n
                + p.A * r)
        force = alpha * z + c0 * r + p.k0_N_m * (d - y) + p.k1_N_m * d
        ug = np.interp(t, t_rec, accel)
        dx = A @ x + bg * ug - bf * count * force
        return np.concatenate([dx, [ydot, zdot, -p.eta_1_s * (u - current)]])

    s0 = np.zeros(n + 3)
    s0[-1] = current
    sol = solve_ivp(rhs, (0.0, t_rec[-1]), s0, method="Radau", t_eval=t_rec, rtol=1e-6,
                    atol=1e-12, max_step=0.01)
    x, y, z, u = sol.y[:n], sol.y[n], sol.y[n + 1], sol.y[n + 2]
    d, v = x[i1], x[iv]
    alpha, c0 = p.alpha_a_N_m + p.alpha_b_N_m_A * u, p.c0a_Ns_m + p.c0b_Ns_m_A * u
    c1 = p.c1a_Ns_m + p.c1b_Ns_m_A * u
    ydot = (alpha * z + c0 * v + p.k0_N_m * (d - y)) / (c0 + c1)
    force = count * (alpha * z + c0 * (v - ydot) + p.k0_N_m * (d - y) + p.k1_N_m * d)
    return float(np.max(np.abs(d))), float(np.max(np.abs(force))), sol.nfev


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-baseline", action="store_true", help="skip the solve_ivp case")
    args = ap.parse_args()
    model, device = tower5_model(), load_device(DEVICE)
    target = {"5th-floor acceleration": TARGETS["5th-floor acceleration"]}
    print(f"study: 5 records x {len(CASES)} cases x 2 excitations (ground, pseudo-test "
          "5:acceleration)")
    t0, c0 = time.perf_counter(), time.process_time()
    # The scales are the study's: every target's command within the HMD profile.
    result = run_study(model, device, FidelityOptions(targets=target, scale_targets=TARGETS))
    t_study, c_study = time.perf_counter() - t0, time.process_time() - c0
    n_runs = len(result.rows)
    print(f"  ours: {t_study:.1f} s wall, {c_study:.1f} s CPU for {n_runs} case results ("
          + ", ".join(f"{k} {v:.1f} s" for k, v in result.timings.items()) + ")")
    print(f"  load average now {', '.join(f'{x:.1f}' for x in os.getloadavg())} on "
          f"{os.cpu_count()} cores")
    print(f"  within the 60 s budget: {'yes' if t_study <= 60 else 'NO'}")
    if args.no_baseline:
        return
    sc = scale_records(model, HMD(1500.0, 5), {"El Centro": thesis_records()["El Centro"]},
                       TARGETS)[0]
    accel, fs = sc.record.accel, sc.record.fs
    sim = DeviceSimulator(model, device.params, device.installation, None, fs)
    t0 = time.perf_counter()
    ours = sim.run(accel, Passive(1.0, 3.0))
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    d_ref, f_ref, nfev = baseline_case(model, device, accel, fs, 1.0)
    t_base = time.perf_counter() - t0
    d_ours, f_ours = ours.peak("displacement:1"), float(np.max(np.abs(ours.force_N)))
    print(f"one case (El Centro x {sc.factor:.4g}, passive 1.0 A, ground, {accel.size} "
          "samples):")
    print(f"  ours {t_ours:.3f} s, solve_ivp Radau {t_base:.1f} s ({nfev} evaluations): "
          f"ratio {t_base / t_ours:.0f}x")
    print(f"  peak floor-1 displacement: ours {d_ours * 1e3:.5f} mm, Radau {d_ref * 1e3:.5f} mm "
          f"(rel. difference {d_ours / d_ref - 1:+.2e})")
    print(f"  peak damper force: ours {f_ours:.1f} N, Radau {f_ref:.1f} N "
          f"(rel. difference {f_ours / f_ref - 1:+.2e})")
    print(f"  the study's {n_runs} case results by Radau would take about "
          f"{t_base * n_runs / 60:.0f} min")


if __name__ == "__main__":
    main()
