"""Benchmark of the QP refinement on the 76-story benchmark LMS case (a script, not a test).

Builds the case from the shared 76-DOF matrices (M76 t, K76 kN/m, C76 kN s/m -> SI x 1e3): an LMS
of 500 t on floor 76 pushed by the force u, reaction -u on floor 76; target: the 75th-floor
absolute acceleration under a seeded wind-like stand-in load (white noise low-passed to 1 Hz on
every floor, scaled to 0.1 m/s^2 RMS at floor 75), 900 s at 10 Hz with 100 s pre- and post-roll.

Reports:
1. the unconstrained needs (peak force and stroke of the QP without limits),
2. wall time and peak memory (ru_maxrss) of the refinement of the full record with
   F_max = 300 kN and S_max = 0.5 m, stroke and mass velocity back to zero at the end,
3. e_f (Eq. 3.9) and relative RMS error of the refined, the clipped and the scaled command,
4. sparse vs dense (time ratio and difference) on a record short enough for the dense one,
5. windowed vs full sparse on the same short record.

Run: ``PYTHONPATH=src python benchmarks/bench_refine.py`` (SHAKERDESIGN_DATA for the data).
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np
import scipy.io
import scipy.signal as ss

from shakerdesign.data_path import data_file
from shakerdesign.drive._modal import simulate
from shakerdesign.drive.refine import (
    clip_command,
    refine_command,
    scale_command,
    scale_to_limits,
)

DT = 0.1
M_LMS = 500e3
FLOOR = 75  # index of floor 76 (LMS)
TRACK = 74  # index of floor 75 (target)
F_MAX = 300e3
S_MAX = 0.5


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def lms_plant(M, C, K):
    """Continuous state space x = [q (76), q' (76), x_m, v_m]; outputs acc75, stroke, v_m."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.zeros((2 * n + 2, 2 * n + 2))
    A[:n, n : 2 * n] = np.eye(n)
    A[n : 2 * n, :n] = -Minv @ K
    A[n : 2 * n, n : 2 * n] = -Minv @ C
    A[2 * n, 2 * n + 1] = 1.0
    B = np.zeros((2 * n + 2, 1))
    B[n : 2 * n, 0] = -Minv[:, FLOOR]
    B[2 * n + 1, 0] = 1.0 / M_LMS
    Bw = np.zeros((2 * n + 2, n))
    Bw[n : 2 * n] = Minv
    acc = A[n + TRACK]
    stroke = np.zeros(2 * n + 2)
    stroke[2 * n], stroke[FLOOR] = 1.0, -1.0
    vel = np.zeros(2 * n + 2)
    vel[2 * n + 1] = 1.0
    Cout = np.vstack([acc, stroke, vel])
    Dout = np.array([B[n + TRACK, 0], 0.0, 0.0])
    Dw = np.vstack([Bw[n + TRACK], np.zeros(n), np.zeros(n)])
    return A, B, Bw, Cout, Dout, Dw


def e_f(z_a, z_f):
    """Eq. 3.9: mean |Z_a - Z_f| over the DFT bins, over max |Z_f|."""
    Za, Zf = np.fft.rfft(z_a), np.fft.rfft(z_f)
    return float(np.mean(np.abs(Za - Zf)) / np.max(np.abs(Zf)))


def rel_rms(z_a, z_f):
    return float(np.linalg.norm(z_a - z_f) / np.linalg.norm(z_f))


def main(argv=None) -> int:
    t_all = time.perf_counter()
    mat = scipy.io.loadmat(data_file("benchmark76", "76dof_MKC_matrix.mat"))
    M, C, K = (mat[k] * 1e3 for k in ("M76", "C76", "K76"))
    A, B, Bw, Cout, Dout, Dw = lms_plant(M, C, K)
    n = A.shape[0]
    Ad, Bd, Cd, Dd, _ = ss.cont2discrete((A, B, Cout, Dout[:, None]), DT, method="foh")
    Adw, Bdw, _, Ddw, _ = ss.cont2discrete((A, Bw, Cout, Dw), DT, method="foh")
    Dd = Dd.ravel()

    # -- target: a seeded wind-like stand-in, 100 s + 900 s + 100 s --
    pre, rec, post = 100.0, 900.0, 100.0
    N = int(round((pre + rec + post) / DT))
    rng = np.random.default_rng(76)
    bf, af = ss.butter(4, 1.0, fs=1 / DT)
    Fw = ss.lfilter(bf, af, rng.standard_normal((76, N)), axis=1)
    t = np.arange(N) * DT
    env = np.clip((t - 0.0) / 30.0, 0, 1) * np.clip((pre + rec + 30.0 - t) / 30.0, 0, 1)
    Fw *= env  # the load acts during the record (ramped), rest before and after
    x = np.zeros(n)
    Xw = np.empty((n, N))
    for k in range(N):
        Xw[:, k] = x
        x = Adw @ x + Bdw @ Fw[:, k]
    y_wind = Cd[0] @ Xw + Ddw[0] @ Fw
    scale = 0.1 / np.sqrt(np.mean(y_wind[int(pre / DT) : int((pre + rec) / DT)] ** 2))
    y_ref = (scale * y_wind)[None, :]
    print(f"plant: {n} states, N = {N} samples at {1 / DT:g} Hz; rss {rss_mb():.0f} MB")

    bounded = [("stroke", Cd[1], Dd[1], S_MAX)]
    zero_end = [("stroke", Cd[1], Dd[1]), ("mass_velocity", Cd[2], Dd[2])]

    # -- 1. unconstrained needs (the warm start) --
    t0 = time.perf_counter()
    free = refine_command(
        Ad,
        Bd,
        Cd[:1],
        Dd[:1],
        y_ref,
        dt=DT,
        zero_end_outputs=zero_end,
        method="sparse",
        solver_settings={"eps_abs": 1e-3, "eps_rel": 1e-3},  # a crude warm start only
    )
    t_free = time.perf_counter() - t0
    Yf, _, _ = simulate(Ad, Bd, Cd, Dd, free.u)
    print(
        f"unconstrained: peak force {free.peaks['u'] / 1e3:.0f} kN, peak stroke "
        f"{np.max(np.abs(Yf[1])):.3f} m, rel RMS error {free.tracking_error:.2e}, "
        f"{t_free:.2f} s, {free.n_states_used}/{free.n_states_full} states, band "
        f"{free.band_hz:.2f} Hz"
    )

    # -- 2. the full-record refinement --
    rss0 = rss_mb()
    t0 = time.perf_counter()
    res = refine_command(
        Ad,
        Bd,
        Cd[:1],
        Dd[:1],
        y_ref,
        dt=DT,
        u_init=free.u,
        u_max=F_MAX,
        bounded_outputs=bounded,
        zero_end_outputs=zero_end,
    )
    t_ref = time.perf_counter() - t0
    rss1 = rss_mb()
    print(
        f"refined ({res.method}, {res.n_states_used}/{res.n_states_full} states): wall "
        f"{t_ref:.2f} s (setup {res.setup_time_s:.2f} s, OSQP {res.solve_time_s:.2f} s, "
        f"{res.iterations} it), peak RSS {rss1:.0f} MB (before {rss0:.0f} MB)"
    )
    print(
        f"  peak force {res.peaks['u'] / 1e3:.3f} kN (limit {F_MAX / 1e3:g}), peak stroke "
        f"{res.peaks['stroke']:.5f} m (limit {S_MAX}), u[0] {res.u[0]:.2e} N, u[-1] "
        f"{res.u[-1]:.2e} N, end stroke {res.end_values['stroke']:.2e} m, end velocity "
        f"{res.end_values['mass_velocity']:.2e} m/s, truncation error {res.truncation_error:.1e}"
    )

    # -- 3. against clipping and scaling --
    u_clip = clip_command(free.u, F_MAX)
    fac = scale_to_limits(
        free.u,
        {"u": free.peaks["u"], "stroke": np.max(np.abs(Yf[1]))},
        {"u": F_MAX, "stroke": S_MAX},
    )
    u_scl = scale_command(free.u, fac)
    rows = []
    for name, u in (("refined", res.u), ("clipped", u_clip), ("scaled", u_scl)):
        Y, _, _ = simulate(Ad, Bd, Cd, Dd, u)
        rows.append(
            (
                name,
                e_f(Y[0], y_ref[0]),
                rel_rms(Y[0], y_ref[0]),
                np.max(np.abs(u)) / 1e3,
                np.max(np.abs(Y[1])),
            )
        )
    print(f"  scale factor to meet the limits: {fac:.3f}")
    print("  command   e_f(75)   relRMS(75)  peak F kN  peak stroke m")
    for r in rows:
        print(f"  {r[0]:8s}  {r[1]:.4f}    {r[2]:.4f}      {r[3]:8.1f}   {r[4]:.3f}")

    # -- 4./5. sparse vs dense vs windowed on a short record --
    Ns = int(round(120.0 / DT))
    ys = y_ref[:, int(pre / DT) - 200 : int(pre / DT) - 200 + Ns].copy()
    ys *= np.sin(np.pi * np.arange(Ns) / (Ns - 1))[None, :] ** 2  # start and end at rest
    common = dict(
        dt=DT,
        u_max=F_MAX * 0.5,
        bounded_outputs=[("stroke", Cd[1], Dd[1], 0.2)],
        zero_end_outputs=zero_end,
        # untruncated, the 110 near-zero discrete eigenvalues of the 10 Hz model form one dense
        # block and the sparse problem is slower than the dense one; compare the truncated model
        band_hz="auto",
    )
    out = {}
    for meth in ("sparse", "dense", "windowed"):
        t0 = time.perf_counter()
        out[meth] = refine_command(
            Ad,
            Bd,
            Cd[:1],
            Dd[:1],
            ys,
            method=meth,
            window_s=40.0,
            overlap_s=40.0,
            progress=False,
            **common,
        )
        out[meth].wall = time.perf_counter() - t0
    sp_, de_, wi_ = out["sparse"], out["dense"], out["windowed"]
    print(f"short record {Ns} samples (no truncation, {sp_.n_states_used} states):")
    print(f"  sparse   {sp_.wall:6.2f} s  tracking {sp_.tracking_error:.5f}")
    print(
        f"  dense    {de_.wall:6.2f} s  tracking {de_.tracking_error:.5f}  "
        f"dense/sparse time ratio {de_.wall / sp_.wall:.1f}, "
        f"|u_s - u_d|/|u_d| = {np.linalg.norm(sp_.u - de_.u) / np.linalg.norm(de_.u):.1e}"
    )
    print(
        f"  windowed {wi_.wall:6.2f} s  tracking {wi_.tracking_error:.5f}  "
        f"({wi_.n_windows} windows of 40 s + 40 s), "
        f"|u_w - u_s|/|u_s| = {np.linalg.norm(wi_.u - sp_.u) / np.linalg.norm(sp_.u):.1e}, "
        f"objective ratio {wi_.objective / sp_.objective:.4f}"
    )
    trunc = refine_command(
        Ad, Bd, Cd[:1], Dd[:1], ys, method="sparse", **{**common, "band_hz": "auto"}
    )
    print(
        f"  truncated sparse ({trunc.n_states_used} states, band {trunc.band_hz:.2f} Hz): "
        f"measured truncation error {trunc.truncation_error:.1e}, "
        f"|u_t - u_s|/|u_s| = {np.linalg.norm(trunc.u - sp_.u) / np.linalg.norm(sp_.u):.1e}"
    )
    print(f"total {time.perf_counter() - t_all:.1f} s, peak RSS {rss_mb():.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
