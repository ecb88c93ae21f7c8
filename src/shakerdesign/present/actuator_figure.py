"""``actuator_fit.png``: the HMD actuator's measured and fitted inverse FRF (thesis Fig. 3.25).

Magnitude, phase and coherence against frequency; grey shades what lies outside the fitted band
(the band the compensator is fitted over), as it shades what lies outside the band limit on the
design's figures (:func:`~shakerdesign.present.figures.shade_outside_band`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shakerdesign.present.figures import _figure, _finish, shade_outside_band

#: The legend entry of the grey shading.
OUTSIDE_FIT_BAND = "outside the fitted band (not compensated)"


def build_actuator_fit_figure(model, frf):
    """Measured 1/H1 against the fitted inverse and 1/G_fit, the coherence below (a Figure).

    Parameters are the :func:`~shakerdesign.model.actuator.fit_actuator` pair: the
    :class:`~shakerdesign.model.actuator.ActuatorModel` and the FRF it was fitted on.
    """
    freq = frf.freq[1:]
    h = frf.h1[0, 1:]
    coh = frf.coherence[0, 1:]
    show = freq <= min(frf.fs / 2, 3 * model.band_hz[1])
    freq, h, coh = freq[show], h[show], coh[show]
    fig = _figure(figsize=(7, 8))
    axes = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2, 1]})
    fits = [("fitted inverse (direct)", model.inverse_measured, "C1"),
            ("1 / G_fit (compensator)", model.inverse, "C2")]
    axes[0].loglog(freq, 1 / np.abs(h), "k--", lw=1, label="measured 1/H1")
    axes[1].semilogx(freq, np.degrees(np.angle(1 / h)), "k--", lw=1, label="measured")
    for label, fit, color in fits:
        if fit is None:
            continue
        hf = fit(freq)
        axes[0].loglog(freq, np.abs(hf), color=color, lw=1.2, label=label)
        axes[1].semilogx(freq, np.degrees(np.angle(hf)), color=color, lw=1.2)
    axes[2].semilogx(freq, coh, "k", lw=1)
    axes[2].set_xlim(freq[0], freq[-1])
    lo, hi = model.band_hz
    for k, ax in enumerate(axes):
        shade_outside_band(ax, lo, hi, OUTSIDE_FIT_BAND if k == 0 else None)
        ax.grid(True, which="both", lw=0.3)
    axes[0].set_ylabel("|V / A| [V/(m/s$^2$)]")
    axes[1].set_ylabel("phase [deg]")
    axes[1].set_ylim(-200, 200)
    axes[2].set_ylabel("coherence")
    axes[2].set_ylim(0, 1.05)
    axes[2].set_xlabel("frequency [Hz]")
    inv = model.inverse_measured
    axes[0].set_title(
        f"HMD inverse transfer function (cf. thesis Fig. 3.25); band {lo:g}-{hi:g} Hz\n"
        f"fitted inverse {inv.order[0]}/{inv.order[1]}: {inv.mag_err_db_rms:.2f} dB, "
        f"{inv.phase_err_deg_rms:.1f} deg rms", fontsize=9)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def actuator_fit_figure(model, frf, path) -> Path:
    """``actuator_fit.png`` (:func:`build_actuator_fit_figure`), written atomically."""
    return _finish(build_actuator_fit_figure(model, frf), path)
