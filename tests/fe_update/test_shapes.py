"""Mode-shape correlation (MAC)."""

import numpy as np

from shakerdesign.fe_update.shapes import mac


def test_mac_is_one_for_parallel_and_zero_for_orthogonal_shapes():
    a = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    b = np.array([[-2.0, 0.0], [-4.0, 0.0], [0.0, 5.0]])
    assert np.allclose(mac(a, b), np.eye(2))

