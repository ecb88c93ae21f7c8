"""Figures of the loop: convergence, target vs measured (with the difference), errors per floor.

matplotlib (Agg) is imported inside each function, never at start-up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def convergence_figure(errors, path, *, tolerance=None, optimum=None, title="",
                       others=None) -> Path:
    """Target rel_rms per play (log scale), with the tolerance and a reference optimum.

    Parameters
    ----------
    errors : list of float
        The target's rel_rms of each play.
    path : path
        PNG to write.
    tolerance, optimum : float, optional
        Horizontal lines: the campaign's tolerance and the constrained optimum.
    title : str
        Figure title.
    others : dict, optional
        More per-play curves, label -> list of float (e.g. the virtual test's error against
        the test building's own response).

    Returns
    -------
    Path
    """
    from matplotlib.ticker import MaxNLocator

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(np.arange(len(errors)), errors, "o-", label="measured target rel_rms")
    for label, values in (others or {}).items():
        ax.semilogy(np.arange(len(values)), values, "s--", alpha=0.7, label=label)
    if tolerance is not None:
        ax.axhline(tolerance, color="g", ls="--", label=f"tolerance {tolerance:g}")
    if optimum is not None:
        ax.axhline(optimum, color="k", ls=":", label=f"constrained optimum {optimum:.3g}")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("play (0 = the design's drive)")
    ax.set_ylabel("relative RMS error of the target [-]")
    ax.set_title(title or "drive iteration: convergence")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def overlay_figure(time_s, target, first, best, path, *, name="", labels=("first play",
                                                                           "best play")) -> Path:
    """Target vs measured (first and best play) and the best play's difference, m/s².

    Parameters
    ----------
    time_s : (n,) ndarray
        Time over the record, s.
    target, first, best : (n,) ndarray
        The target and two measured responses, m/s².
    path : path
        PNG to write.
    name : str
        The channel, for the axis label.
    labels : (str, str)
        Legend names of ``first`` and ``best``.

    Returns
    -------
    Path
    """
    plt = _plt()
    time_s = np.asarray(time_s)
    same = labels[0] == labels[1]  # the best play is the first: one curve, one legend entry
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.4), sharex=True)
    axes[0].plot(time_s, target, "k", lw=1.2, label="target")
    axes[0].plot(time_s, first, "tab:red", lw=0.7, alpha=0.7,
                 label=f"{labels[0]} (the best)" if same else labels[0])
    if not same:
        axes[0].plot(time_s, best, "tab:blue", lw=0.8, label=labels[1])
    floor = name.split(":")[-1] if name.startswith("acceleration:") else name.split(":")[0]
    axes[0].set_ylabel(f"floor {floor}\nabsolute acceleration [m/s^2]")
    axes[0].grid(alpha=0.3)
    if not same:
        axes[1].plot(time_s, best - target, "tab:blue", lw=0.8, label=f"{labels[1]} - target")
    axes[1].plot(time_s, first - target, "tab:red", lw=0.5, alpha=0.5 if not same else 0.9,
                 label=f"{labels[0]} - target")
    axes[1].set_ylabel("difference [m/s^2]")
    axes[1].set_xlabel("time [s] (0 = start of the record; pre-roll t < 0 shaded)"
                       if time_s[0] < 0 else "time [s]")
    axes[1].grid(alpha=0.3)
    for ax in axes:
        if time_s[0] < 0:
            ax.axvspan(time_s[0], 0, color="tab:gray", alpha=0.15, lw=0)
        ax.set_xlim(time_s[0], time_s[-1])
    handles, names = [], []
    for ax in axes:  # one legend above both panels, each entry once
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in names:
                handles.append(h)
                names.append(lab)
    fig.legend(handles, names, loc="upper center", ncol=len(names), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def floor_errors_figure(rows_first, rows_best, path) -> Path:
    """rel_rms of every floor's acceleration, first vs best play (integer floor ticks)."""
    from matplotlib.ticker import MaxNLocator

    plt = _plt()
    fl = [r["floor"] for r in rows_first]
    fig, ax = plt.subplots(figsize=(5, max(3, 0.12 * len(fl) + 2)))
    ax.semilogx([r["rel_rms"] for r in rows_first], fl, "o-", color="tab:red",
                label="first play")
    ax.semilogx([r["rel_rms"] for r in rows_best], fl, "s-", color="tab:blue", label="best play")
    for r in rows_best:
        if r.get("target"):
            ax.axhline(r["floor"], color="k", lw=0.5, ls=":")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("relative RMS error of the floor's absolute acceleration [-]")
    ax.set_ylabel("floor")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def loop_figures(ctx, plays, history, best: int, out, *, tolerance=None, optimum=None,
                 others=None) -> list[Path]:
    """convergence.png, overlay.png (first target) and floor_errors.png into ``out``.

    Parameters
    ----------
    ctx : LoopContext
        The loop's grid and target.
    plays : list of AlignedRecord
        The plays, oldest first.
    history : list of dict
        Per play: ``target_rel_rms`` and ``errors`` (rows per floor).
    best : int
        The best play.
    out : path
        Folder.
    tolerance, optimum : float, optional
        Lines on the convergence figure.
    others : dict, optional
        More curves on the convergence figure (:func:`convergence_figure`).

    Returns
    -------
    list of Path
    """
    out = Path(out)
    errs = [h["target_rel_rms"] for h in history]
    paths = [convergence_figure(errs, out / "convergence.png", tolerance=tolerance,
                                optimum=optimum, others=others)]
    rs = ctx.record_slice
    name = ctx.targets[0]
    # from the pre-roll's start: the building at rest under the load before t = 0
    n_pre = rs.start
    target = ctx.target.full[ctx.target.floors.index(name)][: rs.stop - rs.start]
    target = np.concatenate([np.zeros(n_pre), target])
    n = target.size
    t = (np.arange(n) - n_pre) / ctx.fs
    paths.append(overlay_figure(t, target, plays[0].responses[name][:n],
                                plays[best].responses[name][:n], out / "overlay.png",
                                name=name, labels=("play 0", f"play {best}")))
    paths.append(floor_errors_figure(history[0]["errors"], history[best]["errors"],
                                     out / "floor_errors.png"))
    return paths


def campaign_figures(result, out) -> list[Path]:
    opt = result.references.get("constrained_optimum", {}).get("target_rel_rms")
    others = {}
    name = result.context.targets[0]
    own = [p.get("vs_test_building_own_response", {}).get(name) for p in result.plays]
    if all(v is not None for v in own):
        others[f"{name} vs the test building's own response (noise-free)"] = own
    return loop_figures(result.context, result.aligned, result.plays, result.best_play, out,
                        tolerance=result.references.get("tolerance"), optimum=opt,
                        others=others)
