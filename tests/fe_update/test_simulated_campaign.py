"""30 simulated white-noise tests of the built-in tower with the features of real records.

Each test: the HMD on floor 5, 4, 3 or 2 (so that some modes are barely driven: the
participation of mode 3 from floor 2 is 0.06, of mode 4 from floor 3 0.12), a stiffness that
drifts by 0, 1 or 2 % at mid-record (each resonance splits into two peaks up to 1 % apart), a
dead channel in every third test, a channel with 70 % noise in every other (its coherence
below 0.5 between the modes), 5 % sensor noise elsewhere.

The specification: no spurious mode in any test (a counted mode farther than 3 % from every
true one; candidates are reported, not counted); every mode whose participation is at least
:data:`MIN_PARTICIPATION` found; frequency errors within 1.5 % and damping errors within
50 % (mode 1, resolution-limited) and 25 % (the others) of the record-average truth (the
drifted record's average frequency is f (1 + sqrt(1 + drift)) / 2). The full 30 are marked
slow (about 90 s); three run always.
"""

import numpy as np
import pytest

from shakerdesign.fe_update.simulated_test import (
    WhiteNoiseTest,
    identify_simulated_test,
    known_modes,
)
from shakerdesign.model.tower5 import tower5_model

MIN_PARTICIPATION = 0.1
FREQ_TOL = 0.015
# Damping: the first mode's half-power band spans 1.7 bins (df = 0.0122 Hz), where the Hann
# window's leakage biases the damping up by up to half its value; the others span 6-20 bins.
DAMPING_TOL = np.array([0.5, 0.25, 0.25, 0.25, 0.25])
FLOORS = (5, 4, 3, 2)
DRIFTS = (0.0, 0.01, 0.02)


def case(seed: int) -> dict:
    dead = [f"{seed % 5 + 1}:acceleration"] if seed % 3 == 0 else []
    noisy = {f"{(seed + 2) % 5 + 1}:acceleration": 0.7} if seed % 2 == 1 else {}
    return {"seed": seed, "floor": FLOORS[seed % 4], "drift": DRIFTS[seed % 3], "dead": dead,
            "noisy": noisy}


def run_case(model, c: dict):
    test = WhiteNoiseTest(hmd_floor=c["floor"], stiffness_drift=c["drift"])
    res = identify_simulated_test(model, c["seed"], dead=c["dead"], noisy=c["noisy"],
                                  test=test, match_tol=0.03)
    # Errors against the record-average truth (identify_simulated_test: the first half's).
    shift = (1 + np.sqrt(1 + c["drift"])) / 2
    f_err = (1 + res.freq_rel_error) / shift - 1
    return res, f_err


def table(rows) -> str:
    lines = ["seed floor drift  dead            noisy           | freq error % per mode"
             "             | "
             "damping error % per mode     | spurious candidates"]
    for c, res, f_err in rows:
        fe = " ".join(f"{100 * v:6.2f}" if np.isfinite(v) else "   --" for v in f_err)
        ze = " ".join(f"{100 * v:5.0f}" if np.isfinite(v) else "   --"
                      for v in res.damping_rel_error)
        lines.append(f"{c['seed']:4d} {c['floor']:5d} {c['drift']:5.2f}  "
                     f"{','.join(c['dead']) or '-':15s} {','.join(c['noisy']) or '-':15s} | "
                     f"{fe} | {ze} | {res.n_spurious:8d} {res.n_candidates:10d}")
    return "\n".join(lines)


def check(rows) -> None:
    for c, res, f_err in rows:
        assert res.n_spurious == 0, c
        driven = res.participation >= MIN_PARTICIPATION
        assert np.all(np.isfinite(f_err[driven])), (c, f_err, res.participation)
        ok = np.isfinite(f_err)
        assert np.all(np.abs(f_err[ok]) <= FREQ_TOL), (c, f_err)
        assert np.all(np.abs(res.damping_rel_error[ok]) <= DAMPING_TOL[ok]), (c, res)
        assert set(c["dead"]) <= set(res.reported_dead), (c, res.reported_dead)
        # the modes' frequencies are the counted modes' alone: each a found mode, no candidate
        assert res.natural_freq_hz.size == np.count_nonzero(ok), (c, res.natural_freq_hz)
        assert len(res.candidate_freq_hz) == res.n_candidates
        assert not set(res.candidate_freq_hz) & set(res.natural_freq_hz.tolist()), c


@pytest.fixture(scope="module")
def model():
    return tower5_model()


@pytest.mark.slow
def test_three_simulated_tests_with_split_peaks_dead_and_noisy_channels(model):
    rows = [(case(s), *run_case(model, case(s))) for s in (2, 3, 5)]
    print("\n" + table(rows))
    check(rows)


@pytest.mark.slow
def test_thirty_simulated_tests_no_spurious_mode_every_driven_mode_found(model):
    rows = [(case(s), *run_case(model, case(s))) for s in range(30)]
    print("\n" + table(rows))
    truth = known_modes(model)
    print("true frequencies (Hz): " + ", ".join(f"{f:.4f}" for f in truth.natural_freq_hz))
    check(rows)
