"""``shakerdesign hybrid`` with ``[hybrid] device = FILE``: the device jobs."""

import json
import re
import textwrap
from pathlib import Path

import pytest

from shakerdesign.cli import main

JOB = """
name = "short MR job"
[model]
builtin = "tower5"
[load]
sine_hz = 0.52
sine_amplitude_m_s2 = {amplitude}
sine_duration_s = {duration}
[hybrid]
device = "{device}"
controller = {controller}
fs_hz = 200.0
{rig}"""


UTM_RIG = Path(__file__).resolve().parents[2] / "cli" / "rig-utm-mr.toml"


def _write(tmp_path, device_text, controller='"mhf:150e3"', amplitude=0.05, duration=4.0,
           rig=None):
    (tmp_path / "dev.toml").write_text(textwrap.dedent(device_text))
    job = tmp_path / "job.toml"
    job.write_text(JOB.format(device="dev.toml", controller=controller, amplitude=amplitude,
                              duration=duration,
                              rig="" if rig is None else f'[rig]\nfile = "{rig}"\n'))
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


def test_a_device_job_whose_only_case_is_beyond_the_utm_exits_2(tmp_path, capsys):
    """§4.3.2's sine at the printed 5 m/s²: the drift leaves the UTM's ±25 mm; one case, so
    nothing of the job is playable: one line with the limit, the peak and the time."""
    job = _write(tmp_path, '[bouc-wen]\npreset = "eq-4.13"\n', '"passive:0"', amplitude=5.0,
                 duration=2.0, rig=UTM_RIG)
    assert main(["hybrid", str(job), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "the case beyond the UTM rig 'utm-mr'" in err
    m = re.search(r"the UTM's stroke ([\d.]+) (m|mm) exceeds the rig's stroke limit 25 mm by "
                  r"[\d.]+ m?m at t = ([\d.]+) s", err)
    assert m, err
    assert float(m.group(1)) > 0.1 and m.group(2) == "m" and float(m.group(3)) <= 2.0
    assert not (tmp_path / "out").exists()


def test_a_case_beyond_the_utm_is_flagged_in_the_summary_and_on_the_console(tmp_path, capsys):
    """Two cases at 5 gal on a UTM of 8 mm stroke: 0 A drifts 11 mm (flagged with its numbers),
    3 A 4 mm (within); the job runs and says which."""
    (tmp_path / "short.toml").write_text(UTM_RIG.read_text().replace(
        "max_stroke_m = 0.025", "max_stroke_m = 0.008"))
    job = _write(tmp_path, '[bouc-wen]\npreset = "eq-4.13"\n', '["passive:0", "passive:3"]',
                 duration=8.0, rig="short.toml")
    assert main(["hybrid", str(job), "--out", str(tmp_path / "out")]) == 0
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    zero, three = s["cases"]
    assert zero["flag"].startswith("beyond the UTM's stroke: the UTM's stroke 11")
    assert "exceeds the rig's stroke limit 8 mm" in zero["flag"] and "at t = " in zero["flag"]
    assert zero["utm"]["stroke"]["passed"] is False and three["utm"]["stroke"]["passed"]
    assert three["flag"] is None and s["flags"] == [f"sine 0.52 Hz / passive:0: {zero['flag']}"]
    out = capsys.readouterr().out
    assert "sine 0.52 Hz / passive:0: hybrid vs conventional nRMS" in out
    assert "(flagged below)" in out and "flagged: sine 0.52 Hz / passive:0: beyond" in out
    assert "flag" in (tmp_path / "out" / "cases.csv").read_text().splitlines()[0]


@pytest.mark.slow
def test_the_shipped_mr_job_runs_inside_its_utm(tmp_path):
    """cli/hybrid-mr-devices.toml: the sine at 5 gal, the four controllers, none beyond the
    UTM's stroke, velocity or force; hybrid within 2 % of the conventional test."""
    job = Path(__file__).resolve().parents[2] / "cli" / "hybrid-mr-devices.toml"
    assert main(["hybrid", str(job), "--out", str(tmp_path / "out")]) == 0
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["flags"] == [] and len(s["cases"]) == 4
    for c in s["cases"]:
        assert all(v["passed"] for v in c["utm"].values())
        assert c["hybrid_vs_conventional_nrms_pct"] <= 2.0
