"""The shared reader layer: every kind of numeric file, every failure one line naming the file."""

import h5py
import numpy as np
import pytest
import scipy.io

from shakerdesign.core.errors import InputError
from shakerdesign.core.readers import (
    check_time_step,
    is_time_column,
    read_array,
    read_table,
    split_spec,
    time_step,
)

A = np.array([[1.0, 2.0], [3.0, 4.5]])


def test_split_spec_separates_a_container_from_its_variable():
    assert split_spec("m.mat:K76") == (split_spec("m.mat")[0], "K76")
    assert split_spec("d/x.h5:/model/K")[1] == "/model/K"
    assert split_spec("plain.txt:odd") == (split_spec("plain.txt:odd")[0], None)


@pytest.mark.parametrize("kind", ["txt", "csv", "npy", "npz", "mat", "h5"])
def test_every_kind_of_file_reads_the_same_numbers(tmp_path, kind):
    path = tmp_path / f"a.{kind}"
    if kind == "txt":
        np.savetxt(path, A)
    elif kind == "csv":
        path.write_text("1, 2\n3, 4.5\n")
    elif kind == "npy":
        np.save(path, A)
    elif kind == "npz":
        np.savez(path, A=A)
    elif kind == "mat":
        scipy.io.savemat(path, {"A": A})
    else:
        with h5py.File(path, "w") as fh:
            fh["/g/A"] = A
    # a container holding one array needs no name
    np.testing.assert_array_equal(read_array(path), A)


@pytest.mark.parametrize("content, expected", [
    (b"", "empty file (0 bytes); expected a stiffness matrix"),
    (b"\x00\x01\xff\xfe", "not a text file"),
    (b"# only a comment\n", "no numbers found"),
    (b"1 2\n3\n", "line 2 has 1 values; expected 2 like the first row"),
    (b"1 2\n3 nan\n", "line 2, entry 2: NaN or infinity, not a finite number"),
])
def test_bad_text_files_are_one_line_naming_file_and_line(tmp_path, content, expected):
    path = tmp_path / "K.txt"
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        read_array(path, what="stiffness matrix")
    text = str(info.value)
    assert text.startswith(str(path)) and expected in text and "\n" not in text


def test_a_folder_or_a_corrupt_container_is_one_line(tmp_path):
    with pytest.raises(InputError, match="is a folder"):
        read_array(_folder(tmp_path))
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5 at all")
    with pytest.raises(InputError, match="bad.h5: cannot read the array"):
        read_array(bad)


def _folder(tmp_path):
    folder = tmp_path / "data.txt"
    folder.mkdir()
    return folder


def test_read_table_keeps_rows_and_columns(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("header\n0 1 # comment\n0.5 2\n")
    np.testing.assert_array_equal(read_table(path, skip_header=1), [[0, 1], [0.5, 2]])


def test_time_step_of_printed_times_and_its_check_against_dt():
    t = np.round(np.arange(100) * 0.005, 3)  # printed to 1 ms: jitter of half a digit
    step = time_step(t, "rec")
    assert step.fs_hz == 200.0 and step.t0_s == 0.0
    assert is_time_column(t) and not is_time_column(np.sin(t))
    with pytest.raises(InputError, match=r"steps 0.005 s \(200 Hz\) but dt is 0.01 s"):
        check_time_step(step, 0.01, "rec")
    check_time_step(step, 0.005, "rec")  # agrees: no error


def test_a_header_line_is_named_with_how_to_skip_it(tmp_path):
    path = tmp_path / "rec.txt"
    path.write_text("time accel\n0 1\n0.01 2\n")
    with pytest.raises(InputError, match=r"line 1, entry 1: not a number \(a header line\? "
                                         r"skip 1 line\(s\) with skip_header = 1\)"):
        read_table(path)
    np.testing.assert_array_equal(read_table(path, skip_header=1), [[0, 1], [0.01, 2]])
