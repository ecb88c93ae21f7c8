"""The rehearsal: its fast closed-loop form equals the sample-by-sample loop, the Bouc-Wen
reference agrees with an adaptive ODE solver, noise is seeded."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shakerdesign.hybrid.rehearsal import (
    DeviceCoupling,
    Sensors,
    monolithic_reference,
    rehearse,
    resample_ground,
)
from shakerdesign.hybrid.specimen import BoucWen
from shakerdesign.model.tower5 import tower5_model
from tests.hybrid.hybrid_cases import sine, table_design, utm_design


@pytest.mark.slow
@pytest.mark.parametrize("case", ["table", "utm"])
def test_fast_and_sample_by_sample_rehearsals_agree(case):
    d = table_design(1000.0, "feedforward") if case == "table" else utm_design(1000.0)
    g = resample_ground(sine(1.3 if case == "table" else 0.52, 0.5, 6.0), 100.0, 1000.0)
    dev = (lambda: DeviceCoupling(d.specimen.nonlinear(), 1)) if case == "utm" else (
        lambda: None)
    fast = rehearse(d.controller, d.rig, g, d.loop_delay_s, device=dev(),
                    motion_channel=d.motion_channel)
    # a saturation limit that never acts selects the sample-by-sample loop
    slow = rehearse(d.controller, d.rig, g, d.loop_delay_s, device=dev(),
                    motion_channel=d.motion_channel, sensors=Sensors(command_limit=1e30))
    scale = np.max(np.abs(fast.controller_outputs), axis=1, keepdims=True)
    np.testing.assert_allclose(fast.controller_outputs / scale, slow.controller_outputs / scale,
                               atol=1e-9)


@pytest.mark.slow
def test_bouc_wen_reference_agrees_with_solve_ivp():
    m = tower5_model()
    bw = BoucWen.eq_4_13()
    fs = 1000.0
    g = resample_ground(sine(0.52, 0.5, 10.0), 100.0, fs)
    ref = monolithic_reference(m, g, fs, device=bw, device_floor_index=0, substeps=2)
    n = 5
    Minv = np.linalg.inv(m.M)
    t = np.arange(g.size) / fs

    def rhs(tt, s):
        x, v, z = s[:n], s[n:2 * n], s[-1]
        gg = np.interp(tt, t, g)
        f = bw.alpha_N_m * z + bw.c_Ns_m * v[0] + bw.k_N_m * x[0] + bw.f0_N
        a = Minv @ (-m.K @ x - m.C @ v - np.eye(n)[0] * f) - gg
        zd = (-bw.gamma_1_mn * abs(v[0]) * z * abs(z) ** (bw.n - 1)
              - bw.beta_1_mn * v[0] * abs(z) ** bw.n + bw.A * v[0])
        return np.concatenate([v, a, [zd]])

    sol = solve_ivp(rhs, (0, t[-1]), np.zeros(2 * n + 1), t_eval=t, method="LSODA",
                    rtol=1e-8, atol=1e-12, max_step=1e-3)
    x1 = sol.y[0]
    # 1 ms sub-steps of 0.5 ms and an explicit hysteretic force: 1 % of the peak
    assert np.max(np.abs(ref.displacement[0] - x1)) < 0.01 * np.max(np.abs(x1))


@pytest.mark.slow
def test_sensor_noise_is_seeded():
    d = utm_design(1000.0)
    g = resample_ground(sine(0.52, 0.5, 2.0), 100.0, 1000.0)
    runs = [rehearse(d.controller, d.rig, g, d.loop_delay_s,
                     device=DeviceCoupling(d.specimen.nonlinear(), 1),
                     sensors=Sensors({"N": 5.0}, seed=s), motion_channel=1) for s in (4, 4, 5)]
    assert np.array_equal(runs[0].measured, runs[1].measured)
    assert not np.array_equal(runs[0].measured, runs[2].measured)


@pytest.mark.slow
def test_quantisation_rounds_to_the_adc_step():
    d = utm_design(1000.0)
    g = resample_ground(sine(0.52, 0.5, 2.0), 100.0, 1000.0)
    r = rehearse(d.controller, d.rig, g, d.loop_delay_s,
                 device=DeviceCoupling(d.specimen.nonlinear(), 1),
                 sensors=Sensors(adc_bits=12, ranges={"N": 2e4}), motion_channel=1)
    q = 2 * 2e4 / 2**12
    f = r.measured[0]
    np.testing.assert_allclose(f / q, np.round(f / q), atol=1e-9)
