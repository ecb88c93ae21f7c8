"""Ground-motion records: the KT–CP generator, the readers, and the processing steps."""

import json

import numpy as np
import pytest
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.core.units import G0
from shakerdesign.loads.groundmotion import (
    GroundMotion,
    band_limit,
    baseline_correct,
    kanai_tajimi,
    kanai_tajimi_psd,
    read_at2,
    read_record,
    scale_to_pga,
)
from tests.conftest import shared

# --- Kanai–Tajimi / Clough–Penzien generator ------------------------------------------------


def test_kanai_tajimi_same_seed_gives_identical_record_and_other_seed_differs():
    a = kanai_tajimi(20.0, 100.0, seed=7)
    b = kanai_tajimi(20.0, 100.0, seed=7)
    c = kanai_tajimi(20.0, 100.0, seed=8)
    np.testing.assert_array_equal(a.accel, b.accel)
    assert not np.allclose(a.accel, c.accel)
    assert a.source["seed"] == 7


def test_kanai_tajimi_pga_equals_requested_and_record_starts_at_zero_and_decays():
    gm = kanai_tajimi(30.0, 100.0, pga=0.05 * G0, seed=1)
    assert gm.accel.size == 3000
    assert gm.pga == pytest.approx(0.05 * G0, rel=1e-12)
    assert gm.accel[0] == 0.0  # the Jennings envelope is (t/t1)^2: exactly 0 at t = 0
    # Default envelope ends at 0.05 of the strong phase: the last second is small.
    assert np.max(np.abs(gm.accel[-100:])) < 0.15 * gm.pga
    json.dumps(gm.to_dict())


def test_kanai_tajimi_stationary_welch_psd_matches_analytic_spectrum():
    # 1200 s stationary sample, Welch with 2048-sample Hann segments (50 % overlap): about 116
    # segments, so one bin's estimate has a relative standard deviation near 1/sqrt(~60) ≈ 0.13.
    # Averaging 20 neighbouring bins in each 1-Hz-wide band brings it to ≈ 0.03 (bins are
    # correlated by the window, so take 0.05); 10 % is 2 standard deviations with margin for
    # the Hann window's small leakage bias on this smooth spectrum.
    fs, S0 = 100.0, 2e-3
    gm = kanai_tajimi(1200.0, fs, seed=3, envelope=None, S0=S0)
    f, pxx = signal.welch(gm.accel, fs=fs, nperseg=2048)
    # One-sided PSD in Hz from the two-sided PSD in rad/s: G(f) = 2 · 2π · S(2πf).
    expected = 4 * np.pi * kanai_tajimi_psd(2 * np.pi * f, S0=S0)
    for lo in np.arange(0.5, 15.0, 1.0):
        sel = (f >= lo) & (f < lo + 1.0)
        ratio = pxx[sel].mean() / expected[sel].mean()
        assert ratio == pytest.approx(1.0, abs=0.10), f"band {lo}-{lo + 1} Hz"
    # The Clough–Penzien factor kills the spectrum at 0 Hz; Kanai–Tajimi alone does not.
    assert kanai_tajimi_psd(np.array([0.0]), S0=1.0)[0] == 0.0
    assert kanai_tajimi_psd(np.array([0.0]), S0=1.0, omega_f=None)[0] == pytest.approx(1.0)


def test_kanai_tajimi_variance_matches_integral_of_spectrum():
    # The stationary variance is ∫ S dω over (−π/dt, π/dt): a check of the noise scaling.
    fs, S0 = 100.0, 1e-3
    gm = kanai_tajimi(1200.0, fs, seed=11, envelope=None, S0=S0)
    w = np.linspace(-np.pi * fs, np.pi * fs, 200001)
    var = np.trapezoid(kanai_tajimi_psd(w, S0=S0), w)
    assert np.var(gm.accel) == pytest.approx(var, rel=0.03)  # 120 000 samples, ~1 s correlation


def test_kanai_tajimi_rejects_bad_envelope():
    with pytest.raises(InputError, match="envelope"):
        kanai_tajimi(10.0, 100.0, envelope=("boxcar", 1, 2, 3))


# --- readers ---------------------------------------------------------------------------------


def test_read_record_one_column_and_multi_value_lines_row_major(tmp_path):
    one = tmp_path / "one.txt"
    one.write_text("1.0\n-2.0\n3.5\n")
    multi = tmp_path / "multi.txt"
    multi.write_text("header line\n1.0 -2.0\n3.5\n")
    a = read_record(one, dt=0.01, unit="cm/s^2")
    b = read_record(multi, dt=0.01, unit="gal", skip_header=1)
    np.testing.assert_allclose(a.accel, [0.01, -0.02, 0.035])
    np.testing.assert_allclose(b.accel, a.accel)
    assert a.fs == pytest.approx(100.0)
    assert a.name == "one"
    table = tmp_path / "table.txt"
    table.write_text("0.00 0.1\n0.02 -0.2\n")
    c = read_record(table, dt=0.02, unit="g", column=1)
    np.testing.assert_allclose(c.accel, [0.1 * G0, -0.2 * G0])


