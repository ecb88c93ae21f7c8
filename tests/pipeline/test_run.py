"""Design: band-stop and envelope shapes, the inverse command, least squares, pre-roll, bands."""

import numpy as np
import pytest

from shakerdesign.drive.filters import BandLimit, bandstop_gain, envelope, notch_gain
from shakerdesign.drive.inverse import propose_bands
from shakerdesign.loads import Load
from shakerdesign.loads.groundmotion import kanai_tajimi
from shakerdesign.model.building import modal_analysis, rayleigh_damping, shear_building
from shakerdesign.model.exciters import LMS
from shakerdesign.model.plant import pencil_zeros
from shakerdesign.pipeline.run import run_design


def damped_chain(n, m=1.0e4, k=2.0e7, zeta=0.02):
    model = shear_building([m] * n, [k] * n)
    return model.with_damping(rayleigh_damping(model, zeta))


# ------------------------------------------------------------------------------ filter shapes


def test_notch_is_one_at_its_edges_and_outside_and_zero_at_mid_band():
    # Eq. 3.6 with the ω1 offset; the points are exact in binary so the values are exact.
    w1, w2 = 2.0, 6.0
    omega = np.array([0.0, 1.0, w1, 4.0, w2, 7.0, 100.0])
    np.testing.assert_array_equal(notch_gain(omega, w1, w2), [1, 1, 1, 0, 1, 1, 1])
    # quarter points: ½cos(π/2) + ½ = ½
    np.testing.assert_allclose(notch_gain([3.0, 5.0], w1, w2), 0.5, atol=1e-15)


def test_several_bands_multiply():
    omega = np.linspace(0, 20, 2001)
    bands = [[2.0, 6.0], [5.0, 9.0], [12.0, 13.0]]
    expected = np.prod([notch_gain(omega, a, b) for a, b in bands], axis=0)
    np.testing.assert_array_equal(bandstop_gain(omega, bands), expected)
    np.testing.assert_array_equal(bandstop_gain(omega, []), 1.0)


def test_band_limit_edges():
    lim = BandLimit(lo_stop=1.0, lo_pass=3.0, hi_pass=10.0, hi_stop=14.0)
    omega = np.array([0.0, 1.0, 2.0, 3.0, 6.0, 10.0, 12.0, 14.0, 20.0])
    np.testing.assert_allclose(lim.gain(omega), [0, 0, 0.5, 1, 1, 1, 0.5, 0, 0], atol=1e-15)
    hz = BandLimit.from_hz(0.5, 10.0, taper=0.2)
    two_pi = 2 * np.pi
    np.testing.assert_allclose([hz.lo_stop, hz.lo_pass, hz.hi_pass, hz.hi_stop],
                               [0.4 * two_pi, 0.5 * two_pi, 10 * two_pi, 12 * two_pi])


@pytest.mark.parametrize("shape", ["cosine", "linear"])
def test_envelope_is_zero_at_both_ends_and_one_inside(shape):
    fs, t1, t2 = 100.0, 1.0, 2.0
    w = envelope(1000, fs, t1, t2, shape)
    assert w[0] == 0.0 and w[-1] == 0.0
    np.testing.assert_array_equal(w[100:800], 1.0)
    assert np.all(np.diff(w[:100]) > 0) and np.all(np.diff(w[800:]) < 0)
    np.testing.assert_array_equal(envelope(50, fs, 0.0, 0.0), 1.0)


# ------------------------------------------------------------------------------- the command


def kt_load(duration=20.0, fs=100.0):
    return kanai_tajimi(duration, fs, pga=2.0, seed=11)


def test_lms_command_reproduces_the_targeted_acceleration_without_band_stop():
    model = damped_chain(4)
    run = run_design(model, LMS(500.0, 4), kt_load(), ["4:acceleration"], bands="none",
                     envelope_s=(1.0, 1.0))
    err = run.errors.get(4, "acceleration")
    assert err["e_t"] < 1e-3 and err["e_f"] < 1e-3
    # The envelope ramps live in the pre- and post-roll: the command starts and ends at 0.
    assert run.design.command[0] == 0.0 and run.design.command[-1] == 0.0


def test_lms_command_reproduces_a_random_force_target():
    model = damped_chain(3)
    rng = np.random.default_rng(2)
    load = Load("force", rng.standard_normal((3, 2000)) * 1e3, 100.0, [1, 2, 3])
    run = run_design(model, LMS(300.0, 2), load, ["3:displacement"], bands="none",
                     envelope_s=(1.0, 1.0))
    assert run.errors.get(3, "displacement")["e_t"] < 1e-3


