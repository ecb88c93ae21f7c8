"""The thesis's device studies rehearsed as hybrid tests (§2.6.2–2.6.7, ch. 4)."""

import math

import numpy as np
import pytest

from shakerdesign.hybrid.device_studies import (
    CH4_SINE_M_S2,
    TABLE_2_5_RMS,
    TABLE_2_5_WINDOW_S,
    TABLE_2_6,
    TLMD_ZETA,
    frame_study,
    mr_study,
    peak_frequency,
    record,
    shear_frame,
    tld_3story,
    tld_for,
    tlmd_study,
    utm_rig,
)
from shakerdesign.model.tower5 import tower5_model

needs_data = pytest.mark.skipif(
    not __import__("shakerdesign.core.data_path", fromlist=["data_file"]).data_file(
        "ground_motions", "elcentro_1940_ns.txt").exists(), reason="no ground motions")


def test_tlmd_j1_j4_within_0_05_of_table_2_6_and_hybrid_within_0_02():
    from shakerdesign.device.tlmd import TLMD

    r = tlmd_study(TLMD.table_2_4(tmd_zeta=0.08, head_loss=8.0), zeta_x=TLMD_ZETA["x"],
                   zeta_y=TLMD_ZETA["y"])
    for label in ("TMD", "TLCD"):
        conv = r[label]["conventional"]
        assert max(abs(a - b) for a, b in zip(conv, TABLE_2_6[label], strict=True)) <= 0.05, conv
        assert max(abs(d) for d in r[label]["difference"]) <= 0.02


def _sine(seconds=20.0, amp=CH4_SINE_M_S2):
    t = np.arange(int(100 * seconds)) / 100.0
    return amp * np.sin(2 * math.pi * 0.52 * t)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["passive:0", "passive:3", "co", "mhf:150e3"])
def test_mr_hybrid_drift_within_2_pct_of_the_monolithic_under_the_sine(controller):
    """§4.3.2's sine at 5 gal, inside the UTM's rig (stroke, velocity, force)."""
    rows = mr_study(tower5_model(), {"sine": _sine()}, (controller,), rig=utm_rig())
    v = rows[0].values
    assert v["hybrid_vs_conventional_nrms_pct"] <= 2.0
    assert v["flag"] is None and all(c["passed"] for c in v["utm"].values())


def test_the_printed_5_m_s2_sine_is_flagged_beyond_the_utms_stroke():
    """At 5 m/s² the first storey drifts metres: the case says so, with the numbers."""
    (row,) = mr_study(tower5_model(), {"sine": _sine(2.0, amp=5.0)}, ("passive:0",), fs=200.0,
                      rig=utm_rig())
    flag = row.values["flag"]
    assert flag.startswith("beyond the UTM's stroke")
    assert "exceeds the rig's stroke limit 25 mm" in flag and "at t = " in flag
    assert row.values["utm"]["stroke"]["value"] > 0.1


def test_the_shipped_utm_rig_is_the_cli_one():
    from pathlib import Path

    from shakerdesign.export.rig import load_rig

    cli = load_rig(Path(__file__).resolve().parents[2] / "cli" / "rig-utm-mr.toml")
    assert cli == utm_rig()
    assert (cli.max_force_N, cli.max_stroke_m, cli.max_velocity_m_s) == (200e3, 0.025, 0.1)


@pytest.mark.slow
@needs_data
@pytest.mark.parametrize("name", ["El Centro", "Hachinohe", "Kobe", "Northridge"])
def test_mr_hybrid_drift_against_the_monolithic_under_the_records(name):
    """The records x 0.05 at the study's 2 kHz controller: hybrid against conventional,
    first-story drift nRMS, every controller within the issue's 2 %."""
    ex = {name: record(name, scale=0.05, max_s=20.0)}
    rows = mr_study(tower5_model(), ex)
    for r in rows:
        v = r.values
        assert v["hybrid_vs_conventional_nrms_pct"] <= 2.0, r
        # what the test is read for: the peak and RMS drift and the mean current
        assert abs(v["hybrid_peak_drift_diff_pct"]) <= 2.5, r
        assert abs(v["hybrid_rms_drift_diff_pct"]) <= 1.5, r
        assert abs(v["hybrid_mean_current_A"] - v["mean_current_A"]) <= 0.05, r


