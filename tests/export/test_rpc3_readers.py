"""RPC-III files as other readers see them: the independent readers on the package index
(rpc3-file, rpc-reader; test-only extras) get the same samples, count and scale."""

import contextlib
import io

import numpy as np
import pytest

from shakerdesign import cli
from shakerdesign.export import CommandSignal, read_command, write_command
from shakerdesign.export.rig import rig_from_dict

rpc3 = pytest.importorskip("rpc3")
rpc_reader = pytest.importorskip("rpc_reader.rpc_reader")


def _independent(path):
    """(rpc3-file samples, rpc-reader samples, rpc3-file header) of channel 1."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        ch, header = rpc3.read(str(path))
        r = rpc_reader.ReadRPC(str(path))
        r.import_rpc_data_from_file()
    return np.asarray(ch[0].data, float).ravel(), np.asarray(r.get_data())[:, 0], header


@pytest.mark.parametrize("n", [8352, 8353, 10125, 1, 4096 * 3 + 1])
def test_every_reader_gets_the_same_samples_and_count(n, tmp_path):
    x = 2.5 * np.sin(np.arange(n) * 0.01)
    x[-min(n, 50):] = 0.0  # trailing zeros: no reader may strip them
    path = write_command(CommandSignal(x, 100.0, ["command"], ["m/s^2"], t0=-3.0),
                         tmp_path / "c.drv")
    ours = read_command(path)
    a, b, header = _independent(path)
    assert a.size == b.size == ours.n_samples == n
    scale = float(header["SCALE.CHAN_1"])
    np.testing.assert_allclose(a, ours.data[0], rtol=0, atol=1e-6 * scale * 32768)
    np.testing.assert_allclose(b, ours.data[0], rtol=0, atol=1e-6 * scale * 32768)
    assert np.abs(ours.data[0] - x).max() <= scale / 2 * (1 + 1e-9)
    for key in ("INT_FULL_SCALE", "DATE", "SAMPLES"):
        assert key in header
    assert ours.t0 == -3.0


def test_commands_checked_against_one_rig_share_the_scale(tmp_path):
    rig = rig_from_dict({"name": "r", "max_accel_m_s2": 3.0})
    scales = []
    for i, peak in enumerate((2.9, 0.73, 2.997)):
        x = peak * np.sin(np.linspace(0.0, np.pi, 1000))
        path = write_command(CommandSignal(x, 100.0, ["command"], ["m/s^2"]),
                             tmp_path / f"iteration{i}.drv", rig=rig)
        scales.append(_independent(path)[2]["SCALE.CHAN_1"])
    assert len(set(scales)) == 1
    assert scales[0] == pytest.approx(3.0 / 32752, rel=1e-15)


def test_a_delta_t_edited_against_the_recorded_rate_is_refused(tmp_path, capsys):
    path = write_command(CommandSignal(np.zeros(300), 100.0, ["command"], ["N"]),
                         tmp_path / "c.drv")
    raw = bytearray(path.read_bytes())
    k = raw.index(b"DELTA_T")
    value = raw[k + 32:k + 128].split(b"\0", 1)[0]
    raw[k + 32:k + 32 + len(value)] = f"{0.02:.16E}".encode().ljust(len(value), b"\0")
    path.write_bytes(bytes(raw))
    assert cli.main(["inspect", str(path)]) == 2
    err = capsys.readouterr().err
    assert "DELTA_T 0.02 s disagrees" in err and err.count("\n") == 1
