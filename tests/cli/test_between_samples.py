"""A design's "every limit holds" holds between samples, as the rig plays the command and as
`inspect` checks its file (first-order hold: `export.replay.peak_between_samples`).

The three designs below met their limits at the samples while the response between them went
past (stroke 1.2357 m against the ATMD job's 1.235 m; 0.5231 m against the benchmark LMS's
0.5225 m; stroke velocity 0.7613 m/s against 0.76 m/s): the refinement now holds the limits on
the held response and the summary measures the peaks there, so `inspect` of the written file
finds what the summary says, to the digit.
"""

import json

import pytest

from shakerdesign.export import read_command
from shakerdesign.export.replay import peak_between_samples, recorded_plant
from tests.conftest import shared, shipped_job

pytestmark = pytest.mark.slow  # each designs on the 154-state benchmark model (4-15 s)


def _benchmark(exciter, rig, *extra):
    return lambda: ["benchmark76", "--matrices",
                    str(shared("benchmark76", "76dof_MKC_matrix.mat")), "--exciter", exciter,
                    "--rig", str(shipped_job(rig)), "--refine", "qp", *extra]


CASES = {
    "shipped ATMD job": lambda: ["design", str(shipped_job("benchmark76-atmd.toml"))],
    "benchmark LMS": _benchmark("lms", "rig-benchmark76-lms.toml"),
    "ATMD stroke velocity": _benchmark("atmd", "rig-benchmark76-atmd.toml", "--max-velocity",
                                       "0.8"),
}


@pytest.mark.parametrize("case", CASES)
def test_the_summary_and_inspect_agree_between_samples(case, main, tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*CASES[case](), "--out", str(out), "--no-figures"]) == 0
    said = capsys.readouterr().out
    assert "every limit holds" in said
    summary = json.loads((out / "summary.json").read_text())
    exciter_checks = {c["limit"]: c for c in summary["limit_checks"]
                      if c["channel"] == "predicted"}
    assert exciter_checks and all(c["passed"] for c in exciter_checks.values())

    # the file's own rig (with the job's margin) on the samples played with a linear hold
    assert main(["inspect", str(out / "command.csv")]) == 0, capsys.readouterr()
    signal = read_command(out / "command.csv")
    outputs = {"force": "force", "stroke": "stroke", "velocity": "stroke_velocity"}
    peaks = peak_between_samples(*recorded_plant(signal.metadata), signal.data[0], signal.fs,
                                 [outputs[k] for k in exciter_checks])
    for limit, check in exciter_checks.items():
        between, t = peaks[outputs[limit]]
        assert check["value"] == pytest.approx(between, rel=1e-9), limit
        assert check["time_s"] == pytest.approx(signal.t0 + t, abs=1e-9), limit
        assert between <= check["allowed"], limit
