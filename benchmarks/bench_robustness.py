"""Benchmark: playing one command on sampled test buildings, fast path against the virtual test.

Case: the five-story tower (Eqs. 3.26-3.28), 1.5 t HMD on floor 5, El Centro 1940 NS at 0.05 g
(shared data), target 5:acceleration, band limit 0.15-8 Hz, envelope 2/5 s; modal frequencies
COV 1 %, damping ratios COV 20 %.

Baseline: each sampled building coupled with the exciter, discretised (exact FOH) and simulated
sample by sample (the command and the load): the virtual test. Ours: the same responses on one
DFT grid with the exact free-response correction (``verify.player.FrequencyPlayer``). Both run
on the same samples in this run, on one BLAS thread; the largest difference between them is
printed with the ratio. Then the whole 300-sample study (with the robust variant on 100 other
samples) is timed.

Run: ``PYTHONPATH=src SHAKERDESIGN_DATA=... .venv/bin/python benchmarks/bench_robustness.py
[--samples 20]``. Timings on a shared machine are noisy: compare the ratio, not the seconds.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from shakerdesign.core.data_path import data_file
from shakerdesign.jobs.job import job_from_dict
from shakerdesign.pipeline.run import design
from shakerdesign.study._threads import blas_threads
from shakerdesign.study.robustness import (
    RobustnessOptions,
    design_player,
    modal_uncertainty,
    robustness_study,
    sample_buildings,
)


def elcentro_job(path) -> dict:
    return {"name": "El Centro 0.05 g", "model": {"builtin": "tower5"},
            "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
            "load": {"type": "ground", "file": str(path), "unit": "cm/s^2", "dt_s": 0.01,
                     "pga_g": 0.05},
            "design": {"targets": ["5:acceleration"], "bandstop": "none",
                       "band_limit_hz": [0.15, 8.0], "envelope_s": [2.0, 5.0]}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=20, help="samples timed both ways")
    args = parser.parse_args()
    path = data_file("ground_motions", "elcentro_1940_ns.txt")
    if not path.exists():
        print(f"skipped: {path} not found (set SHAKERDESIGN_DATA)", file=sys.stderr)
        return 0
    with blas_threads(1):
        run = design(**job_from_dict(elcentro_job(path)))
        cov = modal_uncertainty(5, 0.01, 0.2)
        samples = sample_buildings(run.model, cov, args.samples, np.random.default_rng(1))
        player = design_player(run)
        u = run.design.command
        t = time.perf_counter()
        slow = []
        for m in samples.models:
            coupled, target = player.plants(m)
            y = coupled.simulate(u[None, :])[coupled.rows(player.outputs)]
            y_load = target.simulate(run.load.data)
            slow.append((y[:, player.n_pre : player.n_pre + player.n_rec], y_load))
        t_slow = time.perf_counter() - t
        t = time.perf_counter()
        fast = [player.play(m, [u])[0] for m in samples.models]
        t_fast = time.perf_counter() - t
        diff = max(float(np.max(np.abs(f.command - s[0]) / np.abs(s[0]).max(axis=-1,
                                                                              keepdims=True)))
                   for f, s in zip(fast, slow, strict=True))
        print(f"{args.samples} samples: time-stepped virtual test {t_slow:.2f} s "
              f"({1e3 * t_slow / args.samples:.1f} ms/sample), fast path {t_fast:.2f} s "
              f"({1e3 * t_fast / args.samples:.1f} ms/sample): {t_slow / t_fast:.1f}x; largest "
              f"difference {diff:.1e} of the peak")
    t = time.perf_counter()
    result = robustness_study(run, cov, RobustnessOptions(n_samples=300, seed=1,
                                                          robust_samples=100, check_samples=0))
    total = time.perf_counter() - t
    rel = result.target_summary()["5:acceleration"]["rel_rms"]
    print(f"300-sample study + robust variant on 100: {total:.2f} s (sampling "
          f"{result.timings_s['samples']:.2f} s); target rel_rms median {rel['median']:.4f}, "
          f"90th percentile {rel['p90']:.4f}")
    print(f"  at the time-stepped rate the 300 samples x 2 commands would take about "
          f"{600 * t_slow / args.samples:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
