"""Figures of the identification and the update (matplotlib, Agg, imported when drawing).

- :func:`plot_stabilisation`: the stabilisation diagram over the FRF sum, selected modes marked;
- :func:`plot_fit`: the fitted modal model over the measured FRFs (full band), the difference
  drawn;
- :func:`plot_mode_shapes`: the identified shapes against the floors, with their MAC matrix
  (auto-MAC, or against a reference model's modes);
- :func:`plot_identification`: |H1|, phase and coherence with the modes marked;
- :func:`plot_update`: initial, measured and updated shapes (the thesis's Fig. 3.21);
- :func:`plot_quality`: auto-MAC, MAC against a model, MPC / MPD / coherence / COV per mode.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.export.atomic import write_atomic
from shakerdesign.fe_update.baruch import UpdateResult
from shakerdesign.fe_update.estimates import ModalIdentification
from shakerdesign.fe_update.frf import FRFEstimate
from shakerdesign.fe_update.peaks import mode_indicator
from shakerdesign.fe_update.shapes import mac

__all__ = ["plot_stabilisation", "plot_fit", "plot_mode_shapes", "plot_identification",
           "plot_update", "plot_quality", "identification_figure_names",
           "render_identification_figures"]

_LABELS = {"o": ("new", "0.75", "."), "f": ("stable f", "tab:blue", "."),
           "d": ("stable f, ζ", "tab:cyan", "."), "v": ("stable f, shape", "tab:green", "."),
           "s": ("stable f, ζ, shape", "tab:red", "o")}


def _labels(ident: ModalIdentification) -> list[str]:
    """Each resonance's name in the figures: its number among the counted modes (as
    ``modes.json`` numbers them), or "candidate"."""
    counted = ident.counted
    return [f"mode {counted.index(k) + 1}" if k in counted else "candidate"
            for k in range(len(ident.modes))]


def _margins(fig, left: float, right: float, bottom: float, top: float, **space) -> None:
    """Fixed margins in inches (the labels' room), instead of ``tight_layout``, which measures
    every tick label and costs a third of the drawing; ``space``: ``wspace``, ``hspace``."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        **space)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> Path:
    """Write the figure atomically (no half-written file), replacing an earlier one."""
    path = Path(path)
    return write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110,
                                                      format=path.suffix.lstrip(".") or "png"),
                        force=True)


