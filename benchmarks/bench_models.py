"""Large models: a ten-storey 3-D OpenSees frame (extraction + reduction + design, then the
check on the full model) and a 20,000-DOF synthetic sparse model (design time and peak memory).

Targets: frame extraction + reduction + design <= 10 s; 20k-DOF design <= 30 s and <= 2 GB
(peak resident memory of this process, ``getrusage``). The machine is shared: the busy-loop
check printed first says how loaded it is. BLAS runs on one thread (``OPENBLAS_NUM_THREADS=1``
unless set), as in ``benchmarks/run.py``.

The 20,000-DOF model is :func:`shakerdesign.model.sparse.synthetic_frame` (40 floors of 13 x 13
nodes, 3 DOFs a node: 20,280 DOFs), HMD 50 t on its roof, El Centro at 0.05 g.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/bench_models.py [frame] [large]``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import importlib.util  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import shakerdesign as sd  # noqa: E402
from shakerdesign.core.data_path import data_file  # noqa: E402
from shakerdesign.model.reduction import FullCheck, verify_full  # noqa: E402
from shakerdesign.model.sparse import synthetic_frame  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _busy_loop(n: int = 3_000_000) -> float:
    t = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    return time.perf_counter() - t


def _record():
    gm = sd.read_record(data_file("ground_motions", "elcentro_1940_ns.txt"), dt=0.01,
                        unit="cm/s^2")
    return sd.scale_to_pga(gm, 0.05 * 9.80665)


def frame() -> None:
    if importlib.util.find_spec("openseespy") is None:
        print("frame: skipped (OpenSeesPy, the `opensees` extra, not installed)")
        return
    from shakerdesign.model.opensees import extract_opensees

    gm = _record()
    t0 = time.perf_counter()
    full = extract_opensees(ROOT / "tests" / "model" / "frame10.py",
                            {f: 10000 + f for f in range(1, 11)})
    t1 = time.perf_counter()
    full.damping = {"rayleigh_zeta": (0.02, 0.02)}
    result = sd.design(full, sd.HMD(2e4, 10), gm, ["10:acceleration"], band_limit_hz=(0.1, 15.0),
                       preroll_s=5.0, postroll_s=5.0, envelope_s=(1.0, 1.0))
    t2 = time.perf_counter()
    red = result.context["reduction"]
    a0, a1 = red["rayleigh"]
    check = verify_full(full.with_rayleigh(a0, a1), sd.HMD(2e4, 10), gm,
                        FullCheck(result.design.command, result.design.n_preroll,
                                  ("10:acceleration",)))
    t3 = time.perf_counter()
    rel_red = result.errors.get(10, "acceleration")["rel_rms"]
    rel_full = check["10:acceleration"]["rel_rms"]
    print(f"frame: {full.n_dofs} DOFs -> {red['n_reduced']} ({red['n_modes']} modes to "
          f"{red['cutoff_hz']:g} Hz), target FRF error against the full model "
          f"{red['errors']['accelerance']:.2e} (accelerance), "
          f"{red['errors']['transmissibility']:.2e} (transmissibility) at "
          f"{red['errors']['n_frequencies']} frequencies")
    print(f"frame: extraction {t1 - t0:.2f} s + reduction and design {t2 - t1:.2f} s = "
          f"{t2 - t0:.2f} s (target <= 10 s); full-model check {t3 - t2:.2f} s")
    print(f"frame: target rel_rms reduced {rel_red:.5f}, full {rel_full:.5f}, "
          f"difference {abs(rel_red - rel_full):.2e} (target <= 1e-3)")


def large() -> None:
    gm = _record()
    t0 = time.perf_counter()
    model = synthetic_frame(40, 13)
    model.damping = {"rayleigh_zeta": (0.02, 0.02)}
    t1 = time.perf_counter()
    result = sd.design(model, sd.HMD(5e4, 40), gm, ["40:acceleration"],
                       band_limit_hz=(0.1, 8.0), preroll_s=5.0, postroll_s=5.0,
                       envelope_s=(1.0, 1.0))
    t2 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB
    red = result.context["reduction"]
    print(f"synthetic: {model.n_dofs} DOFs -> {red['n_reduced']} ({red['n_modes']} modes), "
          f"target FRF error {red['errors']['accelerance']:.2e} (accelerance), "
          f"{red['errors']['transmissibility']:.2e} (transmissibility), target rel_rms "
          f"{result.errors.get(40, 'acceleration')['rel_rms']:.4f}")
    print(f"synthetic: generated {t1 - t0:.2f} s, design {t2 - t1:.2f} s (target <= 30 s), "
          f"peak memory {peak:.2f} GiB (target <= 2 GiB)")


if __name__ == "__main__":
    print(f"machine check: busy loop {_busy_loop():.3f} s (about 0.1 s on an idle core)")
    which = sys.argv[1:] or ["frame", "large"]
    if "frame" in which:
        frame()
    if "large" in which:
        large()
