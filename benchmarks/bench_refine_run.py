"""Benchmark of the QP refinement as users run it (``--refine qp``), not a test.

Three cases at the rig profiles of the shipped cases, each refined by this package and by the
implementation it replaced (``design/refine.py`` + ``refine_run.py`` at BASELINE_COMMIT, read
from git into a temporary module), in the same run, with the ratios printed:

1. benchmark76, LMS 500 t on floor 76, the 900 s record at 10 Hz, within 450 kN / 0.55 m;
2. benchmark76, ATMD, within 660 kN / 1.3 m;
3. tower5, the 1.5 t HMD on floor 5, El Centro at 0.05 g (cli/tower5-elcentro-hmd.toml),
   within 0.4 m of stroke and 3 m/s^2 of HMD acceleration.

4. Scaling: the benchmark76 LMS refinement on 225, 450 and 900 s records: solver time per
   iteration and per knot (linear in the record length if the per-knot figure stays flat).

Per case: wall and CPU time of the whole refinement (all solves, the full-rate checks and the
clipped/scaled alternatives), solver time and iterations, the process's peak memory, the
peaks against the limits, the stroke at the end, and e_f / rel_rms of the refined, clipped
and scaled commands. The machine may be shared: CPU time is the steadier figure.

    PYTHONPATH=src SHAKERDESIGN_DATA=... .venv/bin/python benchmarks/bench_refine_run.py
"""

from __future__ import annotations

import importlib.util
import resource
import subprocess
import sys
import time
import types
from pathlib import Path

from shakerdesign.benchmark76.case import benchmark76_case, run_case
from shakerdesign.core.data_path import data_file
from shakerdesign.core.progress import Progress
from shakerdesign.pipeline.refinement import refine_run

ROOT = Path(__file__).resolve().parents[1]
BASELINE_COMMIT = "33f8376"


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def load_baseline():
    """The refine_run of BASELINE_COMMIT as a module (None if git cannot give it)."""

    def show(path: str) -> str | None:
        try:
            return subprocess.run(["git", "-C", str(ROOT), "show", f"{BASELINE_COMMIT}:{path}"],
                                  capture_output=True, text=True, check=True).stdout
        except (OSError, subprocess.CalledProcessError):
            return None

    refine_src = show("src/shakerdesign/design/refine.py")
    run_src = show("src/shakerdesign/refine_run.py")
    modal_src = show("src/shakerdesign/design/_modal.py")
    if refine_src is None or run_src is None or modal_src is None:
        return None
    modal_mod = types.ModuleType("baseline_modal")
    sys.modules["baseline_modal"] = modal_mod
    exec(compile(modal_src, "baseline/design/_modal.py", "exec"), modal_mod.__dict__)
    refine_src = (refine_src.replace("from shakerdesign.design._modal import",
                                     "from baseline_modal import")
                  .replace("from shakerdesign.errors import",
                           "from shakerdesign.core.errors import"))
    refine_mod = types.ModuleType("baseline_refine")
    sys.modules["baseline_refine"] = refine_mod  # before exec: its dataclasses look it up
    exec(compile(refine_src, "baseline/design/refine.py", "exec"), refine_mod.__dict__)
    # the first round's code on this round's DesignResult (typed fields for its extra dict)
    run_src = (run_src.replace("from .design.refine import", "from baseline_refine import")
               .replace("DesignRun", "DesignResult")
               .replace('run.extra["_y_all"]', "run.load_response_padded")
               .replace("    refined.extra = dict(run.extra)\n", "")
               .replace("from .errors import", "from shakerdesign.core.errors import")
               .replace("from .pipeline import DesignResult, Progress, verify_command",
                        "from shakerdesign.core.progress import Progress\n"
                        "from shakerdesign.pipeline.result import DesignResult\n"
                        "from shakerdesign.pipeline.verification import verify_command")
               .replace("from .plant import", "from shakerdesign.model.plant import"))
    spec = importlib.util.spec_from_loader("baseline_refine_run", loader=None)
    assert spec is not None
    run_mod = importlib.util.module_from_spec(spec)
    sys.modules["baseline_refine_run"] = run_mod
    exec(compile(run_src, "baseline/refine_run.py", "exec"), run_mod.__dict__)
    return run_mod


def timed(fn, run, spec):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(run, spec, Progress(quiet=True))
    return out, time.perf_counter() - t0, time.process_time() - c0


def target_error(rf: dict, key: str = "errors_target_after") -> dict:
    return rf[key][0]


