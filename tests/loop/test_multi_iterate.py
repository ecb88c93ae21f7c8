"""The multi-input H1 estimate and the pseudo-inverse update of several exciters' drives."""

import numpy as np
import pytest
import scipy.fft as sfft

from shakerdesign.loop.multi_iterate import (
    MultiLoopContext,
    estimate_h1_mimo,
    mimo_correction,
)


def _fir_plays(rng, n=256, taps=12, plays=2):
    """Two-input, two-output FIR system and ``plays`` independent random drives, each
    followed by ``taps`` zeros so the whole response lies within the record."""
    h = rng.standard_normal((2, 2, taps)) * np.exp(-np.arange(taps) / 4.0)
    drives, responses = [], []
    for _ in range(plays):
        x = np.zeros((2, n))
        x[:, : n - taps] = rng.standard_normal((2, n - taps))
        y = np.array([sum(np.convolve(h[p, e], x[e])[:n] for e in range(2)) for p in range(2)])
        drives.append(x)
        responses.append(y)
    return h, drives, responses


def test_h1_recovers_a_noiseless_two_by_two_system_to_round_off():
    rng = np.random.default_rng(3)
    h, drives, responses = _fir_plays(rng)
    nfft = 512
    est = estimate_h1_mimo(drives, responses, nfft, smooth_bins=1)
    exact = sfft.rfft(h, nfft, axis=-1)
    # two independent drives determine the 2x2 matrix at every bin; only round-off remains
    assert np.max(np.abs(est.h1 - exact)) < 1e-10 * np.max(np.abs(exact))
    assert np.min(est.coherence) > 1 - 1e-9


def test_h1_of_a_constant_system_is_exact_with_bin_averaging_too():
    rng = np.random.default_rng(4)
    H = np.array([[1.0, -0.5], [0.3, 2.0]])
    drives = [rng.standard_normal((2, 200))]
    est = estimate_h1_mimo(drives, [H @ drives[0]], 400, smooth_bins=5)
    np.testing.assert_allclose(est.h1[:, :, 3:-3].real, H[:, :, None] * np.ones((1, 1, 195)),
                               atol=1e-10)


def test_coherent_drives_leave_sxx_singular():
    # one load seen through two filters: rank one at every bin, whatever the averaging
    rng = np.random.default_rng(5)
    a = rng.standard_normal(300)
    x = np.vstack([a, 0.5 * a])
    est = estimate_h1_mimo([x], [x], 600, smooth_bins=5)
    assert np.median(est.condition) > 1e12


def _context(n_t, n_e, nf, weights=None):
    """A loop context with unit filters and scales: only what the update reads."""
    nfft = 2 * (nf - 1)
    one = np.ones(nf)
    return MultiLoopContext(
        run=None, labels=[f"x{e}" for e in range(n_e)], exciters=[],
        targets=[f"{p + 1}:acceleration" for p in range(n_t)],
        weights=np.ones(n_t) if weights is None else np.asarray(weights, float),
        reference=np.zeros((n_t, nfft)), floors=[], full=np.zeros((n_t, 1)), nfft=nfft,
        omega=np.linspace(0, 1, nf), gain_filter=one, exciter_gain=np.ones((n_e, nf)),
        scales=np.ones(n_e), env=np.ones(nfft), model_frf=np.zeros((n_t, n_e, nf)))


def test_update_inverts_a_square_frf_exactly():
    rng = np.random.default_rng(6)
    nf = 9
    H = rng.standard_normal((2, 2, nf)) + 1j * rng.standard_normal((2, 2, nf))
    V = rng.standard_normal((2, nf)) + 1j * rng.standard_normal((2, nf))
    E = np.einsum("pef,ef->pf", H, V)
    dU = mimo_correction(_context(2, 2, nf), H, E, np.ones(nf))
    np.testing.assert_allclose(dU, V, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("weights", [None, [1.0, 4.0, 0.5]])
def test_update_is_the_weighted_least_squares_step_of_a_rectangular_frf(weights):
    rng = np.random.default_rng(7)
    nf = 7
    H = rng.standard_normal((3, 2, nf)) + 1j * rng.standard_normal((3, 2, nf))
    E = rng.standard_normal((3, nf)) + 1j * rng.standard_normal((3, nf))
    ctx = _context(3, 2, nf, weights)
    dU = mimo_correction(ctx, H, E, 0.5 * np.ones(nf))
    # the normal equations H^H W (H dU/alpha - E) = 0 at every bin
    r = np.einsum("pef,ef->pf", H, dU / 0.5) - E
    normal = np.einsum("pef,p,pf->ef", H.conj(), ctx.weights, r)
    assert np.max(np.abs(normal)) < 1e-10 * np.max(np.abs(E))
