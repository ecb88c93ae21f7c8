"""`shakerdesign benchmark76` through the real main(): refusals before any work."""

import numpy as np
import pytest

from tests.cli.refusals import refused_with_progress_on
from tests.conftest import shared


def test_a_negative_seed_is_refused_with_one_line(main, tmp_path, capsys):
    rc = main(["benchmark76", "--seed", "-1", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--seed -1" in err
    assert not (tmp_path / "b").exists()


def test_a_reduced_target_on_a_condensed_floor_names_the_kept_floors(main, tmp_path, capsys):
    mat = shared("benchmark76", "76dof_MKC_matrix.mat")
    if not mat.is_file():
        pytest.skip("no benchmark76 matrices")
    rc = main(["benchmark76", "--matrices", str(mat), "--reduced", "--target",
               "74:acceleration", "--duration", "100", "--out", str(tmp_path / "b"),
               "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "floor 74 is not among the kept floors" in err and "73, 75" in err
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("argv, expect", [
    (["benchmark76", "--bandstop", "5-3", "--out", "{out}"], "band [5, 3] rad/s"),
    (["benchmark76", "--bandstop-rad-s", "5-3", "--out", "{out}"],
     "--bandstop-rad-s '5-3': band [5, 3] rad/s"),
    (["benchmark76", "--bandstop-hz", "0.8-0.5", "--out", "{out}"],
     "--bandstop-hz '0.8-0.5': band [0.8, 0.5] Hz: expected 0 <= f1 < f2"),
    (["benchmark76", "--bandstop-hz", "half-1", "--out", "{out}"], "expected F1-F2 in Hz"),
    (["benchmark76", "--bandstop-hz", "0.5-0.6", "--bandstop-rad-s", "3-4", "--out", "{out}"],
     "--bandstop-hz and --bandstop-rad-s both give the band-stop notches; keep one"),
    (["benchmark76", "--bandstop-hz", "none", "--bandstop", "3-4", "--out", "{out}"],
     "--bandstop-hz and --bandstop both give the band-stop notches"),
])
def test_bad_input_is_one_line_even_with_progress_on(tmp_path, capsys, argv, expect):
    refused_with_progress_on(tmp_path, capsys, argv, expect)


@pytest.mark.slow
@pytest.mark.parametrize("margin_line, said", [("", "less its 5 % margin"), ("margin = 0\n", "")])
def test_rig_file_gets_the_default_margin_as_in_a_job_unless_it_gives_one(
        main, tmp_path, capsys, margin_line, said):
    """``--rig`` is read as a job's ``[rig] file``: 5 % kept in reserve unless the file says."""
    mat = shared("benchmark76", "76dof_MKC_matrix.mat")
    if not mat.is_file():
        pytest.skip("no benchmark76 matrices")
    rig = tmp_path / "rig.toml"
    rig.write_text(f"max_force_N = 450000.0\n{margin_line}")
    rc = main(["benchmark76", "--matrices", str(mat), "--reduced", "--duration", "100",
               "--rig", str(rig), "--out", str(tmp_path / "b"), "--quiet", "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 2 and "exceeds the rig's force limit 450 kN" in err
    assert ("margin" in err.split("by")[0]) == bool(said) and said in err


def test_bandstop_hz_gives_the_notches_in_hz_and_bandstop_rad_s_in_rad_s():
    import argparse
    import math

    from shakerdesign.cli.benchmark76 import _bands, register
    from shakerdesign.jobs.schema import parse_bands_text

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())

    def bands(*flags):
        return _bands(parser.parse_args(["benchmark76", *flags, "--out", "x"]), parse_bands_text)

    hz = bands("--bandstop-hz", "0.52-0.54,3.3-3.44")
    np.testing.assert_allclose(hz, [[2 * math.pi * 0.52, 2 * math.pi * 0.54],
                                    [2 * math.pi * 3.3, 2 * math.pi * 3.44]], rtol=1e-15)
    assert bands("--bandstop-rad-s", "3.27-3.38") == ((3.27, 3.38),)
    assert bands("--bandstop", "3.27-3.38") == ((3.27, 3.38),)  # the former spelling, rad/s
    assert bands() == "auto" and bands("--bandstop-hz", "none") == "none"
