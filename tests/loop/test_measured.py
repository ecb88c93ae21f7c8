"""Measured records: the floor channels as FLOOR:QUANTITY, the older spelling still read."""

import numpy as np

from shakerdesign.export.formats import read_command, write_command
from shakerdesign.export.signal import CommandSignal
from shakerdesign.loop.measured import align_record
from shakerdesign.loop.play import play
from shakerdesign.model.exciters import HMD
from shakerdesign.model.tower5 import tower5_model


def _played():
    rng = np.random.default_rng(3)
    drive = CommandSignal(rng.standard_normal((1, 800)) * 0.1, 100.0, ["command"], ["m/s^2"])
    return drive, play(drive, tower5_model(), HMD(1500.0, 5), noise=0.0).record


def test_a_played_record_names_every_floor_channel_floor_first():
    _, record = _played()
    assert record.channels == ["drive", *(f"{f}:acceleration" for f in range(1, 6)),
                               "exciter_acceleration", "stroke"]
    assert all(k in record.metadata["channel_quantities"]
               for k in ("1:acceleration", "5:acceleration"))


def test_a_record_written_with_the_quantity_first_spelling_aligns_to_the_same_samples(tmp_path):
    drive, record = _played()
    old = record.copy(channels=[c if ":" not in c else "acceleration:" + c.split(":")[0]
                                for c in record.channels])
    path = write_command(old, tmp_path / "old.csv")
    assert read_command(path).channels[1] == "acceleration:1"
    names = ["acceleration:5", "3:acceleration"]  # the plant's row name and the record's
    now, before = (align_record(r, drive, names) for r in (record, read_command(path)))
    for name in names:
        np.testing.assert_allclose(before.responses[name], now.responses[name], rtol=1e-12,
                                   atol=1e-12 * np.abs(now.responses[name]).max())
