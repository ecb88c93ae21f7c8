"""``shakerdesign hybrid``: a run folder on good input; one line, exit 2 and nothing written on
bad input."""

import json
import textwrap

import pytest

from shakerdesign.cli import main

JOB = """
name = "tower5 + Bouc-Wen damper, short sine"
[model]
builtin = "tower5"
[hybrid]
partition = "drift"
interface_floor = 1
controller = "feedforward"
fs_hz = 200.0
band_hz = [0.1, 5.0]
sine_hz = 0.52
sine_amplitude_m_s2 = 0.5
sine_duration_s = 6.0
tail_s = 2.0
{extra}
[hybrid.transfer]
{transfer}
[hybrid.device]
preset = "eq-4.13"
"""


def _job(tmp_path, extra="", transfer='preset = "utm-servo"'):
    p = tmp_path / "job.toml"
    p.write_text(textwrap.dedent(JOB.format(extra=extra, transfer=transfer)))
    return p


@pytest.mark.slow
def test_writes_the_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["hybrid", str(_job(tmp_path)), "--out", str(out), "--noise", "0"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"controller.mat", "controller.h5", "controller.json", "hybrid_controller.c",
            "hybrid_controller.h", "rehearsal.csv", "rehearsal.h5", "summary.json",
            "tracking.png", "floors.png", "stability.png", "report.html"} <= names
    s = json.loads((out / "summary.json").read_text())
    assert s["stability"]["stable"] and s["drift"]["nrms_pct"] < 5
    header = (out / "rehearsal.csv").read_text().splitlines()[0]
    cells = header.split(",")
    assert cells[0] == "time_s" and "ground acceleration [m/s^2]" in cells
    assert "1:relative_displacement (reference) [m]" in cells
    assert "1:absolute_acceleration (hybrid) [m/s^2]" in cells
    assert not [c for c in cells if "_m_s2" in c or c.startswith(("hybrid_", "reference_"))]
    import h5py

    with h5py.File(out / "rehearsal.h5") as f:
        assert f["1:absolute_acceleration (hybrid)"].attrs["unit"] == "m/s^2"


@pytest.mark.parametrize("extra, transfer, message", [
    ("", 'numerator = [1.0, 0.0, 1.0]\ndenominator = [1.0, 1.0]\nquantity = "displacement"',
     "improper"),
    ("", 'numerator = [1.0]\ndenominator = [1.0, -1.0]\nquantity = "displacement"',
     "unstable"),
    ('fs_hz_typo = 1', 'preset = "utm-servo"', "did you mean"),
])
def test_bad_job_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, extra, transfer,
                                                          message):
    out = tmp_path / "run"
    assert main(["hybrid", str(_job(tmp_path, extra, transfer)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


def test_rate_below_twice_the_band_and_zero_experimental_mass(tmp_path, capsys):
    job = _job(tmp_path).read_text().replace("fs_hz = 200.0", "fs_hz = 8.0")
    (tmp_path / "slow.toml").write_text(job)
    assert main(["hybrid", str(tmp_path / "slow.toml"), "--out", str(tmp_path / "a")]) == 2
    assert "below twice the band" in capsys.readouterr().err
    top = (_job(tmp_path).read_text().replace('partition = "drift"', 'partition = "table"')
           .replace("interface_floor = 1", "interface_floor = 5")
           .replace('preset = "utm-servo"', 'preset = "table-eq-2.35"'))
    (tmp_path / "top.toml").write_text(top)
    assert main(["hybrid", str(tmp_path / "top.toml"), "--out", str(tmp_path / "b")]) == 2
    assert "zero mass" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_an_unstable_design_is_refused_not_written(tmp_path, capsys):
    out = tmp_path / "run"
    # 40 ms more delay than the compensation was designed for
    rc = main(["hybrid", str(_job(tmp_path)), "--out", str(out), "--delay-s", "0.2",
               "--controller", "itrf"])
    err = capsys.readouterr().err
    assert rc == 2 and "unstable" in err and "--" not in err.split("error:")[1].split(";")[0]
    assert not out.exists()



@pytest.mark.slow
def test_a_utm_drift_beyond_the_rig_exits_2_with_the_limit_the_peak_and_the_time(tmp_path,
                                                                                  capsys):
    """§4.3.2's sine at the printed 5 m/s²: the first storey's drift (the UTM's command) leaves
    the UTM rig's ±25 mm within a second; refused with the limit, the peak and its time."""
    import re
    from pathlib import Path

    rig = Path(__file__).resolve().parents[2] / "cli" / "rig-utm-mr.toml"
    job = _job(tmp_path)
    text = job.read_text().replace("sine_amplitude_m_s2 = 0.5", "sine_amplitude_m_s2 = 5.0")
    text = text.replace("sine_duration_s = 6.0", "sine_duration_s = 2.0")
    job.write_text(text + f'[rig]\nfile = "{rig}"\n')
    out = tmp_path / "run"
    assert main(["hybrid", str(job), "--out", str(out), "--noise", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    m = re.search(r"the UTM's stroke ([\d.]+) (mm|m) exceeds the rig's stroke limit 25 mm by "
                  r"[\d.]+ m?m at t = ([\d.]+) s", err)
    assert m, err
    peak = float(m.group(1)) * (1e-3 if m.group(2) == "mm" else 1.0)
    assert 0.1 < peak < 1.0 and 0.0 < float(m.group(3)) <= 2.0
    assert "[rig].max_stroke_m" in err and "rig-utm-mr.toml" in err
    assert not out.exists()


@pytest.mark.slow
def test_a_utm_drift_within_the_rig_runs(tmp_path):
    """The same job at 5 gal stays inside the rig (about 5 mm of drift in 6 s)."""
    from pathlib import Path

    rig = Path(__file__).resolve().parents[2] / "cli" / "rig-utm-mr.toml"
    job = _job(tmp_path)
    text = job.read_text().replace("sine_amplitude_m_s2 = 0.5", "sine_amplitude_m_s2 = 0.05")
    job.write_text(text + f'[rig]\nfile = "{rig}"\n')
    assert main(["hybrid", str(job), "--out", str(tmp_path / "run"), "--noise", "0"]) == 0
