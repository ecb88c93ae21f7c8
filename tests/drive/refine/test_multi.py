"""Several exciters refined together (drive.refine.multi): each within its own rig.

A three-storey shear building with an LMS on floor 1 and an HMD on floor 3 under a short
quake: the unconstrained two-exciter design reproduces both targets, and is then refined
within rigs that cut its peaks.
"""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import RigProfile
from shakerdesign.drive.filters import BandLimit
from shakerdesign.drive.mimo import MimoOptions, design_mimo
from shakerdesign.drive.refine.multi import ExciterLimitProblem, refine_exciters_to_limits
from shakerdesign.loads.groundmotion import kanai_tajimi
from shakerdesign.model.building import rayleigh_damping, shear_building
from shakerdesign.model.exciter_array import couple_exciters
from shakerdesign.model.exciters import HMD, LMS
from shakerdesign.verify.multi_player import played_responses

TARGETS = ["1:acceleration", "3:acceleration"]
LABELS = ["lms1", "hmd3"]
OUTPUTS = ["acceleration:1", "acceleration:3"]


@pytest.fixture(scope="module")
def case():
    model = shear_building([2.0e4, 1.5e4, 1.0e4], [4.0e7, 3.0e7, 2.0e7])
    model = model.with_damping(rayleigh_damping(model, 0.02))
    exciters = [LMS(300.0, 1), HMD(200.0, 3)]
    quake = kanai_tajimi(4.0, 100.0, pga=1.0, seed=4)
    design = design_mimo(model, exciters, quake, TARGETS,
                         MimoOptions(band_limit=BandLimit.from_hz(0.5, 20.0),
                                     envelope_s=(0.5, 1.0), labels=tuple(LABELS)))
    plant = couple_exciters(model, exciters, LABELS)
    play = played_responses(model, exciters, design.commands, design.fs, OUTPUTS, LABELS)
    return model, exciters, design, plant, play


def _problem(case, u_init=None):
    model, exciters, design, plant, _ = case
    return ExciterLimitProblem(plant, design.fs, design.result.target_grid, design.targets,
                               LABELS, exciters,
                               u_init=design.commands if u_init is None else u_init,
                               envelope_s=(0.5, 1.0))


def _rel(case, commands):
    model, exciters, design, _, _ = case
    y = played_responses(model, exciters, commands, design.fs, OUTPUTS, LABELS).response
    ref = design.result.target_grid
    return np.sqrt(np.sum((y - ref) ** 2, axis=1) / np.sum(ref**2, axis=1))


def _rigs(play, share=0.4):
    """Rigs at ``share`` of the unconstrained peaks: the LMS's force, stroke and stroke
    velocity, the HMD's acceleration and stroke, 5 % margin."""
    pk = play.peaks()
    return [RigProfile(max_force_N=share * pk["lms1"]["force_peak_N"],
                       max_stroke_m=share * pk["lms1"]["stroke_peak_m"],
                       max_velocity_m_s=share * pk["lms1"]["stroke_velocity_peak_m_s"],
                       margin=0.05),
            RigProfile(max_accel_m_s2=share * pk["hmd3"]["device_acceleration_peak_m_s2"],
                       max_stroke_m=share * pk["hmd3"]["stroke_peak_m"], margin=0.05)]


def test_commands_that_fit_every_rig_come_back_unrefined(case):
    _, _, design, _, play = case
    out = refine_exciters_to_limits(_problem(case), _rigs(play, share=2.0))
    assert not out.refined
    np.testing.assert_array_equal(out.commands, design.commands)


@pytest.fixture(scope="module")
def refined(case):
    rigs = _rigs(case[4])
    return rigs, refine_exciters_to_limits(_problem(case), rigs)


