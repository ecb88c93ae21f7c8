"""Benchmark: the study grid run sequentially, on joblib (2 workers) and on a Dask LocalCluster.

Grid: the five shipped earthquake records (shared data) x target floors 1-5 (acceleration) x
band edges 0.15 and 0.4 Hz, on the five-story tower with the 1.5 t HMD on floor 5 at 0.05 g, the
HMD profile (stroke 0.4 m, acceleration 3 m/s^2) reported as limits: 50 designs, each writing its
own folder (no figures). ``--quick``: two records, 20 cases.

Each engine runs the same grid into its own folder in this run; the script prints cases per
second, the ratio to the sequential run, and whether the three tables are identical. Worker start
(process spawn, imports) is inside the measured time: that is what a user waits for.

Run: ``PYTHONPATH=src SHAKERDESIGN_DATA=... .venv/bin/python benchmarks/bench_sweep.py
[--quick] [--workers 2]``. On a shared machine the seconds are noisy: compare the ratios.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

from shakerdesign.core.data_path import data_file
from shakerdesign.study.sweep import SweepOptions, grid_from_dict, run_sweep

RECORDS = ("elcentro_1940_ns.txt", "hachinohe_1968_ns.txt", "kobe_1995_ns.txt",
           "northridge_1994_ns.txt", "mexico_1985.txt")


def study_grid(records=RECORDS):
    base = {"name": "tower5 HMD study", "model": {"builtin": "tower5"},
            "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
            "load": {"type": "ground", "unit": "cm/s^2", "dt_s": 0.01, "pga_g": 0.05},
            "design": {"targets": ["5:acceleration"], "bandstop": "none",
                       "band_limit_hz": [0.15, 8.0], "envelope_s": [2.0, 5.0]},
            "rig": {"max_stroke_m": 0.4, "max_accel_m_s2": 3.0}}
    return grid_from_dict({"base": base, "sweep": {"name": "records x floors x band edges"},
                           "grid": {"load.file": ["${SHAKERDESIGN_DATA}/ground_motions/" + r
                                                  for r in records],
                                    "design.targets": [[f"{f}:acceleration"]
                                                       for f in range(1, 6)],
                                    "design.band_limit_hz": [[0.15, 8.0], [0.4, 8.0]]}})


def _busy_loop(n: int = 3_000_000) -> float:
    t = time.perf_counter()
    total = 0
    for i in range(n):
        total += i * i
    return time.perf_counter() - t


def machine_scaling() -> float:
    """How much more work two processes get done than one right now (2.0 on two idle cores;
    about 1.0 when the machine is already busy)."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_busy_loop, [10_000, 10_000]))  # start the workers first
        alone = pool.submit(_busy_loop).result()
        both = list(pool.map(_busy_loop, [3_000_000, 3_000_000]))
    return 2 * alone / max(both)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two records (20 cases)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if not data_file("ground_motions", RECORDS[0]).exists():
        print("skipped: the ground motions are not found (set SHAKERDESIGN_DATA)",
              file=sys.stderr)
        return 0
    grid = study_grid(RECORDS[:2] if args.quick else RECORDS)
    root = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    runs = {}
    try:
        for label, kwargs in (("sequential", {"workers": 1}),
                              (f"joblib {args.workers} workers", {"workers": args.workers}),
                              (f"dask LocalCluster {args.workers} workers",
                               {"workers": args.workers, "scheduler": "local"})):
            out = root / label.split()[0]
            t = time.perf_counter()
            result = run_sweep(grid, out, SweepOptions(**kwargs))
            runs[label] = (time.perf_counter() - t, (out / "results.csv").read_text(),
                           result.counts())
        seq = runs["sequential"][0]
        for label, (seconds, _, counts) in runs.items():
            print(f"{label:32s} {grid.n_cases} cases in {seconds:6.1f} s: "
                  f"{grid.n_cases / seconds:5.2f} cases/s, {seq / seconds:4.2f}x sequential "
                  f"({counts['ok']} ok, {counts['failed']} failed)")
        print(f"machine check: two busy processes do {machine_scaling():.2f}x the work of one "
              "right now (2.0 = two free cores)")
        tables = {text for _, text, _ in runs.values()}
        print(f"tables identical across the three engines: {len(tables) == 1}")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
