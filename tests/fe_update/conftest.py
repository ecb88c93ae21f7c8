"""Shared cases of the fe_update tests: a simulated two-DOF test and the tower's identification."""

import numpy as np
import pytest
import scipy.linalg as sla

from shakerdesign.fe_update.frf import lowpass, segment_spectra
from shakerdesign.fe_update.identify import identify_modes
from shakerdesign.fe_update.testdata import read_tower5_whitenoise
from tests.conftest import shared


def simulated_two_dof_test(seed=0, fs=50.0, n=2**16):
    """White noise through a 2-DOF model (f = 1 and ~2.6 Hz, zeta 2 %), accelerance outputs."""
    from scipy import signal

    M = np.diag([1.0, 1.0])
    K = np.array([[2.0, -1.0], [-1.0, 1.0]]) * (2 * np.pi) ** 2 / 0.381966
    lam, phi = sla.eigh(K, M)
    zeta = 0.02
    C = M @ phi @ np.diag(2 * zeta * np.sqrt(lam)) @ phi.T @ M
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-K, -C]])
    B = np.array([[0.0], [0.0], [0.0], [1.0]])  # force on DOF 2
    Cy = np.hstack([-K, -C])
    D = np.array([[0.0], [1.0]])
    sysd = signal.cont2discrete((A, B, Cy, D), 1 / fs, method="bilinear")
    rng = np.random.default_rng(seed)
    u = rng.normal(size=n)
    _, y, _ = signal.dlsim(sysd[:4] + (1 / fs,), u)
    return u, y.T, fs, np.sqrt(lam) / (2 * np.pi), phi, zeta



@pytest.fixture(scope="session")
def tower_ident():
    rec = read_tower5_whitenoise(shared("tower5", "whitenoise_01.dat"))
    floors = [f"floor{i}" for i in range(1, 6)]
    x = lowpass(rec.channel("hmd"), rec.fs, 8.0)
    y = lowpass(np.vstack([rec.channel(n) for n in floors]), rec.fs, 8.0)
    sp = segment_spectra(x, y, rec.fs, nperseg=8192, output_names=floors)
    # The peak-picking path (the LSCF cross-check) on the real record; LSCF: test_identify_lscf.
    return identify_modes(sp, method="peaks", f_range=(0.15, 8.0), n_bootstrap=10)
