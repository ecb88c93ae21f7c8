"""Partitions: the substructures add up to the whole (Eqs. 2.3-2.8) and Eq. 2.10's interface
force drives the numerical substructure exactly as the whole structure moves it."""

import numpy as np
import pytest
import scipy.signal as ss

from shakerdesign.core.errors import InputError
from shakerdesign.hybrid.substructure import drift_partition, table_partition
from shakerdesign.hybrid.thesis import five_story_model
from shakerdesign.model.building import BuildingModel, shear_building


def test_table_partition_adds_up_to_the_whole_model():
    m = five_story_model()
    p = table_partition(m, 3)
    assert p.numerical.floors == (1, 2, 3) and p.experimental_floors == (4, 5)
    assert p.experimental_mass_kg == pytest.approx(7.14)
    K = np.zeros((5, 5))
    K[:3, :3] = p.numerical.K
    K[3:, 3:] = p.K_E
    k4 = m.K[3, 3] - m.K[4, 4]  # the storey joining the experimental part to the interface
    K[2, 2] += k4
    K[2, 3] = K[3, 2] = -k4
    np.testing.assert_allclose(K, m.K, rtol=1e-12)


def test_eq_2_10_force_reproduces_the_numerical_floors():
    """Whole model under a ground motion; i = -sum m_E y''_E fed to Eqs. 2.11-2.15."""
    m = five_story_model()
    p = table_partition(m, 3)
    n = 5
    Minv = np.linalg.inv(m.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ m.K, -Minv @ m.C]])
    B = np.concatenate([np.zeros(n), -np.ones(n)])[:, None]
    Ca = np.hstack([-Minv @ m.K, -Minv @ m.C])
    t = np.arange(0, 10, 0.001)
    g = np.sin(2 * np.pi * 1.1 * t) * np.exp(-0.2 * t)
    _, _, xw = ss.lsim((A, B, np.eye(2 * n), np.zeros((2 * n, 1))), g, t)
    acc = xw @ Ca.T
    i = -(acc[:, 3] * m.M[3, 3] + acc[:, 4] * m.M[4, 4])
    An, Bn, Cn, Dn = p.numerical.state_space()
    _, yn, _ = ss.lsim((An, Bn, Cn, Dn), np.column_stack([i, g]), t)
    # i is sampled every 1 ms and taken linear between samples: an error of order
    # (w dt)^2 / 12 = 4e-4 at the top mode (10.9 Hz); 1e-3 of the peak bounds it
    np.testing.assert_allclose(yn[:, :3], xw[:, :3], atol=1e-3 * np.abs(xw[:, :3]).max())
    np.testing.assert_allclose(yn[:, 6:9], acc[:, :3], atol=1e-3 * np.abs(acc).max())


def test_a_partition_that_does_not_fit_is_refused():
    m = five_story_model()
    with pytest.raises(InputError, match="zero mass"):
        table_partition(m, 5)
    # a spring from floor 5 to the ground: the experimental part is not on the table alone
    K = m.K.copy()
    K[4, 4] += 100.0
    tied = BuildingModel(m.M, K, m.C)
    with pytest.raises(InputError, match="does not fit"):
        table_partition(tied, 3)


def test_drift_partition_locates_the_damper_force():
    m = shear_building([1.0, 1.0, 1.0], [1e3, 1e3, 1e3])
    m = m.with_damping(1e-3 * m.K)
    assert drift_partition(m, 2).numerical.h.tolist() == [1.0, -1.0, 0.0]
    assert drift_partition(m, 1).numerical.h.tolist() == [-1.0, 0.0, 0.0]
