"""``shakerdesign hybrid`` with ``[hybrid] device = FILE``: the device jobs."""

import json
import textwrap

import pytest

from shakerdesign.cli import main

JOB = """
name = "short MR job"
[model]
builtin = "tower5"
[load]
sine_hz = 0.52
sine_amplitude_m_s2 = 5.0
sine_duration_s = 4.0
[hybrid]
device = "{device}"
controller = {controller}
fs_hz = 200.0
"""


def _write(tmp_path, device_text, controller='"mhf:150e3"'):
    (tmp_path / "dev.toml").write_text(textwrap.dedent(device_text))
    job = tmp_path / "job.toml"
    job.write_text(JOB.format(device="dev.toml", controller=controller))
    return job


def test_device_job_runs_and_writes_summary(tmp_path, capsys):
    job = _write(tmp_path, '[bouc-wen]\npreset = "eq-4.13"\n')
    assert main(["hybrid", str(job), "--out", str(tmp_path / "out")]) == 0
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["cases"][0]["hybrid_vs_conventional_nrms_pct"] < 2.0
    assert "mhf" in capsys.readouterr().out


@pytest.mark.parametrize("device, controller, message", [
    ('[tld]\nlength_m = 0.28\nwidth_m = 0.6\ndepth_m = -0.046\n', '"none"', "depth_m"),
    ('[tlcd]\nlength_m = 0.2\nhorizontal_m = 0.3\narea_m2 = 0.01\nhead_loss = 2.0\n', '"none"',
     "horizontal part"),
    ('band_hz = [0.1, 0.5]\n[tld]\nlength_m = 0.28\nwidth_m = 0.6\ndepth_m = 0.046\n', '"none"',
     "band_hz"),
    ('[bouc-wen]\ncurrent_A = 4.0\n', '"passive:0"', "calibrated range"),
    ('[bouc-wen]\n', '"passive:3.5"', "calibrated range"),
])
def test_bad_device_files_exit_2_with_one_line(tmp_path, capsys, device, controller, message):
    job = _write(tmp_path, device, controller)
    assert main(["hybrid", str(job), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()
