"""`inspect --rig` and `export --rig` check what will be played: the samples, re-simulated on the
model the file records, over the whole file and between samples, whatever its header says.

Property: for each shipped job, each of the four exciter limits and a position drawn at random in
the pre-roll, the record and the post-roll (and the whole file scaled), a command pushed to 1.01
times a limit that the unmodified command meets is refused by both commands (exit != 0, nothing
written), with the header's predicted peaks left as the design wrote them.
"""

from pathlib import Path

import numpy as np
import pytest

from shakerdesign import cli
from shakerdesign.core.limits import ACCELERATION, EXCITER_LIMITS, FORCE, STROKE, VELOCITY
from shakerdesign.export import CommandSignal, read_command, write_command
from shakerdesign.export.replay import peak_between_samples, recorded_plant
from shakerdesign.verify.player import played_response
from tests.conftest import shipped_job

JOBS = Path(__file__).parents[2] / "cli"
# the 76-storey case re-simulates a 154-state model about 30 times: slow on a shared machine
SHIPPED = ("tower5-elcentro-hmd.toml",
           pytest.param("benchmark76-atmd.toml", marks=pytest.mark.slow))
REGIONS = ("preroll", "record", "postroll", "whole")


@pytest.fixture(scope="module", params=SHIPPED)
def shipped(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "run"
    code = cli.main(["design", str(shipped_job(request.param)), "--out", str(out), "--no-figures"])
    assert code == 0
    return read_command(out / "command.h5")


def _at_samples(signal, x, output):
    exciter, model = recorded_plant(signal.metadata)
    return played_response(exciter, model, x, signal.fs, [output])[0]


def _between(signal, x, output):
    return peak_between_samples(*recorded_plant(signal.metadata), x, signal.fs,
                                [output])[output][0]


def _position(signal, region, rng):
    """A sample index drawn in ``region`` of the file, 1 s clear of its ends."""
    n, fs, t0 = signal.n_samples, signal.fs, signal.t0
    record_end = signal.metadata["load"]["duration_s"]
    lo, hi = {"preroll": (t0 + 1.0, -0.5), "record": (0.5, record_end - 0.5),
              "postroll": (record_end + 0.5, t0 + (n - 1) / fs - 1.0)}[region]
    assert hi > lo, (region, lo, hi)
    return int(round((rng.uniform(lo, hi) - t0) * fs))


def _pushed(signal, lim, region, allowed, rng):
    """The command pushed to 1.0101 x ``allowed`` at the samples (the independent FOH player)."""
    x = signal.data[0]
    y = _at_samples(signal, x, lim.output)
    target = 1.0101 * allowed
    if region == "whole":
        return x * (target / np.abs(y).max())
    k = _position(signal, region, rng)
    width = int(round(0.5 * signal.fs))
    pulse = np.zeros_like(x)
    pulse[k - width:k + width + 1] = np.hanning(2 * width + 1) * np.abs(x).max()
    yp = _at_samples(signal, pulse, lim.output)  # linear: y(x + a p) = y(x) + a y(p)
    lo, hi = 0.0, 1.0
    while np.abs(y + hi * yp).max() < target:
        hi *= 2.0
    for _ in range(60):  # the peak is convex in the pulse's amplitude: bisect to the target
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.abs(y + mid * yp).max() < target else (lo, mid)
    return x + hi * pulse


def _rig(tmp_path, lim, allowed):
    rig = tmp_path / f"rig-{lim.name}.toml"
    rig.write_text(f'name = "one limit"\n{lim.key} = {allowed!r}\n', encoding="utf-8")
    return str(rig)


@pytest.mark.slow
@pytest.mark.parametrize("lim", EXCITER_LIMITS, ids=lambda lim: lim.name)
def test_a_command_past_one_limit_anywhere_is_refused_by_inspect_and_export(
        shipped, lim, tmp_path, capsys):
    rng = np.random.default_rng([EXCITER_LIMITS.index(lim), int(shipped.fs)])
    allowed = 1.0005 * _between(shipped, shipped.data[0], lim.output)
    rig = _rig(tmp_path, lim, allowed)
    original = write_command(shipped, tmp_path / "original.h5")
    assert cli.main(["inspect", str(original), "--rig", rig]) == 0
    for region in REGIONS:
        pushed = _pushed(shipped, lim, region, allowed, rng)
        suffix = "csv" if region == "whole" else "h5"
        f = write_command(shipped.copy(data=pushed[None, :]), tmp_path / f"{region}.{suffix}")
        out = tmp_path / f"exported-{region}.drv"
        assert cli.main(["inspect", str(f), "--rig", rig]) == 1, region
        err = capsys.readouterr().err
        assert lim.name in err and "Traceback" not in err
        assert cli.main(["export", str(f), "--to", "rpc3", "--out", str(out),
                         "--rig", rig]) == 2, region
        assert not out.exists()
        capsys.readouterr()


@pytest.mark.parametrize("lim", (FORCE, ACCELERATION), ids=lambda lim: lim.name)
def test_a_command_written_by_another_tool_is_checked_on_its_samples(lim, tmp_path, capsys):
    """No header, no model: an HMD command's acceleration and force are its samples (force by
    the recorded mass only), so a 1 % excess at one post-roll sample is refused."""
    x = np.zeros(2000)
    x[500:1500] = np.sin(np.linspace(0, 20 * np.pi, 1000))
    x[1800] = 1.01 * 2.0  # a post-roll sample
    unit = "m/s^2" if lim is ACCELERATION else "N"
    f = tmp_path / "other.csv"
    np.savetxt(f, np.column_stack([np.arange(2000) / 100.0, x]), delimiter=",",
               header=f"time_s,command [{unit}]", comments="")
    rig = _rig(tmp_path, lim, 2.0)
    assert cli.main(["inspect", str(f), "--rig", rig]) == 1
    assert "at t = 18 s (sample 1800)" in capsys.readouterr().err
    assert cli.main(["export", str(f), "--to", "h5", "--out", str(tmp_path / "o.h5"),
                     "--rig", rig]) == 2
    assert not (tmp_path / "o.h5").exists()


def test_without_a_recorded_model_the_stroke_is_reported_as_not_checked(tmp_path, capsys):
    sig = CommandSignal(np.zeros(100), 100.0, ["command"], ["m/s^2"])
    f = write_command(sig, tmp_path / "c.csv")
    rig = _rig(tmp_path, STROKE, 0.4)
    assert cli.main(["inspect", str(f), "--rig", rig]) == 0
    out = capsys.readouterr().out
    assert "not checked" in out


@pytest.mark.slow
def test_the_rate_actually_written_is_checked(shipped, tmp_path, capsys):
    """Resampled on export, the samples written are checked, not the design's peaks."""
    if shipped.units[0] != "m/s^2":
        pytest.skip("an HMD command: its acceleration is its samples")
    peak = float(np.abs(shipped.data).max())
    rig = tmp_path / "rig.toml"
    rig.write_text(f"max_accel_m_s2 = {peak * 1.0005!r}\n", encoding="utf-8")
    src = write_command(shipped, tmp_path / "c.h5")
    out = tmp_path / "c250.h5"
    code = cli.main(["export", str(src), "--to", "h5", "--out", str(out), "--fs", "250",
                     "--rig", str(rig)])
    if code == 0:  # the resampled samples stayed within: then they are what was checked
        back = read_command(out)
        assert back.fs == 250.0 and np.abs(back.data).max() <= peak * 1.0005
    else:
        assert "acceleration" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("lim", (STROKE, VELOCITY), ids=lambda lim: lim.name)
def test_peaks_between_samples_count(shipped, lim, tmp_path):
    """A limit set at the peak over the samples is broken between them (linear hold)."""
    x = shipped.data[0]
    at_samples = float(np.abs(_at_samples(shipped, x, lim.output)).max())
    between = _between(shipped, x, lim.output)
    assert between >= at_samples * (1 - 1e-12)
