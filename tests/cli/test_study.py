"""`shakerdesign frontier / robustness / sweep` through the real main(): refusals and markers."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_frontier_at_a_scale_the_arithmetic_cannot_carry_is_refused_not_a_nan_row(
        main, tmp_path, capsys):
    job = ROOT / "cli" / "tower5-elcentro-hmd.toml"
    out = tmp_path / "fr"
    rc = main(["frontier", str(job), "--scales", "1e300", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "not finite" in err and "--scales 1e300" in err
    assert not out.exists()