def plot_stabilisation(ident: ModalIdentification, frf: FRFEstimate, path) -> Path:
    """Poles of every order (by stability label) over the coherence-weighted FRF sum.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from shakerdesign.fe_update import identify_modes, simulated_test
    >>> frf = simulated_test.modal_frf([1.0, 2.5], [0.02, 0.02], [[0.5, 1.0], [1.0, -0.5]])
    >>> ident, folder = identify_modes(frf, f_range=(0.5, 4.0)), pathlib.Path(tempfile.mkdtemp())
    >>> plot_stabilisation(ident, frf, folder / "stabilisation.png").name
    'stabilisation.png'
    """
    plt = _pyplot()
    diagram = ident.diagram
    if diagram is None:
        raise InputError("plot_stabilisation: the identification has no stabilisation diagram "
                         "(method='peaks')")
    fig, ax = plt.subplots(figsize=(10, 5.5))
    for code, (label, colour, marker) in _LABELS.items():
        xs, ys = [], []
        for n, f, lab in zip(diagram.orders, diagram.freq_hz, diagram.label, strict=True):
            for fi, li in zip(f, lab, strict=True):
                if li == code:
                    xs.append(fi)
                    ys.append(n)
        ax.plot(xs, ys, marker, color=colour, ms=5 if code == "s" else 3,
                mfc="none" if code == "s" else colour, ls="none", label=label)
    for m in ident.modes:
        peaks_only = any("peaks" in f for f in m.flags)
        ax.axvline(m.natural_freq_hz, color="k", ls="--" if peaks_only else "-", lw=0.8)
        ax.annotate(f"{m.natural_freq_hz:.3f} Hz" + (" (peaks)" if peaks_only else ""),
                    (m.natural_freq_hz, 1.0), xycoords=("data", "axes fraction"), rotation=90,
                    fontsize=7, va="top", ha="right")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("model order")
    ax.set_xlim(*diagram.band_hz)
    twin = ax.twinx()
    sel = frf.band(*diagram.band_hz)
    twin.semilogy(frf.freq[sel], mode_indicator(frf)[sel], "k", lw=0.8, alpha=0.7)
    twin.set_ylabel(f"FRF sum sqrt(Σ γ²|H1|²) ({frf.input_name} → outputs)")
    ax.legend(fontsize=7, loc="lower right", ncol=3)
    ax.set_title(f"LSCF stabilisation diagram (tolerances f {100 * diagram.tol_freq:g} %, "
                 f"ζ {100 * diagram.tol_damping:g} %, MAC {diagram.tol_mac:g})")
    _margins(fig, 0.75, 0.85, 0.55, 0.4)
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_fit(ident: ModalIdentification, frf: FRFEstimate, path) -> Path:
    """Measured |H1| of every output, the fitted modal model and |measured − fitted|.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from shakerdesign.fe_update import identify_modes, simulated_test
    >>> frf = simulated_test.modal_frf([1.0, 2.5], [0.02, 0.02], [[0.5, 1.0], [1.0, -0.5]])
    >>> ident, folder = identify_modes(frf, f_range=(0.5, 4.0)), pathlib.Path(tempfile.mkdtemp())
    >>> plot_fit(ident, frf, folder / "frf_fit.png").name
    'frf_fit.png'
    """
    plt = _pyplot()
    if ident.fit is None or ident.band_hz is None:
        raise InputError("plot_fit: the identification has no fitted model (method='peaks')")
    sel = frf.band(*ident.band_hz) & (frf.freq > 0)
    f = frf.freq[sel]
    rows = [frf.output_names.index(n) for n in ident.output_names]
    model = ident.fit.evaluate(f)
    n = len(rows)
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.9 * n + 1), sharex=True, squeeze=False)
    for k, (ax, i) in enumerate(zip(axes[:, 0], rows, strict=True)):
        ax.semilogy(f, np.abs(frf.h1[i, sel]), "k", lw=0.8, label="measured H1")
        ax.semilogy(f, np.abs(model[k]), "r", lw=1.0, label="fitted model")
        ax.semilogy(f, np.abs(frf.h1[i, sel] - model[k]), color="tab:orange", lw=0.6,
                    label="|measured − fitted|")
        for m in ident.modes:
            ax.axvline(m.natural_freq_hz, color="0.6", ls=":", lw=0.7)
        ax.set_ylabel(f"{ident.output_names[k]}\n|H1| (-)", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="lower right", ncol=3)
    axes[-1, 0].set_xlabel("frequency (Hz)")
    fig.suptitle(f"LSFD model over the measured FRFs, {ident.band_hz[0]:.2f}-"
                 f"{ident.band_hz[1]:.2f} Hz (residual {ident.modes[0].fit_residual:.3f})"
                 if ident.modes else "LSFD model over the measured FRFs", fontsize=9)
    _margins(fig, 0.95, 0.2, 0.5, 0.4, hspace=0.12)
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_mode_shapes(ident: ModalIdentification, path, reference: np.ndarray | None = None,
                     reference_label: str = "model") -> Path:
    """Shapes against the floors (integer ticks) and a MAC matrix panel.

    Without ``reference``: the auto-MAC of the identified shapes (off-diagonal terms show how
    distinct the modes are). With ``reference`` (n_dofs, m) mode shapes of a model on the same
    DOFs: MAC(identified, reference), and the reference shapes drawn too.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from shakerdesign.fe_update import identify_modes, simulated_test
    >>> frf = simulated_test.modal_frf([1.0, 2.5], [0.02, 0.02], [[0.5, 1.0], [1.0, -0.5]])
    >>> ident, folder = identify_modes(frf, f_range=(0.5, 4.0)), pathlib.Path(tempfile.mkdtemp())
    >>> plot_mode_shapes(ident, folder / "mode_shapes.png").name
    'mode_shapes.png'
    """
    plt = _pyplot()
    shapes = np.column_stack([md.mode_shape for md in ident.modes])  # candidates too, named
    names = _labels(ident)
    m = shapes.shape[1]
    floors = np.asarray(ident.dofs, dtype=float)
    fig, axes = plt.subplots(1, m + 1, figsize=(2.1 * m + 3.6, 4.2),
                             gridspec_kw={"width_ratios": [1] * m + [1.6]})
    ref = None if reference is None else np.asarray(reference, dtype=float)
    for k in range(m):
        ax = axes[k]
        phi = shapes[:, k] / np.max(np.abs(shapes[:, k]))
        ax.plot(np.concatenate([[0.0], phi]), np.concatenate([[0.0], floors]), "k-o", ms=4,
                label="identified")
        if ref is not None and k < ref.shape[1]:
            r = ref[:, k] / np.max(np.abs(ref[:, k]))
            r = r * np.sign(r @ phi or 1.0)
            ax.plot(np.concatenate([[0.0], r]), np.concatenate([[0.0], floors]), "b--x",
                    ms=4, label=reference_label)
        ax.axvline(0, color="0.7", lw=0.6)
        ax.set_xlim(-1.15, 1.15)
        ax.set_yticks(np.arange(0, int(floors.max()) + 1))
        ax.set_title(f"{names[k]}\n{ident.modes[k].natural_freq_hz:.3f} Hz", fontsize=8)
        ax.set_xlabel("shape (-)", fontsize=8)
    axes[0].set_ylabel("floor")
    axes[0].legend(fontsize=6, loc="upper left")
    mat = mac(shapes, ref if ref is not None else shapes)
    ax = axes[-1]
    im = ax.imshow(mat, vmin=0, vmax=1, cmap="viridis", origin="lower")
    for (i, j), v in np.ndenumerate(mat):
        ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=6,
                color="w" if v < 0.6 else "k")
    ax.set_xticks(range(mat.shape[1]), [str(j + 1) for j in range(mat.shape[1])] if ref
                  is not None else [nm.replace("mode ", "").replace("candidate", "cand.")
                                    for nm in names])
    short = [nm.replace("mode ", "").replace("candidate", "cand.") for nm in names]
    ax.set_yticks(range(mat.shape[0]), short)
    ax.set_xlabel(f"{reference_label} mode" if ref is not None else "identified mode")
    ax.set_ylabel("identified mode")
    ax.set_title("MAC (-)", fontsize=8)
    fig.colorbar(im, ax=ax, fraction=0.046)
    _margins(fig, 0.55, 0.5, 0.55, 0.5, wspace=0.45)
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_identification(spectra, ident: ModalIdentification, path) -> Path:
    """|H1|, phase and coherence of every output with the identified frequencies marked.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from shakerdesign.fe_update import identify_modes, simulated_test
    >>> frf = simulated_test.modal_frf([1.0, 2.5], [0.02, 0.02], [[0.5, 1.0], [1.0, -0.5]])
    >>> ident, folder = identify_modes(frf, f_range=(0.5, 4.0)), pathlib.Path(tempfile.mkdtemp())
    >>> plot_identification(frf, ident, folder / "frf_coherence.png").name
    'frf_coherence.png'
    """
    plt = _pyplot()
    frf = spectra.frf() if hasattr(spectra, "frf") else spectra
    fmax = (ident.band_hz[1] if ident.band_hz else max(m.band_hz[1] for m in ident.modes))
    sel = (frf.freq > 0) & (frf.freq <= fmax)
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for i, name in enumerate(frf.output_names):
        ax[0].semilogy(frf.freq[sel], np.abs(frf.h1[i, sel]), lw=0.9, label=name)
        ax[1].plot(frf.freq[sel], np.degrees(np.angle(frf.h1[i, sel])), lw=0.7)
        ax[2].plot(frf.freq[sel], frf.coherence[i, sel], lw=0.7)
    for name, m in zip(_labels(ident), ident.modes, strict=True):
        for a in ax:
            a.axvline(m.natural_freq_hz, color="k", ls=":", lw=0.8)
        short = name.replace("mode ", "").replace("candidate", "c")
        ax[0].annotate(f"{short}: {m.natural_freq_hz:.3f} Hz\n"
                       f"ζ={100 * m.damping_ratio:.2f}%",
                       (m.natural_freq_hz, 1.0), xycoords=("data", "axes fraction"),
                       fontsize=7, va="top", ha="left")
    ax[0].set_ylabel(f"|H1| ({frf.input_name} → floor) (-)")
    ax[0].legend(fontsize=7, loc="lower right")
    ax[1].set_ylabel("phase (deg)")
    ax[2].set_ylabel("coherence (-)")
    ax[2].set_xlabel("frequency (Hz)")
    ax[2].set_ylim(0, 1.02)
    fig.suptitle(f"H1 FRFs, nperseg={frf.nperseg}, {frf.n_averages} averages")
    _margins(fig, 0.85, 0.2, 0.5, 0.4, hspace=0.1)
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_update(result: UpdateResult, path) -> Path:
    """Mode shapes of the initial, measured and updated models (the thesis's Fig. 3.21).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> import scipy.linalg as sla
    >>> from shakerdesign.fe_update.baruch import update_model
    >>> M = np.diag([1000.0, 1000.0])
    >>> K = np.array([[2.0, -1.0], [-1.0, 1.0]]) * 1e6
    >>> w2, phi = sla.eigh(1.1 * K, M)
    >>> result = update_model(K, M, phi, np.sqrt(w2) / (2 * np.pi))
    >>> plot_update(result, Path(tempfile.mkdtemp()) / "mode_shapes.png").name
    'mode_shapes.png'
    """
    plt = _pyplot()
    m = result.modes_used
    n = result.M.shape[0]
    levels = np.arange(0, n + 1)

    def prep(phi):
        return np.concatenate([[0.0], phi / np.max(np.abs(phi))])

    fig, axes = plt.subplots(1, m, figsize=(2.4 * m + 1, 4.2), sharey=True, squeeze=False)
    i0 = result.matched_initial or list(range(m))
    i1 = result.matched_updated or list(range(m))
    for k, ax in enumerate(axes[0]):
        ax.plot(prep(result.mode_shapes_initial[:, i0[k]]), levels, "b--o", ms=3,
                label="initial")
        ax.plot(prep(result.mode_shapes_measured[:, k]), levels, "ko", ms=5, mfc="none",
                label="measured")
        ax.plot(prep(result.mode_shapes_updated[:, i1[k]]), levels, "r-x", ms=4,
                label="updated")
        ax.axvline(0, color="0.7", lw=0.6)
        ax.set_title(f"measured {result.natural_freq_hz_measured[k]:.3f} Hz\nupdated mode "
                     f"{i1[k] + 1}, MAC {result.mac[k, k]:.3f}", fontsize=8)
        ax.set_xlim(-1.15, 1.15)
        ax.set_xlabel("shape (-)", fontsize=8)
    axes[0][0].set_yticks(levels)
    axes[0][0].set_ylabel("floor")
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_quality(ident: ModalIdentification, path) -> Path:
    """The reviewer's page: auto-MAC, MAC against the model (when given), and per mode the
    MPC, MPD, coherence at the peak and the bootstrap COVs, candidates and doubtful shapes
    marked."""
    q = ident.quality
    if q is None or not ident.modes:
        raise InputError("plot_quality: the identification has no quality assessment")
    plt = _pyplot()
    n = len(ident.modes)
    labels = [f"{nm.replace('mode ', '').replace('candidate', 'cand.')}\n"
              f"{m.natural_freq_hz:.2f} Hz" for nm, m in zip(_labels(ident), ident.modes,
                                                              strict=True)]
    panels = 2 if q.model_mac is not None else 1
    fig, axes = plt.subplots(1, panels + 1, figsize=(4.2 * (panels + 1), 4.2),
                             gridspec_kw={"width_ratios": [1] * panels + [1.4]})
    mats = [("auto-MAC", q.auto_mac, labels)]
    if q.model_mac is not None:
        mats.append(("MAC vs model", q.model_mac,
                     [f"model {j + 1}" for j in range(q.model_mac.shape[1])]))
    for ax, (title, mat, xl) in zip(axes, mats, strict=False):
        im = ax.imshow(mat, vmin=0, vmax=1, cmap="viridis")
        for (i, j), v in np.ndenumerate(mat):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7,
                    color="w" if v < 0.6 else "k")
        ax.set_xticks(range(mat.shape[1]), xl, fontsize=7)
        ax.set_yticks(range(n), labels, fontsize=7)
        ax.set_title(title)
    fig.colorbar(im, ax=axes[len(mats) - 1], fraction=0.046)
    ax = axes[len(mats)]
    x = np.arange(n)
    width = 0.2
    cov_f = np.array([m.freq_cov for m in ident.modes]) * 10  # x10: one axis for all
    cov_s = np.array([m.shape_cov for m in ident.modes])
    coh = np.array([m.coherence for m in ident.modes])
    ax.bar(x - 1.5 * width, q.mpc, width, label="MPC")
    ax.bar(x - 0.5 * width, q.mpd_deg / 90.0, width, label="MPD / 90°")
    ax.bar(x + 0.5 * width, np.nan_to_num(coh), width, label="coherence at peak")
    ax.bar(x + 1.5 * width, np.nan_to_num(cov_s), width, label="shape COV")
    ax.plot(x, np.nan_to_num(cov_f), "kD", label="freq. COV × 10")
    for k, st in enumerate(q.status):
        note = "candidate" if st == "candidate" else ("shape doubtful" if q.shape_doubts[k]
                                                      else "")
        if note:
            ax.text(k, 1.03, note, ha="center", fontsize=7, color="tab:red")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(0, 1.45)
    ax.set_title(f"per mode ({q.n_counted} counted)")
    ax.legend(fontsize=7, loc="upper center", ncol=3)
    _margins(fig, 0.85, 0.2, 0.65, 0.35, wspace=0.45)
    return _save(fig, path)


