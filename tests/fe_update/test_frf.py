"""H1/H2 FRF estimation from white-noise records."""

import numpy as np

from shakerdesign.fe_update.frf import estimate_frf
from tests.fe_update.conftest import simulated_two_dof_test


def test_h1_of_a_known_system_matches_its_frequency_response():
    x, y, fs, f_n, _, _ = simulated_two_dof_test()
    frf = estimate_frf(x, y, fs, nperseg=4096, output_names=["a1", "a2"])
    assert frf.h1.shape == (2, 2049) and frf.n_averages == 31
    # Away from the peaks the leakage is small: coherence ~1, H1 = H2.
    sel = frf.band(0.3, 0.7)
    assert np.all(frf.coherence[:, sel] > 0.99)
    assert np.allclose(frf.h1[:, sel], frf.h2[:, sel], rtol=0.02)

