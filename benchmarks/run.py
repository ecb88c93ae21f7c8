"""Benchmark: design + verification, modal kernels against the state-space path (a script).

Cases
-----
demo   the five-story tower (Eqs. 3.26-3.28), HMD 1.5 t on floor 5, seeded Kanai-Tajimi ground
       motion 40 s at 100 Hz (PGA 0.05 g), target 5:acceleration, band limit 0.15-8 Hz, envelope
       2/5 s.
b76    the 76-story benchmark (shared data; skipped with a message when absent), LMS 500 t on
       floor 76, synthetic across-wind 900 s at 10 Hz calibrated to 0.1 m/s^2 RMS at floor 75,
       target 75:acceleration, automatic bands, envelope 100/100 s, every floor verified.
       ``--atmd``: the same with the 500 t ATMD (0.16 Hz, 20 %); ``--reduced``: the 23-DOF
       Guyan-reduced model with the wind lumped consistently.

Three ways of doing the same job, timed in the same run (best of N, interleaved):

ours        :func:`shakerdesign.pipeline.run_design` as shipped (modal kernels where exact).
state space the same pipeline with every plant on the state-space kernel: complex-Schur
            frequency responses and the FOH state recursion (the path before the modal form).
reference   for the 76-story LMS only: ``benchmarks/modal_reference.py``, the same design and
            verification written by hand in modal form with numpy/scipy (the yardstick of
            issue 15: ours must take at most 1.2x its time, and its command must agree to 1e-8).

BLAS runs on one thread (``OPENBLAS_NUM_THREADS=1`` unless set): on a shared 2-core machine a
second BLAS thread makes timings swing by several times; set it yourself to measure otherwise.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/run.py [--atmd] [--reduced] [--repeat N]``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from contextlib import contextmanager  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from shakerdesign.core.errors import InputError  # noqa: E402
from shakerdesign.loads import as_load  # noqa: E402
from shakerdesign.loads.groundmotion import kanai_tajimi  # noqa: E402
from shakerdesign.model.exciters import HMD  # noqa: E402
from shakerdesign.model.plant import DiscretePlant, StateSpacePlant, parse_output  # noqa: E402
from shakerdesign.pipeline.run import run_design

G0 = 9.80665
BUDGET_S = 0.25  # issue 15: benchmark76 LMS design + verification, in-process
REFERENCE_RATIO_MAX = 1.2
COMMAND_AGREEMENT = 1e-8


@contextmanager
def state_space_kernels():
    """Every plant computed on the state-space path while inside (as ``kernel="state_space"``
    does for one plant), through the same pipeline code: the baseline is the present path, not
    a re-implementation, whatever builds the plants."""
    from unittest import mock

    with mock.patch.object(StateSpacePlant, "modal", lambda self: None), \
            mock.patch.object(DiscretePlant, "_modal", lambda self: None):
        yield


def timed(fn):
    """(wall s, CPU s of this process, result) of one call."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t0, time.process_time() - c0, out


def best_of(repeat, runners: dict) -> tuple[dict, dict, dict]:
    """Run each of ``runners`` ``repeat`` times, interleaved so that the machine's load falls
    on all alike; returns (best wall time, best CPU time, last result) per name.

    With one BLAS thread the CPU time is what the wall time would be on an idle machine; on a
    shared one the wall time also counts the waits for a core.
    """
    best: dict = {}
    cpu: dict = {}
    last: dict = {}
    steps: dict = {}
    for _ in range(repeat):
        for name, fn in runners.items():
            dt, dc, last[name] = timed(fn)
            best[name] = min(best.get(name, np.inf), dt)
            cpu[name] = min(cpu.get(name, np.inf), dc)
            now = np.array(list(_timings(last[name]).values()))
            steps[name] = np.minimum(steps.get(name, now), now)
    return best, cpu, last, steps


def _timings(result) -> dict:
    """Wall time of each step: a DesignResult's ``timings`` or the reference's ``"timings"``;
    the pipeline's rest correction counts with the design (the reference has no such step)."""
    if isinstance(result, dict):
        return result["timings"]
    t = dict(result.timings)
    rest = t.pop("exciter back at rest", 0.0)
    key = next(k for k in t if k.startswith("inverse-transfer-function"))
    t[key] += rest
    return t


def rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    if a.size != b.size:
        return float("nan")
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def run_case(label, model, exciter, load, target, *, bands, band_limit_hz, envelope_s, repeat,
             reference=False):
    """Time ours, the state-space path (and the reference) on one case; print and return a row.

    Parameters
    ----------
    label : str
        The case's name in the printout.
    model, exciter, load, target
        What :func:`shakerdesign.pipeline.run_design` takes (one target, ``"75:acceleration"``).
    bands, band_limit_hz, envelope_s
        Band-stop (``"auto"``/``"none"``/bands in rad/s), band limit (Hz) and ramps (s).
    repeat : int
        Best of this many interleaved runs of each way.
    reference : bool
        Also time ``modal_reference.reference_run`` (an LMS case only).

    Returns
    -------
    dict
        Wall times (s) and the commands' largest relative differences to ours.
    """
    load = as_load(load)
    print(f"\n== {label}: {model.n_dofs} DOFs, {exciter.type.upper()} "
          f"{exciter.mass_kg / 1e3:g} t on floor {exciter.floor}, {load.n_samples} samples at "
          f"{load.fs:g} Hz, target {target}, every floor verified", flush=True)

    def ours():
        return run_design(model, exciter, load, [target], bands=bands,
                          band_limit_hz=band_limit_hz, envelope_s=envelope_s)

    def state_space():
        with state_space_kernels():
            return ours()

    runners = {"ours": ours, "state space": state_space}
    if reference:
        sys.path.insert(0, str(Path(__file__).parent))
        from modal_reference import reference_run

        floor, quantity = parse_output(target)
        runners["reference"] = lambda: reference_run(model, exciter, load, f"{quantity}:{floor}",
                                                     envelope_s)
    best, cpu, out, step_best = best_of(repeat, runners)
    run = out["ours"]
    d = run.design
    floor, quantity = parse_output(target)
    eo = run.errors.get(floor, quantity)
    es = out["state space"].errors.get(floor, quantity)
    print(f"   bands {[[round(a, 4), round(b, 4)] for a, b in d.bands_rad_s]} rad/s, band limit "
          f"{d.band_limit.to_dict() if d.band_limit else None}")
    print(f"   {'':12s} {'wall s':>8s} {'CPU s':>8s} {'e_t':>10s} {'e_f':>10s} {'rel_rms':>10s}")
    print(f"   {'ours':12s} {best['ours']:8.3f} {cpu['ours']:8.3f} {eo['e_t']:10.3e} "
          f"{eo['e_f']:10.3e} {eo['rel_rms']:10.3e}")
    print(f"   {'state space':12s} {best['state space']:8.3f} {cpu['state space']:8.3f} "
          f"{es['e_t']:10.3e} {es['e_f']:10.3e} {es['rel_rms']:10.3e}")
    row = {"case": label, "steps": {k: v.tolist() for k, v in step_best.items()},
           "ours_s": best["ours"],
           "state_space_s": best["state space"],
           "ours_cpu_s": cpu["ours"], "state_space_cpu_s": cpu["state space"],
           "cmd_state_space": rel_diff(out["state space"].design.command, d.command)}
    if reference:
        ref = out["reference"]
        i = ref["outputs"].index(f"{quantity}:{floor}")
        print(f"   {'reference':12s} {best['reference']:8.3f} {cpu['reference']:8.3f} "
              f"{ref['errors']['e_t'][i]:10.3e} {ref['errors']['e_f'][i]:10.3e} "
              f"{ref['errors']['rel_rms'][i]:10.3e}")
        row["reference_s"], row["reference_cpu_s"] = best["reference"], cpu["reference"]
        # the reference has no rest correction: compare up to the post-roll, which the
        # pipeline corrects so the exciter ends at rest
        keep = d.n_preroll + d.n_record
        row["cmd_reference"] = rel_diff(ref["command"][:keep], d.command[:keep])
    print(f"   speed-up state space / ours: {best['state space'] / best['ours']:.1f}x wall, "
          f"{cpu['state space'] / cpu['ours']:.1f}x CPU (best of {repeat}, interleaved)")
    print(f"   command max |state space - ours| / max |ours| = {row['cmd_state_space']:.1e}")
    if reference:
        print(f"   ours / reference: {best['ours'] / best['reference']:.2f} wall, "
              f"{cpu['ours'] / cpu['reference']:.2f} CPU (issue 15: <= {REFERENCE_RATIO_MAX}); "
              f"ours {best['ours']:.3f} s wall, {cpu['ours']:.3f} s CPU (budget {BUDGET_S} s)")
        print(f"   command max |reference - ours| / max |ours| (pre-roll and record; the "
              f"post-roll is ours brought to rest) = {row['cmd_reference']:.1e} "
              f"(issue 15: <= {COMMAND_AGREEMENT:.0e})")
        print("   reference step times (best of each): " + ", ".join(
            f"{k} {v:.3f}s" for k, v in zip(ref["timings"], step_best["reference"], strict=True)))
    print("   ours step times (best of each): " + ", ".join(
        f"{k} {v:.3f}s" for k, v in zip(_timings(run), step_best["ours"], strict=True)))
    return row


