"""Peak picking: the half-power damping."""

import numpy as np

from shakerdesign.fe_update.peaks import half_power


def test_half_power_of_an_sdof_magnitude_gives_its_damping():
    f = np.linspace(0.5, 1.5, 4001)
    r = f / 1.0
    mag = 1 / np.sqrt((1 - r**2) ** 2 + (2 * 0.02 * r) ** 2)
    f_n, z = half_power(f, mag, int(np.argmax(mag)))
    assert abs(f_n - 1.0) < 1e-3 and abs(z - 0.02) < 5e-4

