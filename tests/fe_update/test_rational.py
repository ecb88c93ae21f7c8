"""Rational-fraction band fits."""

import numpy as np

from shakerdesign.fe_update.rational import fit_rational_fraction


def test_rational_fraction_fit_is_exact_on_noise_free_sdof_data():
    f = np.linspace(0.8, 1.2, 200)
    s = 2j * np.pi * f
    wn, z = 2 * np.pi, 0.03
    h = np.vstack([1.0, -0.5])[:, :1] * (s**2 / (s**2 + 2 * z * wn * s + wn**2))
    fit = fit_rational_fraction(f, h)
    pole = fit.poles[np.argmax(fit.poles.imag)]
    assert abs(abs(pole) - wn) < 1e-8 * wn and abs(-pole.real / abs(pole) - z) < 1e-8

