"""FE model updating: test-data readers, FRF estimation, modal identification, Baruch update."""

import json

import numpy as np
import pytest
import scipy.linalg as sla

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.baruch import (
    baruch_update,
    berman_nagy_mass_update,
    orthogonalize_modes,
    update_model,
)
from shakerdesign.fe_update.frf import estimate_frf, segment_spectra
from shakerdesign.fe_update.identify import identify_modes
from shakerdesign.fe_update.modes_file import read_modes_file
from shakerdesign.fe_update.peaks import half_power
from shakerdesign.fe_update.rational import fit_rational_fraction
from shakerdesign.fe_update.shapes import mac
from shakerdesign.fe_update.testdata import read_test_data, read_tower5_whitenoise
from tests.conftest import shared


def random_model(n, seed):
    """A random stable model: diagonal positive masses, a positive-definite K."""
    rng = np.random.default_rng(seed)
    M = np.diag(rng.uniform(1e3, 2e4, n))
    A = rng.normal(size=(n, n))
    K = A @ A.T * 1e6 + n * 1e6 * np.eye(n)
    return M, K


# ---------------------------------------------------------------- Baruch (property tests) ---
@pytest.mark.parametrize("n,m,seed", [(3, 1, 1), (5, 3, 2), (8, 4, 3), (12, 12, 4), (20, 7, 5)])
def test_baruch_reproduces_measured_modes_exactly_and_stays_symmetric(n, m, seed):
    M, K_a = random_model(n, seed)
    rng = np.random.default_rng(100 + seed)
    # "Measured" modes: the model's own lowest modes perturbed, frequencies shifted by +-10 %.
    lam, phi = sla.eigh(K_a, M)
    phi_m = phi[:, :m] + 0.05 * rng.normal(size=(n, m)) * np.abs(phi[:, :m]).max(0)
    f_m = np.sqrt(lam[:m]) / (2 * np.pi) * rng.uniform(0.9, 1.1, m)
    K = baruch_update(K_a, M, phi_m, f_m)
    Phi = orthogonalize_modes(phi_m, M)
    Lam = np.diag((2 * np.pi * f_m) ** 2)
    # Eq. 3.12: K Phi = M Phi Lambda, to round-off relative to the size of the terms.
    assert np.linalg.norm(K @ Phi - M @ Phi @ Lam) <= 1e-9 * np.linalg.norm(M @ Phi @ Lam)
    assert np.allclose(Phi.T @ M @ Phi, np.eye(m), atol=1e-12)
    assert np.array_equal(K, K.T)  # Eq. 3.13, exactly


@pytest.mark.parametrize("n,m,seed", [(4, 2, 11), (6, 6, 12), (10, 3, 13)])
def test_baruch_returns_K_unchanged_for_the_models_own_modes(n, m, seed):
    M, K_a = random_model(n, seed)
    lam, phi = sla.eigh(K_a, M)
    rng = np.random.default_rng(seed)
    # Any scaling of the model's own modes: Eq. 3.15 restores the mass normalisation.
    phi_m = phi[:, :m] * rng.uniform(0.1, 10, m)
    K = baruch_update(K_a, M, phi_m, np.sqrt(lam[:m]) / (2 * np.pi))
    assert np.linalg.norm(K - K_a) <= 1e-10 * np.linalg.norm(K_a)


def test_baruch_with_fewer_modes_keeps_the_measured_frequencies_as_eigenvalues():
    M, K_a = random_model(6, 21)
    lam, phi = sla.eigh(K_a, M)
    f_m = np.sqrt(lam[:2]) / (2 * np.pi) * np.array([1.05, 0.97])
    K = baruch_update(K_a, M, phi[:, :2], f_m)
    f = np.sqrt(sla.eigh(K, M, eigvals_only=True)) / (2 * np.pi)
    assert all(np.min(np.abs(f - fm)) <= 1e-9 * fm for fm in f_m)


def test_orthogonalize_modes_is_mass_orthonormal_and_minimal_for_orthogonal_input():
    M, K = random_model(5, 31)
    _, phi = sla.eigh(K, M)
    assert np.allclose(orthogonalize_modes(phi[:, :3] * 3.0, M), phi[:, :3], atol=1e-12)