@pytest.mark.slow
@needs_data
def test_a_switching_controllers_residual_grows_as_its_rate_falls():
    """Clipped optimal under Hachinohe: at 1 kHz the coarser 0/3 A decisions leave more than
    twice the 2 kHz residual (4.5 % against 1.5 % nRMS), of the order of the conventional
    test's own sensitivity to its integration step."""
    ex = {"Hachinohe": record("Hachinohe", scale=0.05, max_s=20.0)}
    (fine,) = mr_study(tower5_model(), ex, ("co",), fs=2000.0)
    (coarse,) = mr_study(tower5_model(), ex, ("co",), fs=1000.0)
    e_fine = fine.values["hybrid_vs_conventional_nrms_pct"]
    e_coarse = coarse.values["hybrid_vs_conventional_nrms_pct"]
    assert e_fine <= 2.0 and e_coarse >= 2.0 * e_fine
    assert e_coarse <= 3.0 * coarse.values["conventional_step_nrms_pct"]


def test_the_loops_record_the_controllers_commands():
    """Clipped optimal switches between 0 and 3 A; the driver's current lags behind."""
    from shakerdesign.device.semiactive import parse_semiactive
    from shakerdesign.hybrid.device_tests import monolithic_drift_device

    m = tower5_model()
    r = monolithic_drift_device((m.M, m.C, m.K), 0, parse_semiactive("co"), _sine(2.0), 100.0,
                                substeps=2)
    assert set(np.unique(r.command)) == {0.0, 3.0}
    between = (r.current > 0.01) & (r.current < 2.99)
    assert between.any() and 0.0 <= float(np.min(r.current)) <= float(np.max(r.current)) <= 3.0


@pytest.mark.slow
def test_first_story_peak_moves_from_0_52_towards_0_62_hz_with_current():
    model = tower5_model()
    f0, f3 = peak_frequency(model, 0.0), peak_frequency(model, 3.0)
    assert f0 == pytest.approx(0.52, abs=0.03)  # the tower alone: 0.525 Hz
    assert 0.57 <= f3 <= 0.66


@pytest.mark.slow
@needs_data
def test_three_story_tld_rms_ratios_against_table_2_5():
    """The printed tank (14 cm wide, 4.6 cm of water tuned to 1.15 Hz: 1.80 kg, the whole water
    as the NSD model's tuned mass) over Table 2.5's 60 s: every record's controlled-to-
    uncontrolled RMS ratio of the top-story absolute acceleration within +-0.1 of the table's."""
    M, C, K = shear_frame(128.8, 13.52, 33908.0, 3)
    recs = {n: record(n, pga_m_s2=0.40, max_s=TABLE_2_5_WINDOW_S) for n in TABLE_2_5_RMS}
    rows = frame_study("3story", (M, C, K), tld_3story(), recs, fs=100.0)
    for r in rows:
        unc, ctl = TABLE_2_5_RMS[r.case]
        assert abs(r.values["rms_ratio_conventional"] - ctl / unc) <= 0.1, r
        assert abs(r.values["rms_ratio_hybrid"] - ctl / unc) <= 0.1, r
        assert r.values["hybrid_vs_conventional_nrms_pct"] < 10.0
        assert r.values["validity"]["within"]


@needs_data
def test_a_tld_of_2_pct_of_the_structure_overshoots_table_2_5_under_el_centro():
    """The whole 2 % of the structure's mass as sloshing water (a 0.60 m wide tank) controls
    El Centro far more than the lab's TLD did: the printed tank is the one that fits."""
    from shakerdesign.device.liquid import simulate_coupled

    M, C, K = shear_frame(128.8, 13.52, 33908.0, 3)
    a = record("El Centro", pga_m_s2=0.40, max_s=TABLE_2_5_WINDOW_S)
    au = simulate_coupled(M, C, K, a, 100.0).acceleration[2]
    big = simulate_coupled(M, C, K, a, 100.0, device=tld_for(1.15, 0.046, 0.02 * 3 * 128.8),
                           floor_index=2, substeps=2).acceleration[2]
    ratio = float(np.sqrt(np.mean(big ** 2) / np.mean(au ** 2)))
    unc, ctl = TABLE_2_5_RMS["El Centro"]
    assert ratio < ctl / unc - 0.15
