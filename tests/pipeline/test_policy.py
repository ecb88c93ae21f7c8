"""The rig policy: the HMD's voltage command played through the fitted actuator."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm

from tests.conftest import shared

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args, cwd):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src")
    env["SHAKERDESIGN_DATA"] = str(shared("ground_motions", "elcentro_1940_ns.txt").parents[1])
    return subprocess.run([sys.executable, "-m", "shakerdesign", *map(str, args)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=600)


def _independent_accel(volts: np.ndarray, fs: float, forward: dict) -> np.ndarray:
    """G(jw) V by a zero-padded FFT of its own, G from actuator.json's coefficients."""
    n = volts.size
    total = 1 << int(np.ceil(np.log2(4 * n)))
    s = 2j * np.pi * np.fft.rfftfreq(total, 1.0 / fs)
    g = np.polyval(forward["num"], s) / np.polyval(forward["den"], s)
    g[-1] = g[-1].real
    a = np.fft.irfft(np.fft.rfft(np.concatenate([volts, np.zeros(total - n)])) * g, total)
    return a[:n]


def _foh_sim(plant, u: np.ndarray, fs: float, rows) -> np.ndarray:
    """scipy's first-order hold and dlsim, from rest (x(0) = 0: scipy's FOH state starts at
    -Gamma u(0), so that a first sample that is not zero is a step, as a record starts)."""
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    dt = 1.0 / fs
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), dt, method="foh")
    n, m = A.shape[0], B.shape[1]
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n], big[:n, n:n + m] = A * dt, B * dt
    big[n:n + m, n + m:] = np.eye(m)
    gamma2 = expm(big)[:n, n + m:]
    x0 = -gamma2 @ u[:, 0]
    _, y, _ = signal.dlsim((Ad, Bd, Cd, Dd, dt), u.T, x0=x0)
    return y[:, rows].T


@pytest.fixture(scope="module")
def voltage_run(tmp_path_factory):
    """The shipped voltage job designed through the CLI in a folder of its own: (root, out)."""
    tmp_path = tmp_path_factory.mktemp("voltage")
    noise = shared("tower5", "whitenoise_01.dat")
    shared("ground_motions", "elcentro_1940_ns.txt")
    fit = _cli("fit-actuator", noise, "--preset", "tower5-whitenoise", "--out",
               tmp_path / "out" / "act", cwd=tmp_path)
    assert fit.returncode == 0, fit.stderr
    (tmp_path / "cli").mkdir()
    for name in ("tower5-elcentro-hmd-voltage.toml", "rig-tower5-hmd-voltage.toml"):
        (tmp_path / "cli" / name).write_text((ROOT / "cli" / name).read_text())
    run = _cli("design", "cli/tower5-elcentro-hmd-voltage.toml", "--out", "out/v",
               cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    return tmp_path, tmp_path / "out" / "v"


def _played(root, out):
    """G(jw) applied to the written volts, then the building by scipy: (volts, accel, y
    (acceleration:5, stroke), job)."""
    from shakerdesign.export.formats import read_command
    from shakerdesign.jobs.job import load_job

    volts = read_command(out / "command_voltage.csv")
    accel = _independent_accel(volts.data[0], volts.fs, json.loads(
        (root / "out" / "act" / "actuator.json").read_text())["forward"])
    job = load_job(out / "job.toml")
    coupled = job.exciter.couple(job.model)
    rows = [coupled.outputs.index("acceleration:5"), coupled.outputs.index("stroke"),
            coupled.outputs.index("stroke_velocity")]
    return volts, accel, _foh_sim(coupled, accel[None, :], volts.fs, rows), job


@pytest.mark.slow
def test_voltage_summary_verify_and_an_independent_computation_agree(voltage_run):
    """The summary's target error, ``verify`` of both files and G(jw) applied to the volts,
    then the building simulated by scipy, agree to 1e-6 relative (the voltage is what is
    played: the summary describes it, not the designed acceleration)."""
    tmp_path, out = voltage_run
    summary = json.loads((out / "summary.json").read_text())
    target = next(e for e in summary["errors"] if e["floor"] == 5
                  and e["quantity"] == "acceleration")
    for name in ("command_voltage.csv", "command.csv"):
        ver = _cli("verify", out / name, "--job", out / "job.toml", "--json", cwd=tmp_path)
        assert ver.returncode == 0, ver.stdout + ver.stderr
        row = next(e for e in json.loads(ver.stdout)["errors"] if e["target"])
        assert row["rel_rms"] == pytest.approx(target["rel_rms"], rel=1e-6)

    from shakerdesign.export.formats import read_command
    from shakerdesign.loads import scaled_load
    from shakerdesign.model.plant import building_plant

    volts, accel, y, job = _played(tmp_path, out)
    fs = volts.fs
    load = scaled_load(job.load, summary["scale"], "as designed")
    n_pre = int(round(-volts.t0 * fs))
    bare = building_plant(job.model, load.kind, load.floors)
    y_load = _foh_sim(bare, load.data, fs, [bare.outputs.index("acceleration:5")])[0]
    y_cmd = y[0, n_pre:n_pre + load.n_samples]
    rel = np.sqrt(np.mean((y_cmd - y_load) ** 2) / np.mean(y_load**2))
    assert rel == pytest.approx(target["rel_rms"], rel=1e-6)
    assert np.max(np.abs(y[1])) == pytest.approx(summary["actuator"]["stroke_peak_m"], rel=1e-6)
    # the acceleration file is what the voltage plays
    np.testing.assert_allclose(read_command(out / "command.csv").data[0], accel,
                               atol=1e-6 * np.max(np.abs(accel)))


@pytest.mark.slow
def test_the_voltage_job_ends_at_rest(voltage_run):
    """What the written voltage plays (G(jw) V, then the building, computed independently)
    leaves the HMD at rest: stroke and stroke velocity at the last sample are round-off of the
    stroke's peak (the band window had left it 0.84 mm off centre), and the voltage itself ends
    within the rig's zero tolerance."""
    from shakerdesign.core.limits import rig_from_dict
    from shakerdesign.export.rig import zero_tolerance

    root, out = voltage_run
    volts, _, y, _ = _played(root, out)
    stroke_peak = np.max(np.abs(y[1]))
    assert abs(y[1, -1]) < 1e-6 * stroke_peak
    assert abs(y[2, -1]) < 1e-6 * np.max(np.abs(y[2]))
    summary = json.loads((out / "summary.json").read_text())
    assert abs(summary["actuator"]["stroke_end_m"]) < 1e-6 * stroke_peak
    rig = rig_from_dict(volts.metadata["rig"], "the file's rig")
    tol = zero_tolerance(rig, float(np.max(np.abs(volts.data[0]))))
    assert abs(volts.data[0, 0]) <= tol and abs(volts.data[0, -1]) <= tol
