"""Benchmark: a 40-case sweep sequentially, on two local workers and on a two-worker TCP cluster.

Grid: eight synthetic Kanai-Tajimi records (seeds 1-8, 20 s at 100 Hz) x five PGAs (0.03-0.07 g)
on the five-story tower with the 1.5 t HMD on floor 5, each refined by QP within the HMD's
profile (stroke 0.4 m, acceleration 3 m/s^2; ``cli/rig-tower5-hmd.toml``): 40 designs of about
a second each, every one writing its folder. No shared data is needed. ``--quick``: 10 cases.

The same grid runs, in this one process and run, (1) sequentially in this process, (2) on two
local joblib (loky) workers, (3) on a Dask cluster of a ``dask scheduler`` and two ``dask
worker`` processes over TCP on localhost (started before the clock, as a standing cluster is),
and (4) on a Dask ``LocalCluster`` of two workers. Worker start and imports are inside the
measured time of (2) and (4), the workers' imports inside (3): that is what a user waits for.
The script prints cases per second and the ratio to sequential beside the targets (>= 1.7x on
two local workers, >= 1.5x on the TCP cluster), the per-model work the sequential run shared,
whether the tables are identical, and how busy the machine was.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/bench_sweep.py [--quick] [--workers 2]``.
On a shared machine the seconds are noisy: read the ratios beside the machine check.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from dask_cluster import tcp_cluster

import shakerdesign
from shakerdesign.core import shared_work
from shakerdesign.study.sweep import SweepOptions, grid_from_dict, run_sweep

RIG = Path(__file__).resolve().parents[1] / "cli" / "rig-tower5-hmd.toml"
#: Speed-ups the sweep is expected to reach over sequential on two workers.
TARGETS = {"joblib": 1.7, "dask-tcp": 1.5}


def study_grid(quick: bool = False):
    base = {"name": "tower5 HMD, synthetic records x PGA, refined",
            "model": {"builtin": "tower5"},
            "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
            "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 20.0,
                     "fs_hz": 100.0, "seed": 1, "pga_g": 0.05},
            "design": {"targets": ["5:acceleration"], "bandstop": "none",
                       "band_limit_hz": [0.15, 8.0], "envelope_s": [2.0, 5.0]},
            "rig": {"file": str(RIG), "on_exceed": "refine"},
            "export": {"formats": ["csv"]}}
    seeds = [1, 2] if quick else list(range(1, 9))
    return grid_from_dict({"base": base, "sweep": {"name": "records x PGA"},
                           "grid": {"load.seed": seeds,
                                    "load.pga_g": [0.03, 0.04, 0.05, 0.06, 0.07]}},
                          where="bench grid")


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


def _timed(grid, out: Path, options: SweepOptions):
    t = time.perf_counter()
    result = run_sweep(grid, out, options)
    return time.perf_counter() - t, (out / "results.csv").read_text(), result.counts()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two records (10 cases)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        dask_ok = False
        print("dask[distributed] is not installed: the two Dask runs are skipped",
              file=sys.stderr)
    else:
        dask_ok = True
    grid = study_grid(args.quick)
    n, w = grid.n_cases, args.workers
    root = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    load_before = os.getloadavg()
    runs: dict[str, tuple] = {}
    try:
        shared_work.clear()
        runs["sequential"] = _timed(grid, root / "seq", SweepOptions(workers=1))
        shared = (sum(shared_work.computed.values()), sum(shared_work.reused.values()))
        runs["joblib"] = _timed(grid, root / "joblib", SweepOptions(workers=w))
        if dask_ok:
            src = str(Path(shakerdesign.__file__).resolve().parents[1])
            path = os.pathsep.join(p for p in (src, os.environ.get("PYTHONPATH")) if p)
            with tcp_cluster(w, env={"PYTHONPATH": path}) as address:
                runs["dask-tcp"] = _timed(grid, root / "tcp", SweepOptions(scheduler=address))
            runs["dask-local"] = _timed(grid, root / "local",
                                        SweepOptions(workers=w, scheduler="local"))
        load_after = os.getloadavg()
        labels = {"sequential": "sequential (this process)",
                  "joblib": f"joblib, {w} local workers",
                  "dask-tcp": f"Dask TCP cluster, {w} workers",
                  "dask-local": f"Dask LocalCluster, {w} workers"}
        seq = runs["sequential"][0]
        print(f"sweep of {n} cases (tower5 HMD, refined within the rig; "
              f"{seq / n:.2f} s a case sequentially)")
        for key, (seconds, _, counts) in runs.items():
            ratio = seq / seconds
            target = TARGETS.get(key)
            mark = "" if target is None else \
                f"  target >= {target:.1f}x: {'met' if ratio >= target else 'NOT met'}"
            print(f"  {labels[key]:32s} {seconds:6.1f} s  {n / seconds:5.2f} cases/s  "
                  f"{ratio:4.2f}x sequential ({counts['ok']} ok, {counts['failed']} failed)"
                  f"{mark}")
        print(f"  per-model work in the sequential run: computed {shared[0]} times, "
              f"reused {shared[1]} times")
        tables = {text for _, text, _ in runs.values()}
        print(f"  tables identical across the {len(runs)} runs: {len(tables) == 1}")
        print(f"  machine: load average {load_before[0]:.2f} before, {load_after[0]:.2f} "
              f"after ({os.cpu_count()} cores); two busy processes do "
              f"{machine_scaling():.2f}x the work of one right now (2.0 = two free cores)")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
