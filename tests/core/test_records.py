"""One sampled-record vocabulary for wind forces, ground motions, loads and command files."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.core.records import SampledRecord
from shakerdesign.export import CommandSignal
from shakerdesign.loads import Load, as_load
from shakerdesign.loads.groundmotion import GroundMotion
from shakerdesign.loads.wind import WindLoad

N, FS = 250, 50.0


def _records():
    x = np.sin(np.arange(N) / 7.0)
    return [
        GroundMotion(x, FS, "gm"),
        WindLoad(np.vstack([x, 2 * x]), FS, [3, 4]),
        Load("force", np.vstack([x, 2 * x]), FS, [3, 4]),
        CommandSignal(x, FS, ["command"], ["V"], t0=-1.0),
    ]


@pytest.mark.parametrize("record", _records(), ids=lambda r: type(r).__name__)
def test_every_record_has_the_same_vocabulary(record):
    assert isinstance(record, SampledRecord)
    assert record.samples.ndim == 2 and record.samples.shape[-1] == N
    assert record.n_samples == N and record.duration_s == N / FS == 5.0
    assert record.dt == 1 / FS
    assert record.time[0] == record.t0 and record.time.size == N
    assert len(record.channels) == len(record.units) == record.n_channels
    assert isinstance(record.provenance, dict)
    d = record.record_dict()
    assert d["fs_hz"] == FS and d["duration_s"] == 5.0 and d["channels"] == record.channels


def test_channels_are_named_not_positions():
    wind = WindLoad(np.zeros((2, N)), FS, [3, 4])
    assert wind.channels == ["floor 3", "floor 4"] and wind.units == ["N", "N"]
    assert wind.channel_index("floor 4") == 1
    with pytest.raises(InputError, match="no channel 'floor 9'; channels are floor 3, floor 4"):
        wind.channel_index("floor 9")
    gm = as_load(GroundMotion(np.ones(N), FS))
    assert gm.channels == ["ground acceleration"] and gm.units == ["m/s^2"]


def test_wind_keeps_its_old_duration_name():
    wind = WindLoad(np.zeros((1, N)), FS, [1])
    assert wind.duration == wind.duration_s == 5.0
    assert wind.to_dict()["duration_s"] == 5.0