def test_weighted_least_squares_with_a_zero_weight_is_the_single_target_design():
    model = damped_chain(4)
    load = kt_load(10.0)
    single = run_design(model, LMS(500.0, 4), load, ["4:acceleration"], bands="none",
                        envelope_s=(1.0, 1.0))
    pair = run_design(model, LMS(500.0, 4), load, ["4:acceleration", "2:acceleration"],
                      weights=[1.0, 0.0], bands="none", envelope_s=(1.0, 1.0))
    assert pair.design.preroll_s == single.design.preroll_s
    a, b = pair.design.command, single.design.command
    # T̄Y/|T|² against Y/T: the same number up to rounding of one complex division per bin.
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * np.abs(b).max())


def test_weighted_least_squares_of_two_targets_lies_between_them():
    model = damped_chain(4)
    load = kt_load(10.0)
    targets = ["4:acceleration", "2:acceleration"]
    e = {}
    for w in ([1.0, 0.0], [1.0, 1.0], [0.0, 1.0]):
        run = run_design(model, LMS(500.0, 4), load, targets, weights=w, bands="none",
                         envelope_s=(1.0, 1.0))
        e[tuple(w)] = [run.errors.get(4, "acceleration")["rel_rms"],
                       run.errors.get(2, "acceleration")["rel_rms"]]
    # Each weight-only target is met; the equal-weight compromise is worse on floor 4 than the
    # floor-4 design and worse on floor 2 than the floor-2 design, better on each than the other.
    assert e[(1.0, 0.0)][0] < 1e-3 and e[(0.0, 1.0)][1] < 1e-3
    assert e[(1.0, 0.0)][0] < e[(1.0, 1.0)][0] < e[(0.0, 1.0)][0]
    assert e[(0.0, 1.0)][1] < e[(1.0, 1.0)][1] < e[(1.0, 0.0)][1]


def discrete_zeros(plant, output: str, dt: float) -> np.ndarray:
    """Zeros (z-plane) of one channel of the FOH model: the Rosenbrock pencil's eigenvalues."""
    sub = plant.select([output], ["command"]).observed()
    d = sub.discretize(dt)
    return pencil_zeros(d.Ad, d.Bd, d.Cd, d.Dd)


def test_far_target_is_non_minimum_phase_gets_a_preroll_and_is_reproduced():
    # LMS on floor 3, target floor-1 displacement: relative degree 6, so the sampled (FOH) model
    # has sampling zeros outside the unit circle and its inverse is non-causal.
    model = damped_chain(3)
    lms = LMS(500.0, 3)
    fs = 100.0
    assert np.max(np.abs(discrete_zeros(lms.couple(model), "displacement:1", 1 / fs))) > 1.0
    rng = np.random.default_rng(1)
    load = Load("force", rng.standard_normal((3, 2000)) * 1e3, fs, [1, 2, 3])
    run = run_design(model, lms, load, ["1:displacement"], bands="none", envelope_s=(0.0, 1.0))
    d = run.design
    assert d.noncausal_s > 0 and d.preroll_s >= d.noncausal_s
    assert d.truncated_energy_fraction < 1e-6  # measured 8e-10
    assert run.errors.get(1, "displacement")["e_t"] < 1e-3  # measured 1.4e-5


# Five DOFs (relative degree 10) need a longer non-causal part than the design filter's
# impulse-response energy suggests; the default pre-roll must cover it (it used not to:
# 0.68 s and e_t = 0.23).
def test_five_dof_far_target_is_reproduced_with_the_default_preroll():
    model = damped_chain(5)
    rng = np.random.default_rng(1)
    load = Load("force", rng.standard_normal((5, 2000)) * 1e3, 100.0, [1, 2, 3, 4, 5])
    run = run_design(model, LMS(500.0, 5), load, ["1:displacement"], bands="none",
                     envelope_s=(0.0, 1.0))
    assert run.errors.get(1, "displacement")["e_t"] < 1e-3


def test_five_dof_far_target_is_reproduced_with_a_longer_preroll():
    model = damped_chain(5)
    rng = np.random.default_rng(1)
    load = Load("force", rng.standard_normal((5, 2000)) * 1e3, 100.0, [1, 2, 3, 4, 5])
    run = run_design(model, LMS(500.0, 5), load, ["1:displacement"], bands="none",
                     envelope_s=(1.0, 1.0), preroll_s=2.0)
    assert run.errors.get(1, "displacement")["e_t"] < 1e-3


