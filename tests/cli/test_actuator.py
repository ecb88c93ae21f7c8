"""`shakerdesign fit-actuator` through the real main(): fits that would be wrong are refused."""

import numpy as np
import pytest

from tests.cli.refusals import one_line_exit_2, run_cli
from tests.conftest import shared


@pytest.mark.slow
def test_a_fit_far_off_the_measured_frf_is_refused_and_not_written(main, tmp_path, capsys):
    whitenoise = shared("tower5", "whitenoise_01.dat")
    out = tmp_path / "act"
    rc = main(["fit-actuator", str(whitenoise), "--preset", "tower5-whitenoise", "--order",
               "50,50", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "--order 50,50: the forward fit misses the measured FRF" in err
    assert not (out / "actuator.json").exists()


def test_an_all_zero_command_column_is_named(main, tmp_path, capsys):
    data = tmp_path / "zero.dat"
    accel = np.random.default_rng(1).standard_normal(4096)
    np.savetxt(data, np.column_stack([np.zeros_like(accel), accel]))
    rc = main(["fit-actuator", str(data), "--input-column", "1", "--output-column", "2",
               "--fs", "100", "--out", str(tmp_path / "a")])
    err = capsys.readouterr().err
    assert rc == 2 and "column 1 (the command) is zero in every sample" in err
    assert not (tmp_path / "a").exists()


def test_fit_actuator_with_order_zero(tmp_path, capsys):
    from tests.conftest import shared

    wn = shared("tower5", "whitenoise_01.dat")
    rc, err = run_cli(capsys, ["fit-actuator", wn, "--preset", "tower5-whitenoise", "--order",
                              "0,0", "--out", tmp_path / "act"])
    one_line_exit_2(rc, err)
    assert not (tmp_path / "act").exists()


@pytest.mark.parametrize("extra, expect", [
    (["--preset", "tower5-whitenoise", "--order", "4,2"], "improper"),
    (["--fs", "100", "--input-column", "1", "--output-column", "1"], "both 1"),
    (["--preset", "tower5-whitenoise", "--input-scale", "nan"], "--input-scale nan"),
    (["--preset", "tower5-whitenoise", "--input-scale", "0"], "--input-scale 0"),
    (["--preset", "tower5-whitenoise", "--input-scale", "2"], "the preset tower5-whitenoise"),
])
def test_fit_actuator_refuses_what_it_used_to_fit(tmp_path, capsys, extra, expect):
    from tests.conftest import shared

    wn = shared("tower5", "whitenoise_01.dat")
    rc, err = run_cli(capsys, ["fit-actuator", wn, *extra, "--out", tmp_path / "act"])
    one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "act").exists()


def test_fit_actuator_onto_a_file(tmp_path, capsys):
    from tests.conftest import shared

    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc, err = run_cli(capsys, ["fit-actuator", shared("tower5", "whitenoise_01.dat"), "--preset",
                              "tower5-whitenoise", "--out", blocker])
    one_line_exit_2(rc, err)
    assert "exists and is not a folder" in err
