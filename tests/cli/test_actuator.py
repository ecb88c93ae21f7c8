"""`shakerdesign fit-actuator` through the real main(): fits that would be wrong are refused."""

import numpy as np
import pytest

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