#: An identification's figures, in the order ``identify`` lists them, each drawn from the run
#: (:class:`~shakerdesign.fe_update.identify.IdentifyRun`) into a path.
IDENTIFICATION_FIGURES = {
    "frf_coherence.png": lambda run, path: plot_identification(
        run.spectra if run.spectra is not None else run.frf, run.ident, path),
    "stabilisation.png": lambda run, path: plot_stabilisation(run.ident, run.frf, path),
    "frf_fit.png": lambda run, path: plot_fit(run.ident, run.frf, path),
    "mode_shapes.png": lambda run, path: plot_mode_shapes(run.ident, path),
    "quality.png": lambda run, path: plot_quality(run.ident, path),
}


def identification_figure_names(run) -> list[str]:
    """The figures ``run`` (an ``IdentifyRun``) gets: the FRFs and coherence always; the
    stabilisation diagram and the fit with a diagram; the shapes with modes; the quality page
    with its assessment."""
    ident = run.ident
    names = ["frf_coherence.png"]
    if ident.diagram is not None and ident.modes:
        names += ["stabilisation.png", "frf_fit.png"]
    if ident.modes:
        names.append("mode_shapes.png")
    if ident.modes and ident.quality is not None:
        names.append("quality.png")
    return names


def render_identification_figures(run, out_dir, names=None) -> list[Path]:
    """Write the figures ``names`` (default :func:`identification_figure_names`) of ``run``
    into ``out_dir`` (here, or in a figure worker); their paths in that order.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from shakerdesign.fe_update.identify import IdentifyOptions, identify_test
    >>> from shakerdesign.fe_update.simulated_test import modal_frf
    >>> frf = modal_frf([1.0], [0.02], [[1.0]])
    >>> run = identify_test(frf, IdentifyOptions(f_range=(0.5, 4.0), method="peaks"))
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> [p.name for p in render_identification_figures(run, folder)]
    ['frf_coherence.png', 'mode_shapes.png']
    """
    out = Path(out_dir)
    names = identification_figure_names(run) if names is None else names
    return [IDENTIFICATION_FIGURES[name](run, out / name) for name in names]
