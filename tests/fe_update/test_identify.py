"""Modal identification from segment spectra: a known system and the tower."""

import numpy as np
import pytest

from shakerdesign.fe_update.frf import segment_spectra
from shakerdesign.fe_update.identify import identify_modes
from shakerdesign.fe_update.shapes import mac
from tests.fe_update.conftest import simulated_two_dof_test


@pytest.mark.slow
def test_identification_recovers_frequencies_damping_and_shapes_of_a_known_system():
    x, y, fs, f_n, phi, zeta = simulated_two_dof_test()
    sp = segment_spectra(x, y, fs, nperseg=4096)
    ident = identify_modes(sp, n_modes=2, f_range=(0.3, 5.0), n_bootstrap=8)
    # The bilinear discretisation maps f to (fs / pi) atan(pi f / fs) (0.9 % lower at 2.6 Hz).
    f_digital = fs / np.pi * np.arctan(np.pi * f_n / fs)
    assert np.allclose(ident.natural_freq_hz, f_digital, rtol=0.002)
    # Hann-window leakage biases damping up by a few % of its value at this resolution.
    assert np.allclose(ident.damping_ratio, zeta, rtol=0.15)
    assert np.all(np.diag(mac(ident.mode_shapes, phi)) > 0.999)
    assert all(0 < m.freq_cov < 0.01 for m in ident.modes)


def test_tower5_first_three_frequencies_within_3_percent_of_the_thesis(tower_ident):
    assert np.allclose(tower_ident.natural_freq_hz[:3], [0.52, 1.7578, 2.94], rtol=0.03)
    assert all(np.isfinite(m.damping_cov) and np.isfinite(m.fit_residual)
               for m in tower_ident.modes)

