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

