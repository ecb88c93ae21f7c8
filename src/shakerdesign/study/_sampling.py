"""The robustness study's fast path: a design's frequency-domain player and the commands
played on every sampled building (errors and the exciter's peaks)."""

from __future__ import annotations

import time

import numpy as np

from shakerdesign.core.progress import Progress
from shakerdesign.verify.metrics import error_metrics
from shakerdesign.verify.player import QUANTITIES, FrequencyPlayer, PlayGrid, device_peaks

METRICS = ("rel_rms", "e_t", "e_f")


def design_player(nominal_run, floor_outputs: list[str] | None = None) -> FrequencyPlayer:
    """The frequency-domain player of ``nominal_run``'s command grid, exciter and load, at
    ``floor_outputs`` (default: every floor's acceleration and displacement)."""
    d = nominal_run.design
    grid = PlayGrid(d.fs, d.n_preroll, d.n_record, d.command.size)
    outputs = floor_outputs or [f"{q}:{f}" for q in QUANTITIES for f in nominal_run.model.dofs]
    return FrequencyPlayer(nominal_run.exciter, nominal_run.load, nominal_run.exciter_plant,
                           grid, outputs)


def played_on_samples(player: FrequencyPlayer, models, commands: dict,
                      progress: Progress) -> tuple[dict, dict]:
    """Each command of ``commands`` (name -> (N,)) played on every sampled building: the
    errors (name -> metric -> (S, q)) and the exciter's peaks (name -> peak key -> (S,))."""
    n, q = len(models), len(player.outputs)
    errors = {v: {m: np.empty((n, q)) for m in METRICS} for v in commands}
    peaks: dict = {v: {} for v in commands}
    t = time.perf_counter()
    for i, sample_model in enumerate(models):
        for v, resp in zip(commands, player.play(sample_model, list(commands.values())),
                           strict=True):
            m = error_metrics(resp.command, resp.load)
            for key in METRICS:
                errors[v][key][i] = m[key]
            for key, value in device_peaks(resp.device).items():
                peaks[v].setdefault(key, np.empty(n))[i] = value
        if (i + 1) % 50 == 0 or i + 1 == n:
            el = time.perf_counter() - t
            eta = el / (i + 1) * (n - i - 1)
            progress.note(f"sample {i + 1}/{n} ({el:.1f} s, ETA {eta:.1f} s)")
    return errors, peaks
