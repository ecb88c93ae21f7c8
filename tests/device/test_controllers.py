"""The semi-active controllers: their switching rules, the Kalman estimate, the SNC training,
and the folded (fast) simulation giving the same currents as the step-by-step one."""

from pathlib import Path

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.device.controllers import (
    controller_settings,
    make_controller,
    parse_controller,
)
from shakerdesign.device.fidelity import train_snc
from shakerdesign.device.mrdamper import load_device
from shakerdesign.device.nonlinear import DeviceSimulator, Sensors
from shakerdesign.loads.groundmotion import kanai_tajimi
from shakerdesign.model.exciters import HMD
from shakerdesign.model.tower5 import tower5_model

DEVICE = Path(__file__).resolve().parents[2] / "cli" / "mr-damper-1t.toml"
FS = 100.0


@pytest.fixture(scope="module")
def setup():
    model, device = tower5_model(), load_device(DEVICE)
    quake = kanai_tajimi(15.0, FS, pga=0.03, seed=5).accel
    return model, device, quake


@pytest.mark.parametrize("kind, y, force, expected", [
    ("co", [5.0], 2.0, 3.0),     # desired force beyond the damper's, same sign: more current
    ("co", [1.0], 2.0, 0.0),     # the damper already gives more than desired: release
    ("co", [-5.0], 2.0, 0.0),    # desired force of the other sign: release
    ("lyap", [1.0], -2.0, 3.0),  # x̂ᵀ P B f < 0: the Lyapunov function falls faster
    ("lyap", [1.0], 2.0, 0.0),
    ("meda", [0.01], -2.0, 3.0),  # force against the velocity: dissipating, max current
    ("meda", [0.01], 2.0, 0.0),
])
def test_switching_rules(setup, kind, y, force, expected):
    model, device, _ = setup
    ctrl = make_controller(kind, device, model, FS)
    assert ctrl.decide(np.array(y), force) == expected


def test_kalman_filter_tracks_the_dampers_displacement_and_velocity(setup):
    # The passive 0 A run's measured channels (floor accelerations, dampers' displacement and
    # force) through the filter: the estimate of what the dampers see must follow the truth.
    model, device, quake = setup
    sim = DeviceSimulator(model, device.params, device.installation, None, FS)
    resp = sim.run(quake, make_controller("passive", device, model, FS, current_A=0.0))
    ctrl = make_controller("meda", device, model, FS)
    dm = ctrl.dm
    meas = np.vstack([resp.outputs[f"acceleration:{f}"] for f in model.dofs]
                     + [resp.outputs["displacement:1"]])
    estimates = []
    for k in range(meas.shape[1]):
        ctrl.step(meas[:, k], resp.force_N[k])
        estimates.append(ctrl.estimator.x.copy())
    x = np.array(estimates).T
    # measured: 0.07 % and 4.8 % relative RMS error
    for name, row, tol in (("displacement:1", dm.disp_index, 0.01),
                           ("velocity:1", dm.vel_index, 0.08)):
        true = resp.outputs[name]
        rel = np.sqrt(np.mean((x[row] - true) ** 2) / np.mean(true**2))
        assert rel < tol, (name, rel)


@pytest.mark.parametrize("kind", ["co", "lyap", "meda", "snc"])
@pytest.mark.parametrize("hmd", [False, True])
def test_folded_simulation_gives_the_step_by_step_currents(setup, kind, hmd):
    model, device, quake = setup
    sim = DeviceSimulator(model, device.params, device.installation,
                          HMD(1500.0, 5) if hmd else None, FS)
    ctrl = make_controller(kind, device, model, FS)
    sensors = Sensors(accel_noise_m_s2=0.003, disp_noise_m=1e-6, force_noise_N=20.0, seed=2)
    a = sim.run(quake[:600], ctrl, sensors=sensors)
    b = sim.run(quake[:600], ctrl, sensors=sensors, fast=False)
    assert np.allclose(a.command_A, b.command_A, rtol=0, atol=1e-9)
    assert np.allclose(a.force_N, b.force_N, rtol=0, atol=1e-6)


@pytest.mark.slow
def test_snc_training_lowers_its_cost_on_a_record_it_was_not_trained_on(setup):
    model, device, quake = setup
    settings = controller_settings(device)
    sim = DeviceSimulator(model, device.params, device.installation, None, FS)
    t = settings["snc"]

    def cost(resp):
        acc = sum(resp.outputs[f"acceleration:{f}"] ** 2 for f in model.dofs)
        return float(np.sum(t["weight_disp_1_m2"] * resp.outputs["displacement:1"] ** 2
                            + t["weight_acc_s4_m2"] * acc
                            + t["weight_force_1_N2"] * resp.force_N**2))

    untrained = make_controller("snc", device, model, FS, settings=settings)
    trained = make_controller("snc", device, model, FS, settings=settings,
                              trainer=train_snc(sim, settings))
    assert not np.allclose(untrained.W1, trained.W1)
    assert cost(sim.run(quake, trained)) < 0.8 * cost(sim.run(quake, untrained))


@pytest.mark.parametrize("spec, message", [
    ("passive", "passive:CURRENT_A"), ("passive:4", "0 ... 3 A"), ("co:1", "no argument"),
    ("pid", "expected passive"),
])
def test_bad_controller_specs_are_one_line_errors(setup, spec, message):
    model, device, _ = setup
    with pytest.raises(InputError) as exc:
        kind, current = parse_controller(spec)
        make_controller(kind, device, model, FS, current_A=current)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_unknown_settings_are_errors_naming_the_file(setup):
    _, device, _ = setup
    with pytest.raises(InputError, match=r"ctl.toml.co: unknown key 'gain'"):
        controller_settings(device, {"co": {"gain": 1.0}}, where="ctl.toml")
    with pytest.raises(InputError, match=r"ctl.toml.estimator.disp_noise_m = -1"):
        controller_settings(device, {"estimator": {"disp_noise_m": -1}}, where="ctl.toml")
