"""The nonlinear building + dampers simulation: exact linear part, stable damper coupling."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from shakerdesign.device.controllers import Passive
from shakerdesign.device.mrdamper import Installation, load_device
from shakerdesign.device.nonlinear import DeviceSimulator, Sensors, dampered_plant
from shakerdesign.loads.groundmotion import kanai_tajimi
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.exciters import HMD
from shakerdesign.model.plant import building_plant
from shakerdesign.model.tower5 import tower5_model

DEVICE = Path(__file__).resolve().parents[2] / "cli" / "mr-damper-1t.toml"
FS = 100.0


@pytest.fixture(scope="module")
def setup():
    quake = kanai_tajimi(12.0, FS, pga=0.03, seed=5).accel
    return tower5_model(), load_device(DEVICE), quake


def test_damper_force_column_under_the_hmd_is_the_bare_buildings_floor_force(setup):
    # The HMD's acceleration is prescribed: with a zero command its mass exerts no force, so a
    # force on floor 1 moves the coupled building exactly as it moves the bare one.
    model = setup[0]
    omega = 2 * np.pi * np.array([0.3, 0.52, 1.7, 4.0])
    coupled = dampered_plant(model, HMD(1500.0, 5), 1)
    bare = building_plant(model, "force", [1])
    for q in ("displacement", "acceleration"):
        names = [f"{q}:{f}" for f in model.dofs]
        a = coupled.frequency_response(omega, names, ["damper_force"])
        b = bare.frequency_response(omega, names, ["force:1"])
        assert np.allclose(a, b, rtol=1e-9, atol=1e-18)


def test_bare_building_run_equals_the_verifiers_foh_simulation(setup):
    model, device, quake = setup
    sim = DeviceSimulator(model, device.params, device.installation, None, FS)
    got = sim.run(quake, None)
    names = [f"displacement:{f}" for f in model.dofs] + [f"acceleration:{f}"
                                                         for f in model.dofs]
    ref = building_plant(model, "ground").select(names).discretize(1 / FS).simulate(quake)
    for name, row in zip(names, ref, strict=True):  # the same matrices: round-off only
        assert np.max(np.abs(got.outputs[name] - row)) < 1e-12 * np.max(np.abs(row))


def test_a_viscoelastic_damper_limit_matches_the_exact_linear_building(setup):
    # α → 0 and c1 → ∞ freeze the internal displacement y: F = c0 ẋ + (k0 + k1) x, linear.
    # The coupling's Newton step is then exact, and the run must equal the building with that
    # dashpot and spring added to floor 1's diagonal, simulated by the FOH model, up to the
    # force entering as a first-order-hold input (linear in time over a step): second order
    # in dt, measured 3.4e-4 of the peak 5th-floor acceleration.
    model, device, quake = setup
    p = replace(device.params, alpha_a_N_m=1e-9, alpha_b_N_m_A=0.0, c1a_Ns_m=1e13,
                c1b_Ns_m_A=0.0, c0b_Ns_m_A=0.0)
    c0, k = p.c0a_Ns_m * 2, (p.k0_N_m + p.k1_N_m) * 2
    C, K = model.C.copy(), model.K.copy()
    C[0, 0] += c0
    K[0, 0] += k
    damped = BuildingModel(model.M, K, C)
    sim = DeviceSimulator(model, p, Installation(2, 1), None, FS)
    got = sim.run(quake, Passive(0.0, 3.0))
    ref = building_plant(damped, "ground").select(["displacement:1", "acceleration:5"])
    ref = ref.discretize(1 / FS).simulate(quake)
    scale = np.max(np.abs(ref), axis=1)
    assert np.max(np.abs(got.outputs["displacement:1"] - ref[0])) < 1e-4 * scale[0]
    assert np.max(np.abs(got.outputs["acceleration:5"] - ref[1])) < 1e-3 * scale[1]
    assert np.allclose(-got.force_N, c0 * got.outputs["velocity:1"]
                       + k * got.outputs["displacement:1"], rtol=1e-4, atol=1e-6 * c0)


@pytest.mark.parametrize("current", [0.0, 3.0])
def test_100_hz_run_matches_a_1000_hz_run_within_one_percent(setup, current):
    # 3 A: the series dashpot (2.7 MN s/m a damper) made an explicit coupling diverge.
    model, device, quake = setup
    e = quake[:600]
    fine = np.interp(np.arange(e.size * 10 - 9) / 1000.0, np.arange(e.size) / FS, e)
    peaks = []
    for fs, x in ((FS, e), (1000.0, fine)):
        sim = DeviceSimulator(model, device.params, device.installation, None, fs)
        r = sim.run(x, Passive(current, 3.0))
        peaks.append((r.peak("displacement:1"), r.peak_acceleration(model.dofs),
                      np.max(np.abs(r.force_N))))
    assert np.allclose(peaks[0], peaks[1], rtol=0.01)


def test_dampers_reduce_the_first_floor_displacement_more_at_3_A_than_at_0_A(setup):
    model, device, quake = setup
    sim = DeviceSimulator(model, device.params, device.installation, None, FS)
    bare = sim.run(quake, None).peak("displacement:1")
    off = sim.run(quake, Passive(0.0, 3.0)).peak("displacement:1")
    on = sim.run(quake, Passive(3.0, 3.0)).peak("displacement:1")
    assert on < off < bare


def test_driver_lag_delays_the_current_by_its_time_constant(setup):
    model, device, quake = setup
    sim = DeviceSimulator(model, device.params, device.installation, None, FS)
    r = sim.run(quake[:100], Passive(2.0, 3.0), sensors=Sensors(driver_lag_s=0.1))
    # i_k = 2 A (1 − e^(−k dt / τ)) with the first step at k = 0 already taken.
    k = 10
    assert r.current_A[k] == pytest.approx(2.0 * (1 - np.exp(-(k + 1) * 0.01 / 0.1)), rel=1e-9)
    assert np.all(r.command_A == 2.0)


def test_sensor_noise_is_seeded(setup):
    from shakerdesign.device.controllers import make_controller

    model, device, quake = setup
    sim = DeviceSimulator(model, device.params, device.installation, None, FS)
    ctrl = make_controller("meda", device, model, FS)
    s = Sensors(accel_noise_m_s2=0.01, disp_noise_m=1e-5, force_noise_N=50.0, seed=3)
    a = sim.run(quake[:300], ctrl, sensors=s)
    b = sim.run(quake[:300], ctrl, sensors=s)
    c = sim.run(quake[:300], ctrl, sensors=replace(s, seed=4))
    assert np.array_equal(a.command_A, b.command_A)
    assert not np.array_equal(a.command_A, c.command_A)