def test_berman_nagy_mass_makes_measured_modes_orthonormal():
    M, K = random_model(6, 41)
    rng = np.random.default_rng(41)
    _, phi = sla.eigh(K, M)
    phi_m = phi[:, :3] + 0.02 * rng.normal(size=(6, 3)) * np.abs(phi[:, :3]).max(0)
    phi_m /= np.sqrt(np.einsum("ij,ik,kj->j", phi_m, M, phi_m))
    M_u = berman_nagy_mass_update(M, phi_m)
    assert np.allclose(phi_m.T @ M_u @ phi_m, np.eye(3), atol=1e-10)
    assert np.array_equal(M_u, M_u.T)
    result = update_model(K, M, phi_m, [1.0, 2.0, 3.0], method="berman-nagy")
    assert np.allclose(result.natural_freq_hz_updated[:3], [1.0, 2.0, 3.0], rtol=1e-9)


def test_baruch_rejects_a_shape_with_the_wrong_number_of_dofs():
    M, K = random_model(4, 1)
    with pytest.raises(InputError, match="3 DOFs; the model has 4"):
        baruch_update(K, M, np.ones((3, 1)), [1.0])


def test_mac_is_one_for_parallel_and_zero_for_orthogonal_shapes():
    a = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    b = np.array([[-2.0, 0.0], [-4.0, 0.0], [0.0, 5.0]])
    assert np.allclose(mac(a, b), np.eye(2))


# ----------------------------------------------------------------- FRF and identification ---
def simulated_test(seed=0, fs=50.0, n=2**16):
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


def test_h1_of_a_known_system_matches_its_frequency_response():
    x, y, fs, f_n, _, _ = simulated_test()
    frf = estimate_frf(x, y, fs, nperseg=4096, output_names=["a1", "a2"])
    assert frf.h1.shape == (2, 2049) and frf.n_averages == 31
    # Away from the peaks the leakage is small: coherence ~1, H1 = H2.
    sel = frf.band(0.3, 0.7)
    assert np.all(frf.coherence[:, sel] > 0.99)
    assert np.allclose(frf.h1[:, sel], frf.h2[:, sel], rtol=0.02)


def test_identification_recovers_frequencies_damping_and_shapes_of_a_known_system():
    x, y, fs, f_n, phi, zeta = simulated_test()
    sp = segment_spectra(x, y, fs, nperseg=4096)
    ident = identify_modes(sp, n_modes=2, f_range=(0.3, 5.0), n_bootstrap=8)
    # The bilinear discretisation maps f to (fs / pi) atan(pi f / fs) (0.9 % lower at 2.6 Hz).
    f_digital = fs / np.pi * np.arctan(np.pi * f_n / fs)
    assert np.allclose(ident.natural_freq_hz, f_digital, rtol=0.002)
    # Hann-window leakage biases damping up by a few % of its value at this resolution.
    assert np.allclose(ident.damping_ratio, zeta, rtol=0.15)
    assert np.all(np.diag(mac(ident.mode_shapes, phi)) > 0.999)
    assert all(0 < m.freq_cov < 0.01 for m in ident.modes)


def test_half_power_of_an_sdof_magnitude_gives_its_damping():
    f = np.linspace(0.5, 1.5, 4001)
    r = f / 1.0
    mag = 1 / np.sqrt((1 - r**2) ** 2 + (2 * 0.02 * r) ** 2)
    f_n, z = half_power(f, mag, int(np.argmax(mag)))
    assert abs(f_n - 1.0) < 1e-3 and abs(z - 0.02) < 5e-4


def test_rational_fraction_fit_is_exact_on_noise_free_sdof_data():
    f = np.linspace(0.8, 1.2, 200)
    s = 2j * np.pi * f
    wn, z = 2 * np.pi, 0.03
    h = np.vstack([1.0, -0.5])[:, :1] * (s**2 / (s**2 + 2 * z * wn * s + wn**2))
    fit = fit_rational_fraction(f, h)
    pole = fit.poles[np.argmax(fit.poles.imag)]
    assert abs(abs(pole) - wn) < 1e-8 * wn and abs(-pole.real / abs(pole) - z) < 1e-8