def _write_at2(path, header4, values, per_line=5):
    lines = ["PEER NGA STRONG MOTION DATABASE RECORD", "TEST 2000, FIXTURE, 000",
             "ACCELERATION TIME SERIES IN UNITS OF G", header4]
    for i in range(0, len(values), per_line):
        lines.append("  ".join(f"{v: .7E}" for v in values[i:i + per_line]))
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    "header4", ["NPTS=   12, DT=   .0050 SEC", "   12    0.0050    NPTS, DT"]
)
def test_read_at2_both_header_forms_row_major_in_g(tmp_path, header4):
    values = np.linspace(-0.1, 0.12, 12)
    path = tmp_path / "rec.AT2"
    _write_at2(path, header4, values)
    gm = read_at2(path)
    assert gm.fs == pytest.approx(200.0)
    np.testing.assert_allclose(gm.accel, values * G0, rtol=1e-7)
    assert gm.source["npts"] == 12


def test_read_at2_rejects_count_inconsistent_with_npts(tmp_path):
    path = tmp_path / "bad.AT2"
    _write_at2(path, "NPTS=   13, DT=   .0050 SEC", np.zeros(12))
    with pytest.raises(InputError, match=r"bad\.AT2.*NPTS=13.*12 values"):
        read_at2(path)


def test_read_at2_rejects_non_positive_dt(tmp_path):
    path = tmp_path / "dt0.AT2"
    _write_at2(path, "NPTS=   3, DT=   .0000 SEC", np.zeros(3))
    with pytest.raises(InputError, match="dt must be positive"):
        read_at2(path)


def test_readers_reject_bad_input_with_one_line_naming_file_and_line(tmp_path):
    nan = tmp_path / "nan.txt"
    nan.write_text("1.0\n2.0\nnan\n")
    with pytest.raises(InputError, match=r"nan\.txt: line 3, entry 1: NaN or infinity"):
        read_record(nan, dt=0.01, unit="m/s^2")
    inf = tmp_path / "inf.txt"
    inf.write_text("1.0 inf\n")
    with pytest.raises(InputError, match=r"inf\.txt: line 1, entry 2: NaN or infinity, not a fin"):
        read_record(inf, dt=0.01, unit="m/s^2")
    word = tmp_path / "word.txt"
    word.write_text("1.0\n2.0 abc\n")
    with pytest.raises(InputError, match=r"word\.txt: line 2, entry 2: not a number"):
        read_record(word, dt=0.01, unit="m/s^2")
    ok = tmp_path / "ok.txt"
    ok.write_text("1.0\n2.0\n")
    with pytest.raises(InputError, match="missing dt"):
        read_record(ok, dt=None, unit="m/s^2")
    with pytest.raises(InputError, match="dt must be positive"):
        read_record(word, dt=-0.01, unit="m/s^2")
    with pytest.raises(InputError, match="unknown acceleration unit 'ft/s'"):
        read_record(word, dt=0.01, unit="ft/s")
    empty = tmp_path / "empty.txt"
    empty.write_text("\n\n")
    with pytest.raises(InputError, match=r"empty\.txt: empty record"):
        read_record(empty, dt=0.01, unit="g")
    with pytest.raises(InputError) as err:
        read_record(nan, dt=0.01, unit="m/s^2")
    assert "\n" not in str(err.value)


# --- processing ------------------------------------------------------------------------------


def test_processing_steps_return_new_records_and_log_the_step():
    t = np.arange(2000) / 100.0
    gm = GroundMotion(np.sin(2 * np.pi * 2 * t) + 0.3 + 0.02 * t, fs=100.0, name="ramp")
    flat = baseline_correct(gm, order=1)
    assert abs(np.polyfit(t, flat.accel, 1)[0]) < 1e-12
    assert gm.source["processing"] == []  # the input is untouched
    assert flat.source["processing"][-1]["step"] == "baseline_correct"
    scaled = scale_to_pga(flat, 0.5)
    assert scaled.pga == pytest.approx(0.5)
    assert [s["step"] for s in scaled.source["processing"]] == ["baseline_correct", "scale_to_pga"]


def test_velocity_baseline_removes_velocity_drift():
    t = np.arange(3000) / 100.0
    # A constant 0.01 m/s^2 offset makes the velocity ramp to 0.3 m/s by the end.
    gm = GroundMotion(0.2 * np.sin(2 * np.pi * 1.3 * t) + 0.01, fs=100.0)
    fixed = baseline_correct(gm, order=0, fit="velocity")
    vel = np.cumsum(fixed.accel) / fixed.fs
    assert abs(np.polyfit(t, vel, 1)[0]) < 1e-3 * 0.01  # the 0.01 m/s^2 drift is gone
    assert abs(np.polyfit(t, np.cumsum(gm.accel) / gm.fs, 1)[0]) == pytest.approx(0.01, rel=0.01)


