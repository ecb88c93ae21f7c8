"""``update`` refuses what it must not accept: exit 2, one line, nothing written.

The model is the tower's initial (ANSYS) model; the "measured" modes are its own modes with the
frequencies raised 5 %, altered where a case needs it.
"""

import json

import numpy as np
import pytest
import scipy.linalg as sla

from shakerdesign.cli import main
from tests.conftest import shared


@pytest.fixture(scope="module")
def tower():
    M = np.loadtxt(shared("tower5", "initial_M.txt"))
    K = np.loadtxt(shared("tower5", "initial_K.txt"))
    lam, phi = sla.eigh(K, M)
    return M, K, np.sqrt(lam) / (2 * np.pi), phi


def write_case(tmp_path, M, K, freq, shapes, dofs=(1, 2, 3, 4, 5)):
    np.savetxt(tmp_path / "M.txt", M)
    np.savetxt(tmp_path / "K.txt", K)
    doc = {"natural_freq_hz": list(map(float, freq)),
           "mode_shapes": [list(map(float, shapes[:, k])) for k in range(shapes.shape[1])],
           "dofs": list(dofs)}
    (tmp_path / "modes.json").write_text(json.dumps(doc))


def run_update(tmp_path, *extra):
    out = tmp_path / "out"
    rc = main(["update", "--mass", str(tmp_path / "M.txt"), "--stiffness",
               str(tmp_path / "K.txt"), "--modes", str(tmp_path / "modes.json"),
               "--out", str(out), "--no-figures", *extra])
    return rc, out


def assert_refused(rc, out, capsys, *words):
    err = capsys.readouterr().err
    assert rc == 2, err
    assert not out.exists()
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in lines[0], lines[0]


def test_a_good_update_is_accepted_and_reproduces_the_measured_modes(tower, tmp_path, capsys):
    M, K, f, phi = tower
    write_case(tmp_path, M, K, 1.05 * f[:3], phi[:, :3])
    rc, out = run_update(tmp_path)
    assert rc == 0, capsys.readouterr().err
    doc = json.loads((out / "update.json").read_text())
    np.testing.assert_allclose(doc["natural_freq_hz_updated"][:3], 1.05 * f[:3], rtol=1e-9)
    assert min(doc["mac_measured_vs_updated"]) > 0.999


def test_a_mass_matrix_that_is_not_positive_definite_is_refused(tower, tmp_path, capsys):
    M, K, f, phi = tower
    bad = M.copy()
    bad[2, 2] = -bad[2, 2]
    write_case(tmp_path, bad, K, f[:2], phi[:, :2])
    assert_refused(*run_update(tmp_path), capsys, "M.txt", "not positive definite")


def test_a_stiffness_matrix_that_is_not_symmetric_is_refused(tower, tmp_path, capsys):
    M, K, f, phi = tower
    bad = K.copy()
    bad[0, 1] *= 1.5
    write_case(tmp_path, M, bad, f[:2], phi[:, :2])
    assert_refused(*run_update(tmp_path), capsys, "K.txt", "not symmetric")


def test_duplicate_modes_are_refused(tower, tmp_path, capsys):
    M, K, f, phi = tower
    write_case(tmp_path, M, K, [f[0], f[1], f[1] * 1.004], phi[:, [0, 1, 2]])
    assert_refused(*run_update(tmp_path), capsys, "modes 2 and 3 are duplicates")


def test_dofs_that_are_not_floors_of_the_model_are_refused(tower, tmp_path, capsys):
    M, K, f, phi = tower
    write_case(tmp_path, M, K, f[:2], phi[:, :2], dofs=(1, 2, 3, 4, 9))
    assert_refused(*run_update(tmp_path), capsys, "[9] are not floors")


def test_shapes_missing_a_floor_are_refused(tower, tmp_path, capsys):
    M, K, f, phi = tower
    # As identify writes them when floor 3's sensor was dead: four values, dofs 1, 2, 4, 5.
    write_case(tmp_path, M, K, f[:2], phi[[0, 1, 3, 4], :2], dofs=(1, 2, 4, 5))
    assert_refused(*run_update(tmp_path), capsys, "no value at floors [3]")


def test_a_stiffness_in_kn_per_m_read_as_n_per_m_is_named(tower, tmp_path, capsys):
    M, K, f, phi = tower
    # The file holds K in kN/m; read as N/m the model is 1000x too soft, f 31.6x too low.
    write_case(tmp_path, M, K / 1e3, f[:3], phi[:, :3])
    assert_refused(*run_update(tmp_path), capsys, "0.0316x the measured",
                   "--stiffness-unit kN/m")


def test_an_update_that_does_not_reproduce_the_measured_shapes_is_refused(tower, tmp_path,
                                                                          capsys):
    M, K, f, phi = tower
    # Mode 2 "measured" as a mix of modes 1 and 2 (MAC 0.79 with mode 1, below the duplicate
    # bound): Eq. 3.15 must distort both shapes to make them M-orthogonal (MAC 0.70).
    mixed = phi[:, 0] + 0.5 * phi[:, 1] * np.abs(phi[:, 0]).max() / np.abs(phi[:, 1]).max()
    write_case(tmp_path, M, K, 1.05 * f[:2], np.column_stack([phi[:, 0], mixed]))
    assert_refused(*run_update(tmp_path), capsys, "does not reproduce measured mode 1",
                   "MAC 0.697 < 0.8")


def test_berman_nagy_moving_a_floor_mass_by_more_than_half_is_refused(tower, tmp_path, capsys):
    M, K, f, phi = tower
    shapes = phi[:, :3].copy()
    shapes[0, 0] += 2.0 * np.abs(shapes[:, 0]).max()  # a floor-1 reading far off
    write_case(tmp_path, M, K, 1.05 * f[:3], shapes)
    assert_refused(*run_update(tmp_path, "--method", "berman-nagy"), capsys,
                   "Berman-Nagy moves floor 4's mass from 19.37 t to 30.83 t (+59 %")


def test_default_mode_set_leaves_out_flagged_and_complex_modes(tower, tmp_path, capsys):
    M, K, f, phi = tower
    write_case(tmp_path, M, K, 1.05 * f[:4], phi[:, :4])
    doc = json.loads((tmp_path / "modes.json").read_text())
    doc["mode_flags"] = [[], ["peaks only: no stable LSCF pole"], [], []]
    doc["mode_coherence"] = [0.9, 0.9, 0.1, 0.9]
    doc["mode_complexity"] = [0.01, 0.01, 0.01, 0.5]
    (tmp_path / "modes.json").write_text(json.dumps(doc))
    rc, out = run_update(tmp_path)
    assert rc == 0
    assert "modes used: 1 (chosen from the data" in capsys.readouterr().out
    assert json.loads((out / "update.json").read_text())["modes_used"] == [1]
