"""Benchmark: design + verification, ours against a straightforward baseline (a script, not a test).

Cases
-----
demo  the five-story tower (Eqs. 3.26-3.28), HMD 1.5 t on floor 5, seeded Kanai-Tajimi ground
      motion 40 s at 100 Hz (PGA 0.05 g), target 5:acceleration, the demo's own band limit
      0.15-8 Hz and envelope 2/5 s.
b76   the 76-story benchmark (shared data; skipped with a message when absent), LMS 500 t on
      floor 76, synthetic across-wind 900 s at 10 Hz calibrated to 0.1 m/s^2 RMS at floor 75,
      target 75:acceleration, automatic bands, envelope 100/100 s. ``--reduced``: the same on the
      23-DOF Guyan-reduced model with the wind lumped consistently.

Ours is :func:`shakerdesign.pipeline.run_design` (complex-Schur frequency response, FOH
recursion). The baseline does the same design with the textbook kernels: one dense solve of
(zI - Ad) X = Bd per frequency (``plant.dense_freqresp``) for T_yu on the same grids, and
``scipy.signal.lsim`` (``plant.simulate_lsim``) for the target and the verification. Both use
the same band-stop bands (the ones ours proposed), envelope and design arithmetic, so the
command difference printed is that of the kernels alone.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/run.py [--reduced] [--repeat N]``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from shakerdesign.drive.inverse import design_command
from shakerdesign.errors import InputError
from shakerdesign.exciters import HMD, LMS
from shakerdesign.loads import as_load
from shakerdesign.loads.groundmotion import kanai_tajimi
from shakerdesign.pipeline import DEFAULT_QUANTITIES, run_design
from shakerdesign.plant import (
    DiscretePlant,
    building_plant,
    dense_freqresp,
    parse_output,
    simulate_lsim,
)
from shakerdesign.verify import FloorErrors

G0 = 9.80665


class DenseDiscretePlant(DiscretePlant):
    """A DiscretePlant whose frequency response is the per-frequency dense solve."""

    def frequency_response(self, omega, outputs=None):
        r = list(range(len(self.outputs))) if outputs is None else self.rows(outputs)
        z = np.exp(1j * np.asarray(omega, dtype=float) * self.dt)
        return dense_freqresp(self.Ad, self.Bd, self.Cd[r], self.Dd[r], z)


def baseline_run(model, exciter, load, targets, *, bands, band_limit, envelope_s):
    """Design + verification with dense solves and lsim; returns (command, errors, design)."""
    load = as_load(load)
    fs, dt = load.fs, 1.0 / load.fs
    names = [f"{q}:{f}" for f, q in (parse_output(t) for t in targets)]
    floor_outputs = [f"{q}:{f}" for q in DEFAULT_QUANTITIES for f in model.dofs]
    exciter_c = exciter.couple(model)
    target_c = building_plant(model, load.kind, load.floors).select(floor_outputs)
    n_rec = load.n_samples
    n_post = int(round(float(envelope_s[1]) * fs))
    padded = np.concatenate([load.data, np.zeros((load.data.shape[0], n_post))], axis=1)
    y_all = simulate_lsim(target_c, padded, dt)
    rows = [floor_outputs.index(nm) for nm in names]
    # Only the targets' observable states: the free exciter mass has a pole at z = 1 that the
    # dense solve cannot take at ω = 0 (and that no floor output sees).
    d = exciter_c.select(names).observed().discretize(dt)
    dense = DenseDiscretePlant(d.Ad, d.Bd, d.Cd, d.Dd, d.dt, d.inputs, d.outputs,
                               d.input_units, d.output_units, d.gamma)
    design = design_command(dense, y_all[rows, :n_rec], y_all[rows, n_rec:], targets=names,
                            fs=fs, bands=bands, band_limit=band_limit, envelope_s=envelope_s,
                            command_unit=exciter.command_unit)
    y_cmd = simulate_lsim(exciter_c.select(floor_outputs), design.command[None, :], dt)
    n_pre = design.n_preroll
    errors = FloorErrors.compare(floor_outputs, y_cmd[:, n_pre : n_pre + n_rec], y_all[:, :n_rec])
    return design.command, errors, design


def best_of(repeat, fn):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def run_case(label, model, exciter, load, target, *, bands, band_limit_hz, envelope_s, repeat):
    print(f"\n== {label}: {model.n_dofs} DOFs, {exciter.type.upper()} "
          f"{exciter.mass_kg / 1e3:g} t on floor {exciter.floor}, "
          f"{as_load(load).n_samples} samples at {as_load(load).fs:g} Hz, target {target}")
    t_ours, ours = best_of(repeat, lambda: run_design(
        model, exciter, load, [target], bands=bands, band_limit_hz=band_limit_hz,
        envelope_s=envelope_s))
    d = ours.design
    t_base, (cmd_b, err_b, design_b) = best_of(repeat, lambda: baseline_run(
        model, exciter, load, [target], bands=d.bands_rad_s, band_limit=d.band_limit,
        envelope_s=envelope_s))
    floor, quantity = parse_output(target)
    eo, eb = ours.errors.get(floor, quantity), err_b.get(floor, quantity)
    n = min(cmd_b.size, d.command.size)
    same_len = cmd_b.size == d.command.size
    rel = np.max(np.abs(cmd_b[:n] - d.command[:n])) / np.max(np.abs(d.command))
    best = f"best of {repeat}" if repeat > 1 else "1 run"
    print(f"   bands {d.bands_rad_s} rad/s, band limit "
          f"{d.band_limit.to_dict() if d.band_limit else None}")
    print(f"   pre-roll {d.preroll_s:g} s, truncated energy {d.truncated_energy_fraction:.2e}")
    print(f"   {'':10s} {'wall s':>9s} {'e_t':>10s} {'e_f':>10s} {'rel_rms':>10s}")
    print(f"   {'ours':10s} {t_ours:9.3f} {eo['e_t']:10.3e} {eo['e_f']:10.3e} "
          f"{eo['rel_rms']:10.3e}")
    print(f"   {'baseline':10s} {t_base:9.3f} {eb['e_t']:10.3e} {eb['e_f']:10.3e} "
          f"{eb['rel_rms']:10.3e}")
    print(f"   speed-up baseline/ours: {t_base / t_ours:.1f}x  ({best})")
    print(f"   command max |baseline - ours| / max |ours| = {rel:.2e}"
          + ("" if same_len else f"  (lengths differ: {cmd_b.size} vs {d.command.size})"))
    print("   ours step times: " + ", ".join(f"{k} {v:.2f}s" for k, v in ours.timings.items()))
    return {"case": label, "ours_s": t_ours, "baseline_s": t_base, "ratio": t_base / t_ours,
            "command_rel_diff": float(rel)}


def demo_case(repeat):
    from shakerdesign.tower5 import FS_HZ, HMD_FLOOR, HMD_MASS_KG, tower5_model

    gm = kanai_tajimi(40.0, FS_HZ, pga=0.05 * G0, seed=2026)
    return run_case("demo (tower5 + HMD)", tower5_model(), HMD(HMD_MASS_KG, HMD_FLOOR), gm,
                    "5:acceleration", bands="none", band_limit_hz=(0.15, 8.0),
                    envelope_s=(2.0, 5.0), repeat=repeat)


def b76_case(reduced, repeat):
    from shakerdesign.benchmark76.model import (
        DEFAULT_KEPT_FLOORS,
        guyan_reduce,
        load_benchmark76,
        lump_wind,
    )
    from shakerdesign.loads.wind import calibrate_wind, synthetic_across_wind

    try:
        model = load_benchmark76()
    except InputError as exc:
        print(f"\n== 76-story benchmark skipped: {exc}")
        return None
    wind = calibrate_wind(synthetic_across_wind(900.0, 10.0, seed=0), model, 75, 0.10)
    label = "76-story benchmark (76 DOFs)"
    if reduced:
        model, T = guyan_reduce(model, DEFAULT_KEPT_FLOORS)
        wind = lump_wind(wind, DEFAULT_KEPT_FLOORS, method="consistent", T=T)
        label = "76-story benchmark, Guyan-reduced (23 DOFs)"
    return run_case(label, model, LMS(500e3, 76), wind, "75:acceleration", bands="auto",
                    band_limit_hz=None, envelope_s=(100.0, 100.0), repeat=repeat)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reduced", action="store_true",
                        help="also run the 23-DOF Guyan-reduced 76-story model")
    parser.add_argument("--repeat", type=int, default=3,
                        help="best of N for the demo (default 3)")
    parser.add_argument("--repeat-76", type=int, default=1,
                        help="best of N for the 76-story cases (default 1: they take minutes)")
    args = parser.parse_args(argv)
    rows = [demo_case(args.repeat), b76_case(False, args.repeat_76)]
    if args.reduced:
        rows.append(b76_case(True, args.repeat))
    print("\n== summary")
    print(f"   {'case':45s} {'ours s':>8s} {'base s':>8s} {'ratio':>7s} {'cmd diff':>9s}")
    for r in rows:
        if r:
            print(f"   {r['case']:45s} {r['ours_s']:8.2f} {r['baseline_s']:8.2f} "
                  f"{r['ratio']:6.1f}x {r['command_rel_diff']:9.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