def test_band_limit_is_zero_phase_and_removes_out_of_band():
    fs = 100.0
    t = np.arange(6000) / fs
    inside = np.sin(2 * np.pi * 2.0 * t)
    gm = GroundMotion(inside + np.sin(2 * np.pi * 30.0 * t) + np.sin(2 * np.pi * 0.02 * t), fs)
    out = band_limit(gm, 0.3, 10.0)
    mid = slice(1000, 5000)  # away from the filtfilt edges
    np.testing.assert_allclose(out.accel[mid], inside[mid], atol=0.01)
    with pytest.raises(InputError, match="below Nyquist"):
        band_limit(gm, 0.3, 60.0)


# --- the shared records ----------------------------------------------------------------------

RECORDS = [
    ("elcentro_1940_ns.txt", 5376, 341.7),
    ("hachinohe_1968_ns.txt", 3601, 224.8),
    ("kobe_1995_ns.txt", 4998, 817.0),
    ("northridge_1994_ns.txt", 2999, 825.9),
    ("mexico_1985.txt", 18011, 97.8),
]


@pytest.mark.parametrize(("fname", "count", "pga_gal"), RECORDS)
def test_shared_records_have_source_md_counts_and_pga(fname, count, pga_gal):
    gm = read_record(shared("ground_motions", fname), dt=0.01, unit="cm/s^2")
    assert gm.accel.size == count
    # SOURCE.md rounds the PGA to 0.1 cm/s^2.
    assert gm.pga * 100 == pytest.approx(pga_gal, abs=0.051)


def test_el_centro_scaled_to_005g():
    gm = read_record(shared("ground_motions", "elcentro_1940_ns.txt"), dt=0.01, unit="cm/s^2")
    scaled = scale_to_pga(gm, 0.05 * G0)
    assert scaled.pga == pytest.approx(0.05 * 9.80665, rel=1e-12)
    assert scaled.duration_s == pytest.approx(53.76)


# ------------------------------------------------------------------------ columns and time


def _two_column(path, dt, n=50, t0=0.0):
    t = t0 + np.arange(n) * dt
    a = np.sin(2 * np.pi * 1.3 * t)
    path.write_text("".join(f"{ti:.4f} {ai:.6f}\n" for ti, ai in zip(t, a, strict=True)))
    return np.round(a, 6)


def test_two_column_time_acceleration_file_reads_the_acceleration_column(tmp_path):
    path = tmp_path / "ta.txt"
    a = _two_column(path, 0.01)
    gm = read_record(path, dt=0.01, unit="m/s^2")
    # read as interleaved samples this would be 100 values starting 0.0, 0.0, 0.01, ...
    assert gm.accel.size == 50
    np.testing.assert_allclose(gm.accel, a, rtol=0, atol=1e-12)
    assert gm.source["time_column"] == 0 and gm.source["column"] == 1
    assert gm.source["layout"] == "columns"


def test_dt_is_taken_from_the_time_column_when_left_out(tmp_path):
    path = tmp_path / "ta.txt"
    _two_column(path, 0.005)
    assert read_record(path, unit="m/s^2").fs == pytest.approx(200.0, rel=1e-9)


def test_a_time_column_that_disagrees_with_dt_is_refused_with_both_rates(tmp_path):
    path = tmp_path / "resampled.txt"
    _two_column(path, 0.005)  # resampled to 200 Hz, job still says dt = 0.01 s
    with pytest.raises(InputError, match=r"steps 0\.005 s \(200 Hz\) but dt is 0\.01 s "
                                         r"\(100 Hz\)"):
        read_record(path, dt=0.01, unit="m/s^2")


def test_explicit_columns_and_a_non_uniform_time_column(tmp_path):
    path = tmp_path / "three.txt"
    path.write_text("0.00 5 0.1\n0.01 6 0.2\n0.02 7 0.3\n0.04 8 0.4\n")
    with pytest.raises(InputError, match="time column is not uniformly sampled: step 0.02 s "
                                         "at row 4"):
        read_record(path, unit="g", column=2, time_column=0)
    gm = read_record(path, dt=0.01, unit="g", column=2)
    np.testing.assert_allclose(gm.accel, np.array([0.1, 0.2, 0.3, 0.4]) * G0)


def test_three_columns_with_a_time_column_ask_which_is_the_acceleration(tmp_path):
    path = tmp_path / "three.txt"
    path.write_text("0.00 5 0.1\n0.01 -6 0.2\n0.02 7 -0.3\n")
    with pytest.raises(InputError, match="column 0 .* is the time and the file has 3 columns"):
        read_record(path, unit="g")


def test_the_thesis_records_stay_one_column(tmp_path):
    gm = read_record(shared("ground_motions", "elcentro_1940_ns.txt"), dt=0.01, unit="cm/s^2")
    assert gm.source["layout"] == "row-major" and gm.source["time_column"] is None


def test_a_one_sample_record_is_refused_before_any_design(tmp_path):
    from shakerdesign.loads import Load

    path = tmp_path / "one.txt"
    path.write_text("12.5\n")
    with pytest.raises(InputError, match="one: 1 sample; a ground motion needs at least 2"):
        read_record(path, dt=0.01, unit="cm/s^2")
    with pytest.raises(InputError, match="1 sample\\(s\\); a load needs at least 2"):
        Load("ground", np.ones((1, 1)), 100.0)
