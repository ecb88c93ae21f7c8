"""[hybrid] job tables: validated like every job table, with the closest key suggested."""

import numpy as np
import pytest
import scipy.signal as ss

from shakerdesign.core.errors import InputError
from shakerdesign.hybrid.spec import hybrid_job_from_dict

BASE = {"model": {"builtin": "tower5"},
        "hybrid": {"partition": "drift", "interface_floor": 1, "fs_hz": 1000.0,
                   "sine_hz": 0.52, "sine_amplitude_m_s2": 5.0,
                   "transfer": {"preset": "utm-servo"}, "device": {"preset": "eq-4.13"}}}


def _with(**hybrid):
    return {**BASE, "hybrid": {**BASE["hybrid"], **hybrid}}


def test_unknown_keys_and_tables_name_the_closest():
    with pytest.raises(InputError, match=r"\[hybrid\].fs_Hz: unknown key; did you mean `fs_hz`"):
        hybrid_job_from_dict(_with(fs_Hz=100.0))
    with pytest.raises(InputError, match=r"\[hybrid\.transfer\]\.presett: .*`preset`"):
        hybrid_job_from_dict(_with(transfer={"presett": "utm-servo"}))
    with pytest.raises(InputError, match=r"unknown table \[hybryd\]; did you mean \[hybrid\]"):
        hybrid_job_from_dict({**BASE, "hybryd": {}})


def test_a_floor_outside_the_model_is_refused():
    with pytest.raises(InputError, match="interface_floor = 9"):
        hybrid_job_from_dict(_with(interface_floor=9))


def test_device_parameters_default_to_eq_4_13_and_can_be_overridden():
    job = hybrid_job_from_dict(_with(device={"preset": "eq-4.13", "c_Ns_m": 1000.0}))
    bw = job.specimen(job.partition())
    assert bw.c_Ns_m == 1000.0 and bw.alpha_N_m == 13288.130
    with pytest.raises(InputError, match="missing"):
        job = hybrid_job_from_dict(_with(device={"type": "bouc-wen", "A": 1.0}))
        job.specimen(job.partition())


def test_transfer_fitted_from_a_white_noise_record(tmp_path):
    fs, wn = 200.0, 2 * np.pi * 7.4
    u = np.random.default_rng(0).standard_normal(40000)
    y = ss.lfilter(*ss.bilinear([wn**2], [1, 2 * 0.7 * wn, wn**2], fs), u)
    np.savetxt(tmp_path / "wn.csv", np.column_stack([u, y]), delimiter=",",
               header="command_m,measured_m")
    job = hybrid_job_from_dict(_with(transfer={"record": "wn.csv", "quantity": "displacement",
                                               "record_fs_hz": fs, "order": [0, 2]}),
                               base=tmp_path)
    g = job.transfer_system()
    assert np.degrees(np.angle(g.freqresp([5.0])[0])) == pytest.approx(-60.0, abs=2.0)


@pytest.mark.slow
def test_a_rig_profile_saturates_the_command_and_the_run_is_refused(tmp_path):
    from shakerdesign.core.limits import RigLimitError
    from shakerdesign.hybrid.design import rehearse_design
    from shakerdesign.hybrid.run import _command_limit, design_job, run_hybrid

    (tmp_path / "utm.toml").write_text('name = "utm"\nunit = "m"\nmax_stroke_m = 0.002\n')
    raw = {**_with(fs_hz=200.0, sine_amplitude_m_s2=0.5, sine_duration_s=6.0, tail_s=0.0,
                   band_hz=[0.1, 5.0], controller="feedforward"),
           "rig": {"file": "utm.toml"}}
    job = hybrid_job_from_dict(raw, base=tmp_path)
    with pytest.raises(RigLimitError, match=r"the UTM's stroke .* exceeds the rig's stroke "
                       r"limit 2 mm by .* at t = "):
        run_hybrid(job)
    # the rehearsal itself plays the rig's saturation
    d = design_job(job)
    accel, fs, _ = job.ground_motion()
    res = rehearse_design(d, accel, fs, sensors=job.sensors_for(0.0, None, _command_limit(job, d)))
    assert res.criteria["saturated_samples"] > 0
    assert np.max(np.abs(res.record.output("command"))) > 0.002  # what was asked
    cmd = res.record.true_motion
    # what the UTM did: the stroke plus the overshoot of a damped servo (zeta 0.7: 4.6 %) on a
    # clipped command; 10 % bounds it
    assert np.max(np.abs(cmd)) < 1.1 * 0.002


@pytest.mark.slow
def test_the_mr_damper_of_the_device_files_in_the_utm():
    """The modified Bouc-Wen damper of shakerdesign.device (cli/mr-damper-1t.toml, two
    dampers at 1 A) as the experimental part: the rehearsal reproduces the drift."""
    from pathlib import Path

    from shakerdesign.hybrid.design import rehearse_design
    from shakerdesign.hybrid.run import design_job

    cli = Path(__file__).resolve().parents[2] / "cli"
    job = hybrid_job_from_dict(_with(controller="feedforward", band_hz=[0.1, 10.0],
                                     sine_amplitude_m_s2=0.5, sine_duration_s=20.0,
                                     device={"type": "mr-damper", "file": "mr-damper-1t.toml",
                                             "current_A": 1.0}), base=cli)
    d = design_job(job)
    assert d.specimen.count == 2 and d.stability.stable
    accel, fs, _ = job.ground_motion()
    res = rehearse_design(d, accel, fs)
    assert res.criteria["drift"]["nrms_pct"] < 2.0
    bad = hybrid_job_from_dict(_with(device={"type": "mr-damper", "file": "mr-damper-1t.toml",
                                             "current_A": 9.0}), base=cli)
    with pytest.raises(InputError, match="current_A = 9"):
        bad.specimen(bad.partition())
