"""The figure a person checks a refinement with: target vs refined response (with the
difference), and the command and stroke against their limits over the whole command."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_refinement(refined, path, *, before=None, target: str | None = None) -> Path:
    """Write a three-panel PNG of a refinement and return its path.

    Parameters
    ----------
    refined : DesignRun
        The refined run (from :func:`shakerdesign.refine_run.refine_run`).
    before : DesignRun, optional
        The run before refinement, drawn in grey (default: the one ``refine_run`` kept).
    path : str or Path
        Output PNG.
    target : str, optional
        The output drawn in the first panel (default the design's first target).

    Returns
    -------
    Path
    """
    from matplotlib.figure import Figure  # no pyplot: a notebook keeps its backend

    from ...figures import _finish, _place
    from ...plant import parse_output

    d = refined.design
    before = refined.unrefined if before is None else before
    name = target or d.targets[0]
    floor, quantity = parse_output(name)
    row = refined.floor_outputs.index(f"{quantity}:{floor}")
    unit = {"acceleration": "m/s²", "velocity": "m/s", "displacement": "m"}[quantity]
    t_rec = np.arange(d.n_record) / d.fs
    t_cmd = np.arange(d.command.size) / d.fs - d.preroll_s
    rf = refined.refinement or {}
    limits = rf.get("limits", {})
    fig = Figure(figsize=(10, 8))
    axes = fig.subplots(3, 1, sharex=True)
    target_y = refined.response_load[row]
    achieved = refined.response_command[row]
    axes[0].plot(t_rec, target_y, lw=0.8, label="target (full load)")
    axes[0].plot(t_rec, achieved, lw=0.8, label="refined command")
    axes[0].plot(t_rec, achieved - target_y, lw=0.8, label="difference")
    axes[0].set_ylabel(f"{quantity}, floor {floor} ({unit})")
    axes[0].legend(loc="upper right", fontsize=8)
    cu = d.command_unit
    if before is not None:
        axes[1].plot(t_cmd, before.design.command, lw=0.6, color="0.6", label="unrefined")
        axes[2].plot(t_cmd, before.device["stroke"], lw=0.6, color="0.6", label="unrefined")
    axes[1].plot(t_cmd, d.command, lw=0.8, label="refined")
    axes[2].plot(t_cmd, refined.device["stroke"], lw=0.8, label="refined")
    for ax, lim in ((axes[1], limits.get("max_command")), (axes[2], limits.get("max_stroke_m"))):
        if lim:
            ax.axhline(lim, color="r", lw=0.8, ls="--", label="limit")
            ax.axhline(-lim, color="r", lw=0.8, ls="--")
            ax.set_ylim(-1.5 * lim, 1.5 * lim)  # the unrefined command may be far beyond
        ax.legend(loc="upper right", fontsize=8)
    axes[1].set_ylabel(f"command ({cu})")
    axes[2].set_ylabel("stroke (m)")
    axes[2].set_xlabel("time (s)")
    _place(fig, left=0.85, top=0.2, hspace=0.08)
    return _finish(fig, path)
