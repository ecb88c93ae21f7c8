"""``identify`` from lab files: a DAQ CSV with a column map and an HDF5 group, end to end."""

import json

import numpy as np
import pytest

from shakerdesign.cli import main
from shakerdesign.fe_update.simulated_test import known_modes, simulate_whitenoise_test
from shakerdesign.model.tower5 import tower5_model

G = 9.81  # the DAQ stores accelerations in g: the column map's factor converts to m/s^2
FLOORS = [f"floor{i}" for i in range(1, 6)]


@pytest.fixture(scope="module")
def simulated():
    model = tower5_model()
    return simulate_whitenoise_test(model, seed=7), known_modes(model)


def check_modes(out, truth):
    doc = json.loads((out / "modes.json").read_text())
    f = np.array(doc["natural_freq_hz"])
    assert f.size == 5 and doc["identification_method"] == "lscf"
    np.testing.assert_allclose(f, truth.natural_freq_hz, rtol=0.01)
    assert doc["dofs"] == [1, 2, 3, 4, 5]
    return doc


def test_identify_reads_a_daq_csv_through_its_column_map(simulated, tmp_path, capsys):
    rec, truth = simulated
    path = tmp_path / "daq.csv"
    # Columns: time, then the channels in g, in a scrambled order as a DAQ might export them.
    order = ["floor3", "hmd", "floor5", "floor1", "floor4", "floor2"]
    table = np.column_stack([rec.time] + [rec.channel(n) / G for n in order])
    np.savetxt(path, table, delimiter=",", header="t," + ",".join(order), comments="")
    cols = [f"--column={n}:{i + 1}:{G}:m/s^2" for i, n in enumerate(order)]
    out = tmp_path / "out"
    rc = main(["identify", str(path), "--fs", "100", "--skip-header", "1", *cols,
               "--input", "hmd", "--outputs", ",".join(FLOORS), "--range", "0.15-8",
               "--lowpass", "8", "--bootstrap", "10", "--out", str(out), "--no-figures",
               "--quiet"])
    assert rc == 0, capsys.readouterr().err
    doc = check_modes(out, truth)
    assert all(0 < c < 0.05 for c in doc["natural_freq_cov"])
    assert doc["source"]["scale"]["floor3"] == G


def test_identify_reads_an_hdf5_group_of_channels(simulated, tmp_path, capsys):
    import h5py

    rec, truth = simulated
    path = tmp_path / "test.h5"
    with h5py.File(path, "w") as h5:
        grp = h5.create_group("run1")
        grp.attrs["fs"] = rec.fs
        for name in rec.channels:
            grp[name] = rec.channel(name)
    cols = [f"--column={n}:{n}:1:m/s^2" for n in rec.channels]  # by dataset name
    out = tmp_path / "out"
    rc = main(["identify", f"{path}:/run1", *cols, "--input", "hmd", "--outputs",
               ",".join(FLOORS), "--range", "0.15-8", "--lowpass", "8", "--bootstrap", "0",
               "--out", str(out), "--no-figures", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    check_modes(out, truth)


def test_swapped_channels_give_no_stable_pole_and_say_so(simulated, tmp_path, capsys):
    from shakerdesign.fe_update.identify import IdentifyOptions, identify_test

    rec, _ = simulated
    # floor1 taken as the input by mistake: the "FRFs" are transmissibilities, not FRFs.
    run = identify_test(rec, IdentifyOptions(input_name="floor1", outputs=["hmd", *FLOORS[1:]],
                                             lowpass_hz=8.0, f_range=(0.15, 8.0),
                                             n_bootstrap=0))
    assert any("input channel is the excitation" in w for w in run.ident.warnings)


def test_identify_with_a_missing_column_map_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "daq.csv"
    path.write_text("1,2\n3,4\n")
    rc = main(["identify", str(path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "column per channel" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_skip_header_under_a_preset_is_refused_not_ignored(main, tmp_path, capsys):
    from tests.conftest import shared

    data = shared("tower5", "whitenoise_01.dat")
    rc = main(["identify", str(data), "--preset", "tower5-whitenoise", "--skip-header", "500",
               "--out", str(tmp_path / "id")])
    err = capsys.readouterr().err
    assert rc == 2 and "--skip-header" in err and "the preset tower5-whitenoise sets" in err
    assert not (tmp_path / "id").exists()
