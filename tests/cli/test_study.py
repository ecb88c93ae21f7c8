"""`shakerdesign frontier / robustness / sweep` through the real main(): refusals and markers."""

import json
import re
from pathlib import Path

import pytest

from tests.cli.refusals import (
    JOB,
    one_line_exit_2,
    refused_before_any_work,
    refused_with_progress_on,
    run_cli,
)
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
def test_robustness_refines_a_rig_breaking_robust_command_within_the_rig_and_shows_its_share(
        main, tmp_path, capsys):
    from shakerdesign.export.formats import read_command

    job = shipped_job("tower5-elcentro-hmd.toml")
    out = tmp_path / "rb"
    rc = main(["robustness", str(job), "--samples", "20", "--robust-samples", "20",
               "--no-figures", "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0
    assert re.search(r"stroke limit 0\.4 m: nominal command over it on [\d.]+ % of 20 sampled "
                     r"buildings \(worst 0\.\d+ m\)", text), text
    assert "acceleration limit 3 m/s^2: robust command over it on" in text
    # the unconstrained robust command peaks near 2.8 m and 15 m/s^2: refined within the rig
    # (limits held on the model and 20 sampled buildings) it is judged within it
    assert "refined within the rig on 20 sampled buildings" in text
    share = re.search(r"robust command within every rig limit on ([\d.]+) % of 20", text)
    assert share and float(share.group(1)) >= 95.0, text
    summary = json.loads((out / "robustness.json").read_text())
    within = summary["robust"]["within_rig"]
    assert within["refined"] and within["unconstrained_peaks_max"]["stroke_peak_m"] > 2.0
    assert summary["robust"]["share_within_rig"] >= 0.95
    assert summary["robust"]["verdict"] in ("helps", "does not help")
    robust = [r for r in summary["limits"] if r["command"] == "robust"]
    assert all(r["peak_max"] <= r["allowed"] for r in robust if r["limit"] == "max_stroke_m")
    command = read_command(out / "command_robust.csv")
    assert abs(command.data).max() <= 3.0




@pytest.mark.parametrize("argv, expect", [
    (["robustness", "{job}", "--samples", "0", "--out", "{out}"], "--samples 0"),
])
def test_bad_input_is_one_line_even_with_progress_on(tmp_path, capsys, argv, expect):
    refused_with_progress_on(tmp_path, capsys, argv, expect)


@pytest.mark.parametrize("argv, expect", [
    # each was attempted until a timeout or the OOM killer
    (["robustness", "{job}", "--samples", "100000000", "--out", "{out}"],
     "at most 10000 sampled buildings"),
    (["robustness", "{job}", "--seed", "-1", "--samples", "5", "--out", "{out}"],
     "--seed -1"),  # a numpy traceback before
    (["sweep", "{grid}", "--workers", "100000", "--out", "{out}"], "worker processes"),
    (["sweep", "{grid}", "--retry-failed", "--out", "{out}"], "only with --resume"),
])
def test_a_bad_flag_is_refused_before_any_work(tmp_path, capsys, demo_h5, argv, expect):
    refused_before_any_work(tmp_path, capsys, demo_h5, argv, expect)


@pytest.mark.parametrize("grid, expect", [
    # a typo failed every case, one row each, and exited 0
    ('"load.pga" = [0.01]', "[load] has no key 'pga'; did you mean `pga_g`?"),
    ('"load.pga_g" = [' + ", ".join(["0.01"] * 101) + ']\n"load.seed" = ['
     + ", ".join(str(i) for i in range(100)) + "]", "10100 cases; at most 10000"),
])
def test_a_sweep_grid_refused_before_any_case(tmp_path, capsys, grid, expect):
    job = tmp_path / "job.toml"
    job.write_text(JOB)
    g = tmp_path / "grid.toml"
    g.write_text(f'base = "{job}"\n[grid]\n{grid}\n')
    rc, err = run_cli(capsys, ["sweep", g, "--out", tmp_path / "out", "--quiet"])
    one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "out").exists()
