"""The golden cases: every shipped job and both benchmark76 exciters, run through the CLI.

``python tests/golden/cases.py record`` writes ``tests/golden/<case>.json`` (the summary's numbers
without timings, paths and versions, and the console lines with their timings masked);
``tests/test_golden.py`` re-runs each case and compares. A restructuring must leave them equal
to 1e-12 relative; a change of behaviour re-records them and says why in its commit.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
DATA = Path(os.environ.get("SHAKERDESIGN_DATA", ROOT.parent / "shared" / "data"))
B76 = DATA / "benchmark76" / "76dof_MKC_matrix.mat"
WHITENOISE = DATA / "tower5" / "whitenoise_01.dat"
ELCENTRO = DATA / "ground_motions" / "elcentro_1940_ns.txt"

#: name -> (argument list after ``shakerdesign``, shared files it needs); ``{out}`` is the
#: case's folder, ``{act}`` the fitted actuator's folder
CASES = {
    "demo": (["demo", "--out", "{out}"], []),
    "tower5-elcentro-hmd": (["design", "cli/tower5-elcentro-hmd.toml", "--out", "{out}"],
                            [ELCENTRO]),
    "tower5-elcentro-hmd-voltage": (["design", "cli/tower5-elcentro-hmd-voltage.toml",
                                     "--out", "{out}"], [ELCENTRO, WHITENOISE]),
    "benchmark76-atmd": (["design", "cli/benchmark76-atmd.toml", "--out", "{out}"], [B76]),
    "benchmark76-lms-cli": (["benchmark76", "--matrices", str(B76), "--exciter", "lms",
                             "--rig", "cli/rig-benchmark76-lms.toml", "--refine", "qp",
                             "--out", "{out}"], [B76]),
    "benchmark76-atmd-cli": (["benchmark76", "--matrices", str(B76), "--exciter", "atmd",
                              "--rig", "cli/rig-benchmark76-atmd.toml", "--refine", "qp",
                              "--out", "{out}"], [B76]),
    "tower5-elcentro-two-hmd": (["design", "cli/tower5-elcentro-two-hmd.toml", "--out",
                                 "{out}"], [ELCENTRO]),
    "benchmark76-wind-two-lms": (["design", "cli/benchmark76-wind-two-lms.toml", "--out",
                                  "{out}"], [B76]),
}

#: summary keys that are not results: wall times, memory, versions, where files were
VOLATILE = re.compile(r"(^|_)(time|times|wall|timing|memory|software|file|files|path|paths|"
                      r"source|mass|stiffness|damping|log|date|created|sha256|job)(_|$)")


def _clean(x, key=""):
    if isinstance(x, dict):
        return {k: _clean(v, k) for k, v in x.items()
                if not VOLATILE.search(k) and not k.endswith("_s") or k in KEEP_S}
    if isinstance(x, list):
        return [_clean(v, key) for v in x]
    return x


#: ``..._s`` keys that are results, not timings
KEEP_S = {"preroll_s", "postroll_s", "command_duration_s", "noncausal_s", "envelope_s", "dt_s",
          "duration_s", "time_s", "t_peak_s", "ramp_in_s", "ramp_out_s", "max_duration_s",
          "start_s", "end_s"}


def _mask(line: str) -> str:
    line = re.sub(r"\d+(\.\d+)? s\b(?! of)", "<t> s", line) if re.search(
        r": \d+(\.\d+)? s$|\[\d", line) else line
    line = re.sub(r"\[[\d.]+ s\]", "[<t> s]", line)
    line = re.sub(r"\d+(\.\d+)? s of solve", "<t> s of solve", line)
    line = re.sub(r"(\d+ iterations), [\d.]+ s", r"\1, <t> s", line)
    return line.replace(str(ROOT), "<root>")


def needs(name: str) -> list[Path]:
    return CASES[name][1]


def run_case(name: str, workdir: Path, exe: str) -> dict:
    """Run one case; its cleaned summary and masked console lines."""
    args, _ = CASES[name]
    out = workdir / name
    env = dict(os.environ, SHAKERDESIGN_DATA=str(DATA), SHAKERDESIGN_FIGURE_WORKERS="1")
    if name == "tower5-elcentro-hmd-voltage":
        # the voltage job reads the actuator fitted from the white-noise test
        subprocess.run([exe, "fit-actuator", str(WHITENOISE), "--preset", "tower5-whitenoise",
                        "--out", str(ROOT / "out" / "act"), "--force"], check=True, cwd=ROOT,
                       env=env, capture_output=True)
    cmd = [exe, *[a.format(out=out) for a in args], "--no-figures"]
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{name}: exit {p.returncode}: {p.stderr.strip()[-400:]}")
    summary = json.loads((out / "summary.json").read_text())
    lines = [_mask(s) for s in p.stdout.splitlines() if "wrote " not in s]
    return {"summary": _clean(summary), "stdout": lines}


def compare(a, b, where="", rtol=1e-12) -> list[str]:
    """Every difference between two cleaned results beyond ``rtol`` (relative, with an
    absolute floor of rtol times the largest magnitude of the list or dict it sits in)."""
    out: list[str] = []

    def scale(x):
        vals = []
        if isinstance(x, dict):
            x = list(x.values())
        if isinstance(x, list):
            for v in x:
                if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                    vals.append(abs(v))
        return max(vals, default=0.0)

    def walk(x, y, w, s):
        if isinstance(x, dict) and isinstance(y, dict):
            if set(x) != set(y):
                out.append(f"{w}: keys {sorted(set(x) ^ set(y))}")
            sc = scale(x)
            for k in set(x) & set(y):
                walk(x[k], y[k], f"{w}.{k}", sc)
        elif isinstance(x, list) and isinstance(y, list):
            if len(x) != len(y):
                out.append(f"{w}: length {len(x)} != {len(y)}")
            sc = scale(x)
            for i, (u, v) in enumerate(zip(x, y, strict=False)):
                walk(u, v, f"{w}[{i}]", sc)
        elif isinstance(x, (int, float)) and isinstance(y, (int, float)) \
                and not isinstance(x, bool):
            if math.isnan(x) and math.isnan(y):
                return
            if not abs(x - y) <= rtol * max(abs(x), abs(y), 1e-300) + rtol * 1e-6 * s:
                out.append(f"{w}: {x!r} != {y!r}")
        elif x != y:
            out.append(f"{w}: {x!r} != {y!r}")

    walk(a, b, where, 0.0)
    return out


def main() -> int:
    exe = str(ROOT / ".venv" / "bin" / "shakerdesign")
    with tempfile.TemporaryDirectory() as w:
        for name in CASES:
            if not all(p.exists() for p in needs(name)):
                print(f"skip {name}: shared data absent")
                continue
            res = run_case(name, Path(w), exe)
            (HERE / f"{name}.json").write_text(json.dumps(res, indent=1, sort_keys=True) + "\n")
            print(f"recorded {name}")
    return 0


if __name__ == "__main__" and sys.argv[1:] == ["record"]:
    sys.exit(main())
