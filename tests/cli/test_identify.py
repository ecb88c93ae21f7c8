"""``identify`` from lab files: a DAQ CSV with a column map and an HDF5 group, end to end."""

import json
from pathlib import Path

import numpy as np
import pytest

from shakerdesign.cli import main
from shakerdesign.fe_update.simulated_test import (
    WhiteNoiseTest,
    known_modes,
    simulate_whitenoise_test,
)
from shakerdesign.model.tower5 import tower5_model
from tests.cli.refusals import TOWER_DATA, one_line_exit_2, run_cli
from tests.conftest import shared

G = 9.81  # the DAQ stores accelerations in g: the column map's factor converts to m/s^2
FLOORS = [f"{i}:acceleration" for i in range(1, 6)]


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
    # columns named floorN (the older spelling) give outputs named FLOOR:QUANTITY
    assert doc["output_names"] == FLOORS and [c["name"] for c in doc["channels"]] == FLOORS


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


# ------------------------------------------------- whitenoise_01: counts, quality, update ---
TOWER = "tower5"


@pytest.fixture(scope="module")
def tower_identified(tmp_path_factory):
    out = tmp_path_factory.mktemp("wn01")
    rc = main(["identify", str(shared(TOWER, "whitenoise_01.dat")), "--preset",
               "tower5-whitenoise", "--model", "tower5", "--bootstrap", "20", "--quiet",
               "--out", str(out)])
    assert rc == 0
    return out, json.loads((out / "modes.json").read_text())


def test_whitenoise_01_counts_four_modes_and_reports_the_2_94_hz_peak_as_a_candidate(
        tower_identified):
    _, doc = tower_identified
    assert doc["mode_status"] == ["mode"] * 4 and doc["n_modes_counted"] == 4
    # The modes' frequencies are the counted modes' (Table 3.5's 0.5249, 1.7578, 3.67, 5.38 Hz
    # within 1 %); the 2.94 Hz peak without a stable pole is listed apart, as a candidate.
    np.testing.assert_allclose(doc["natural_freq_hz"], [0.5249, 1.7578, 3.67, 5.38], rtol=0.01)
    assert all(len(doc[k]) == 4 for k in ("damping_ratio", "mode_shapes", "natural_freq_cov",
                                          "mode_shape_cov", "model_mode_of_mode"))
    (cand,) = doc["candidates"]
    assert cand["natural_freq_hz"] == pytest.approx(2.94, rel=0.01)
    assert "peaks only" in cand["flags"][0] and cand["model_mode"] == 3
    assert 0 < cand["damping_cov"] and 0 < cand["mode_shape_cov"] and 0 < cand["mpc"] <= 1


def test_whitenoise_01_mode_4_shape_is_doubtful_by_its_auto_mac_and_the_models_mac(
        tower_identified):
    _, doc = tower_identified
    amac = np.array(doc["auto_mac"])  # of the counted modes: 3.68 Hz is the 3rd
    assert amac.shape == (4, 4) and np.allclose(np.diag(amac), 1.0)
    assert amac[1, 2] > 0.9  # modes 2 and 3 (1.76, 3.68 Hz): the same shape twice
    model_mac = np.array(doc["model_mac"])
    assert doc["model_mode_of_mode"] == [1, 2, 4, 5]
    own = [model_mac[k, j - 1] for k, j in enumerate(doc["model_mode_of_mode"])]
    assert own[0] > 0.95 and own[1] > 0.95 and own[2] < 0.2
    assert doc["shape_doubtful"] == [False, False, True, False]
    assert any("auto-MAC 0.96 with mode 2 at 1.758 Hz" in d for d in doc["shape_doubts"][2])
    assert all(0 < c < 0.2 for c in doc["mode_shape_cov"])
    assert all(0 <= v <= 1 for v in doc["mode_mpc"]) and len(doc["mode_mpd_deg"]) == 4


