"""The must-show cases: §2.1 as the thesis partitioned it, the supported configuration, the
ch. 4 UTM with the MR damper, and the delay sweep."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.hybrid.design import design_hybrid, rehearse_design
from shakerdesign.hybrid.rehearsal import Sensors
from tests.hybrid.hybrid_cases import RECORDS, record, sine, table_design, utm_design


def test_thesis_partition_at_100_hz_is_unstable_and_the_rehearsal_diverges():
    d = table_design(100.0)
    assert not d.stability.stable
    assert d.stability.dominant_pole_hz == pytest.approx(9.43, abs=0.02)  # mode 4, 9.42 Hz
    res = rehearse_design(d, record("elcentro_1940_ns"))
    assert res.criteria["rehearsal"]["verdict"] == "diverged"


@pytest.mark.slow
def test_thesis_partition_at_1000_hz_grows_as_the_linear_analysis_predicts():
    """ρ − 1 = 7e-6 a sample: too slow to diverge within the record, so the rehearsal's
    verdict is the growth of its 240 s tail, which must equal fs ln ρ."""
    d = table_design(1000.0)
    st = d.stability
    assert not st.stable and st.dominant_pole_hz == pytest.approx(4.19, abs=0.01)
    res = rehearse_design(d, record("elcentro_1940_ns"), tail_s=240.0)
    reh = res.criteria["rehearsal"]
    assert reh["verdict"] == "growing"
    # the tail is dominated by the growing mode within 2 % after 120 s
    assert reh["tail_growth_rate_1_s"] == pytest.approx(st.growth_rate, rel=0.02)


@pytest.mark.slow
def test_an_unstable_design_is_refused_with_its_numbers():
    from shakerdesign.hybrid.specimen import TableSpecimen
    from shakerdesign.hybrid.transfer import preset_transfer

    d = table_design(100.0)
    with pytest.raises(InputError, match=r"unstable: spectral radius 1\.02.*9\.4.*Hz.*"
                       r"15 ms of delay .* negative damping .*`controller` feedforward"):
        design_hybrid(d.partition, TableSpecimen(d.partition.M_E, d.partition.C_E,
                      d.partition.K_E, d.partition.experimental_floors),
                      preset_transfer("table-eq-2.35"), d.options)


def test_the_cause_is_the_delay_removing_the_modes_damping():
    """At 1000 Hz the growing pole is the whole structure's 2nd mode (4.19 Hz, damping ratio
    0.59 %), left with −0.07 %: the 1.5 ms of computation and hold remove 0.65 % of damping;
    at 100 Hz ten times the delay drives the 4th mode (9.42 Hz, 1.38 %) to −3.8 %."""
    from shakerdesign.hybrid.thesis import five_story_model
    from shakerdesign.model.building import modal_analysis

    zeta = modal_analysis(five_story_model()).damping_ratio
    assert zeta[1] == pytest.approx(0.00586, abs=1e-5) and zeta[3] == pytest.approx(0.01379,
                                                                                    abs=1e-5)
    assert table_design(1000.0).stability.dominant_damping == pytest.approx(-0.00068, abs=2e-5)
    assert table_design(100.0).stability.dominant_damping == pytest.approx(-0.038, abs=0.001)
    # inertia compensation does not cure it (the mass ratio 7.14/2.04 is not the cause)
    assert not table_design(1000.0, inertia_compensation=True).stability.stable


@pytest.mark.slow
def test_supported_configuration_reproduces_floors_3_to_5_within_5_percent():
    """The ITRF on the reference extrapolated over the loop's delay (feedforward), 1000 Hz."""
    d = table_design(1000.0, "feedforward")
    assert d.stability.stable and d.stability.delay_margin_s > 1e-3
    res = rehearse_design(d, record("elcentro_1940_ns"), tail_s=20.0,
                          sensors=Sensors({"m/s^2": 5e-4}, seed=1))
    assert res.criteria["rehearsal"]["verdict"] == "decaying"
    rows = {r["floor"]: r for r in res.criteria["floors"]}
    for f in (3, 4, 5):
        assert rows[f]["acceleration_nrms_pct"] < 5.0
        assert rows[f]["displacement_nrms_pct"] < 5.0


def test_supported_configuration_at_100_hz_is_stable_but_not_accurate():
    d = table_design(100.0, "feedforward")
    assert d.stability.stable
    res = rehearse_design(d, record("elcentro_1940_ns"), tail_s=20.0)
    assert res.criteria["rehearsal"]["verdict"] == "decaying"
    # stable, yet 20-32 % off: at 100 Hz the extrapolation over 15 ms is too coarse
    assert min(r["acceleration_nrms_pct"] for r in res.criteria["floors"]) > 5.0


