"""Several exciters in one drive (drive.mimo): the pseudo-inverse of the transfer matrix.

The fast cases use a three-storey shear building; the slow ones are the issue's: two LMS on the
76-story benchmark (floors 50 and 76) and two HMDs on the five-story tower (floors 3 and 5)
under El Centro 1940, each beside the single-exciter design, with a per-floor table.
"""

import time
from pathlib import Path

import numpy as np
import pytest
import scipy.fft as sfft
import scipy.signal as ss

from shakerdesign.core.errors import InputError
from shakerdesign.drive.filters import BandLimit
from shakerdesign.drive.inverse import DesignOptions, design_command
from shakerdesign.drive.mimo import (
    ExciterBand,
    MimoOptions,
    design_mimo,
    mimo_command,
    regularised_solve,
)
from shakerdesign.loads import Load
from shakerdesign.loads.groundmotion import kanai_tajimi, read_record, scale_to_pga
from shakerdesign.model.building import rayleigh_damping, shear_building
from shakerdesign.model.exciter_array import couple_exciters
from shakerdesign.model.exciters import HMD, LMS
from shakerdesign.model.plant import building_plant, simulate_lsim
from shakerdesign.verify.multi_player import played_responses
from tests.conftest import shared

FS = 100.0
BAND = BandLimit.from_hz(0.5, 30.0)
ENVELOPE = (0.5, 1.0)


@pytest.fixture(scope="module")
def model():
    m = shear_building([2.0e4, 1.5e4, 1.0e4], [4.0e7, 3.0e7, 1.5e7])
    return m.with_damping(rayleigh_damping(m, 0.02))


@pytest.fixture(scope="module")
def quake():
    return kanai_tajimi(4.0, FS, pga=1.0, seed=5)


def _target(model, quake, names, n_post):
    plant = building_plant(model, "ground").select(names).discretize(1 / FS)
    y = plant.simulate(np.concatenate([quake.accel, np.zeros(n_post)])[None])
    return y[:, : quake.accel.size], y[:, quake.accel.size :]


def test_square_pseudo_inverse_is_the_exact_inverse_to_round_off(model):
    """n_t = n_e, full rank, λ = 0: the SVD solution equals T⁻¹ Y bin by bin (the building's
    2 x 2 transfer matrix from two exciters to two floors, and a random 3 x 3 one)."""
    plant = couple_exciters(model, [LMS(200.0, 1), HMD(100.0, 3)]).discretize(1 / FS)
    omega = 2 * np.pi * np.linspace(0.3, 45.0, 400)
    names = ["acceleration:1", "acceleration:3"]
    T = plant.frequency_response(omega, outputs=names)
    rng = np.random.default_rng(0)
    Y = rng.standard_normal((2, omega.size)) + 1j * rng.standard_normal((2, omega.size))
    U, dropped, cond = regularised_solve(T, Y, np.array([1.0, 3.0]))
    exact = np.linalg.solve(np.moveaxis(T, -1, 0), Y.T[:, :, None])[:, :, 0].T
    assert not dropped.any()
    np.testing.assert_allclose(U, exact, rtol=1e-10 * float(cond.max()), atol=0)
    T3 = rng.standard_normal((3, 3, 50)) + 1j * rng.standard_normal((3, 3, 50))
    Y3 = rng.standard_normal((3, 50)) + 0j
    U3, _, cond3 = regularised_solve(T3, Y3, np.ones(3))
    exact3 = np.linalg.solve(np.moveaxis(T3, -1, 0), Y3.T[:, :, None])[:, :, 0].T
    assert np.max(np.abs(U3 - exact3)) <= 1e-13 * float(cond3.max()) * np.max(np.abs(exact3))


def test_one_exciter_one_target_is_the_single_exciter_design(model, quake):
    """With one exciter the pseudo-inverse is U = G Y / T: the same command as
    drive.inverse.design_command, pre-roll and all."""
    lms = LMS(200.0, 3)
    n_post = 100
    y, decay = _target(model, quake, ["acceleration:3"], n_post)
    one = design_command(lms.couple(model).discretize(1 / FS), y, decay, DesignOptions(
        targets=["acceleration:3"], fs=FS, band_limit=BAND, envelope_s=(0.5, 1.0)))
    many = mimo_command(couple_exciters(model, [lms]).discretize(1 / FS), ["acceleration:3"],
                        y, decay, MimoOptions(band_limit=BAND, envelope_s=(0.5, 1.0)))
    assert many.preroll_s == one.preroll_s and many.noncausal_s == one.noncausal_s
    np.testing.assert_allclose(many.commands[0], one.command,
                               atol=1e-9 * np.max(np.abs(one.command)))
    np.testing.assert_allclose(many.target_band, one.target_band, atol=1e-12)


