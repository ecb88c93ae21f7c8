"""The MR damper model and its calibration to the thesis's 1-ton damper (§3.3.2)."""

from pathlib import Path

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.device.mrdamper import (
    MRDamper,
    check_calibration,
    device_from_dict,
    harmonic_loop,
    load_device,
    loops_figure,
)
from shakerdesign.device.nonlinear import DEFAULT_SUBSTEPS

DEVICE = Path(__file__).resolve().parents[2] / "cli" / "mr-damper-1t.toml"


@pytest.fixture(scope="module")
def device():
    return load_device(DEVICE)


def test_shipped_damper_is_within_10_percent_of_the_three_thesis_figures(device):
    # §3.3.2: ~10 kN at 60 mm/s and 3 A, ~2 kN uncontrollable at 0 A, ~8 kN controllable.
    got = check_calibration(device.params, device.calibration)
    assert {k: v[0] for k, v in got.items()} == {"force_0A_N": 2000.0, "force_max_N": 10000.0,
                                                 "controllable_N": 8000.0}
    for target, achieved, rel in got.values():
        assert abs(rel) < 0.10, (target, achieved)
    assert device.params.max_current_A == 3.0
    assert (device.installation.count, device.installation.floor) == (2, 1)


@pytest.mark.slow
def test_force_at_the_design_velocity_grows_with_current(device):
    forces = [harmonic_loop(device.params, c).force_at_peak_velocity_N
              for c in (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)]
    assert np.all(np.diff(forces) > 0)


def test_loops_dissipate_more_energy_at_higher_current(device):
    # ∮ F dx over one steady cycle is the energy dissipated (J); it must be positive.
    energy = []
    for c in (0.0, 1.0, 3.0):
        loop = harmonic_loop(device.params, c)
        energy.append(float(np.sum(0.5 * (loop.force_N[1:] + loop.force_N[:-1])
                                   * np.diff(loop.x_m))))
    assert energy[0] > 0 and energy[0] < energy[1] < energy[2]


def test_substeps_at_100_hz_match_a_fine_integration_within_half_a_percent(device):
    # The simulation steps the damper at 100 Hz with its sub-steps; the reference at 2 kHz.
    ref = harmonic_loop(device.params, 3.0)
    fs, w = 100.0, 2 * np.pi
    t = np.arange(301) / fs
    x, v = 0.06 / w * np.sin(w * t), 0.06 * np.cos(w * t)
    damper = MRDamper(device.params, substeps=DEFAULT_SUBSTEPS)
    damper.u = 3.0
    f = [damper.advance(x[k], v[k], x[k + 1], v[k + 1], 3.0, 1 / fs) for k in range(300)]
    assert max(np.abs(f[200:])) == pytest.approx(max(np.abs(ref.force_N)), rel=5e-3)


def test_tangent_is_the_derivative_of_the_end_force(device):
    base = MRDamper(device.params)
    base.u = 1.0
    for k in range(20):  # into a loaded state
        base.advance(1e-4 * k, 0.01, 1e-4 * (k + 1), 0.01, 1.0, 0.01)
    state = (base.y, base.z, base.u)

    def end_force(x1, v1):
        d = MRDamper(device.params)
        d.y, d.z, d.u = state
        return d.advance(2e-3, 0.01, x1, v1, 1.0, 0.01), d

    f0, d0 = end_force(2.1e-3, 0.011)
    tx, tv = d0.tangent()
    h = 1e-7
    assert tv == pytest.approx((end_force(2.1e-3, 0.011 + h)[0] - f0) / h, rel=1e-2)
    assert tx == pytest.approx((end_force(2.1e-3 + h, 0.011)[0] - f0) / h, rel=1e-2)


def _only_A(raw):
    raw["damper"] = {"A": 301.0}


def _set(table, key, value):
    def change(raw):
        raw[table] = {**raw[table], key: value} if key else value
    return change


@pytest.mark.parametrize("change, message", [
    (_only_A, "missing"),
    (_set("pump", None, {}), "unknown table"),
    (_set("damper", None, "x"), "[damper]"),
    (_set("damper", "c1a_Ns_m", -1.0), "c1a_Ns_m"),
    (_set("damper", "eta_1_s", "fast"), "eta_1_s"),
    (_set("installation", "count", 0), "count"),
])
def test_bad_device_entries_are_one_line_errors_naming_the_entry(change, message):
    import tomllib

    raw = tomllib.loads(DEVICE.read_text())
    change(raw)
    with pytest.raises(InputError) as exc:
        device_from_dict(raw, where="dev.toml")
    text = str(exc.value)
    assert "\n" not in text and "dev.toml" in text and message in text


def test_loops_figure_is_written(device, tmp_path):
    path = loops_figure(device.params, tmp_path / "loops.png", currents=(0.0, 3.0),
                        targets=device.calibration["targets"])
    assert path.stat().st_size > 10_000
