"""Benchmark of the command line as a person starts it (wall time of the whole process).

Timed in the same run, best of N, interleaved:

--version            ``shakerdesign --version`` (issue 15: <= 0.3 s);
demo, no figures     ``shakerdesign demo --no-figures``: imports, design, refinement, files;
demo, in-process     ``shakerdesign demo`` with every figure drawn in the main process
                     (``SHAKERDESIGN_FIGURE_WORKERS=1``, the way before the figure pool);
demo                 ``shakerdesign demo`` as shipped: the figures drawn by two worker
                     processes forked from a server that imported matplotlib while the
                     design ran (issue 15: <= 2 s end to end).

The ratios in-process / shipped are printed; the process's own lines give the time of the
QP and of the files and figures. Run: ``.venv/bin/python benchmarks/bench_cli.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXE = Path(sys.executable).with_name("shakerdesign")
VERSION_BUDGET_S = 0.3
DEMO_BUDGET_S = 2.0


def wall(cmd: list[str], env: dict) -> tuple[float, str]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {proc.returncode}: {proc.stderr.strip()[-300:]}")
    return dt, proc.stderr


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=5,
                        help="best of N runs of each, interleaved (a count; default 5)")
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; {EXE}")
    tmp = Path(tempfile.mkdtemp(prefix="bench_cli."))
    out = str(tmp / "demo")
    base_env = dict(os.environ)
    ways = {
        "--version": ([str(EXE), "--version"], {}),
        "demo, no figures": ([str(EXE), "demo", "--out", out, "--force", "--no-figures"], {}),
        "demo, in-process figures": ([str(EXE), "demo", "--out", out, "--force"],
                                     {"SHAKERDESIGN_FIGURE_WORKERS": "1"}),
        "demo": ([str(EXE), "demo", "--out", out, "--force"],
                 {"SHAKERDESIGN_FIGURE_WORKERS": ""}),
    }
    best = {name: float("inf") for name in ways}
    notes: dict[str, list[str]] = {name: [] for name in ways}
    try:
        for _ in range(args.repeat):
            for name, (cmd, extra) in ways.items():
                dt, err = wall(cmd, {**base_env, **extra})
                if dt < best[name]:
                    best[name] = dt
                    notes[name] = [ln.strip() for ln in err.splitlines()
                                   if "QP refinement" in ln or "figures (" in ln]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\n{'command':28s} {'best wall':>10s}  its own lines")
    for name in ways:
        print(f"{name:28s} {best[name]:9.3f}s  {'; '.join(notes[name])}")
    ratio = best["demo, in-process figures"] / best["demo"]
    print(f"\nfigure pool: in-process / shipped = {ratio:.2f}x")
    print(f"--version {best['--version']:.3f} s (budget {VERSION_BUDGET_S} s); demo "
          f"{best['demo']:.2f} s (budget {DEMO_BUDGET_S} s, "
          f"{'met' if best['demo'] <= DEMO_BUDGET_S else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
