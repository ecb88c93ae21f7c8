"""modes.json reading and validation."""

import json

import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.modes_file import read_modes_file


def test_modes_file_validation_names_file_and_key(tmp_path):
    path = tmp_path / "modes.json"
    path.write_text(json.dumps({"natural_freq_hz": [0.5, -1.0], "mode_shapes": [[1, 2], [1, 0]]}))
    with pytest.raises(InputError, match=r"modes.json: 'natural_freq_hz'\[1\] is -1.0"):
        read_modes_file(path, n_dofs=2)
    path.write_text(json.dumps({"natural_freq_hz": [0.5], "mode_shapes": [[1, 2, 3]]}))
    with pytest.raises(InputError, match=r"'mode_shapes'\[0\] has 3 values; the model has 2"):
        read_modes_file(path, n_dofs=2)
    path.write_text(json.dumps({"natural_freq_hz": [0.5], "mode_shapes": [[1, None]]}))
    with pytest.raises(InputError, match="non-finite"):
        read_modes_file(path, n_dofs=2)



def test_the_identified_modes_reader_keeps_counted_modes_with_their_covs(tmp_path):
    from shakerdesign.fe_update.modes_file import read_identified_modes

    path = tmp_path / "modes.json"
    path.write_text(json.dumps({
        "natural_freq_hz": [0.5, 2.9, 3.7], "damping_ratio": [0.02, 0.01, 0.02],
        "mode_shapes": [[0.5, 1.0], [1.0, 0.1], [1.0, -0.5]],
        "natural_freq_cov": [0.003, 0.01, 0.004], "damping_ratio_cov": [0.05, 0.6, 0.3],
        "mode_shape_cov": [0.01, 0.05, 0.04], "mode_status": ["mode", "candidate", "mode"],
        "shape_doubtful": [False, False, True], "model_mac": [[1, 0], [0, 0.8], [0.05, 0.1]],
        "model_mode_of_mode": [1, 2, 2]}))
    m = read_identified_modes(path)
    assert m.mode_index == [1, 3] and m.shape_cov.tolist() == [0.01, 0.04]
    assert m.shape_doubtful.tolist() == [False, True] and m.model_mac.tolist() == [1.0, 0.1]
