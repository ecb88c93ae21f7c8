"""Figures a person checks before reading numbers (Agg backend, PNG files).

* ``transfer_function.png`` — |T_yu| of each target (continuous model) with its zeros (dotted),
  the band-stop bands (red) and the band limits (grey), each in the legend (Fig. 3.4 / 3.10a).
* ``command.png`` — the command, the stroke, the target floor's response under the load
  (target) and under the command (achieved) and their difference, all on the command's time
  axis; then the two spectra and the spectrum of the difference (Figs. 3.5, 3.8, 3.11, 3.12).
* ``floors.png`` (acceleration) and ``floors_displacement.png`` — target vs achieved with the
  difference for every floor (up to :data:`MAX_FLOOR_ROWS` floors, always including the
  targets), in time and frequency.
* ``errors.png`` — e_t (Eq. 3.8), e_f (Eq. 3.9) and the relative RMS error per floor for
  acceleration and displacement (Fig. 3.7/3.13), integer floor ticks.

Every axis names its quantity and unit; legends sit outside the axes, above the panels, so they
never cover data. matplotlib is imported inside the functions (Agg backend), not when this
module is imported.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shakerdesign.core.limits import EXCITER_LIMITS, STROKE
from shakerdesign.core.units import format_number

#: At most this many floors get a row in ``floors.png`` (the targets, the top and the bottom
#: floor always among them); the title says how many of how many are drawn.
MAX_FLOOR_ROWS = 8
QUANTITY_UNITS = {"displacement": "m", "velocity": "m/s", "acceleration": "m/s^2",
                  "relative_acceleration": "m/s^2"}
TARGET_COLOR, ACHIEVED_COLOR, DIFF_COLOR = "tab:blue", "tab:orange", "tab:red"


def _figure(**kwargs):
    """A matplotlib Figure without pyplot: no backend switch, no global figure state (a notebook
    that saves a run keeps its own backend and figures)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def _subplots(*args, figsize=None, **kwargs):
    fig = _figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def _split(name: str) -> tuple[str, int]:
    quantity, floor = str(name).split(":")
    return quantity, int(floor)


def _label(name: str) -> str:
    """``acceleration:5`` -> ``floor 5 absolute acceleration [m/s^2]`` (the frame said)."""
    from shakerdesign.model.plant import describe_quantity

    quantity, floor = _split(name)
    return f"floor {floor} {describe_quantity(quantity)} [{QUANTITY_UNITS.get(quantity, '')}]"


#: What the spectra's amplitude axis means, on every spectrum panel.
AMPLITUDE_DEFINITION = "amplitude 2|X_k|/N"


def _command_label(run) -> str:
    """The command axis label, its physical meaning and frame said (an HMD's command is the
    moving mass's absolute acceleration)."""
    from shakerdesign.model.exciters import HMD

    d = run.design
    if isinstance(run.exciter, HMD):
        return f"command: moving-mass\nabsolute acceleration [{d.command_unit}]"
    return f"command [{d.command_unit}]"


def _shade_preroll(ax, t_start: float, t_record_end: float, t_end: float) -> None:
    """Grey before t = 0 (the pre-roll) and after the record (the post-roll)."""
    ax.axvspan(t_start, 0, color="tab:gray", alpha=0.15, lw=0)
    if t_end > t_record_end:
        ax.axvspan(t_record_end, t_end, color="tab:gray", alpha=0.15, lw=0)


def _limit_lines(ax, run, which: str) -> None:
    """The rig's ± limit of the command or the stroke as red dashed lines (none without one);
    the rig's own limit, not the bound less its margin."""
    from shakerdesign.core.limits import ACCELERATION, FORCE, ExciterLimit

    rig = getattr(run, "rig", None)
    if rig is None:
        return
    limit: ExciterLimit | None = STROKE if which == "stroke" else {
        "m/s^2": ACCELERATION, "N": FORCE}.get(run.design.command_unit)
    value = None if limit is None else getattr(rig, limit.key)
    if value:
        ax.axhline(value, color="tab:red", lw=0.8, ls="--", label="rig limit")
        ax.axhline(-value, color="tab:red", lw=0.8, ls="--")


