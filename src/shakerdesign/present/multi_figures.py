"""Figures of a multi-exciter run (Agg, PNG), one topic each.

* ``targets.png`` — per target: the response to the full load (target) and to the commands
  (achieved) on the command's time axis, and their difference, with the target's rel_rms.
* ``exciters.png`` — per exciter: its command, its stroke and its moving-mass acceleration,
  each against its rig's limit and the bound held (limit less the margin) where the rig sets
  one.

Every axis names its quantity, frame and unit; legends sit above the panels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shakerdesign.core.limits import ACCELERATION, FORCE, STROKE
from shakerdesign.model.plant import COMMAND_QUANTITIES, QUANTITY_UNITS, describe_quantity
from shakerdesign.present.figures import (
    ACHIEVED_COLOR,
    DIFF_COLOR,
    TARGET_COLOR,
    _finish,
    _place,
    _subplots,
)


def _limit_lines(ax, rig, lim) -> None:
    limit = None if rig is None else getattr(rig, lim.key)
    if limit is None:
        return
    allowed = rig.allowed(lim)
    for sign in (1, -1):
        ax.axhline(sign * limit, color="k", lw=0.8, ls="--",
                   label=f"{lim.label} limit" if sign > 0 else None)
        if allowed is not None and allowed != limit:
            ax.axhline(sign * allowed, color="0.5", lw=0.8, ls=":",
                       label=f"bound held ({100 * rig.margin:g} % margin)" if sign > 0 else None)


def targets_figure(run, path) -> Path:
    """Target vs achieved, and the difference, for every target."""
    d = run.design
    t = d.time
    rec = d.record
    n = len(d.targets)
    fig, axes = _subplots(n, 2, figsize=(11.0, 2.6 * n + 1.0), squeeze=False,
                          sharex="col")
    rel = d.rel_rms
    for i, name in enumerate(d.targets):
        quantity, floor = name.split(":")
        unit = QUANTITY_UNITS.get(quantity, "")
        k = d.outputs.index(name)
        target = np.full(t.size, np.nan)
        target[rec] = d.reference[k]
        ax, axd = axes[i]
        ax.plot(t, target, color=TARGET_COLOR, lw=0.9, label="target (full load)")
        ax.plot(t, d.predicted[k], color=ACHIEVED_COLOR, lw=0.7, label="achieved (commands)")
        ax.set_ylabel(f"floor {floor} {describe_quantity(quantity)}\n[{unit}]")
        ax.set_title(f"target {floor}:{quantity}: rel_rms {rel[name]:.3g}", fontsize=9)
        axd.plot(t[rec], d.predicted[k, rec] - d.reference[k], color=DIFF_COLOR, lw=0.7,
                 label="achieved - target")
        axd.set_ylabel(f"difference [{unit}]")
        for a in (ax, axd):
            a.grid(alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("time [s] (t = 0: start of the record)")
    handles = [h for a in axes[0] for h in a.get_legend_handles_labels()[0]]
    labels = [lb for a in axes[0] for lb in a.get_legend_handles_labels()[1]]
    fig.legend(handles, labels, loc="upper center", ncol=3, fontsize=8, frameon=False)
    _place(fig, left=1.0, right=0.3, bottom=0.6, top=0.6, hspace=0.45, wspace=0.3)
    return _finish(fig, path)


def exciters_figure(run, path) -> Path:
    """Each exciter's command, stroke and moving-mass acceleration against its rig."""
    d = run.design
    t = d.time
    n = len(d.labels)
    fig, axes = _subplots(n, 3, figsize=(12.0, 2.6 * n + 1.0), squeeze=False, sharex=True)
    for i, (label, ex, rig) in enumerate(zip(d.labels, d.exciters, run.rigs, strict=True)):
        dev = run.play.device[label]
        ax_u, ax_s, ax_a = axes[i]
        quantity = COMMAND_QUANTITIES.get(ex.command_unit, "command")
        ax_u.plot(t, d.commands[i], color="tab:purple", lw=0.7, label="command")
        ax_u.set_ylabel(f"{label} command:\n{quantity} [{ex.command_unit}]")
        if ex.command_unit == "N":
            _limit_lines(ax_u, rig, FORCE)
        ax_s.plot(t, dev["stroke"], color="tab:green", lw=0.7, label="stroke")
        ax_s.set_ylabel(f"{label}: stroke (mass - floor) [m]")
        _limit_lines(ax_s, rig, STROKE)
        ax_a.plot(t, dev["device_acceleration"], color="tab:brown", lw=0.7,
                  label="moving-mass acceleration")
        ax_a.set_ylabel(f"{label}: moving-mass absolute\nacceleration [m/s^2]")
        _limit_lines(ax_a, rig, ACCELERATION)
        for a in axes[i]:
            a.grid(alpha=0.3)
            a.set_title(f"{label} ({ex.type.upper()} {ex.mass_kg:g} kg, floor {ex.floor})",
                        fontsize=9)
    for a in axes[-1]:
        a.set_xlabel("time [s] (t = 0: start of the record)")
    seen: dict = {}
    for a in axes.ravel():
        for h, lb in zip(*a.get_legend_handles_labels(), strict=True):
            seen.setdefault(lb, h)
    fig.legend(list(seen.values()), list(seen), loc="upper center", ncol=min(6, len(seen)),
               fontsize=8, frameon=False)
    _place(fig, left=1.0, right=0.3, bottom=0.6, top=0.6, hspace=0.5, wspace=0.4)
    return _finish(fig, path)


def render_multi_figures(run, out_dir) -> list[Path]:
    """Write ``targets.png`` and ``exciters.png`` of a multi-exciter run into ``out_dir``."""
    out = Path(out_dir)
    return [targets_figure(run, out / "targets.png"), exciters_figure(run, out / "exciters.png")]