@pytest.fixture(scope="module")
def utm_ff():
    return utm_design(1000.0)


@pytest.mark.slow
def test_utm_feedforward_reproduces_the_drift_under_the_sine(utm_ff):
    res = rehearse_design(utm_ff, sine(), 100.0)
    assert res.criteria["drift"]["nrms_pct"] < 2.0
    assert res.criteria["compensation"]["max_abs_phase_error_deg"] <= 5.0


@pytest.mark.slow
def test_utm_feedforward_reproduces_the_drift_under_el_centro(utm_ff):
    gm = record("elcentro_1940_ns")
    res = rehearse_design(utm_ff, 0.05 * gm.accel, gm.fs)
    assert res.criteria["drift"]["nrms_pct"] < 2.0


@pytest.mark.slow
@pytest.mark.parametrize("name", RECORDS)
def test_utm_feedforward_reproduces_the_drift_under_the_four_records(utm_ff, name):
    gm = record(name)
    res = rehearse_design(utm_ff, 0.05 * gm.accel, gm.fs)
    assert res.criteria["drift"]["nrms_pct"] < 2.0


def test_utm_itrf_leaves_40_degrees_at_5_hz():
    d = utm_design(1000.0, "itrf")
    pe = d.phase_error_deg()
    assert pe["phase_error_at_5hz_deg"] == pytest.approx(-43.9, abs=0.5)
    assert pe["max_abs_phase_error_deg"] > 40.0


@pytest.mark.slow
def test_delay_sweep_onset_within_10_percent_of_the_margin():
    from pathlib import Path

    from shakerdesign.hybrid.run import delay_sweep, design_job, sweep_onset
    from shakerdesign.hybrid.spec import load_hybrid_job

    record("elcentro_1940_ns")
    job = load_hybrid_job(Path(__file__).resolve().parents[2] / "cli" /
                          "hybrid-5story-table.toml")
    dm = design_job(job).stability.delay_margin_s
    _, rows = delay_sweep(job, dm * np.array([0.9, 0.95, 1.02, 1.05, 1.1, 1.2]), tail_s=60.0)
    onset = sweep_onset(rows)
    assert onset is not None and abs(onset / dm - 1) <= 0.10
    assert all(r["predicted_stable"] == (r["rehearsal_verdict"] == "decaying") for r in rows)


@pytest.mark.slow
def test_a_device_on_a_floor_through_a_load_cell():
    """§2.2: a tuned mass (2 % of the tower, tuned to its first mode) on floor 5, tested on
    the table through a load cell; the tower is numerical. The experimental part is the
    device alone, taken out of the model as M_E, C_E, K_E."""
    from shakerdesign.hybrid.design import HybridOptions
    from shakerdesign.hybrid.specimen import TableSpecimen
    from shakerdesign.hybrid.substructure import table_partition
    from shakerdesign.hybrid.transfer import preset_transfer
    from shakerdesign.model.building import BuildingModel, modal_analysis
    from shakerdesign.model.tower5 import tower5_model

    t = tower5_model()
    md = 0.02 * float(np.trace(t.M))
    w1 = 2 * np.pi * modal_analysis(t).natural_freq_hz[0]
    kd, cd = md * w1**2, 2 * 0.1 * md * w1
    M, K, C = (np.zeros((6, 6)) for _ in range(3))
    M[:5, :5], K[:5, :5], C[:5, :5] = t.M, t.K, t.C
    M[5, 5] = md
    for mat, v in ((K, kd), (C, cd)):
        mat[4, 4] += v
        mat[5, 5] += v
        mat[4, 5] = mat[5, 4] = -v
    whole = BuildingModel(M, K, C, [1, 2, 3, 4, 5, 6])
    p = table_partition(whole, 5, force_from="load_cell")
    spec = TableSpecimen(p.M_E, p.C_E, p.K_E, p.experimental_floors, "load_cell")
    d = design_hybrid(p, spec, preset_transfer("perfect-acceleration"),
                      HybridOptions(fs=1000.0, controller="feedforward", itrf=None,
                                    itrf_order=(0, 0), band_hz=(0.1, 10.0)))
    assert d.rig.channels == ("load cell force", "table acceleration")
    res = rehearse_design(d, sine(0.52, 0.5, 40.0), 100.0)
    rows = {r["floor"]: r for r in res.criteria["floors"]}
    assert rows[5]["acceleration_nrms_pct"] < 2.0 and rows[6]["displacement_nrms_pct"] < 2.0
