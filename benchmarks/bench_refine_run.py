"""Benchmark of the QP refinement as users run it (``--refine qp``), not a test.

1. The full 900 s benchmark76 record at 10 Hz, LMS 500 t, F_max 300 kN, S_max 0.5 m: wall time of
   the refinement (all solves, full-model checks and the clipped/scaled alternatives), OSQP time,
   iterations, peak memory (ru_maxrss), limits reached and e_f against clipping and scaling.
2. A short record (120 s) refined with the sparse state-space QP (OSQP) and with the dense
   impulse-response QP on the same knots, in the same run: time ratio and command difference.
   The dense QP is solved with CLARABEL: OSQP does not converge on it within 20 000 iterations
   (measured), so it is the dense formulation with a solver that can take it.

    PYTHONPATH=src .venv/bin/python benchmarks/bench_refine_run.py
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np

from shakerdesign.benchmark76.case import benchmark76_case, run_case
from shakerdesign.data_path import data_file
from shakerdesign.pipeline import Progress
from shakerdesign.refine_run import refine_run

F_MAX, S_MAX = 300e3, 0.5


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def refine(run, **extra):
    spec = {"method": "qp", "max_force_N": F_MAX, "max_stroke_m": S_MAX, **extra}
    t0 = time.perf_counter()
    refined = refine_run(run, spec, Progress(quiet=True))
    return refined, time.perf_counter() - t0


def main() -> int:
    if not data_file("benchmark76", "76dof_MKC_matrix.mat").exists():
        print("benchmark76 matrices not found (set SHAKERDESIGN_DATA); nothing to time")
        return 0
    case = benchmark76_case(exciter="lms", duration_s=900.0, fs=10.0, seed=0)
    run = run_case(case, "75:acceleration", bands="auto", envelope_s=(100.0, 100.0))
    rss0 = peak_rss_mb()
    refined, wall = refine(run)
    rf = refined.refinement
    act = refined.actuator_summary()
    print(f"== full record: {run.design.command.size} samples at 10 Hz (900 s + pre/post-roll)")
    print(f"   refine wall {wall:.1f} s, OSQP {rf['solve_time_s']:.1f} s over "
          f"{len(rf['attempts'])} solves, {rf['iterations']} iterations, knots every "
          f"{rf['decimate']} samples, {rf['n_states_used']}/{rf['n_states_full']} states")
    print(f"   peak memory {peak_rss_mb():.0f} MB (before the refinement {rss0:.0f} MB)")
    print(f"   force peak {act['force_peak_N'] / 1e3:.3f} kN (limit 300), stroke peak "
          f"{act['stroke_peak_m']:.5f} m (limit 0.5), end stroke {act['stroke_end_m']:.1e} m")
    print("   command    e_f(75)   rel_rms(75)")
    rows = [("refined", rf["errors_target_after"][0])]
    rows += [(k, v["errors_target"][0]) for k, v in rf["alternatives"].items()]
    for name, e in rows:
        print(f"   {name:9s}  {e['e_f']:.5f}   {e['rel_rms']:.4f}")

    short = run_case(benchmark76_case(exciter="lms", duration_s=120.0, fs=10.0, seed=0),
                     "75:acceleration", bands="auto", envelope_s=(20.0, 20.0))
    sparse, t_sparse = refine(short, method_qp="sparse")
    dense, t_dense = refine(short, method_qp="dense", solver="CLARABEL")
    diff = np.max(np.abs(sparse.design.command - dense.design.command)) / F_MAX
    print(f"== short record: {short.design.command.size} samples, knots every "
          f"{sparse.refinement['decimate']}")
    for name, r, t in (("sparse OSQP", sparse, t_sparse), ("dense CLARABEL", dense, t_dense)):
        e = r.refinement["errors_target_after"][0]
        print(f"   {name:15s} {t:6.2f} s  e_f {e['e_f']:.5f}  rel_rms {e['rel_rms']:.4f}")
    print(f"   dense/sparse time {t_dense / t_sparse:.1f}x, max |u_sparse - u_dense| / F_max = "
          f"{diff:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
