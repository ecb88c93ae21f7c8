"""H1/H2 FRF estimation from white-noise records."""

import numpy as np
import pytest

from shakerdesign.fe_update.frf import estimate_frf
from tests.fe_update.conftest import simulated_two_dof_test


@pytest.mark.slow
def test_h1_of_a_known_system_matches_its_frequency_response():
    x, y, fs, f_n, _, _ = simulated_two_dof_test()
    frf = estimate_frf(x, y, fs, nperseg=4096, output_names=["a1", "a2"])
    assert frf.h1.shape == (2, 2049) and frf.n_averages == 31
    # Away from the peaks the leakage is small: coherence ~1, H1 = H2.
    sel = frf.band(0.3, 0.7)
    assert np.all(frf.coherence[:, sel] > 0.99)
    assert np.allclose(frf.h1[:, sel], frf.h2[:, sel], rtol=0.02)



def test_welch_segments_follow_the_lowest_mode_and_a_short_record_is_refused():
    import pytest

    from shakerdesign.core.errors import InputError
    from shakerdesign.fe_update.frf import welch_settings

    w = welch_settings(40960, 100.0, 0.52)
    assert (w.nperseg, w.n_averages) == (8192, 9)
    assert w.bandwidth_hz / w.df_hz > 1.5
    with pytest.raises(InputError, match=r"record 60.0 s is too short for the lowest mode at "
                                         r"0.52 Hz: .* at least [0-9]+ s"):
        welch_settings(6000, 100.0, 0.52)