def report(name, run, spec, limits, baseline) -> None:
    ours, wall, cpu = timed(refine_run, run, spec)
    rss = peak_rss_mb()
    rf = ours.refinement
    act = ours.actuator_summary()
    print(f"== {name}: {run.design.command.size} samples at {run.design.fs:g} Hz")
    print(f"   ours: wall {wall:.2f} s, CPU {cpu:.2f} s; {len(rf['attempts'])} solves "
          f"({', '.join(a['solver'] for a in rf['attempts'])}), {rf['iterations']} iterations, "
          f"solver {rf['solve_time_s']:.2f} s; knots every {rf['decimate']} samples "
          f"({rf['knots']}), {rf['n_states_used']}/{rf['n_states_full']} states; "
          f"peak memory {rss:.0f} MB")
    for key, (peak_key, unit) in limits.items():
        lim = spec[key]
        print(f"   {key}: peak {act[peak_key]:.6g} {unit} = {act[peak_key] / lim:.5f} x limit")
    s_lim = spec["max_stroke_m"]
    print(f"   stroke at the end {act['stroke_end_m']:.2e} m = "
          f"{abs(act['stroke_end_m']) / s_lim:.1e} x limit; velocity at the end "
          f"{act['stroke_velocity_end_m_s']:.2e} m/s")
    rows = [("refined", target_error(rf))]
    rows += [(k, v["errors_target"][0]) for k, v in rf["alternatives"].items()]
    print("   command    e_f       rel_rms")
    for label, e in rows:
        print(f"   {label:9s}  {e['e_f']:.5f}   {e['rel_rms']:.4f}")
    if baseline is None:
        print("   baseline: not available (git cannot show BASELINE_COMMIT)")
        return
    try:
        base, b_wall, b_cpu = timed(baseline.refine_run, run, spec)
    except Exception as exc:  # the old implementation may fail where ours does not
        print(f"   baseline: failed ({type(exc).__name__}: {exc})")
        return
    be = target_error(base.refinement)
    print(f"   baseline: wall {b_wall:.2f} s, CPU {b_cpu:.2f} s, e_f {be['e_f']:.5f}; "
          f"ratio baseline/ours: wall {b_wall / wall:.2f}x, CPU {b_cpu / cpu:.2f}x")


def main() -> int:
    baseline = load_baseline()
    if data_file("benchmark76", "76dof_MKC_matrix.mat").exists():
        for exciter, f_max, s_max in (("lms", 450e3, 0.55), ("atmd", 660e3, 1.3)):
            case = benchmark76_case(exciter=exciter, duration_s=900.0, fs=10.0, seed=0)
            run = run_case(case, "75:acceleration", bands="auto", envelope_s=(100.0, 100.0))
            spec = {"method": "qp", "max_force_N": f_max, "max_stroke_m": s_max}
            report(f"benchmark76 {exciter.upper()} within {f_max / 1e3:g} kN / {s_max:g} m", run,
                   spec, {"max_force_N": ("force_peak_N", "N"),
                          "max_stroke_m": ("stroke_peak_m", "m")}, baseline)
    else:
        print("benchmark76 matrices not found (set SHAKERDESIGN_DATA); skipped")
    if data_file("benchmark76", "76dof_MKC_matrix.mat").exists():
        print("== scaling with the record length (benchmark76 LMS, 450 kN / 0.55 m)")
        for duration in (225.0, 450.0, 900.0):
            case = benchmark76_case(exciter="lms", duration_s=duration, fs=10.0, seed=0)
            run = run_case(case, "75:acceleration", bands="auto", envelope_s=(100.0, 100.0))
            spec = {"method": "qp", "max_force_N": 450e3, "max_stroke_m": 0.55}
            rf = refine_run(run, spec, Progress(quiet=True)).refinement
            per_it = rf["solve_time_s"] / max(rf["iterations"], 1)
            print(f"   {duration:5.0f} s record, {rf['knots']:5d} knots (q = {rf['decimate']}), "
                  f"{len(rf['attempts'])} solve(s): {rf['iterations']:3d} "
                  f"iterations in {rf['solve_time_s']:.2f} s = {1e3 * per_it:.1f} ms each, "
                  f"{1e6 * per_it / rf['knots']:.1f} us per knot and iteration")
    if data_file("ground_motions", "elcentro_1940_ns.txt").exists():
        from shakerdesign.jobs.job import load_job
        from shakerdesign.pipeline.run import design

        # the shipped job without its rig: the unconstrained design, refined below
        job = load_job(ROOT / "cli" / "tower5-elcentro-hmd.toml").replace(rig=None)
        run = design(**job)
        spec = {"method": "qp", "max_accel_m_s2": 3.0, "max_stroke_m": 0.4}
        report("tower5 HMD, El Centro 0.05 g, within 0.4 m / 3 m/s^2", run, spec,
               {"max_accel_m_s2": ("device_acceleration_peak_m_s2", "m/s^2"),
                "max_stroke_m": ("stroke_peak_m", "m")}, baseline)
    else:
        print("El Centro record not found (set SHAKERDESIGN_DATA); skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