def test_every_exciter_stays_within_its_rig_less_the_margin_on_the_full_model(case, refined):
    """Refined within rigs at 40 % of the unconstrained peaks: every exciter's played peak is
    within its rig's limit less the 5 % margin (checked by an independent play), both end at
    rest (stroke within 1e-4 of its bound: the solver's tolerance on the knots)."""
    model, exciters, _, _, _ = case
    rigs, out = refined
    assert out.refined
    again = played_responses(model, exciters, out.commands, 100.0, OUTPUTS, LABELS).peaks()
    for label, rig in zip(LABELS, rigs, strict=True):
        peaks = again[label]
        assert peaks["stroke_peak_m"] <= 0.95 * rig.max_stroke_m * (1 + 1e-9)
        assert abs(out.end_values[label]["stroke"]) <= 1e-4 * rig.max_stroke_m
    assert again["lms1"]["force_peak_N"] <= 0.95 * rigs[0].max_force_N * (1 + 1e-9)
    assert again["lms1"]["stroke_velocity_peak_m_s"] \
        <= 0.95 * rigs[0].max_velocity_m_s * (1 + 1e-9)
    assert again["hmd3"]["device_acceleration_peak_m_s2"] \
        <= 0.95 * rigs[1].max_accel_m_s2 * (1 + 1e-9)
    assert all(v <= 1.0 for r in out.used_of_limit().values() for v in r.values())
    assert np.all(out.commands[:, 0] == 0) and np.all(out.commands[:, -1] == 0)


def test_the_joint_refinement_errs_less_than_the_design_scaled_to_fit(case, refined):
    """The scaled design is one of the commands the QP may choose (it fits every rig); the
    QP minimises the weighted error, so both targets together err less (the weighted sum of
    squares, up to the knots' interpolation: 2 % of it)."""
    _, _, design, _, play = case
    rigs, out = refined
    pk = play.peaks()
    ratios = [0.95 * r / p for r, p in (
        (rigs[0].max_force_N, pk["lms1"]["force_peak_N"]),
        (rigs[0].max_stroke_m, pk["lms1"]["stroke_peak_m"]),
        (rigs[0].max_velocity_m_s, pk["lms1"]["stroke_velocity_peak_m_s"]),
        (rigs[1].max_accel_m_s2, pk["hmd3"]["device_acceleration_peak_m_s2"]),
        (rigs[1].max_stroke_m, pk["hmd3"]["stroke_peak_m"]))]
    scaled = min(ratios) * design.commands
    e_qp, e_scaled = _rel(case, out.commands), _rel(case, scaled)
    assert np.sum(e_qp**2) < 0.98 * np.sum(e_scaled**2)
    assert np.all(e_qp < 1.0)


def test_an_exciter_without_a_rig_is_only_brought_to_rest(case):
    """Only the HMD limited: the LMS may exceed what the other rig would allow."""
    _, _, _, _, play = case
    rig = _rigs(play)[1]
    out = refine_exciters_to_limits(_problem(case), [None, rig])
    assert out.limits["lms1"] == {}
    assert out.peaks["hmd3"]["stroke"] <= 0.95 * rig.max_stroke_m * (1 + 1e-9)
    assert abs(out.end_values["lms1"]["stroke"]) < 1e-4 * play.peaks()["lms1"]["stroke_peak_m"]


@pytest.mark.parametrize("rigs, u_init, match", [
    ([None, None], None, "no exciter has a limit"),
    ([RigProfile(max_stroke_m=0.1)], None, "1 rigs and 2 exciters"),
    ([RigProfile(max_stroke_m=0.1)] * 2, np.zeros((2, 5)), r"the commands are \(2, 5\)"),
])
def test_bad_input_is_one_input_error(case, rigs, u_init, match):
    with pytest.raises(InputError, match=match):
        refine_exciters_to_limits(_problem(case, u_init), rigs)


