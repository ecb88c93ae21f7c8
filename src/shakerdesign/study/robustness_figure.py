"""The robustness study's figure: per-floor error percentiles, the target's distribution, the
stroke peaks and the 90th-percentile sample's target time history."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def robustness_figure(result, path) -> Path:
    """Per floor median/90th percentile of rel_rms, the target's distribution, the stroke peaks,
    and the 90th-percentile sample's target: own response vs the command's, and the difference
    (``result``: a :class:`~shakerdesign.study.robustness.RobustnessResult`)."""
    from matplotlib.figure import Figure  # no pyplot: no backend switch, no global figures
    from matplotlib.ticker import MaxNLocator

    variants = [("nominal", result.nominal_errors, "tab:blue")]
    if result.robust_errors is not None:
        variants.append(("robust", result.robust_errors, "tab:orange"))
    fig = Figure(figsize=(12, 8))
    axes = fig.subplots(2, 2)
    ax = axes[0, 0]
    acc = [j for j, n in enumerate(result.floor_outputs) if n.startswith("acceleration:")]
    floors = np.array([int(result.floor_outputs[j].split(":")[1]) for j in acc])
    for k, (name, errs, color) in enumerate(variants):
        off = (k - 0.5 * (len(variants) - 1)) * 0.3
        med = np.nanmedian(errs["rel_rms"][:, acc], axis=0)
        p90 = np.nanpercentile(errs["rel_rms"][:, acc], 90, axis=0)
        ax.barh(floors + off, p90, height=0.28, color=color, alpha=0.35,
                label=f"{name}: 90th percentile")
        ax.barh(floors + off, med, height=0.28, color=color, label=f"{name}: median")
    ax.plot(result.design_model_errors["rel_rms"][acc], floors, "k|", ms=14,
            label="on the design model")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("relative RMS error of the floor's absolute acceleration [-]")
    ax.set_ylabel("floor [-]")
    ax.set_title("error against each sample's own response")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    target = result.targets[0]
    j = result.floor_outputs.index(target)
    for name, errs, color in variants:
        ax.hist(errs["rel_rms"][:, j], bins=30, color=color, alpha=0.55, label=name)
        ax.axvline(np.nanmedian(errs["rel_rms"][:, j]), color=color, ls="--")
        ax.axvline(np.nanpercentile(errs["rel_rms"][:, j], 90), color=color, ls=":")
    from shakerdesign.model.plant import QUANTITY_REFERENCE, channel_name, parse_output

    t_floor, t_quantity = parse_output(target)
    ax.set_xlabel(f"relative RMS error of the target {channel_name(t_floor, t_quantity)} "
                  f"({QUANTITY_REFERENCE.get(t_quantity, '')}) [-] (-- median, : 90th pct)")
    ax.set_ylabel("samples [-]")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    for name, _, color in variants:
        stroke = result.peaks[name].get("stroke_peak_m")
        if stroke is not None:
            ax.hist(stroke, bins=30, color=color, alpha=0.55, label=name)
    from shakerdesign.core.limits import STROKE

    rig = getattr(result, "rig", None)
    stroke_limit = None if rig is None else getattr(rig, STROKE.key)
    if stroke_limit:
        ax.axvline(stroke_limit, color="tab:red", ls="--", lw=1.0,
                   label=f"rig stroke limit {stroke_limit:g} m")
    ax.set_xlabel("exciter stroke peak [m]")
    ax.set_ylabel("samples [-]")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    ex = result.example
    t = np.arange(ex["own_response"].size) / ex["fs_hz"]
    ax.plot(t, ex["own_response"], "k", lw=1.0, label="target: the sample's own response")
    ax.plot(t, ex["nominal"], "tab:blue", lw=0.8, label="achieved: nominal command")
    ax.plot(t, ex["nominal"] - ex["own_response"], "tab:red", lw=0.8,
            label="difference (nominal)")
    if "robust" in ex:
        ax.plot(t, ex["robust"] - ex["own_response"], "tab:orange", lw=0.8,
                label="difference (robust)")
    from shakerdesign.model.plant import QUANTITY_UNITS, describe_quantity

    floor, quantity = parse_output(ex["output"])
    ax.set_xlabel("time [s] (0 = start of the record)")
    ax.set_ylabel(f"floor {floor} {describe_quantity(quantity)}\n[{QUANTITY_UNITS[quantity]}]")
    ax.set_title(f"sample {ex['sample']} (90th percentile of the target error)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)
