"""Shape quality (MPC, MPD, auto-MAC, MAC against a model), twins, mode statuses."""

from types import SimpleNamespace

import numpy as np

from shakerdesign.fe_update.quality import (
    assess_modes,
    mean_phase_deviation,
    merge_twins,
    modal_phase_collinearity,
)


def mode(f, shape, *, flags=(), n_stable=5, coherence=0.9, zeta=0.02):
    return SimpleNamespace(natural_freq_hz=f, damping_ratio=zeta, mode_shape=np.array(shape),
                           flags=list(flags), n_stable=n_stable, coherence=coherence)


def test_a_real_mode_has_mpc_1_and_mpd_0_a_rotated_one_too():
    psi = np.array([0.5, 1.0, -0.3]) * np.exp(1j * 0.7)
    assert modal_phase_collinearity(psi) == 1.0
    assert mean_phase_deviation(psi) < 1e-6


def test_a_complex_mode_has_low_mpc_and_large_mpd():
    psi = np.array([1.0, 1j, -1.0, -1j])
    assert modal_phase_collinearity(psi) < 1e-9
    assert mean_phase_deviation(psi) > 40


def test_twins_within_three_bandwidths_with_the_same_shape_merge_into_the_stabler():
    a = mode(2.00, [1.0, 0.5], n_stable=3)
    b = mode(2.04, [1.0, 0.51], n_stable=9)  # 2 % apart, 0.5 bandwidths
    c = mode(2.04 * 1.2, [1.0, 0.51])  # far: not a twin
    kept, notes = merge_twins([a, b, c], df=0.01)
    assert kept == [b, c] and len(notes) == 1 and "MAC 1.00" in notes[0]


def test_different_shapes_close_in_frequency_are_not_twins():
    kept, _ = merge_twins([mode(2.0, [1.0, 1.0]), mode(2.02, [1.0, -1.0])], df=0.01)
    assert len(kept) == 2


def test_a_peaks_only_mode_is_a_candidate_and_an_echo_shape_doubtful():
    modes = [mode(1.0, [0.5, 1.0]), mode(2.9, [1.0, 0.0], flags=["peaks only: no stable"]),
             mode(3.7, [0.5, 1.02])]
    q = assess_modes(modes, [None] * 3)
    assert q.status == ["mode", "candidate", "mode"] and q.n_counted == 2
    assert q.shape_doubts[0] == [] and "auto-MAC" in q.shape_doubts[2][0]


def test_against_a_model_the_mode_that_disagrees_with_its_own_model_mode_is_the_echo():
    model_shapes = np.array([[1.0, 1.0], [1.0, -1.0]]).T
    modes = [mode(1.0, [1.0, 1.0]), mode(3.0, [1.0, 0.95])]
    q = assess_modes(modes, [None, None], model_freq=[1.0, 3.0], model_shapes=model_shapes)
    assert q.model_mode == [1, 2]
    assert q.shape_doubts[0] == [] and len(q.shape_doubts[1]) == 2
