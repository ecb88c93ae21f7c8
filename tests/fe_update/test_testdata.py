"""Test-record readers: DAQ tables, HDF5 groups, the tower preset."""

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.testdata import read_test_data, read_tower5_whitenoise
from tests.conftest import shared


def test_read_test_data_scales_named_columns(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_text("t,a,b\n0,1,2\n1,3,4\n2,5,6\n")
    rec = read_test_data(path, fs=10.0, skip_header=1,
                         columns={"acc": (1, 9.8, "m/s^2"), "v": (2, 1.0, "V")})
    assert rec.channels == ["acc", "v"] and rec.units == ["m/s^2", "V"]
    assert np.allclose(rec.channel("acc"), [9.8, 29.4, 49.0])
    with pytest.raises(InputError, match="column 7"):
        read_test_data(path, fs=10.0, skip_header=1, columns={"x": (7, 1.0, "V")})


def test_read_test_data_from_hdf5_group(tmp_path):
    import h5py

    path = tmp_path / "rec.h5"
    with h5py.File(path, "w") as h5:
        g = h5.create_group("test")
        g.attrs["fs"] = 100.0
        g["hmd"] = np.arange(4.0)
        g["floor1"] = np.ones(4)
    rec = read_test_data(f"{path}:/test", fs=None, columns={"hmd": ("hmd", 2.0, "m/s^2")})
    assert rec.fs == 100.0 and np.allclose(rec.channel("hmd"), [0, 2, 4, 6])


def test_tower5_preset_applies_the_authors_factors_and_floor_order():
    path = shared("tower5", "whitenoise_01.dat")
    rec = read_tower5_whitenoise(path)
    raw = np.loadtxt(path, max_rows=5)
    assert rec.fs == 100.0 and rec.n_samples == 40960
    assert rec.channels[2:] == [*(f"{f}:acceleration" for f in range(1, 6)), "1:displacement"]
    # the floorN spelling of scripts written before reads the same channel
    assert np.allclose(rec.channel("floor5")[:5], -9.8 * raw[:, 2])
    assert np.allclose(rec.channel("5:acceleration")[:5], -9.8 * raw[:, 2])
    assert np.allclose(rec.channel("floor1")[:5], 2.0 * raw[:, 4])
    assert np.allclose(rec.channel("floor3")[:5], raw[:, 6])

