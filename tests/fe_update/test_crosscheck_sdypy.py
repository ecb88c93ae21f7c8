"""The project's LSCF against an independent one (sdypy-EMA, a test-only dependency).

Both estimators get the same H1 FRFs (the project's Welch segments, 0.15-8 Hz); sdypy-EMA
fits its own stabilisation diagram (orders to 60, its default 0.1 % / 5 % stability criteria)
without the coherence weights and the project's selection, and picks the stable pole nearest
each of the project's frequencies.

Tolerances: natural frequencies 1 % (the resolution df = 0.0122 Hz is 0.7 % of 1.76 Hz and the
two fits weight the bins differently); damping a factor 1.5 (damping of modes 1.5-2 bins wide
is resolution-limited and the unweighted fit of sdypy-EMA lets the noisy bins between modes
pull it).
"""

import warnings

import numpy as np
import pytest

from shakerdesign.fe_update.identify import IdentifyOptions, identify_test, load_test
from shakerdesign.fe_update.simulated_test import known_modes, simulate_whitenoise_test
from shakerdesign.model.tower5 import tower5_model
from tests.conftest import shared

EMA = pytest.importorskip("sdypy.EMA", reason="sdypy-EMA (the dev extra) is not installed")

FREQ_TOL = 0.01
DAMPING_FACTOR = 1.5
FLOORS = [f"floor{i}" for i in range(1, 6)]


def sdypy_poles(frf, freq_guess):
    """sdypy-EMA's LSCF poles nearest the given frequencies (0 where it has no stable pole)."""
    sel = (frf.freq >= 0.15) & (frf.freq <= 8.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = EMA.Model(frf=frf.h1[:, sel], freq=frf.freq[sel], lower=0.15, upper=8.0,
                          pol_order_high=60, frf_form="accelerance")
        model.get_poles(show_progress=False)
        model.select_closest_poles(list(freq_guess), f_window=0.05)
    # It returns the poles it found in increasing frequency, zeros for the guesses it found
    # none near: pair each guess with the nearest found pole within 2 %.
    f_all = np.asarray(model.nat_freq, dtype=float)
    z_all = np.asarray(model.nat_xi, dtype=float)
    f, z = np.zeros(len(freq_guess)), np.zeros(len(freq_guess))
    for k, g in enumerate(freq_guess):
        j = int(np.argmin(np.abs(f_all - g)))
        if abs(f_all[j] - g) <= 0.02 * g:
            f[k], z[k] = f_all[j], z_all[j]
    return f, z


def identify(record, **kw):
    opts = IdentifyOptions(input_name="hmd", outputs=FLOORS, lowpass_hz=8.0,
                           f_range=(0.15, 8.0), n_bootstrap=0, **kw)
    return identify_test(record, opts)


# the cross-check make test runs (about a second); the whitenoise_01 one runs with the slow cases
def test_simulated_test_poles_agree_with_sdypy_ema():
    model = tower5_model()
    truth = known_modes(model)
    run = identify(simulate_whitenoise_test(model, seed=3))
    ours_f, ours_z = run.ident.natural_freq_hz, run.ident.damping_ratio
    f, z = sdypy_poles(run.frf, ours_f)
    found = f > 0
    # sdypy-EMA finds the three upper modes; its unweighted diagram over 0.15-8 Hz does not
    # meet its own stability criteria (0.1 % in frequency between orders) at the two lowest,
    # whose half-power bands span 1.7 and 5.8 bins: there the project's coherence-weighted
    # diagram is the one that is stable (and right: within 1 % of the truth, below).
    assert np.count_nonzero(found[2:]) == 3
    np.testing.assert_allclose(f[found], ours_f[found], rtol=FREQ_TOL)
    ratio = z[found] / ours_z[found]
    assert np.all((ratio > 1 / DAMPING_FACTOR) & (ratio < DAMPING_FACTOR)), ratio
    # And both are near the truth.
    np.testing.assert_allclose(ours_f, truth.natural_freq_hz, rtol=FREQ_TOL)


@pytest.fixture(scope="module")
def tower_run():
    record, _ = load_test(shared("tower5", "whitenoise_01.dat"), preset="tower5-whitenoise")
    return identify(record)


@pytest.mark.slow
def test_whitenoise_01_poles_agree_with_sdypy_ema_where_both_see_a_stable_mode(tower_run):
    ident = tower_run.ident
    # every pole the project reports, the candidate included (natural_freq_hz: counted only)
    ours_f = np.array([m.natural_freq_hz for m in ident.modes])
    ours_z = np.array([m.damping_ratio for m in ident.modes])
    status = ident.quality.status
    f, z = sdypy_poles(tower_run.frf, ours_f)
    by_mode = {round(float(a), 2): (float(b), float(c)) for a, b, c in zip(ours_f, f, z,
                                                                           strict=True)}
    # Modes 2 (1.76 Hz) and 5 (5.37 Hz): both estimators agree.
    for k in (1, 4):
        assert f[k] == pytest.approx(ours_f[k], rel=FREQ_TOL)
        assert 1 / DAMPING_FACTOR < z[k] / ours_z[k] < DAMPING_FACTOR
    # Mode 4 (3.68 Hz): the frequency agrees (0.4 %), the damping does not (0.7 % there, 2.1 %
    # here): the mode has the shape of mode 2 (auto-MAC 0.96, MAC 0.05 with the model's mode
    # 4), its pole is weak in the composite FRF and the project's bootstrap COV of its damping
    # is about 30 %; the project flags its shape doubtful and the update uses its frequency
    # only. The damping of this mode is not resolved by this record.
    assert f[3] == pytest.approx(ours_f[3], rel=FREQ_TOL)
    assert any("shape doubtful" in fl for fl in ident.modes[3].flags)
    # Mode 3 (2.94 Hz): neither finds a stable pole there (sdypy-EMA returns none within
    # 0.05 Hz); the project reports the peak as a candidate, not a mode.
    assert status[2] == "candidate" and f[2] == 0.0
    # Mode 1 (0.53 Hz): the project's coherence-weighted diagram is stable there; sdypy-EMA's
    # unweighted one is not within its 0.1 % frequency criterion at 1.7 bins per half-power
    # band. Frequencies agree where it finds one.
    if f[0] > 0:
        assert f[0] == pytest.approx(ours_f[0], rel=FREQ_TOL)
    assert len(by_mode) == 5
