"""`shakerdesign frontier` through the real main(): bad flags refused in one line."""

import pytest

from tests.cli.refusals import refused_before_any_work, refused_with_progress_on


@pytest.mark.parametrize("argv, expect", [
    (["frontier", "{job}", "--scales", "0.01:0.02:2", "--max-error", "-1", "--out", "{out}"],
     "--max-error -1"),
])
def test_bad_input_is_one_line_even_with_progress_on(tmp_path, capsys, argv, expect):
    refused_with_progress_on(tmp_path, capsys, argv, expect)


@pytest.mark.parametrize("argv, expect", [
    # each was attempted until a timeout or the OOM killer
    (["frontier", "{job}", "--scales", "0.01:0.05:10000000", "--out", "{out}"],
     "more than 200 scales"),
])
def test_a_bad_flag_is_refused_before_any_work(tmp_path, capsys, demo_h5, argv, expect):
    refused_before_any_work(tmp_path, capsys, demo_h5, argv, expect)
