"""Figures of a hybrid test: interface tracking, floors against the reference, stability.

matplotlib (Agg) is imported inside each function; each figure is written to ``path`` and its
path returned. Axes carry the quantity and its unit; margins are fixed (one draw a figure).
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _unit(design) -> str:
    return "m/s²" if design.partition.reference == "acceleration" else "m"


def tracking_figure(result, path) -> Path:
    """The reference against the measured interface motion, and their difference."""
    plt = _plt()
    rec = result.record
    t = rec.time
    r = rec.output("reference")
    y = rec.true_motion
    q = result.design.partition.reference
    u = _unit(result.design)
    fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    ax[0].plot(t, r, lw=0.9, label="reference (numerical substructure)")
    ax[0].plot(t, y, lw=0.7, ls="--", label="measured (transfer system)")
    ax[0].set_ylabel(f"interface {q} ({u})")
    ax[0].legend(loc="upper right", fontsize=8)
    tr = result.criteria.get("tracking")
    title = "interface tracking"
    if tr:
        title += (f": delay {tr['delay_ms']:.3g} ms, nRMS {tr['nrms_pct']:.3g} %, peak "
                  f"{tr['peak_pct']:.3g} %")
    ax[0].set_title(title, fontsize=10)
    ax[1].plot(t, y - r, lw=0.7, color="C3")
    ax[1].set_ylabel(f"measured − reference ({u})")
    ax[1].set_xlabel("time (s)")
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.1, top=0.93, hspace=0.25)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def floors_figure(result, path) -> Path:
    """Every floor's absolute acceleration in the rehearsal against the monolithic reference,
    with the difference."""
    plt = _plt()
    t = result.time
    floors = result.floors
    m = result.design.partition.model
    fig, axes = plt.subplots(len(floors), 1, figsize=(9, 1.7 * len(floors) + 0.8),
                             sharex=True, squeeze=False)
    rows = {r["floor"]: r for r in result.criteria.get("floors", [])}
    for i, f in enumerate(floors):
        ax = axes[i, 0]
        ref = result.reference.acceleration[m.index(f)]
        hyb = result.hybrid_acceleration[i]
        ax.plot(t, ref, lw=0.9, label="monolithic reference")
        ax.plot(t, hyb, lw=0.7, ls="--", label="rehearsal")
        ax.plot(t, hyb - ref, lw=0.6, color="C3", label="difference")
        err = rows.get(int(f))
        lab = f"floor {f}" + (f": nRMS {err['acceleration_nrms_pct']:.3g} %" if err else "")
        ax.set_ylabel("accel. (m/s²)", fontsize=8)
        ax.set_title(lab, fontsize=9, loc="left")
        if i == 0:
            ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("time (s)")
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.07, top=0.95, hspace=0.5)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def stability_figure(design, path, sweep=None) -> Path:
    """Closed-loop poles (z-plane), the compensated transfer system's magnitude and phase
    error, and (with ``sweep``) the spectral radius against extra delay."""
    plt = _plt()
    n = 3 if sweep is None else 4
    fig, ax = plt.subplots(1, n, figsize=(4.0 * n, 3.8))
    z = design.stability.poles_z
    th = np.linspace(0, 2 * np.pi, 400)
    ax[0].plot(np.cos(th), np.sin(th), color="0.6", lw=0.8)
    ax[0].plot(z.real, z.imag, "x", ms=5)
    ax[0].set_aspect("equal")
    ax[0].set_xlabel("Re z")
    ax[0].set_ylabel("Im z")
    st = design.stability
    ax[0].set_title(f"closed-loop poles, ρ = {st.spectral_radius:.5f}", fontsize=9)
    f, h = design.freq_hz, design.compensated
    ax[1].plot(f, 20 * np.log10(np.abs(h)))
    ax[1].set_xlabel("frequency (Hz)")
    ax[1].set_ylabel("|measured / reference| (dB)")
    ax[1].set_title(f"compensated transfer system ({design.compensator.kind})", fontsize=9)
    ax[2].plot(f, np.degrees(np.angle(h)))
    ax[2].axhline(5, color="0.6", ls=":")
    ax[2].axhline(-5, color="0.6", ls=":")
    ax[2].set_xlabel("frequency (Hz)")
    ax[2].set_ylabel("phase error (deg)")
    dm = "> searched" if st.delay_margin_s is None else f"{1e3 * st.delay_margin_s:.3g} ms"
    ax[2].set_title(f"delay margin {dm}" if st.stable else "unstable loop", fontsize=9)
    if sweep is not None:
        d = np.array([row["extra_delay_s"] for row in sweep]) * 1e3
        rho = np.array([row["spectral_radius"] for row in sweep])
        ax[3].plot(d, rho, "o-", ms=3)
        ax[3].axhline(1.0, color="C3", lw=0.8)
        ax[3].set_xlabel("extra delay (ms)")
        ax[3].set_ylabel("spectral radius (-)")
        ax[3].set_title("delay sweep", fontsize=9)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.14, top=0.9, wspace=0.35)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _rows_html(d: dict, prefix: str = "") -> str:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out.append(_rows_html(v, f"{prefix}{k}."))
        elif isinstance(v, float):
            out.append(f"<tr><td>{html.escape(prefix + k)}</td><td>{v:.6g}</td></tr>")
        elif isinstance(v, (int, str, bool)) or v is None:
            out.append(f"<tr><td>{html.escape(prefix + k)}</td><td>{html.escape(str(v))}"
                       "</td></tr>")
    return "".join(out)


def report_html(summary: dict, figures) -> str:
    """A self-contained page: the run's numbers, the floors' errors and the figures."""
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>"
             f"{html.escape(str(summary.get('name', 'hybrid test')))}</title><style>"
             "body{font-family:sans-serif;max-width:1100px;margin:auto}"
             "td{padding:1px 8px;border-bottom:1px solid #ddd}</style></head><body>",
             f"<h1>{html.escape(str(summary.get('name', 'hybrid test')))}</h1>"]
    for sec in ("partition", "compensator", "stability", "rehearsal", "tracking", "drift",
                "compensation"):
        if isinstance(summary.get(sec), dict):
            parts.append(f"<h2>{sec}</h2><table>{_rows_html(summary[sec])}</table>")
    floors = summary.get("floors") or []
    if floors:
        keys = list(floors[0])
        parts.append("<h2>floors against the monolithic reference (%)</h2><table><tr>"
                     + "".join(f"<th>{html.escape(k)}</th>" for k in keys) + "</tr>")
        for row in floors:
            parts.append("<tr>" + "".join(
                f"<td>{row[k]:.4g}</td>" if isinstance(row[k], float) else f"<td>{row[k]}</td>"
                for k in keys) + "</tr>")
        parts.append("</table>")
    for fig in figures:
        data = base64.b64encode(Path(fig).read_bytes()).decode()
        parts.append(f"<h3>{html.escape(Path(fig).stem)}</h3>"
                     f"<img src='data:image/png;base64,{data}' style='max-width:100%'>")
    parts.append("</body></html>")
    return "".join(parts)
