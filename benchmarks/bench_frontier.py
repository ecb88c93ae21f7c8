"""Frontier of 8 El Centro PGAs (0.005-0.05 g) on the tower within its HMD profile.

Ours (``sd.frontier``: one unrefined design scaled per PGA, refined where it does not fit)
against the naive baseline (``sd.design`` from scratch at each PGA), in the same run, with the
ratio and the largest difference of the target errors (they must agree: the design is linear in
the record). Issue goal: 8 scales in <= 30 s on this machine.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/bench_frontier.py``.
"""

from __future__ import annotations

import time

import numpy as np

import shakerdesign as sd


def main() -> None:
    path = sd.data_file("ground_motions", "elcentro_1940_ns.txt")
    if not path.exists():
        print(f"skipped: {path} not found (set SHAKERDESIGN_DATA)")
        return
    quake = sd.scale_to_pga(sd.read_record(path, dt=0.01, unit="cm/s^2"), 0.05 * sd.G0)
    job = sd.Job(name="El Centro", model=sd.tower5_model(), exciter=sd.HMD(1500.0, 5),
                 load=quake, targets=("5:acceleration",), bands="none",
                 band_limit_hz=(0.15, 8.0), envelope_s=(2.0, 5.0), rig=sd.hmd_rig())
    scales = np.linspace(0.005, 0.05, 8)
    t0 = time.perf_counter()
    front = sd.frontier(job, scales, max_error=0.05)
    ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    naive = []
    for s in scales:
        load = sd.scale_to_pga(quake, s * sd.G0)
        naive.append(sd.design(**job.replace(load=load, on_exceed="refine")))
    base = time.perf_counter() - t0
    diff = max(abs(p.target_rel_rms - r.target_errors()[0]["rel_rms"])
               for p, r in zip(front.points, naive, strict=True))
    print(f"frontier, 8 PGAs within {job.rig.name}: ours {ours:.1f} s, design-per-scale "
          f"baseline {base:.1f} s, ratio {base / ours:.2f}x; max |rel_rms difference| {diff:.2e}")
    print(f"largest PGA with 5F rel_rms <= 0.05: {front.largest_scale:.4f} g "
          f"(crossing {front.crossing_scale:.4f} g)")


if __name__ == "__main__":
    main()
