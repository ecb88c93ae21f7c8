"""Several exciters played at once on a test building: the exciters, the record, the rigs."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.core.limits import RigLimitError, RigProfile
from shakerdesign.export.signal import CommandSignal
from shakerdesign.loop.building import load_building
from shakerdesign.loop.multi_play import MultiPlayOptions, align_multi, play_multi

TWO_HMD = [{"type": "hmd", "floor": 3, "mass_kg": 1500.0, "label": "hmd3"},
           {"type": "hmd", "floor": 5, "mass_kg": 1500.0, "label": "hmd5"}]


def _command(amplitude=0.05, n=400, fs=50.0):
    t = np.arange(n) / fs
    ramp = np.sin(np.pi * t / t[-1]) ** 2
    data = amplitude * np.vstack([np.sin(2 * np.pi * 1.0 * t), np.sin(2 * np.pi * 1.7 * t)])
    return CommandSignal(data * ramp, fs, ["hmd3", "hmd5"], ["m/s^2"] * 2,
                         metadata={"exciters": TWO_HMD})


def _building(tmp_path, exciters):
    text = '[model]\nbuiltin = "tower5"\n' + "".join(
        f'[[exciter]]\ntype = "hmd"\nfloor = {f}\nmass_kg = 1500.0\n' for f in exciters)
    path = tmp_path / "building.toml"
    path.write_text(text)
    return load_building(path)


def test_a_play_records_every_floor_and_every_exciter_by_name(tmp_path):
    played = play_multi(_command(), _building(tmp_path, [3, 5]), MultiPlayOptions(noise=0.0))
    rec = played.record
    assert rec.channels == ["hmd3", "hmd5", *(f"{f}:acceleration" for f in range(1, 6)),
                            "hmd3:exciter_acceleration", "hmd3:stroke",
                            "hmd5:exciter_acceleration", "hmd5:stroke"]
    assert rec.units[-1] == "m" and rec.units[2] == "m/s^2"
    np.testing.assert_array_equal(rec.data[:2], _command().data)


def test_the_building_without_exciters_plays_the_ones_the_command_records(tmp_path):
    own = play_multi(_command(), _building(tmp_path, [3, 5]), MultiPlayOptions(noise=0.0))
    recorded = play_multi(_command(), _building(tmp_path, []), MultiPlayOptions(noise=0.0))
    np.testing.assert_allclose(own.record.data, recorded.record.data, rtol=0, atol=1e-15)


def test_channels_that_are_not_the_buildings_exciters_are_refused_in_one_line(tmp_path):
    with pytest.raises(InputError, match=r"channels hmd3, hmd5; the test building .* has "
                       r"exciters hmd3, hmd4") as err:
        play_multi(_command(), _building(tmp_path, [3, 4]))
    assert "\n" not in str(err.value)


def test_a_channel_past_its_rig_is_refused_before_any_sample_is_recorded(tmp_path):
    rig = RigProfile(name="small", max_accel_m_s2=10.0, max_stroke_m=1e-4)
    with pytest.raises(RigLimitError, match=r"hmd3's stroke reaches .* beyond its rig's limit"):
        play_multi(_command(), _building(tmp_path, [3, 5]), MultiPlayOptions(rigs={"hmd3": rig}))
    # the DAQ's checks of each channel: a range the command leaves
    daq = RigProfile(name="daq", range=(-0.01, 0.01))
    with pytest.raises(RigLimitError, match="hmd5"):
        play_multi(_command(), _building(tmp_path, [3, 5]), MultiPlayOptions(rigs={"hmd5": daq}))


def test_alignment_removes_the_daq_delay_and_refuses_another_drive(tmp_path):
    from shakerdesign.model.exciters import HMD
    from shakerdesign.model.tower5 import tower5_model
    from shakerdesign.verify.multi_player import played_responses

    cmd = _command()
    played = play_multi(cmd, _building(tmp_path, [3, 5]),
                        MultiPlayOptions(noise=0.0, delay_s=0.04))

    def predict(drive, channel):
        p = played_responses(tower5_model(), [HMD(1500.0, 3), HMD(1500.0, 5)], drive, cmd.fs,
                             [], ["hmd3", "hmd5"])
        return p.device["hmd3"]["device_acceleration"]

    al = align_multi(played.record, cmd, ["5:acceleration"], predict=predict)
    assert al.delay_s == pytest.approx(0.04, abs=2e-3)
    other = CommandSignal(cmd.data[::-1].copy(), cmd.fs, cmd.channels, cmd.units)
    with pytest.raises(InputError, match="records another drive"):
        align_multi(played.record, other, ["5:acceleration"])


@pytest.mark.parametrize("table, message", [
    ('type = "hmd"\nfloor = 9\nmass_kg = 1500.0\n', r"\[\[exciter\]\] #1: floor 9 is not"),
    ('type = "shaker"\nfloor = 3\nmass_kg = 1500.0\n', r"\[\[exciter\]\] #1.type = 'shaker'"),
    ('type = "hmd"\nfloor = 3\nmass_kg = 1500.0\nlabel = "3rd floor"\n', "labels"),
])
def test_a_buildings_exciter_tables_are_checked_in_one_line(tmp_path, table, message):
    path = tmp_path / "building.toml"
    path.write_text('[model]\nbuiltin = "tower5"\n[[exciter]]\n' + table)
    with pytest.raises(InputError, match=message) as err:
        load_building(path)
    assert "\n" not in str(err.value)


def test_a_buildings_exciters_take_their_labels_or_type_and_floor(tmp_path):
    path = tmp_path / "building.toml"
    path.write_text('[model]\nbuiltin = "tower5"\n[[exciter]]\ntype = "hmd"\nfloor = 3\n'
                    'mass_kg = 1500.0\nlabel = "mid"\n[[exciter]]\ntype = "lms"\nfloor = 5\n'
                    'mass_kg = 800.0\n')
    building = load_building(path)
    assert [lb for lb, _ in building.exciters] == ["mid", "lms5"]
    assert building.to_dict()["exciters"][1]["type"] == "lms"
