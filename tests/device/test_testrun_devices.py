"""The device test of the device files' devices (no files written): the TLD's linear limit is
its equivalent TMD, the building without the device is the building alone, a response beyond
the model's validity is flagged, the TLMD's TMD direction is the linear TMD."""

import numpy as np

from shakerdesign.device.files import DeviceFile, device_from_dict, load_any_device
from shakerdesign.device.testrun import DeviceExcitation
from shakerdesign.device.testrun_devices import run_file_device_test
from shakerdesign.jobs.job import load_job
from tests.device.frame_cases import ROOT, frame_job, lsim, nrms, quake, with_tmd


def _test(tmp_path, device_file, g, **frame):
    job, mats = frame_job(tmp_path, g, **frame)
    model = load_job(job).model
    return run_file_device_test(device_file, model, None, DeviceExcitation(g, 100.0)), mats


def test_tld_at_small_amplitude_is_its_equivalent_tmd_to_1_percent(tmp_path):
    g = quake(seconds=6.0, peak=1e-5)
    tld = load_any_device(ROOT / "cli" / "tld-3story.toml")
    r, (M, C, K) = _test(tmp_path, tld, g)
    (run,) = r.runs
    assert run.validity["within"] and run.validity["value"] < 3e-6
    e = tld.device.equivalent_tmd()
    w = 2 * np.pi * e.freq_hz
    Ma, Ca, Ka = with_tmd(M, C, K, e.mass_kg, e.mass_kg * w * w, 2 * e.zeta * e.mass_kg * w)
    _, acc = lsim(Ma, Ca, Ka, -Ma @ np.ones(4), g)
    assert nrms(run.acceleration[2], acc[2] + g) < 0.01
    assert r.flags == []


def test_without_the_device_is_the_building_alone(tmp_path):
    g = quake(seconds=4.0, peak=0.4)
    thin = device_from_dict({"tlcd": {"length_m": 0.35, "horizontal_m": 0.28,
                                      "area_m2": 1e-9, "head_loss": 5.0}})

    r, (M, C, K) = _test(tmp_path, DeviceFile("tlcd", thin, {}, "thin"), g)
    (run,) = r.runs
    disp, acc = lsim(M, C, K, -M @ np.ones(3), g)
    for i in range(3):
        assert nrms(run.bare_acceleration[i], acc[i] + g) < 1e-6
        assert nrms(run.bare_displacement[i], disp[i]) < 1e-6
        assert nrms(run.acceleration[i], run.bare_acceleration[i]) < 1e-6  # no mass, no effect


def test_a_tlcd_beyond_its_columns_is_flagged(tmp_path):
    g = 2.0 * np.sin(2 * np.pi * 1.23 * np.arange(800) / 100.0)
    tlcd = load_any_device(ROOT / "cli" / "tlcd-1story.toml")
    r, _ = _test(tmp_path, tlcd, g, storeys=1, frame=(169.7, 14.6, 9914.3))
    assert not r.runs[0].validity["within"]
    assert len(r.flags) == 1 and "peak column displacement" in r.flags[0]


def test_tlmd_tmd_direction_is_the_linear_tmd_and_y_the_column(tmp_path):
    g = quake(seconds=5.0, peak=0.3)
    tlmd = load_any_device(ROOT / "cli" / "tlmd.toml")
    r, (M, C, K) = _test(tmp_path, tlmd, g)
    x, y = r.runs
    assert (x.label, y.label) == ("x", "y") and "column_displacement" in y.state
    m, k, zeta = 75.0, 1990.0, 0.08
    Ma, Ca, Ka = with_tmd(M, C, K, m, k, 2 * zeta * np.sqrt(k * m))
    _, acc = lsim(Ma, Ca, Ka, -Ma @ np.ones(4), g)
    assert nrms(x.acceleration[2], acc[2] + g) < 1e-4