def test_identify_prints_the_count_the_doubtful_shape_and_the_auto_mac(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["identify", str(shared(TOWER, "whitenoise_01.dat")), "--preset",
               "tower5-whitenoise", "--bootstrap", "0", "--no-figures", "--quiet",
               "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "4 modes counted, 1 candidate(s) not counted (listed apart in modes.json); shapes " \
           "doubtful (not used to update): mode 3" in text
    assert "\ncandidate: 2.94" in text and "\nmode 3: 3.6787 Hz" in text
    assert "auto-MAC of the counted modes:" in text


def test_a_record_too_short_for_the_lowest_mode_is_refused_with_the_numbers(tmp_path, capsys):
    rec = simulate_whitenoise_test(tower5_model(), WhiteNoiseTest(duration_s=60.0), seed=2)
    path = tmp_path / "short.csv"
    np.savetxt(path, np.column_stack([rec.channel(n) for n in rec.channels]), delimiter=",")
    cols = [f"--column={n}:{i}" for i, n in enumerate(rec.channels)]
    out = tmp_path / "out"
    rc = main(["identify", str(path), "--fs", "100", *cols, "--input", "hmd", "--outputs",
               ",".join(FLOORS), "--range", "0.15-8", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists()
    assert "record 60.0 s is too short for the lowest mode at 0.5" in err
    assert "at least" in err and "Traceback" not in err


def _update(out_dir, modes, *extra):
    d = shared(TOWER)
    return main(["update", "--mass", f"{d}/initial_M.txt", "--stiffness",
                 f"{d}/initial_K.txt", "--modes", str(modes), "--out", str(out_dir), *extra])


def test_parametric_update_of_the_initial_model_reproduces_the_counted_frequencies(
        tower_identified, tmp_path, capsys):
    out_id, _ = tower_identified
    rc = _update(tmp_path / "p", out_id / "modes.json", "--method", "parametric")
    text = capsys.readouterr().out
    assert rc == 0
    doc = json.loads((tmp_path / "p" / "update.json").read_text())
    rows = {r["mode"]: r for r in doc["modes"]}
    # every counted mode (the doubtful 3.68 Hz shape by its frequency only); the candidate is
    # no mode of modes.json's lists, so the update neither uses nor predicts it
    assert doc["modes_used"] == [1, 2, 3, 4] and sorted(rows) == [1, 2, 3, 4]
    for k in doc["modes_used"]:
        assert abs(rows[k]["freq_error_updated"]) < 0.01
    assert not rows[3]["shape_trusted"]
    assert "storey  k initial MN/m" in text
    ch = doc["stiffness_changes"]
    assert ch["sign_changes"] == [] and ch["grown_tenfold"] == []
    assert all(0.5 <= r <= 2.0 for r in ch["diagonal_ratio"])
    assert all(0.5 <= t <= 2.0 for t in doc["storey_factor"])
    assert (tmp_path / "p" / "updated_model.npz").exists()


def test_baruch_update_flags_its_non_physical_couplings_and_reports_unused_modes(
        tower_identified, tmp_path, capsys):
    out_id, _ = tower_identified
    rc = _update(tmp_path / "b", out_id / "modes.json")
    text = capsys.readouterr().out
    assert rc == 0
    doc = json.loads((tmp_path / "b" / "update.json").read_text())
    assert [1, 5] in doc["stiffness_changes"]["sign_changes"]
    assert "non-physical: K[1,5] changes sign: +0.01737 -> -0.84 MN/m" in text
    # the doubtful 3.68 Hz shape (mode 3 of the counted four) is left out and predicted; the
    # 2.94 Hz candidate is no mode of the file
    assert {r["mode"] for r in doc["unused_modes"]} == {3}
    assert "unused mode 3 3.6787 Hz" in text


def test_parametric_update_beyond_its_bounds_is_refused_with_the_way_forward(
        tower_identified, tmp_path, capsys):
    out_id, _ = tower_identified
    rc = _update(tmp_path / "x", out_id / "modes.json", "--method", "parametric",
                 "--stiffness-bound", "1.2")
    err = capsys.readouterr().err
    assert rc == 2 and not (tmp_path / "x").exists()
    assert "beyond the accepted 1/1.2..1.2 (--stiffness-bound)" in err


@pytest.mark.slow
def test_several_tests_of_one_building_are_matched_mode_by_mode(tmp_path, capsys):
    model = tower5_model()
    files = []
    for name, seed in (("A", 11), ("B", 12)):
        rec = simulate_whitenoise_test(model, seed=seed)
        path = tmp_path / f"{name}.csv"
        np.savetxt(path, np.column_stack([rec.channel(n) for n in rec.channels]),
                   delimiter=",")
        files.append(str(path))
    cols = [f"--column={n}:{i}" for i, n in enumerate(["hmd", *FLOORS])]
    out = tmp_path / "out"
    rc = main(["identify", *files, "--fs", "100", *cols, "--input", "hmd", "--outputs",
               ",".join(FLOORS), "--range", "0.15-8", "--lowpass", "8", "--bootstrap", "0",
               "--no-figures", "--quiet", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert (out / "A" / "modes.json").exists() and (out / "B" / "modes.json").exists()
    doc = json.loads((out / "tests.json").read_text())
    assert doc["tests"] == ["A", "B"] and len(doc["modes"]) == 5
    assert all(m["n_found"] == 2 and m["freq_spread"] < 0.005 for m in doc["modes"])
    assert "modes across 2 tests (A, B):" in text and "found in 2 of 2" in text


def test_the_robustness_study_reads_the_shape_cov_identify_writes(tower_identified):
    from shakerdesign.study.robustness import modal_uncertainty

    out, doc = tower_identified
    unc = modal_uncertainty(5, shape_cov=0.0, damping_cov=0.2, modes_file=out / "modes.json")
    # the counted modes only, each on the model mode it matched: the 2.94 Hz candidate's COVs
    # (59 % on its damping) are not the model's mode 3's, which keeps the given values
    counted = [k for k, st in enumerate(doc["mode_status"]) if st == "mode"]
    model_of = [doc["model_mode_of_mode"][k] - 1 for k in counted]
    assert model_of == [0, 1, 3, 4]
    np.testing.assert_allclose(unc.shape_cov[model_of],
                               np.array(doc["mode_shape_cov"])[counted])
    np.testing.assert_allclose(unc.damping_cov[model_of],
                               np.array(doc["damping_ratio_cov"])[counted])
    assert unc.shape_cov[2] == 0.0 and unc.damping_cov[2] == 0.2
    assert np.all(unc.shape_cov[model_of] > 0)  # the --modes study samples shapes


def test_skip_header_under_a_preset_is_refused_not_ignored(main, tmp_path, capsys):
    from tests.conftest import shared

    data = shared("tower5", "whitenoise_01.dat")
    rc = main(["identify", str(data), "--preset", "tower5-whitenoise", "--skip-header", "500",
               "--out", str(tmp_path / "id")])
    err = capsys.readouterr().err
    assert rc == 2 and "--skip-header" in err and "the preset tower5-whitenoise sets" in err
    assert not (tmp_path / "id").exists()


def test_update_with_nan_in_k(tmp_path, capsys):
    k = np.loadtxt(TOWER_DATA / "K5.txt")
    k[1, 1] = np.nan
    np.savetxt(tmp_path / "K.txt", k)
    modes = tmp_path / "modes.json"
    modes.write_text(json.dumps({"natural_freq_hz": [0.525, 1.758, 2.95],
                                 "damping_ratio": [0.02, 0.02, 0.02],
                                 "mode_shapes": np.eye(5)[:, :3].tolist(),
                                 "dofs": [1, 2, 3, 4, 5]}))
    rc, err = run_cli(capsys, ["update", "--mass", TOWER_DATA / "M5.txt", "--stiffness",
                              tmp_path / "K.txt", "--modes", modes, "--out", tmp_path / "up"])
    one_line_exit_2(rc, err)
    assert not (tmp_path / "up").exists()


@pytest.mark.parametrize("rows, extra, expect", [
    (1, [], "the zero-phase filter needs more than"),   # a scipy traceback before
    (0, [], "no data rows"),                            # a numpy warning before
    (None, ["--bootstrap", "1000000"], "at most 2000 resamples"),   # hours of work
    (None, ["--band", "0.4-0.6", "--band", "0.5-0.7"], "overlap"),  # one mode found twice
    (None, ["--lowpass", "-3"], "--lowpass -3.0"),
])
def test_identify_refuses(tmp_path, capsys, rows, extra, expect):
    from tests.conftest import shared

    wn = shared("tower5", "whitenoise_01.dat")
    if rows is not None:
        data = tmp_path / "wn.dat"
        data.write_text("".join(Path(wn).read_text().splitlines(keepends=True)[:rows]))
        wn = data
    rc, err = run_cli(capsys, ["identify", wn, "--preset", "tower5-whitenoise", "--no-figures",
                              "--quiet", "--out", tmp_path / "id", *extra])
    one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "id").exists()


def _modes_doc():
    return {"natural_freq_hz": [0.525, 1.758, 2.95], "damping_ratio": [0.02, 0.02, 0.02],
            "mode_shapes": np.eye(5)[:3].tolist(), "dofs": [1, 2, 3, 4, 5]}


@pytest.mark.parametrize("write, expect", [
    (lambda p: p.write_text(json.dumps(_modes_doc()), encoding="utf-16"), "not a text file"),
    (lambda p: p.write_text(json.dumps({**_modes_doc(), "damping_ratio": [-0.02, 0.02, 0.02]})),
     "'damping_ratio'[0] is -0.02; expected 0 <= ratio < 1"),
    (lambda p: p.write_text(json.dumps({**_modes_doc(), "damping_ratio": [0.02, 5.0, 0.02]})),
     "'damping_ratio'[1] is 5"),
    (lambda p: p.write_text(json.dumps({**_modes_doc(), "damping_ratio": ["x", 1, 2]})),
     "'damping_ratio' must be a list of numbers"),
])
def test_update_refuses_a_bad_modes_file(tmp_path, capsys, write, expect):
    modes = tmp_path / "modes.json"
    write(modes)
    rc, err = run_cli(capsys, ["update", "--mass", TOWER_DATA / "M5.txt", "--stiffness",
                              TOWER_DATA / "K5.txt", "--stiffness-unit", "kN/m", "--modes", modes,
                              "--out", tmp_path / "up"])
    one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "up").exists()


def test_identify_does_not_write_into_a_design_folder_without_force(tmp_path, capsys):
    run = tmp_path / "design"
    run.mkdir()
    (run / "summary.json").write_text("{}")
    (run / "command.csv").write_text("0\n")
    daq = tmp_path / "daq.csv"
    daq.write_text("0,1\n1,2\n")
    rc = main(["identify", str(daq), "--fs", "100", "--column=hmd:0", "--column=floor5:1",
               "--input", "hmd", "--outputs", "floor5", "--out", str(run), "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 2 and "summary.json already exists" in err and "--force" in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in run.iterdir()) == ["command.csv", "summary.json"]