def _full_responses(run, names):
    """Time from the pre-roll's start and ``names`` under the whole command, and the load's
    response on the same axis (zero before t = 0, the record then its post-roll)."""
    from shakerdesign.present.verdict import command_response

    t, y_cmd = command_response(run, names)
    d = run.design
    n_pre = d.n_preroll
    y_load = np.zeros_like(y_cmd)
    padded = run.load_response_padded
    for k, name in enumerate(names):
        i = run.floor_outputs.index(name)
        n = min(padded.shape[1], y_cmd.shape[1] - n_pre)
        y_load[k, n_pre:n_pre + n] = padded[i, :n]
    return t, y_cmd, y_load


def _plain_log_ticks(axis, minor: bool = True) -> None:
    """Decade ticks labelled as plain numbers (0.01, 0.1, 1, 10), not 10^-2 glyphs; with
    ``minor=False`` no minor ticks (nor their grid lines): on an amplitude axis spanning six
    decades they were 48 ticks per panel and half the time a figure took to draw."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter, NullLocator

    axis.set_major_locator(LogLocator(base=10.0, numticks=12))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: format_number(v, 3)))
    axis.set_minor_formatter(NullFormatter())
    if not minor:
        axis.set_minor_locator(NullLocator())


def _numbered_log_ticks(axis) -> None:
    """A log axis with numbers at 1, 2 and 5 of each decade: an errors panel often spans less
    than one decade, where decade ticks alone leave it without a number; at most six labels
    so that they never run into each other."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0), numticks=6))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: format_number(v, 2)))
    axis.set_minor_locator(LogLocator(base=10.0, subs="auto", numticks=12))
    axis.set_minor_formatter(NullFormatter())


def _legend_above(fig, axes_list, ncol: int = 4, y: float = 1.0) -> None:
    """One legend for the figure, above the panels, from the labelled artists of ``axes_list``."""
    handles, labels = [], []
    for ax in axes_list:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(handles, labels, loc="upper center", ncol=min(ncol, len(labels)),
                   fontsize=8, frameon=False, bbox_to_anchor=(0.5, y))


def _place(fig, *, left: float = 0.9, right: float = 0.25, bottom: float = 0.6,
           top: float = 0.6, hspace: float | None = None, wspace: float | None = None) -> None:
    """Fixed margins in inches around the axes grid (``hspace``/``wspace`` as in
    ``subplots_adjust``): room for the tick labels, axis labels, titles and the legend above.
    Measured against ``tight_layout`` on these figures, which draws every figure once more to
    find the same margins and so doubled the time a figure took."""
    width, height = fig.get_size_inches()
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height,
                        top=1 - top / height, hspace=hspace, wspace=wspace)


#: PNG compression: zlib level 1 writes a figure in a fifth of the default level's time for
#: files some 30 % larger (line art compresses well either way).
PNG_COMPRESS_LEVEL = 1