# -------------------------------------------------------------------------------- readers ---
def test_read_test_data_scales_named_columns(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_text("t,a,b\n0,1,2\n1,3,4\n2,5,6\n")
    rec = read_test_data(path, fs=10.0, skip_header=1,
                         columns={"acc": (1, 9.8, "m/s^2"), "v": (2, 1.0, "V")})
    assert rec.channels == ["acc", "v"] and rec.units == ["m/s^2", "V"]
    assert np.allclose(rec.channel("acc"), [9.8, 29.4, 49.0])
    with pytest.raises(InputError, match="column 7"):
        read_test_data(path, fs=10.0, skip_header=1, columns={"x": (7, 1.0, "V")})


def test_read_test_data_from_hdf5_group(tmp_path):
    import h5py

    path = tmp_path / "rec.h5"
    with h5py.File(path, "w") as h5:
        g = h5.create_group("test")
        g.attrs["fs"] = 100.0
        g["hmd"] = np.arange(4.0)
        g["floor1"] = np.ones(4)
    rec = read_test_data(f"{path}:/test", fs=None, columns={"hmd": ("hmd", 2.0, "m/s^2")})
    assert rec.fs == 100.0 and np.allclose(rec.channel("hmd"), [0, 2, 4, 6])


def test_tower5_preset_applies_the_authors_factors_and_floor_order():
    path = shared("tower5", "whitenoise_01.dat")
    rec = read_tower5_whitenoise(path)
    raw = np.loadtxt(path, max_rows=5)
    assert rec.fs == 100.0 and rec.n_samples == 40960
    assert np.allclose(rec.channel("floor5")[:5], -9.8 * raw[:, 2])
    assert np.allclose(rec.channel("floor1")[:5], 2.0 * raw[:, 4])
    assert np.allclose(rec.channel("floor3")[:5], raw[:, 6])


# ------------------------------------------------------------------------- modes.json ---
def test_modes_file_validation_names_file_and_key(tmp_path):
    path = tmp_path / "modes.json"
    path.write_text(json.dumps({"natural_freq_hz": [0.5, -1.0], "mode_shapes": [[1, 2], [1, 0]]}))
    with pytest.raises(InputError, match=r"modes.json: 'natural_freq_hz'\[1\] is -1.0"):
        read_modes_file(path, n_dofs=2)
    path.write_text(json.dumps({"natural_freq_hz": [0.5], "mode_shapes": [[1, 2, 3]]}))
    with pytest.raises(InputError, match=r"'mode_shapes'\[0\] has 3 values; the model has 2"):
        read_modes_file(path, n_dofs=2)
    path.write_text(json.dumps({"natural_freq_hz": [0.5], "mode_shapes": [[1, None]]}))
    with pytest.raises(InputError, match="non-finite"):
        read_modes_file(path, n_dofs=2)


# ------------------------------------------------------------------ the tower (real data) ---
@pytest.fixture(scope="module")
def tower_ident():
    rec = read_tower5_whitenoise(shared("tower5", "whitenoise_01.dat"))
    floors = [f"floor{i}" for i in range(1, 6)]
    from shakerdesign.fe_update.frf import lowpass

    x = lowpass(rec.channel("hmd"), rec.fs, 8.0)
    y = lowpass(np.vstack([rec.channel(n) for n in floors]), rec.fs, 8.0)
    sp = segment_spectra(x, y, rec.fs, nperseg=8192, output_names=floors)
    # The peak-picking path (the LSCF cross-check) on the real record; LSCF: test_identify_lscf.
    return identify_modes(sp, method="peaks", f_range=(0.15, 8.0), n_bootstrap=10)


def test_tower5_first_three_frequencies_within_3_percent_of_the_thesis(tower_ident):
    assert np.allclose(tower_ident.natural_freq_hz[:3], [0.52, 1.7578, 2.94], rtol=0.03)
    assert all(np.isfinite(m.damping_cov) and np.isfinite(m.fit_residual)
               for m in tower_ident.modes)


def test_tower5_baruch_update_reproduces_measured_modes(tower_ident):
    M_a = np.loadtxt(shared("tower5", "initial_M.txt"))
    K_a = np.loadtxt(shared("tower5", "initial_K.txt"))
    f_m = tower_ident.natural_freq_hz[:3]
    res = update_model(K_a, M_a, tower_ident.mode_shapes[:, :3], f_m)
    assert np.array_equal(res.K, res.K.T)
    assert np.allclose(res.natural_freq_hz_updated[:3], f_m, rtol=1e-6)
    assert np.allclose(res.natural_freq_hz_initial, [0.5023, 1.5626, 2.7405, 3.9108, 4.8309],
                       rtol=2e-4)
    assert np.all(np.diag(res.mac) >= 0.95)
