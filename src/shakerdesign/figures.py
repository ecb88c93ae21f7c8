"""Figures a person checks before reading numbers (Agg backend, PNG files).

* ``transfer_function.png`` — |T_yu| of each target (continuous model) with its zeros and the
  band-stop bands / band limits shaded (Fig. 3.4 / 3.10a).
* ``command.png`` — the command, the stroke and the target vs reproduced response over time, and
  their spectra (Figs. 3.5, 3.8, 3.11, 3.12, 3.14, 3.15).
* ``errors.png`` — e_t, e_f and rel_rms per floor for acceleration and displacement (Fig. 3.7/3.13).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _shade_bands(ax, design, scale=1.0):
    for a, b in design.bands_rad_s:
        ax.axvspan(a * scale, b * scale, color="tab:red", alpha=0.15, lw=0)
    lim = design.band_limit
    if lim is not None:
        if lim.lo_pass is not None:
            ax.axvspan(0, lim.lo_pass * scale, color="tab:gray", alpha=0.2, lw=0)
        if lim.hi_pass is not None:
            ax.axvspan(lim.hi_pass * scale, ax.get_xlim()[1], color="tab:gray", alpha=0.2, lw=0)


def transfer_function_figure(run, path) -> Path:
    d = run.design
    plant = run.exciter.couple(run.model)
    fny = d.fs / 2
    f = np.geomspace(min(0.01, 0.2 * run.f1_hz), fny, 3000)
    fig, ax = plt.subplots(figsize=(8, 4))
    for name in d.targets:
        T = plant.frequency_response(2 * np.pi * f, outputs=[name], inputs=["command"])[0, 0]
        ax.loglog(f, np.abs(T), label=f"|T| {name} / command [{d.command_unit}]")
        if d.proposal is not None:
            zs = [z for z in plant.zeros(name, "command")
                  if z.imag > 0 and abs(z) / 2 / np.pi < fny]
            for z in zs:
                ax.axvline(abs(z) / (2 * np.pi), color="k", ls=":", lw=0.8)
    ax.set_xlim(f[0], f[-1])
    _shade_bands(ax, d, 1 / (2 * np.pi))
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("magnitude")
    ax.set_title("Target transfer function; zeros (dotted), band-stop (red), band limit (grey)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def command_figure(run, path) -> Path:
    d = run.design
    t_cmd = d.time
    t = run.time_record
    fig, axes = plt.subplots(4, 1, figsize=(9, 10))
    ax = axes[0]
    ax.plot(t_cmd, d.command, lw=0.7)
    ax.axvspan(t_cmd[0], 0, color="tab:gray", alpha=0.15, lw=0)
    ax.axvspan(t[-1], t_cmd[-1], color="tab:gray", alpha=0.15, lw=0)
    ax.set_ylabel(f"command [{d.command_unit}]")
    ax.set_title("Command (pre-roll and post-roll shaded)")
    ax = axes[1]
    ax.plot(t_cmd, run.device["stroke"], lw=0.7, color="tab:orange")
    ax.set_ylabel("stroke [m]")
    ax = axes[2]
    name = d.targets[0]
    i = run.floor_outputs.index(name)
    ax.plot(t, run.response_load[i], lw=0.8, label="under the load (target)")
    ax.plot(t, run.response_command[i], lw=0.6, ls="--", label="under the command")
    ax.set_ylabel(name)
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=8)
    ax = axes[3]
    freq = np.fft.rfftfreq(t.size, 1 / d.fs)
    ax.semilogy(freq, np.abs(np.fft.rfft(run.response_load[i])), lw=0.8, label="load")
    ax.semilogy(freq, np.abs(np.fft.rfft(run.response_command[i])), lw=0.6, ls="--",
                label="command")
    _shade_bands(ax, d, 1 / (2 * np.pi))
    ax.set_xlim(0, min(d.fs / 2, 10 * max(run.f1_hz, 0.1)))
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"|DFT| {name}")
    ax.legend(fontsize=8)
    for a in axes:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def errors_figure(run, path) -> Path:
    rows = run.errors.rows
    fig, axes = plt.subplots(1, 3, figsize=(11, 4), sharey=True)
    targets = set(run.design.targets)
    for ax, key in zip(axes, ("e_t", "e_f", "rel_rms"), strict=True):
        for q, marker in (("acceleration", "o"), ("displacement", "s")):
            sel = [r for r in rows if r["quantity"] == q]
            floors = [r["floor"] for r in sel]
            vals = [r[key] if r[key] is not None else np.nan for r in sel]
            ax.semilogx(vals, floors, marker=marker, ms=3, lw=0.8, label=q)
        for name in targets:
            q, fl = name.split(":")
            ax.axhline(int(fl), color="tab:red", lw=0.6, ls=":")
        ax.set_xlabel(key)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("floor")
    axes[0].legend(fontsize=8)
    fig.suptitle("Errors per floor against the full load response (target floor dotted)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def design_figures(run, out_dir) -> list[Path]:
    out = Path(out_dir)
    return [transfer_function_figure(run, out / "transfer_function.png"),
            command_figure(run, out / "command.png"),
            errors_figure(run, out / "errors.png")]


def frontier_figure(result, path) -> Path:
    """Target error and exciter peaks (as fractions of the rig's limits) over record scales."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = np.array([p.scale for p in result.points])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    ax1.plot(s, [p.target_rel_rms for p in result.points], "o-", label="within the rig "
             "(refined where needed)")
    unref = [(p.scale, p.unrefined_rel_rms) for p in result.points
             if p.unrefined_rel_rms is not None]
    if unref:
        ax1.plot(*zip(*unref, strict=True), "s--", label="unrefined (where it fits)")
    ax1.axhline(result.max_error, color="0.4", lw=0.8, ls=":",
                label=f"max error {result.max_error:g}")
    if result.largest_scale is not None:
        ax1.axvline(result.largest_scale, color="tab:green", lw=0.8)
    ax1.set_ylabel(f"target {result.target} rel_rms (-)")
    ax1.set_title("How big a record the rig reproduces, and how well")
    ax1.legend(fontsize=8, loc="upper left")
    ax1.grid(alpha=0.3)
    keys = {"max_stroke_m": ("stroke_peak_m", "stroke"),
            "max_force_N": ("force_peak_N", "force"),
            "max_accel_m_s2": ("device_acceleration_peak_m_s2", "moving-mass acceleration"),
            "max_velocity_m_s": ("stroke_velocity_peak_m_s", "stroke velocity")}
    for limit, allowed in result.limits.items():
        if limit not in keys:
            continue
        peak_key, label = keys[limit]
        ax2.plot(s, [p.peaks.get(peak_key, np.nan) / allowed for p in result.points], "o-",
                 label=f"{label} / {allowed:g}")
    ax2.axhline(1.0, color="k", lw=0.8)
    ax2.set_ylabel("peak / rig limit (-)")
    ax2.set_xlabel(f"record scale: {result.scale_name} ({result.scale_unit})")
    ax2.legend(fontsize=8, loc="lower right")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