def test_two_exciters_reproduce_two_floors_and_the_play_agrees(model, quake):
    """Two LMS reproduce floors 1 and 3 to the band-limited target, where one cannot; the
    prediction equals the time-stepped play (FOH) and scipy's lsim of the continuous model."""
    exciters = [LMS(200.0, 1), LMS(200.0, 3)]
    targets = ["1:acceleration", "3:acceleration"]
    opts = MimoOptions(band_limit=BAND, envelope_s=ENVELOPE)
    two = design_mimo(model, exciters, quake, targets, opts)
    one = design_mimo(model, exciters[1:], quake, targets[1:], opts)
    assert max(two.rel_rms_band.values()) < 2e-3
    assert one.floor_rel_rms()["acceleration:1"] > 0.3
    play = played_responses(model, exciters, two.commands, FS, list(two.outputs))
    peak = np.max(np.abs(two.predicted))
    np.testing.assert_allclose(play.response, two.predicted, atol=1e-9 * peak)
    plant = couple_exciters(model, exciters).select(list(two.outputs))
    lsim = simulate_lsim(plant, two.commands, 1 / FS)
    np.testing.assert_allclose(lsim, two.predicted, atol=1e-6 * peak)
    assert two.floor_rel_rms(play.response) == pytest.approx(two.floor_rel_rms(), abs=1e-9)
    assert set(play.peaks()) == {"lms1", "lms3"}


def test_least_squares_over_more_targets_than_exciters(model, quake):
    """Two exciters, three targets: the weighted least-squares compromise; a heavy weight on
    one target pulls its error down."""
    exciters = [LMS(200.0, 1), LMS(200.0, 3)]
    targets = ["1:acceleration", "2:acceleration", "3:acceleration"]
    even = design_mimo(model, exciters, quake, targets, MimoOptions(band_limit=BAND,
                                                                    envelope_s=ENVELOPE))
    heavy = design_mimo(model, exciters, quake, targets, MimoOptions(
        band_limit=BAND, envelope_s=ENVELOPE, weights=[1.0, 100.0, 1.0]))
    assert heavy.rel_rms_band["acceleration:2"] < 0.5 * even.rel_rms_band["acceleration:2"]
    assert even.result.singular_bins == 1  # ω = 0: a force gives a floor no static acceleration


def test_tikhonov_regularisation_trades_error_for_a_smaller_command(model, quake):
    exciters = [LMS(200.0, 1), LMS(200.0, 3)]
    targets = ["1:acceleration", "3:acceleration"]
    plain = design_mimo(model, exciters, quake, targets, MimoOptions(band_limit=BAND))
    reg = design_mimo(model, exciters, quake, targets, MimoOptions(band_limit=BAND,
                                                                   regularization=0.1))
    assert np.linalg.norm(reg.commands) < np.linalg.norm(plain.commands)
    assert max(reg.rel_rms_band.values()) > max(plain.rel_rms_band.values())


def test_an_exciter_band_keeps_its_command_out_of_the_stop_band(model, quake):
    """The second exciter may act up to 5 Hz only: its command holds next to nothing above
    6.5 Hz (past the edge's stop at 6 Hz, the envelope's leakage aside), both targets still
    reproduced (above 6 Hz by the first exciter alone, in the least-squares sense)."""
    exciters = [LMS(200.0, 1), LMS(200.0, 3)]
    targets = ["1:acceleration", "3:acceleration"]
    free = design_mimo(model, exciters, quake, targets,
                       MimoOptions(band_limit=BAND, envelope_s=ENVELOPE))
    bands = (ExciterBand(), ExciterBand.from_hz(None, 5.0))
    limited = design_mimo(model, exciters, quake, targets,
                          MimoOptions(band_limit=BAND, envelope_s=ENVELOPE, exciter_bands=bands))

    def high(design):
        freq = sfft.rfftfreq(design.commands.shape[1], 1 / FS)
        spec = np.abs(sfft.rfft(design.commands, axis=-1)) ** 2
        return spec[:, freq > 6.5].sum(axis=1) / spec.sum(axis=1)

    assert high(limited)[1] < 1e-5 < high(free)[1]
    assert max(limited.rel_rms_band.values()) < 5e-3


@pytest.mark.parametrize("kwargs, match", [
    ({"targets": ["3:acceleration"]}, "at least as many targets"),
    ({"options": MimoOptions(weights=[1.0])}, "`weights`"),
    ({"options": MimoOptions(exciter_bands=(ExciterBand(),))}, "`exciter_bands`"),
    ({"options": MimoOptions(regularization=-1.0)}, "`regularization`"),
    ({"targets": ["3:acceleration", "3:acceleration"]}, "targeted once"),
])
def test_bad_input_is_one_input_error(model, quake, kwargs, match):
    args = {"targets": ["1:acceleration", "3:acceleration"], "options": MimoOptions(), **kwargs}
    with pytest.raises(InputError, match=match):
        design_mimo(model, [LMS(200.0, 1), LMS(200.0, 3)], quake, args["targets"],
                    args["options"])


def _table(title, designs, outputs):
    """Per-floor rel_rms of each design, one column per design."""
    lines = [title, "  output              " + "".join(f"{k:>14}" for k in designs)]
    rel = {k: d.floor_rel_rms() for k, d in designs.items()}
    for name in outputs:
        lines.append(f"  {name:<20}" + "".join(f"{rel[k][name]:14.4f}" for k in designs))
    print("\n".join(lines))


