"""Benchmark: the full device study of issue's thesis cases (§2.6.2–2.6.7, ch. 4), every case
rehearsed as a hybrid test beside its conventional (monolithic) test, with per-case times.

Ours: :func:`shakerdesign.hybrid.device_studies.full_study` (records cut to 30 s for the floor
devices except §2.6.3's 60 s of Table 2.5, 20 s for the MR damper at the controller's 2 kHz).
Baseline in the same run: the conventional tests alone (the monolithic simulations the hybrid
rehearsal is compared with), so the ratio says what the hybrid rehearsal costs on top. Target:
the full study <= 120 s on this machine.

Run: ``PYTHONPATH=src SHAKERDESIGN_DATA=... python benchmarks/bench_devices.py``. The machine
is shared: timings are noisy.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from shakerdesign.core.data_path import data_file

TARGET_S = 120.0
#: the ch. 4 study's controller rate (:func:`shakerdesign.hybrid.device_studies.mr_study`)
FS_MR_HZ = 2000.0


def baseline() -> float:
    """The conventional tests of the MR cases alone (monolithic, same controllers)."""
    from shakerdesign.device.semiactive import parse_semiactive
    from shakerdesign.hybrid.device_studies import CH4_SINE_HZ, CH4_SINE_M_S2, record, upsample
    from shakerdesign.hybrid.device_tests import monolithic_drift_device
    from shakerdesign.model.tower5 import tower5_model

    m = tower5_model()
    t = np.arange(2000) / 100.0
    ex = [CH4_SINE_M_S2 * np.sin(2 * math.pi * CH4_SINE_HZ * t)] + [
        record(n, scale=0.05, max_s=20.0) for n in ("El Centro", "Hachinohe", "Kobe",
                                                     "Northridge")]
    t0 = time.perf_counter()
    for g in ex:
        g2 = upsample(g, 100.0, FS_MR_HZ)
        for c in ("passive:0", "passive:3", "co", "mhf:150e3"):
            monolithic_drift_device((m.M, m.C, m.K), 0, parse_semiactive(c), g2, FS_MR_HZ, 2)
    return time.perf_counter() - t0


def main() -> int:
    if not data_file("ground_motions", "elcentro_1940_ns.txt").exists():
        print("bench_devices: no ground motions (set SHAKERDESIGN_DATA); skipped")
        return 0
    from shakerdesign.hybrid.device_studies import full_study

    base = baseline()
    t0 = time.perf_counter()
    res = full_study(quick=True)
    total = time.perf_counter() - t0
    print("bench_devices: the thesis's device studies, hybrid rehearsal + conventional test")
    for label, s in res["times_s"].items():
        print(f"  {label:<34s} {s:7.2f} s")
    print(f"  full study {total:.1f} s (target <= {TARGET_S:g} s); conventional MR tests "
          f"alone {base:.1f} s; MR hybrid+conventional / conventional "
          f"{res['times_s']['ch. 4 MR damper'] / base:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
