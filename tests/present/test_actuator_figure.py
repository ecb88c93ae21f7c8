"""actuator_fit.png: grey means outside the band, as on the design's figures."""

import numpy as np
import pytest
from scipy import signal

from shakerdesign.model.actuator import ActuatorFitOptions, fit_actuator
from shakerdesign.present import figures
from shakerdesign.present.actuator_figure import OUTSIDE_FIT_BAND, build_actuator_fit_figure


def _grey_spans(ax):
    """(x0, x1) of every grey shaded span on ``ax``."""
    spans = []
    for patch in ax.patches:
        if np.allclose(patch.get_facecolor()[:3], (0.498, 0.498, 0.498), atol=0.01):
            if hasattr(patch, "get_width"):  # a Rectangle (matplotlib >= 3.9)
                x = np.array([patch.get_x(), patch.get_x() + patch.get_width()])
            else:  # a Polygon
                x = np.asarray(patch.get_xy())[:, 0]
            spans.append((float(np.min(x)), float(np.max(x))))
    return spans


@pytest.mark.slow
def test_the_actuator_fit_shades_outside_its_band_in_the_design_figures_grey_with_a_legend():
    fs = 100.0
    volts = np.random.default_rng(0).standard_normal(8192)
    accel = signal.lfilter(*signal.butter(2, 15.0, fs=fs), volts)
    model, frf = fit_actuator(volts, accel, fs, ActuatorFitOptions(order=(2, 2)))
    fig = build_actuator_fit_figure(model, frf)
    lo, hi = model.band_hz
    for ax in fig.axes:
        spans = _grey_spans(ax)
        # below the band and above it, nothing inside: what the design figures shade grey
        assert len(spans) == 2, spans
        (a0, a1), (b0, b1) = sorted(spans)
        assert np.isclose(a1, lo) and np.isclose(b0, hi)
        assert a0 <= ax.get_xlim()[0] + 1e-12 and b1 >= ax.get_xlim()[1] - 1e-12
        for patch in ax.patches:
            assert patch.get_alpha() == figures.OUTSIDE_BAND["alpha"]
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert OUTSIDE_FIT_BAND in legend and "outside" in OUTSIDE_FIT_BAND