def _finish(fig, path) -> Path:
    """Write ``path`` atomically (a temporary file renamed onto it); the figure is laid out by
    its builder (:func:`_place`)."""
    from shakerdesign.export.atomic import publish, temp_beside

    path = Path(path)
    with temp_beside(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png",
                    pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
        publish(tmp, path, force=True)
    return path


#: What grey means on every frequency axis: outside the band the design (or fit) covers.
OUTSIDE_BAND = {"color": "tab:gray", "alpha": 0.2, "lw": 0}


def shade_outside_band(ax, lo_hz: float | None, hi_hz: float | None,
                       label: str | None = None) -> None:
    """Shade (grey, :data:`OUTSIDE_BAND`) the frequencies below ``lo_hz`` and above ``hi_hz``
    of a Hz axis, with one legend entry ``label``: the same shading on the design's spectra
    (outside its band limit) and the actuator fit's (outside the fitted band).

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> from shakerdesign.present.figures import shade_outside_band
    >>> ax = Figure().subplots()
    >>> _ = ax.plot([0.0, 10.0], [1.0, 1.0])
    >>> shade_outside_band(ax, 1.0, 8.0, "outside the band limit")
    >>> [p.get_label() for p in ax.patches]
    ['outside the band limit', '_nolegend_']
    """
    x0, x1 = ax.get_xlim()
    if lo_hz is not None:
        ax.axvspan(x0, lo_hz, **OUTSIDE_BAND, label=label)
        label = None
    if hi_hz is not None:
        ax.axvspan(hi_hz, x1, **OUTSIDE_BAND, label=label or "_nolegend_")
    ax.set_xlim(x0, x1)


def _shade_bands(ax, design, *, label: bool = False) -> None:
    """Band-stop bands (red) and band-limit stop regions (grey), frequency axis in Hz."""
    to_hz = 1 / (2 * np.pi)
    for k, (a, b) in enumerate(design.bands_rad_s):
        ax.axvspan(a * to_hz, b * to_hz, color="tab:red", alpha=0.15, lw=0,
                   label="band-stop" if label and k == 0 else None)
    lim = design.band_limit
    if lim is not None:
        shade_outside_band(ax, None if lim.lo_pass is None else lim.lo_pass * to_hz,
                           None if lim.hi_pass is None else lim.hi_pass * to_hz,
                           "outside the band limit" if label else None)


def transfer_function_figure(run, path) -> Path:
    """``transfer_function.png``: see :func:`build_transfer_function_figure`."""
    return _finish(build_transfer_function_figure(run), path)


def build_transfer_function_figure(run):
    """|T_yu(f)| of each target with its zeros, band-stop bands and band limits (a Figure)."""
    d = run.design
    plant = run.exciter.couple(run.model)
    fny = d.fs / 2
    f = np.geomspace(min(0.01, 0.2 * run.f1_hz), fny, 3000)
    fig, ax = _subplots(figsize=(9, 4.5))
    ax.set_xlim(f[0], f[-1])
    zero_label = "zeros of T (|z| / 2 pi)"
    units = set()
    for name in d.targets:
        T = plant.frequency_response(2 * np.pi * f, outputs=[name], inputs=["command"])[0, 0]
        quantity, _ = _split(name)
        units.add(f"({QUANTITY_UNITS.get(quantity, '')}) / ({d.command_unit})")
        ax.loglog(f, np.abs(T), label=f"|T| {_label(name)} per command")
        for z in plant.zeros(name, "command"):
            fz = abs(z) / (2 * np.pi)
            if z.imag >= 0 and f[0] <= fz < fny:
                ax.axvline(fz, color="k", ls=":", lw=0.9, label=zero_label)
                zero_label = None
    _shade_bands(ax, d, label=True)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"|T_yu| [{', '.join(sorted(units))}]")
    drawn = ["its zeros" if zero_label is None else "no zeros below Nyquist"]
    if d.bands_rad_s:
        drawn.append("band-stop bands")
    if d.band_limit is not None:
        drawn.append("band limit")
    ax.set_title("Target transfer function with " + ", ".join(drawn[:-1])
                 + (" and " if len(drawn) > 1 else "") + drawn[-1], fontsize=10)
    _plain_log_ticks(ax.xaxis)  # minor ticks on frequency: the zeros and modes are read off it
    _plain_log_ticks(ax.yaxis, minor=False)
    ax.grid(True, which="both", alpha=0.3)
    _legend_above(fig, [ax], ncol=4)
    _place(fig, top=0.75)
    return fig