def test_commands_below_their_bound_keep_within_their_rigs_ramps(case):
    """Stroke-limited rigs with 1 s ramps and no command limit: the rig's ramp criterion
    scales with each command's own peak, and every channel passes it (and every other DAQ
    check) as the command-file check measures it."""
    from shakerdesign.export.rig import evaluate_limits
    from shakerdesign.export.signal import CommandSignal

    _, exciters, _, _, play = case
    pk = play.peaks()
    rigs = [RigProfile(max_stroke_m=0.4 * pk[lb]["stroke_peak_m"], ramp_in_s=1.0,
                       ramp_out_s=1.0, margin=0.05) for lb in LABELS]
    out = refine_exciters_to_limits(_problem(case), rigs)
    assert out.refined
    for j, (lb, ex, rig) in enumerate(zip(LABELS, exciters, rigs, strict=True)):
        one = CommandSignal(out.commands[j:j + 1], 100.0, [lb], [ex.command_unit])
        checks = {c.limit: c for c in evaluate_limits(one, rig)}
        assert checks["ramp_in"].passed and checks["ramp_out"].passed, lb
        assert out.peaks[lb]["stroke"] <= 0.95 * rig.max_stroke_m * (1 + 1e-9)


def test_a_failed_solve_is_refused_with_each_exciters_excess(case, monkeypatch):
    """The solver's own failure (here forced) comes back as a SolverError naming how far the
    designed commands exceed each exciter's bounds: the rigs at 40 % of the designed peaks,
    less 5 %, are exceeded by 1 / (0.4 * 0.95) - 1 = 163 %."""
    import shakerdesign.drive.refine.multi as multi
    from shakerdesign.core.errors import SolverError

    def failing(*args, **kwargs):
        raise SolverError("refinement: CLARABEL status 'PrimalInfeasible'")

    monkeypatch.setattr(multi, "solve", failing)
    with pytest.raises(SolverError, match=r"refinement of 2 exciters: .*PrimalInfeasible.*; "
                       r"the designed commands exceed lms1's command bound by 163 %.*"
                       r"hmd3's stroke bound by 163 %") as err:
        refine_exciters_to_limits(_problem(case), _rigs(case[4]))
    assert "\n" not in str(err.value)


def _sampled(case, n, seed):
    """``n`` buildings sampled around the case's (1 % frequency, 20 % damping COVs), every
    exciter on each, at the design's rate."""
    from shakerdesign.model.uncertainty import modal_uncertainty, sample_buildings

    model, exciters, design, _, _ = case
    cov = modal_uncertainty(model.n_dofs, 0.01, 0.2)
    models = sample_buildings(model, cov, n, np.random.default_rng(seed)).models
    return tuple(couple_exciters(m, exciters, LABELS).discretize(1.0 / design.fs)
                 for m in models)


def _worst_stroke_over_bound(plants, commands, rigs):
    return max(float(np.max(np.abs(p.simulate(commands, outputs=[f"stroke:{lb}"])[0])))
               / (0.95 * rig.max_stroke_m)
               for p in plants for lb, rig in zip(LABELS, rigs, strict=True))


def test_scenario_limited_refinement_holds_every_exciters_limits_on_the_sampled_buildings(
        case, refined):
    """Refined on the model alone, some of 3 sampled buildings take an exciter past its stroke
    bound; with them as scenarios every exciter stays within its bounds on each (and on the
    model), and the record says so."""
    rigs, alone = refined
    plants = _sampled(case, 3, seed=5)
    assert _worst_stroke_over_bound(plants, alone.commands, rigs) > 1.0
    problem = ExciterLimitProblem(**{**_problem(case).__dict__, "scenarios": plants})
    out = refine_exciters_to_limits(problem, rigs)
    assert out.refined
    assert _worst_stroke_over_bound(plants, out.commands, rigs) <= 1.0 + 1e-9
    assert all(v <= 1.0 for r in out.used_of_limit().values() for v in r.values())
    worst = out.to_dict()["scenario_peak_over_bound"]
    assert set(worst) == set(LABELS) and max(worst["lms1"].values()) <= 1.0
    assert "scenario_peak_over_bound" in out.attempts[-1]
