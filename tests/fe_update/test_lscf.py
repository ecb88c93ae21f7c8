"""LSCF identification: the estimator on exact data, the automatic selection, the tower's test."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.frf import FRFEstimate
from shakerdesign.fe_update.identify import identify_modes
from shakerdesign.fe_update.lscf import frf_weights, lsfd_residues
from shakerdesign.fe_update.rational import levy_sk
from shakerdesign.fe_update.stabilisation import (
    Candidate,
    LSCFSettings,
    merge_twins,
    select_modes,
    stabilisation_diagram,
)
from tests.conftest import shared

FREQ = np.linspace(0.2, 6.0, 600)
F_N = np.array([0.8, 2.1, 4.3])
ZETA = np.array([0.02, 0.03, 0.015])
POLES = -ZETA * 2 * np.pi * F_N + 1j * 2 * np.pi * F_N * np.sqrt(1 - ZETA**2)
RESIDUES = np.array([[1.0, 0.5, -0.3], [0.8, -0.7, 0.6], [0.3, -0.9, -0.9]]) * (1 + 0.05j)


def exact_frf(freq=FREQ):
    """Three modes in pole-residue form (outputs x modes residues), no noise."""
    s = 2j * np.pi * freq
    return (RESIDUES @ (1 / (s[None, :] - POLES[:, None]))
            + np.conj(RESIDUES) @ (1 / (s[None, :] - np.conj(POLES)[:, None])))


def test_lscf_poles_converge_to_the_exact_poles_as_the_order_grows():
    h = exact_frf()
    sd = stabilisation_diagram(FREQ, h, 1 / np.abs(h), orders=[10, 20])
    lam = sd.poles[1]
    f = np.abs(lam) / (2 * np.pi)
    j = [int(np.argmin(np.abs(f - fn))) for fn in F_N]
    # The z-domain model approximates the s-domain modes; at order 20 (measured 5e-8 in
    # frequency, 1.3e-6 in damping) the physical poles are exact to far below any test's noise.
    np.testing.assert_allclose(f[j], F_N, rtol=1e-6)
    np.testing.assert_allclose(-lam[j].real / np.abs(lam[j]), ZETA, rtol=1e-5)


def test_lsfd_recovers_the_residues_of_the_true_poles_to_round_off():
    h = exact_frf()
    fit = lsfd_residues(FREQ, h, np.ones(h.shape), POLES)
    np.testing.assert_allclose(fit.residues, RESIDUES, atol=1e-12)
    np.testing.assert_allclose(fit.evaluate(FREQ), h, rtol=1e-10)


def test_automatic_selection_keeps_exactly_the_three_modes_of_exact_data():
    h = exact_frf()
    frf = FRFEstimate(freq=FREQ, h1=h, h2=h, coherence=np.full(h.shape, 0.99), nperseg=1200,
                      n_averages=30, output_names=["a", "b", "c"])
    modes, _, diagram, _ = select_modes(frf, (0.2, 6.0), LSCFSettings(max_modes=3))
    np.testing.assert_allclose([m.freq_hz for m in modes], F_N, rtol=1e-7)
    np.testing.assert_allclose([m.damping_ratio for m in modes], ZETA, rtol=1e-5)
    assert all(m.n_stable >= 0.8 * len(diagram.orders) for m in modes)


def test_two_close_poles_with_the_same_shape_are_merged_into_the_more_stable_one():
    shape = np.array([0.3, 0.6, 0.8, 0.95, 1.0])
    other = np.array([0.7, 1.0, 0.4, -0.4, -0.6])

    def cand(f, z, n, phi):
        return Candidate(freq_hz=f, damping_ratio=z, pole=0j, order=20, n_stable=n, shape=phi)

    # 1.70 and 1.73 Hz at 3 % damping: 0.03 Hz apart, 0.3 half-power bandwidths (0.10 Hz).
    a, b, c = cand(1.73, 0.03, 20, shape), cand(1.70, 0.03, 9, shape * 1.1), cand(1.75, 0.03,
                                                                                 12, other)
    kept, merged = merge_twins([a, b, c], LSCFSettings())
    assert kept == [a, c] and merged == [b]
    assert "merged into 1.7300 Hz (MAC 1.00" in b.reason
    # The same shape 3.1 bandwidths away (0.31 Hz at 1.73 Hz, 3 %) is a mode of its own.
    far = cand(1.73 + 0.32, 0.03, 9, shape)
    assert merge_twins([a, far], LSCFSettings())[1] == []


def test_frf_weights_are_the_inverse_random_error_of_h1():
    # sigma(H1) = sqrt((1 - g2) / (2 n g2)) |H| (Bendat & Piersol): g2 = 0.5, n = 8, |H| = 2
    # gives sigma = 0.5, weight 2; g2 = 1 is capped at 0.995; zero coherence weighs nothing.
    w = frf_weights(np.array([[0.5, 1.0, 0.0]]), np.array([[2.0, 1.0j, 3.0]]), 8)
    np.testing.assert_allclose(w, [[2.0, np.sqrt(16 * 0.995 / 0.005), 0.0]], rtol=1e-12)


def test_levy_sk_fits_an_exact_common_denominator_response():
    s = 2j * np.pi * FREQ / 4.0
    a = np.poly(np.array([-0.05 + 1j, -0.05 - 1j]))
    b = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, -3.0]])
    h = np.array([np.polyval(bi, s) for bi in b]) / np.polyval(a, s)
    b_fit, a_fit = levy_sk(s, h, np.ones(h.shape), 2, 2, sk_iterations=3)
    np.testing.assert_allclose(a_fit, a.real, atol=1e-10)
    np.testing.assert_allclose(b_fit, b, atol=1e-10)


def test_unknown_identification_method_is_refused():
    h = exact_frf()
    frf = FRFEstimate(freq=FREQ, h1=h, h2=h, coherence=np.ones(h.shape), nperseg=1200,
                      n_averages=1)
    with pytest.raises(InputError, match="expected 'lscf' or 'peaks'"):
        identify_modes(frf, method="polymax")


# ------------------------------------------------------------------ the tower (real data) ---
@pytest.fixture(scope="module")
def tower_run():
    from shakerdesign.fe_update.identify import IdentifyOptions, identify_test
    from shakerdesign.fe_update.testdata import read_tower5_whitenoise

    rec = read_tower5_whitenoise(shared("tower5", "whitenoise_01.dat"))
    return identify_test(rec, IdentifyOptions(input_name="hmd",
                                              outputs=[f"floor{i}" for i in range(1, 6)],
                                              lowpass_hz=8.0, f_range=(0.15, 8.0),
                                              n_bootstrap=20))


def test_whitenoise_01_first_three_modes_within_1_percent_of_table_3_5(tower_run):
    ident = tower_run.ident
    assert len(ident.modes) == 5 and len(ident.counted_modes) == 4
    # Thesis Table 3.5, measured: 0.525, 1.758, 2.94 Hz. Measured here: 0.5266, 1.7583 (LSCF),
    # 2.9404 Hz (peaks: this resonance has no stable LSCF pole in this record: a candidate,
    # reported apart and not among the counted modes' frequencies).
    np.testing.assert_allclose(ident.natural_freq_hz[:2], [0.525, 1.758], rtol=0.01)
    (cand,) = ident.candidate_modes
    assert cand.natural_freq_hz == pytest.approx(2.94, rel=0.01)
    assert cand.flags and "peaks" in cand.flags[0]
    assert not np.any(np.abs(ident.natural_freq_hz - 2.94) < 0.1)
    assert any("2.94" in line and "no stable LSCF pole" in line for line in ident.cross_check)


def test_whitenoise_01_all_five_modes_within_1_percent_with_damping_and_cov(tower_run):
    ident = tower_run.ident
    # Table 3.5 (measured/updated): 0.5249, 1.7578, 2.95, 3.67, 5.38 Hz; the 2.95 Hz one is
    # this record's candidate (its own test above), the four others are counted.
    np.testing.assert_allclose(ident.natural_freq_hz, [0.5249, 1.7578, 3.67, 5.38], rtol=0.01)
    np.testing.assert_allclose([m.natural_freq_hz for m in ident.modes],
                               [0.5249, 1.7578, 2.95, 3.67, 5.38], rtol=0.01)
    for m in ident.modes:
        assert 0.005 < m.damping_ratio < 0.06
        assert 0 < m.freq_cov < 0.02 and 0 < m.damping_cov < 1.0
    # The two well-excited modes have nearly real shapes (measured complexity 0.007, 0.12); the
    # weak 4th and 5th are more complex (0.40, 0.22), which the update's default set weighs.
    lscf = [m for m in ident.modes if m.method == "lscf"]
    assert len(lscf) == 4 and lscf[0].complexity < 0.05 and lscf[1].complexity < 0.2
    # Coherence-weighted relative misfit of the LSFD model over 0.15-8 Hz (measured 0.37).
    assert all(m.fit_residual < 0.5 for m in lscf)


def test_whitenoise_01_rejects_the_poles_that_do_not_stabilise(tower_run):
    rejected = tower_run.ident.rejected
    # The 1.2 and 6.1 Hz pole groups are stable in too few orders to be modes of this test.
    assert any(abs(c.freq_hz - 1.2) < 0.05 and "orders" in c.reason for c in rejected)
    assert any(abs(c.freq_hz - 6.13) < 0.05 for c in rejected)