# ------------------------------------------------------------------------------ band proposal


def test_propose_bands_finds_the_drive_point_antiresonance_of_a_two_dof_chain():
    m1, m2, k1, k2 = 2.0e4, 1.0e4, 4.0e7, 1.5e7
    model = shear_building([m1, m2], [k1, k2])
    model = model.with_damping(rayleigh_damping(model, 0.02))
    plant = LMS(200.0, 1).couple(model)
    omega1 = modal_analysis(model).omega[0]
    prop = propose_bands(plant, ["acceleration:1"], 2 * np.pi * 40, omega_first=omega1)
    w_anti = np.sqrt(k2 / m2)
    # Floor-1 accelerance from a force on floor 1: −s²(m2 s² + c22 s + k2)/det; the product of
    # the quadratic's roots is k2/m2 whatever the damping, so |z| = √(k2/m2) to rounding.
    finite = [z for z in prop.zeros_rad_s if abs(z) > 1e-3 * omega1]
    assert len(finite) >= 1
    np.testing.assert_allclose([abs(z) for z in finite], w_anti, rtol=1e-8)
    assert len(prop.notches_rad_s) == 1
    lo, hi = prop.notches_rad_s[0]
    assert lo < w_anti < hi
    # The double zero at the origin (force → acceleration) gets a high-pass edge, not a notch.
    assert prop.band_limit is not None and prop.band_limit.lo_pass < omega1


def test_band_limited_target_uses_the_designs_own_envelope_shape():
    # errors_band compares with G·y padded like the design's target; with linear ramps the
    # post-roll taper must be linear too (a cosine taper there gave 8.5e-4; the match, 9e-6).
    from shakerdesign.jobs.job import demo_job

    job = demo_job()
    run = run_design(job.model, job.exciter, job.load, job.targets, bands="none",
                     band_limit_hz=(0.15, 8.0), envelope_s=(2.0, 5.0), envelope_shape="linear")
    assert run.design.envelope_shape == "linear"
    assert run.errors_band.get(5, "acceleration")["rel_rms"] < 1e-4


# ------------------------------------------------------------------------------ pre-roll motion


def _preroll_case():
    import dataclasses

    from shakerdesign.core.units import G0
    from shakerdesign.model.exciters import HMD

    model = shear_building([1000.0, 1000.0, 1000.0], [3e6, 2e6, 1e6])
    model = dataclasses.replace(model, C=rayleigh_damping(model, 0.02))
    quake = kanai_tajimi(8.0, 50.0, pga=0.05 * G0, seed=1)
    # the roof HMD reproducing floor 1: a non-causal command of ~9 s; 2 s of pre-roll cut it,
    # and the command's start after a 0.2 s ramp sets the building moving before t = 0
    return dict(model=model, exciter=HMD(200.0, 3), load=quake, targets=["1:acceleration"],
                envelope_s=(0.2, 2.0), preroll_s=2.0)


def test_a_preroll_over_its_motion_bound_is_reshaped_and_keeps_its_length():
    from shakerdesign.pipeline.run import design

    case = _preroll_case()
    plain = design(**case)
    assert plain.preroll_motion()["preroll_peak_fraction"] > 0.03  # 3.3 %: over the bound
    result = design(**case, preroll_motion_max=0.02)
    pre = result.preroll_motion()
    assert pre["preroll_peak_fraction"] <= 0.02 and result.design.preroll_s == 2.0
    assert 0 < result.design.info["preroll_taper"] <= 1.0
    assert result.design.to_dict()["preroll_taper"] == result.design.info["preroll_taper"]
    assert any("reshaped" in n for n in result.notes)
    # the record is still reproduced as before: the reshaping acts before t = 0
    assert result.target_errors()[0]["e_t"] == pytest.approx(plain.target_errors()[0]["e_t"],
                                                            rel=0.02)
    # shortening alone keeps no pre-roll within the bound: every shorter one moves more
    for k in (1, 2, 3):
        shorter = design(**{**case, "preroll_s": 2.0 * 0.75**k})
        assert shorter.preroll_motion()["preroll_peak_fraction"] > 0.02


def test_without_a_motion_bound_the_preroll_is_not_reshaped():
    case = _preroll_case()
    case.pop("load")
    small = kanai_tajimi(2.0, 50.0, pga=0.5, seed=1)
    result = run_design(case.pop("model"), case.pop("exciter"), small, **case)
    assert "preroll_taper" not in result.design.info
    assert "preroll_taper" not in result.design.to_dict()