STEPS = ("models", "bands", "target response", "design (+ rest)", "verification")


def plot_steps(rows, path: Path) -> Path:
    """Bar chart of the wall time of each pipeline step, per way, one panel per case (each
    step's best over the runs; the pipeline's five steps and the reference's in the same order)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r]
    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 2.6 * len(rows)), squeeze=False)
    colours = {"ours": "tab:blue", "state space": "tab:grey", "reference": "tab:orange"}
    x = np.arange(len(STEPS))
    for ax, r in zip(axes[:, 0], rows, strict=True):
        ways = list(r["steps"])
        width = 0.8 / len(ways)
        for k, way in enumerate(ways):
            values = r["steps"][way]
            ax.bar(x + (k - (len(ways) - 1) / 2) * width, values, width, color=colours[way],
                   label=f"{way}: {sum(values):.3f} s summed")
        ax.set_xticks(x, STEPS)
        ax.set_ylabel("wall time (s)")
        ax.set_title(r["case"], fontsize=10)
        ax.legend(fontsize=8)
    fig.suptitle(f"design + verification step times (load average {os.getloadavg()[0]:.1f} on "
                 f"{os.cpu_count()} cores)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path


def demo_case(repeat):
    from shakerdesign.model.tower5 import FS_HZ, HMD_FLOOR, HMD_MASS_KG, tower5_model

    gm = kanai_tajimi(40.0, FS_HZ, pga=0.05 * G0, seed=2026)
    return run_case("demo (tower5 + HMD)", tower5_model(), HMD(HMD_MASS_KG, HMD_FLOOR), gm,
                    "5:acceleration", bands="none", band_limit_hz=(0.15, 8.0),
                    envelope_s=(2.0, 5.0), repeat=repeat)


def b76_case(kind, reduced, repeat):
    from shakerdesign.benchmark76.case import benchmark76_case

    try:
        case = benchmark76_case(exciter=kind, reduced=reduced)
    except InputError as exc:
        print(f"\n== 76-story benchmark skipped: {exc}")
        return None
    label = (f"76-story benchmark, {kind.upper()}, "
             + ("Guyan-reduced (23 DOFs)" if reduced else "76 DOFs"))
    return run_case(label, case.model, case.exciter, case.wind, "75:acceleration",
                    bands="auto", band_limit_hz=None, envelope_s=(100.0, 100.0), repeat=repeat,
                    reference=kind == "lms" and not reduced)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--atmd", action="store_true",
                        help="also run the 76-story model with the ATMD")
    parser.add_argument("--reduced", action="store_true",
                        help="also run the 23-DOF Guyan-reduced 76-story model")
    parser.add_argument("--repeat", type=int, default=5,
                        help="best of N runs of each way, interleaved (a count; default 5)")
    parser.add_argument("--figure", type=Path, default=Path("out/bench/run_steps.png"),
                        help="where to save the step-time bar chart (a PNG path; default "
                             "out/bench/run_steps.png)")
    args = parser.parse_args(argv)
    print(f"BLAS threads: OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}; "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores (timings are noisy "
          "when others share the machine)")
    rows = [demo_case(args.repeat), b76_case("lms", False, args.repeat)]
    if args.atmd:
        rows.append(b76_case("atmd", False, args.repeat))
    if args.reduced:
        rows.append(b76_case("lms", True, args.repeat))
    for kind, key in (("wall", "_s"), ("CPU", "_cpu_s")):
        print(f"\n== summary ({kind} s, best of each)")
        print(f"   {'case':44s} {'ours':>7s} {'st.sp.':>7s} {'ratio':>6s} {'ref':>7s} "
              f"{'ours/ref':>8s} {'cmd vs st.sp.':>13s} {'cmd vs ref':>10s}")
        for r in rows:
            if not r:
                continue
            ours, sts, ref = r["ours" + key], r["state_space" + key], r.get("reference" + key)
            print(f"   {r['case']:44s} {ours:7.3f} {sts:7.3f} {sts / ours:5.1f}x "
                  + (f"{ref:7.3f} {ours / ref:8.2f} " if ref else f"{'-':>7s} {'-':>8s} ")
                  + f"{r['cmd_state_space']:13.1e} "
                  + (f"{r['cmd_reference']:10.1e}" if ref else f"{'-':>10s}"))
    print(f"\nstep times: {plot_steps(rows, args.figure)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
