"""Benchmark of ``identify`` on whitenoise_01 with uncertainty (a script, not a test).

The same record and Welch segments (8192 samples, 9 averages, 8 Hz low-pass, 0.15-8 Hz), three
implementations in the same run, each with 50 bootstrap resamples for the COV:

1. baseline: the implementation before the LSCF method, peak picking with MDOF band fits
   refitted for every resample, its band fits solved by SVD of the stacked Levy matrix
   (``method="peaks", solver="svd"``);
2. the same peak picking with the band fits' normal equations built block by block
   (``method="peaks"``, the cross-check of the new method);
3. ours: LSCF stabilisation diagram, automatic selection, LSFD shapes, the vectorised
   bootstrap, and the peaks cross-check (``method="lscf"``, the default).

Each is run ``REPEATS`` times; the median wall time and the ratio to the baseline are printed,
with the machine's load average (the machine is shared: timings are noisy) and the BLAS thread
setting: most of the baseline's cost on a busy machine is the multi-threaded SVD of its tall
stacked matrices competing for the cores, so run it once as is and once with
``OPENBLAS_NUM_THREADS=1`` to see both.

Then the command itself, ``shakerdesign identify whitenoise_01.dat --preset tower5-whitenoise``
(read, Welch, LSCF, bootstraps, quality, modes.json and the five figures), its wall time per
run against the issue's 5 s budget, twice in the same run: the baseline with the figures drawn
one after the other in the command's process (``SHAKERDESIGN_FIGURE_WORKERS=0``), and ours with
the figure pool (a server importing matplotlib while the record is identified, the figures
split over two workers), the peaks' bootstrap in a thread beside the poles' in both. The
outputs of the two are the same bytes (``tests/present/test_pool.py``). The command starts the
pool only when a core is idle (load average below the cores less one): on a busy machine
"ours" draws in-process too, and the two lines are the same.

Run: ``PYTHONPATH=src SHAKERDESIGN_DATA=... python benchmarks/bench_identify.py`` (``--cli``:
the command's timing only).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

from shakerdesign.core.data_path import data_file
from shakerdesign.fe_update.frf import lowpass, segment_spectra
from shakerdesign.fe_update.identify import identify_modes
from shakerdesign.fe_update.testdata import read_tower5_whitenoise

REPEATS = 3
N_BOOTSTRAP = 50
FLOORS = [f"floor{i}" for i in range(1, 6)]


def main() -> int:
    path = data_file("tower5", "whitenoise_01.dat")
    if not path.exists():
        print(f"{path} not found (set SHAKERDESIGN_DATA)", file=sys.stderr)
        return 1
    if "--cli" in sys.argv[1:]:
        command_line(path)
        return 0
    t0 = time.perf_counter()
    rec = read_tower5_whitenoise(path)
    x = lowpass(rec.channel("hmd"), rec.fs, 8.0)
    y = lowpass(np.vstack([rec.channel(n) for n in FLOORS]), rec.fs, 8.0)
    spectra = segment_spectra(x, y, rec.fs, nperseg=8192, input_name="hmd",
                              output_names=FLOORS)
    prep = time.perf_counter() - t0
    print(f"read + low-pass + segment spectra: {prep:.2f} s (common to all; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')})")
    cases = {
        "baseline peaks (SVD band fits)": dict(method="peaks", solver="svd"),
        "peaks (normal-equation band fits)": dict(method="peaks"),
        "lscf (default)": dict(method="lscf"),
    }
    times: dict[str, float] = {}
    results = {}
    for name, kw in cases.items():
        runs = []
        for _ in range(REPEATS):
            t = time.perf_counter()
            results[name] = identify_modes(spectra, f_range=(0.15, 8.0),
                                           n_bootstrap=N_BOOTSTRAP, seed=0, **kw)
            runs.append(time.perf_counter() - t)
        times[name] = float(np.median(runs))
        print(f"{name:36s} median {times[name]:6.2f} s over {REPEATS} "
              f"({', '.join(f'{r:.2f}' for r in runs)})", flush=True)
    base = times["baseline peaks (SVD band fits)"]
    print("\nratio baseline / implementation (higher is faster):")
    for name, t in times.items():
        print(f"  {name:36s} {base / t:5.2f}x   identify total incl. preparation "
              f"{t + prep:5.2f} s")
    print("\nfrequencies (Hz), damping (%), COV (%):")
    for name, ident in results.items():
        print(f"  {name}")
        for m in ident.modes:
            flag = " [" + "; ".join(m.flags) + "]" if m.flags else ""
            print(f"    {m.natural_freq_hz:7.4f} (COV {100 * m.freq_cov:4.2f})  "
                  f"{100 * m.damping_ratio:5.2f} (COV {100 * m.damping_cov:5.1f}){flag}")
    end_to_end(path)
    command_line(path)
    return 0


BUDGET_S = 5.0


def command_line(path) -> None:
    """``shakerdesign identify`` on one record, as a user runs it: the median wall time of
    ``REPEATS`` runs, figures in-process (baseline) and by the figure pool (ours)."""
    cases = {"baseline: figures in-process (SHAKERDESIGN_FIGURE_WORKERS=0)": "0",
             "ours: figure pool (default)": ""}
    print(f"\nshakerdesign identify {path.name} --preset tower5-whitenoise (the command, "
          f"every output and figure; load average {os.getloadavg()[0]:.1f}):")
    walls = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, workers in cases.items():
            env = dict(os.environ, SHAKERDESIGN_FIGURE_WORKERS=workers)
            runs, cpu = [], []
            for _ in range(REPEATS):
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                t = time.perf_counter()
                subprocess.run([sys.executable, "-m", "shakerdesign", "identify", str(path),
                                "--preset", "tower5-whitenoise", "--out", tmp, "--force",
                                "--quiet"], env=env, check=True, stdout=subprocess.DEVNULL)
                runs.append(time.perf_counter() - t)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            walls[name] = float(np.median(runs))
            print(f"  {name:62s} median {walls[name]:5.2f} s wall over {REPEATS} "
                  f"({', '.join(f'{r:.2f}' for r in runs)}); budget {BUDGET_S:g} s: "
                  f"{'within' if walls[name] <= BUDGET_S else 'OVER'}; CPU of the command "
                  f"{float(np.median(cpu)):.2f} s (the pool's workers not counted)")
    base, ours = walls.values()
    print(f"  ratio baseline / ours: {base / ours:.2f}x")


def end_to_end(path) -> None:
    """``identify`` on one record as the command runs it (read, Welch settings chosen, LSCF,
    50 bootstrap resamples, shape COV, quality against the built-in model), no figures; the
    issue's budget is 5 s on this machine."""
    from shakerdesign.fe_update.identify import IdentifyOptions, identify_test, load_test
    from shakerdesign.model.tower5 import tower5_model

    model = tower5_model()
    runs, cpu = [], []
    for _ in range(REPEATS):
        t, c = time.perf_counter(), time.process_time()
        rec, preset = load_test(path, preset="tower5-whitenoise")
        opts = IdentifyOptions(input_name=preset["input"], outputs=preset["outputs"],
                               lowpass_hz=preset["lowpass_hz"], f_range=preset["f_range"],
                               n_bootstrap=N_BOOTSTRAP, model=model)
        run = identify_test(rec, opts)
        runs.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    med = float(np.median(runs))
    print(f"\nidentify end to end (read + Welch + LSCF + bootstrap + quality): median "
          f"{med:.2f} s over {REPEATS} ({', '.join(f'{r:.2f}' for r in runs)}); budget 5 s: "
          f"{'within' if med <= 5.0 else 'OVER'} (load average {os.getloadavg()[0]:.1f}; CPU "
          f"time median {float(np.median(cpu)):.2f} s: the wall time on an idle machine); "
          f"{run.ident.quality.n_counted} modes counted")


if __name__ == "__main__":
    sys.exit(main())