def _spectrum(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum 2|X_k|/N (the amplitude of a sine at a bin), in x's unit."""
    n = x.shape[-1]
    amp = 2.0 * np.abs(np.fft.rfft(x, axis=-1)) / n
    return np.fft.rfftfreq(n, 1.0 / fs), amp


def _spectrum_panel(ax, run, i: int, f_max: float, *, label: bool) -> None:
    d = run.design
    freq, a_load = _spectrum(run.response_load[i], d.fs)
    _, a_cmd = _spectrum(run.response_command[i], d.fs)
    _, a_diff = _spectrum(run.response_command[i] - run.response_load[i], d.fs)
    keep = (freq > 0) & (freq <= f_max)
    ax.semilogy(freq[keep], a_load[keep], color=TARGET_COLOR, lw=0.9,
                label="target (under the load)" if label else None)
    ax.semilogy(freq[keep], a_cmd[keep], color=ACHIEVED_COLOR, lw=0.7, ls="--",
                label="achieved (under the command)" if label else None)
    ax.semilogy(freq[keep], a_diff[keep], color=DIFF_COLOR, lw=0.7,
                label="difference (achieved - target)" if label else None)
    top = max(float(a_load[keep].max(initial=0.0)), float(a_cmd[keep].max(initial=0.0)))
    if top > 0:
        ax.set_ylim(top * 1e-6, top * 3)
    ax.set_xlim(0, f_max)
    _plain_log_ticks(ax.yaxis, minor=False)
    _shade_bands(ax, d, label=label)


def _f_max(run) -> float:
    """Upper frequency of the spectra: the band limit's upper edge (every mode the command
    drives, up to 1.2 x it to show the roll-off), else Nyquist."""
    d = run.design
    fny = d.fs / 2
    lim = d.band_limit
    hi = getattr(lim, "hi_pass", None) if lim is not None else None
    if hi is None:
        return float(fny)
    return float(min(fny, 1.2 * hi / (2 * np.pi)))


def command_figure(run, path) -> Path:
    """``command.png``: see :func:`build_command_figure`."""
    return _finish(build_command_figure(run), path)


def build_command_figure(run):
    """Command, stroke, target vs achieved and their difference on one time axis; spectra."""
    d = run.design
    t_cmd = d.time
    t = run.time_record
    name = d.targets[0]
    i = run.floor_outputs.index(name)
    unit = QUANTITY_UNITS.get(_split(name)[0], "")
    fig = _figure(figsize=(10, 12))
    outer = fig.add_gridspec(2, 1, height_ratios=[4.2, 1.3], hspace=0.15)
    grid = outer[0].subgridspec(4, 1, height_ratios=[1, 1, 1.2, 1], hspace=0.08)
    axes = [fig.add_subplot(grid[0])]
    axes += [fig.add_subplot(grid[k], sharex=axes[0]) for k in range(1, 4)]
    ax = axes[0]
    ax.plot(t_cmd, d.command, lw=0.7, color="k", label="command")
    ax.set_ylabel(_command_label(run))
    _limit_lines(ax, run, "command")
    ax = axes[1]
    ax.plot(t_cmd, run.device["stroke"], lw=0.7, color="tab:green", label="stroke")
    ax.set_ylabel("stroke [m]")
    t_full, y_cmd, y_load = _full_responses(run, [name])
    ax = axes[2]
    ax.plot(t_full, y_load[0], lw=0.9, color=TARGET_COLOR, label="target (under the load)")
    ax.plot(t_full, y_cmd[0], lw=0.7, ls="--", color=ACHIEVED_COLOR,
            label="achieved (under the command)")
    ax.set_ylabel(_label(name).replace(" [", "\n["))
    ax = axes[3]
    ax.plot(t_full, y_cmd[0] - y_load[0], lw=0.7, color=DIFF_COLOR,
            label="difference (achieved - target)")
    ax.set_ylabel(f"difference [{unit}]")
    ax.set_xlabel("time [s] from the pre-roll's start (0 = start of the record; pre-roll t < 0 "
                  "and post-roll shaded)")
    for a in axes:
        _shade_preroll(a, t_cmd[0], t[-1], t_cmd[-1])
        a.grid(True, alpha=0.3)
    axes[0].set_xlim(t_cmd[0], t_cmd[-1])
    for a in axes[:-1]:
        a.tick_params(labelbottom=False)
    spec = fig.add_subplot(outer[1])
    _spectrum_panel(spec, run, i, _f_max(run), label=True)
    spec.set_xlabel("frequency [Hz]")
    spec.set_ylabel(f"{AMPLITUDE_DEFINITION} [{unit}]")
    spec.grid(True, which="both", alpha=0.3)
    _legend_above(fig, [*axes, spec], ncol=5)
    _place(fig, top=0.45)
    return fig


def _floor_rows(run, quantity: str) -> list[str]:
    """Outputs of ``quantity`` to draw, top floor first: all, or a spread with the targets."""
    names = [n for n in run.floor_outputs if _split(n)[0] == quantity]
    names.sort(key=lambda n: -_split(n)[1])
    if len(names) <= MAX_FLOOR_ROWS:
        return names
    must = [n for n in names if n in run.design.targets] + [names[0], names[-1]]
    picks = list(dict.fromkeys(must))
    spread = np.linspace(0, len(names) - 1, MAX_FLOOR_ROWS).round().astype(int)
    for k in spread:
        if len(picks) >= MAX_FLOOR_ROWS:
            break
        if names[k] not in picks:
            picks.append(names[k])
    return sorted(picks, key=lambda n: -_split(n)[1])


def floors_figure(run, path, quantity: str | None = None) -> Path:
    """``floors.png``: see :func:`build_floors_figure`; by default the acceleration in the
    frame the targets name (relative to the ground when one asks for it, else absolute)."""
    if quantity is None:
        relative = any(_split(n)[0] == "relative_acceleration" for n in run.floor_outputs)
        quantity = "relative_acceleration" if relative else "acceleration"
    return _finish(build_floors_figure(run, quantity), path)


def build_floors_figure(run, quantity: str = "acceleration"):
    """Target vs achieved and their difference for every floor, in time (left) and frequency."""
    rows = _floor_rows(run, quantity)
    if not rows:
        rows = _floor_rows(run, _split(run.floor_outputs[0])[0])
        quantity = _split(rows[0])[0]
    unit = QUANTITY_UNITS.get(quantity, "")
    t, y_cmd, y_load = _full_responses(run, rows)
    t_record_end = run.time_record[-1]
    f_max = _f_max(run)
    fig, axes = _subplots(len(rows), 2, figsize=(12, 1.9 * len(rows) + 1.2), squeeze=False,
                             sharex="col", gridspec_kw={"width_ratios": [1.6, 1]})
    for r, name in enumerate(rows):
        i = run.floor_outputs.index(name)
        first = r == 0
        ax = axes[r, 0]
        ax.plot(t, y_load[r], lw=0.8, color=TARGET_COLOR,
                label="target (under the load)" if first else None)
        ax.plot(t, y_cmd[r], lw=0.6, ls="--", color=ACHIEVED_COLOR,
                label="achieved (under the command)" if first else None)
        ax.plot(t, y_cmd[r] - y_load[r], lw=0.6, color=DIFF_COLOR,
                label="difference (achieved - target)" if first else None)
        _shade_preroll(ax, t[0], t_record_end, t[-1])
        target = " (target)" if name in run.design.targets else ""
        ax.set_ylabel(f"floor {_split(name)[1]}{target}\n[{unit}]")
        ax.grid(True, alpha=0.3)
        ax.set_xlim(t[0], t[-1])
        spec = axes[r, 1]
        _spectrum_panel(spec, run, i, f_max, label=first)
        spec.set_ylabel(f"amplitude [{unit}]")
        spec.grid(True, which="both", alpha=0.3)
    axes[-1, 0].set_xlabel("time [s] (pre-roll t < 0 and post-roll shaded)")
    axes[-1, 1].set_xlabel("frequency [Hz]")
    n_all = sum(1 for n in run.floor_outputs if _split(n)[0] == quantity)
    shown = "every floor" if len(rows) == n_all else f"{len(rows)} of {n_all} floors"
    from shakerdesign.model.plant import describe_quantity

    what = describe_quantity(quantity)
    fig.suptitle(f"{what[0].upper() + what[1:]}: target vs achieved, {shown}; spectra "
                 f"{AMPLITUDE_DEFINITION}", fontsize=11,
                 y=1.0 - 0.3 / fig.get_figheight())
    _legend_above(fig, [axes[0, 0], axes[0, 1]], ncol=5)
    _place(fig, left=1.05, top=0.75, hspace=0.12, wspace=0.2)
    return fig


def errors_figure(run, path) -> Path:
    """``errors.png``: see :func:`build_errors_figure`."""
    return _finish(build_errors_figure(run), path)


def build_errors_figure(run):
    """e_t, e_f and rel_rms per floor (log axis, plain labels), integer floor ticks."""
    from matplotlib.ticker import MaxNLocator

    from shakerdesign.model.plant import describe_quantity

    rows = run.errors.rows
    fig, axes = _subplots(1, 3, figsize=(11, 4.5), sharey=True)
    targets = [_split(n) for n in run.design.targets]
    titles = {"e_t": "e_t (Eq. 3.8) [-]", "e_f": "e_f (Eq. 3.9) [-]",
              "rel_rms": "relative RMS error [-]"}
    for ax, key in zip(axes, ("e_t", "e_f", "rel_rms"), strict=True):
        for q, marker in (("acceleration", "o"), ("displacement", "s")):
            sel = [r for r in rows if r["quantity"] == q]
            if not sel:
                continue
            floors = [r["floor"] for r in sel]
            vals = [r[key] if r[key] is not None and r[key] > 0 else np.nan for r in sel]
            ax.semilogx(vals, floors, marker=marker, ms=3, lw=0.8, label=describe_quantity(q))
        for k, (_q, fl) in enumerate(targets):
            ax.axhline(fl, color="tab:red", lw=0.7, ls=":",
                       label="target floor" if k == 0 else None)
        ax.set_xlabel(titles[key])
        _numbered_log_ticks(ax.xaxis)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("floor")
    axes[0].yaxis.set_major_locator(MaxNLocator(integer=True))
    fig.suptitle("Errors per floor against the response to the full, unfiltered load",
                 fontsize=11, y=0.99)
    _legend_above(fig, [axes[0]], ncol=3, y=0.94)
    _place(fig, left=0.7, top=0.8, wspace=0.08)
    return fig


def _refinement_figure(run, path) -> Path:

    return plot_refinement(run, path)


#: A run's figures by file name, in the order they are written and reported.
DESIGN_FIGURES = {
    "transfer_function.png": transfer_function_figure,
    "command.png": command_figure,
    "floors.png": floors_figure,
    "floors_displacement.png": lambda run, path: floors_figure(run, path, "displacement"),
    "errors.png": errors_figure,
    "refinement.png": _refinement_figure,
}


def design_figure_names(run) -> list[str]:
    """The figures ``run`` gets: all of :data:`DESIGN_FIGURES`, ``floors_displacement.png``
    only when displacements are reported, ``refinement.png`` only for a refined command."""
    names = list(DESIGN_FIGURES)
    if not any(_split(n)[0] == "displacement" for n in run.floor_outputs):
        names.remove("floors_displacement.png")
    refinement = getattr(run, "refinement", None)
    if not (refinement and refinement.get("refined")):
        names.remove("refinement.png")
    return names


def render_design_figures(run, out_dir, names=None) -> list[Path]:
    """Write the figures ``names`` (default :func:`design_figure_names`) of ``run`` into
    ``out_dir``; returns their paths in that order."""
    out = Path(out_dir)
    names = design_figure_names(run) if names is None else names
    return [DESIGN_FIGURES[name](run, out / name) for name in names]


def frontier_figure(result, path) -> Path:
    """Target error and exciter peaks (as fractions of the rig's limits) over record scales."""
    s = np.array([p.scale for p in result.points])
    fig, (ax1, ax2) = _subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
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
    keys = {lim.key: lim for lim in EXCITER_LIMITS}
    for limit, allowed in result.limits.items():
        if limit not in keys:
            continue
        peak_key, label = keys[limit].peak_key, keys[limit].label
        ax2.plot(s, [p.peaks.get(peak_key, np.nan) / allowed for p in result.points], "o-",
                 label=f"{label} / {allowed:g}")
    ax2.axhline(1.0, color="k", lw=0.8)
    ax2.set_ylabel("peak / rig limit (-)")
    ax2.set_xlabel(f"record scale: {result.scale_name} ({result.scale_unit})")
    ax2.legend(fontsize=8, loc="lower right")
    ax2.grid(alpha=0.3)
    _place(fig, left=0.85, top=0.4, hspace=0.08)
    return _finish(fig, path)


def plot_refinement(refined, path, *, before=None, target: str | None = None) -> Path:
    """Write a three-panel PNG of a refinement and return its path.

    Parameters
    ----------
    refined : DesignResult
        The refined run (from :func:`shakerdesign.pipeline.refinement.refine_run`).
    before : DesignResult, optional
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

    from shakerdesign.model.plant import parse_output

    d = refined.design
    before = refined.unrefined if before is None else before
    name = target or d.targets[0]
    floor, quantity = parse_output(name)
    row = refined.floor_outputs.index(f"{quantity}:{floor}")
    unit = {"acceleration": "m/s²", "relative_acceleration": "m/s²", "velocity": "m/s",
            "displacement": "m"}[quantity]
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
    for ax, lim in ((axes[1], limits.get("max_command")), (axes[2], limits.get(STROKE.key))):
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
