"""Benchmark of one drive iteration on the 76-story benchmark (a script, not a test).

Case: the benchmark's LMS (500 t on floor 76) designed on the 76-DOF model for the seeded
synthetic across-wind record (900 s at 10 Hz, 100 s ramps), played on a test building whose 76
storey stiffnesses are scaled by factors uniform in 1 ± 5 % (seed 1), with 1 % sensor noise; the
record has every floor's acceleration (76 channels) plus the exciter's.

Times, in the same run:

1. ours: one :func:`shakerdesign.loop.iterate.iterate_step` with the measured FRF (H1 and
   coherence from the plays, errors and TRAC for all 76 floors, correction, envelope) and with
   the blended FRF, on the loop's context built once (grid, G, the model FRF on every bin by
   one Schur decomposition);
2. the baseline: the same step recomputing the model FRF on every bin of the padded grid by one
   dense solve per frequency (``plant.dense_freqresp``), as a loop without a context would; it
   is timed on 400 bins and scaled to the grid (the solves are independent and equal in cost).

Prints the times and ratios; the machine is shared, so timings are noisy (repeat 3, best kept).
Run: ``PYTHONPATH=src python benchmarks/bench_iterate.py`` (SHAKERDESIGN_DATA for the data).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from shakerdesign.benchmark76.case import benchmark76_case, run_case
from shakerdesign.core.data_path import data_file
from shakerdesign.loop.building import perturb_model
from shakerdesign.loop.campaign import drive_signal
from shakerdesign.loop.iterate import iterate_step, make_context
from shakerdesign.loop.measured import align_record
from shakerdesign.loop.play import play
from shakerdesign.model.plant import dense_freqresp


def best_of(fn, repeat=3):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> int:
    mat = data_file("benchmark76", "76dof_MKC_matrix.mat")
    if not mat.exists():
        print(f"shared data {mat} not found (set SHAKERDESIGN_DATA)", file=sys.stderr)
        return 1
    case = benchmark76_case(mat, exciter="lms", duration_s=900.0, fs=10.0, seed=0)
    t0 = time.perf_counter()
    run = run_case(case, "75:acceleration", envelope_s=(100.0, 100.0))
    t_design = time.perf_counter() - t0
    test = perturb_model(case.model, {"storey_stiffness_spread": 0.05, "seed": 1})
    t_ctx, ctx = best_of(lambda: make_context(run), repeat=1)
    sig = drive_signal(ctx, run.design.command, run.command_signal())
    t_play, rec = best_of(lambda: play(sig, test, case.exciter, noise=0.01, seed=1).record, 1)
    t_align, al = best_of(lambda: align_record(rec, sig, ctx.target.floors,
                                               predict=ctx.predict), 1)
    n_floors = len(ctx.target.floors)
    print(f"benchmark76 LMS: {run.design.n_record} record samples ({run.design.n_record / 10:g} s),"
          f" drive {ctx.n_cmd} samples, {n_floors} floors measured, {ctx.omega.size} bins")
    print(f"  design {t_design:.2f} s, loop context {t_ctx:.2f} s, play (simulation) "
          f"{t_play:.2f} s, align {t_align:.2f} s")
    t_meas, step = best_of(lambda: iterate_step(ctx, [al], frf="measured"))
    t_blend, _ = best_of(lambda: iterate_step(ctx, [al], frf="blend"))
    plant = run.exciter_plant
    rows = plant.rows(ctx.targets)
    sub = np.linspace(1, ctx.omega.size - 1, 400).astype(int)  # z = 1: the free mass pole
    z = np.exp(1j * ctx.omega[sub] * plant.dt)
    t_dense, _ = best_of(lambda: dense_freqresp(plant.Ad, plant.Bd, plant.Cd[rows],
                                                plant.Dd[rows], z), 1)
    t_dense_all = t_dense * ctx.omega.size / sub.size
    t_base = t_blend + t_dense_all
    print(f"  ours, one iteration (measured FRF): {t_meas:.3f} s   "
          f"(target rel_rms of the play {step.history[-1]['target_rel_rms']:.4f})")
    print(f"  ours, one iteration (blend FRF, cached model FRF): {t_blend:.3f} s")
    print(f"  baseline, blend with the model FRF re-solved per bin: {t_base:.1f} s "
          f"(dense solves {t_dense:.2f} s on {sub.size} bins, x {ctx.omega.size / sub.size:.0f})")
    print(f"  ratio baseline / ours (blend): {t_base / t_blend:.0f}x")
    print(f"  ours, align + measured-FRF iteration: {t_align + t_meas:.2f} s "
          f"(within 2 s: {t_align + t_meas <= 2.0})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
