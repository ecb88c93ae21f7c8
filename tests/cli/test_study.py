"""`shakerdesign frontier / robustness / sweep` through the real main(): refusals and markers."""

import json
import re
from pathlib import Path

import pytest

from tests.conftest import shipped_job

ROOT = Path(__file__).resolve().parents[2]


def test_frontier_at_a_scale_the_arithmetic_cannot_carry_is_refused_not_a_nan_row(
        main, tmp_path, capsys):
    job = shipped_job("tower5-elcentro-hmd.toml")
    out = tmp_path / "fr"
    rc = main(["frontier", str(job), "--scales", "1e300", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "not finite" in err and "--scales 1e300" in err
    assert not out.exists()


@pytest.mark.slow
def test_robustness_prints_the_share_over_each_limit_and_never_calls_a_rig_breaker_helpful(
        main, tmp_path, capsys):
    job = shipped_job("tower5-elcentro-hmd.toml")
    out = tmp_path / "rb"
    rc = main(["robustness", str(job), "--samples", "20", "--robust-samples", "20",
               "--no-figures", "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0
    assert re.search(r"stroke limit 0\.4 m: nominal command over it on [\d.]+ % of 20 sampled "
                     r"buildings \(worst 0\.\d+ m\)", text), text
    assert "acceleration limit 3 m/s^2: robust command over it on" in text
    # the unconstrained robust command peaks near 2.8 m and 15 m/s^2
    assert "-> outside the rig's limits" in text and "-> helps" not in text
    summary = json.loads((out / "robustness.json").read_text())
    assert summary["robust"]["helps"] is False
    assert summary["robust"]["verdict"] == "outside the rig's limits"