def _elcentro():
    return read_record(shared("ground_motions", "elcentro_1940_ns.txt"), dt=0.01,
                       unit="cm/s^2")


@pytest.mark.slow
def test_tower5_two_hmds_reproduce_floors_3_and_5_where_one_cannot():
    """Tower, El Centro at 0.05 g, band 0.15-8 Hz (the shipped job's): two 1.5 t HMDs on
    floors 3 and 5 reproduce both targets to rel_rms <= 0.02 (the single-HMD accuracy on its
    own target); one HMD on floor 5 leaves floor 3 at about 1.0."""
    from shakerdesign.model.tower5 import tower5_model

    quake = scale_to_pga(_elcentro(), 0.05 * 9.80665)
    model = tower5_model()
    opts = MimoOptions(band_limit=BandLimit.from_hz(0.15, 8.0), envelope_s=(2.0, 5.0))
    start = time.perf_counter()
    two = design_mimo(model, [HMD(1500.0, 3), HMD(1500.0, 5)], quake,
                      ["3:acceleration", "5:acceleration"], opts)
    took = time.perf_counter() - start
    one = design_mimo(model, [HMD(1500.0, 5)], quake, ["5:acceleration"], opts)
    _table(f"tower5, El Centro 0.05 g (two-HMD design {took:.2f} s)",
           {"HMD 5": one, "HMD 3 + HMD 5": two}, [f"acceleration:{f}" for f in model.dofs])
    assert max(two.rel_rms.values()) <= 0.02
    assert one.rel_rms["acceleration:5"] <= 0.02
    assert one.floor_rel_rms()["acceleration:3"] > 0.5
    play = played_responses(model, two.exciters, two.commands, two.fs, list(two.outputs))
    np.testing.assert_allclose(play.response, two.predicted,
                               atol=1e-9 * np.max(np.abs(two.predicted)))


@pytest.mark.slow
def test_benchmark76_two_lms_reproduce_floors_50_and_75_where_one_cannot():
    """The 76-story benchmark at its 10 Hz, El Centro decimated to it and scaled as the
    benchmark's load (uncontrolled 75th floor at 0.10 m/s^2 RMS): two 500 t LMS on floors 50
    and 76 reproduce the 50th- and 75th-floor accelerations to rel_rms <= 0.02; the one-LMS
    design of the pipeline (floor 76, target 75, automatic bands) leaves floor 50 near 1."""
    from shakerdesign.benchmark76.model import load_benchmark76
    from shakerdesign.pipeline.run import run_design

    model = load_benchmark76(shared("benchmark76", "76dof_MKC_matrix.mat"))
    fs = 10.0
    accel = ss.resample_poly(_elcentro().accel, 1, 10)
    y75 = building_plant(model, "ground").select(["acceleration:75"]).discretize(1 / fs) \
        .simulate(accel[None])
    load = Load("ground", accel[None] * 0.10 / np.sqrt(np.mean(y75**2)), fs,
                name="El Centro 1940 NS at 10 Hz, 75th floor 0.10 m/s^2 RMS")
    start = time.perf_counter()
    two = design_mimo(model, [LMS(500e3, 50), LMS(500e3, 76)], load,
                      ["50:acceleration", "75:acceleration"],
                      MimoOptions(band_limit=BandLimit.from_hz(0.05, None),
                                  envelope_s=(10.0, 20.0)))
    took = time.perf_counter() - start
    one = run_design(model, LMS(500e3, 76), load, ["75:acceleration"], bands="auto",
                     envelope_s=(10.0, 20.0))
    one_rel = {f"{e['quantity']}:{e['floor']}": e["rel_rms"] for e in one.to_dict()["errors"]}
    floors = [f"acceleration:{f}" for f in (25, 50, 60, 70, 75, 76)]
    rel_two = two.floor_rel_rms()
    print(f"benchmark76, El Centro (two-LMS design {took:.2f} s)\n  output"
          "              one LMS (76)  LMS 50 + 76")
    for name in floors:
        print(f"  {name:<20}{one_rel[name]:14.4f}{rel_two[name]:14.4f}")
    assert max(two.rel_rms.values()) <= 0.02
    assert one_rel["acceleration:75"] <= 0.05
    assert one_rel["acceleration:50"] > 0.5
    play = played_responses(model, two.exciters, two.commands, fs, list(two.outputs))
    np.testing.assert_allclose(play.response, two.predicted,
                               atol=1e-7 * np.max(np.abs(two.predicted)))
    # unconstrained, each LMS is far past cli/rig-benchmark76-lms.toml: refused, with the numbers
    from shakerdesign.core.limits import RigLimitError
    from shakerdesign.export.rig import load_rig
    from shakerdesign.pipeline.multi_exciter import refuse_past_rigs

    rig = load_rig(Path(__file__).resolve().parents[2] / "cli" / "rig-benchmark76-lms.toml")
    with pytest.raises(RigLimitError, match="lms50 force .* lms76 force") as err:
        refuse_past_rigs(two, play, [rig, rig])
    print(f"  rig-benchmark76-lms on each LMS: {err.value}")
    assert err.value.fit_scale < 0.05
