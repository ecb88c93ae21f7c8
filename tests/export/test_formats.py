"""Command files: every format reads back what was written, foreign files read correctly, and a
command that breaks a rig limit is never written (not even partly)."""

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.io import savemat

from shakerdesign.core.errors import InputError
from shakerdesign.export import (
    CommandSignal,
    RigLimitError,
    RigProfile,
    check_command,
    load_rig,
    read_command,
    read_rpc3_header,
    resample_command,
    rig_from_dict,
    sidecar_path,
    write_command,
)
from shakerdesign.export.rig import ramp_envelope
from shakerdesign.export.rpc3 import FULL_SCALE_COUNT, frame_size, full_scale
from tests.conftest import shared

FS = 100.0
N_ODD = 2 * 1024 + 317  # not a multiple of the RPC-III frame (1024)
METADATA = {
    "software": "shakerdesign 0.1.0",
    "model_sha256": "ab" * 32,
    "bands_hz": [[1.2, 1.4], [3.0, 3.3]],
    "envelope": {"t1_s": 5.0, "t2_s": 5.0},
    "note": "spaces at chunk ends    survive " * 6,
    "predicted": {"force_peak_N": 1.2e4, "stroke_peak_m": 0.05, "velocity_peak_m_s": 0.3},
}


def ramped(n=N_ODD, fs=FS, amp=3.0, freq=0.7, ramp_s=2.0):
    """A sine with linear ramps of ``ramp_s`` at both ends, zero at the first and last sample."""
    t = np.arange(n) / fs
    env = np.clip(np.minimum(t, t[-1] - t) / ramp_s, 0.0, 1.0)
    return amp * np.sin(2 * np.pi * freq * t) * env


def two_channel():
    x = ramped()
    y = 0.02 * ramped(freq=1.9)  # a second channel in another unit and scale
    return CommandSignal(np.vstack([x, y]), FS, ["command", "stroke_ref"], ["V", "m"],
                         t0=-5.0, metadata=METADATA)


def write_old_csv(signal, path):
    """A CSV as shakerdesign wrote it before its sidecar: a ``# key: value`` comment header with
    the provenance as one JSON line, ``%.17g`` samples."""
    from shakerdesign.export.signal import metadata_to_json, samples_sha256

    lines = ["# format: shakerdesign-command", "# version: 1", f"# fs_hz: {signal.fs!r}",
             f"# t0_s: {signal.t0!r}", f"# n_samples: {signal.n_samples}",
             f"# sha256: {samples_sha256(signal.data)}",
             f"# metadata: {metadata_to_json(signal.metadata)}",
             ",".join(["time_s", *(f"{c} [{u}]" for c, u in zip(signal.channels,
                                                                signal.units, strict=True))])]
    table = np.vstack([signal.time, signal.data]).T
    lines += [",".join(f"{x:.17g}" for x in row) for row in table]
    path.write_text("\n".join(lines) + "\n")
    return path


def assert_same_except_samples(a, b):
    assert b.channels == a.channels
    assert b.units == a.units
    assert b.fs == a.fs
    assert b.t0 == a.t0
    assert b.n_samples == a.n_samples
    assert b.metadata == json.loads(json.dumps(a.metadata))


# --------------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("name", ["c.csv", "c.h5", "c.mat"])
def test_csv_hdf5_mat_round_trip_is_exact(tmp_path, name):
    # CSV prints %.17g (round-trips a float64 exactly); HDF5 and .mat store float64
    sig = two_channel()
    back = read_command(write_command(sig, tmp_path / name))
    assert_same_except_samples(sig, back)
    np.testing.assert_array_equal(back.data, sig.data)


@pytest.mark.parametrize("name, time_type", [("c.drv", "DRIVE"), ("c.rsp", "RESPONSE")])
def test_rpc3_round_trip_within_half_a_scale_step(tmp_path, name, time_type):
    sig = two_channel()
    path = write_command(sig, tmp_path / name)
    back = read_command(path)
    assert_same_except_samples(sig, back)
    h = read_rpc3_header(path)
    for i, x in enumerate(sig.data, start=1):
        scale = float(h[f"SCALE.CHAN_{i}"])
        # without a rig the peak rounded up to 1, 2, 5 x 10^k maps to the full-scale integer
        assert scale == pytest.approx(full_scale(sig, i - 1) / FULL_SCALE_COUNT, rel=1e-15)
        assert np.abs(x).max() <= full_scale(sig, i - 1) < 5 * np.abs(x).max()
        assert np.abs(back.data[i - 1] - x).max() <= scale / 2 * (1 + 1e-9)
    assert h["TIME_TYPE"] == time_type


def test_rpc3_header_keys_and_frames_that_divide_the_samples(tmp_path):
    sig = two_channel()
    path = write_command(sig, tmp_path / "c.drv")
    h = read_rpc3_header(path)
    ppf = frame_size(N_ODD)
    frames = N_ODD // ppf
    assert frames * ppf == N_ODD
    expected = {
        "FORMAT": "BINARY", "FILE_TYPE": "TIME_HISTORY", "TIME_TYPE": "DRIVE",
        "CHANNELS": "2", "PTS_PER_FRAME": str(ppf), "PTS_PER_GROUP": str(ppf),
        "FRAMES": str(frames), "PARTITIONS": "1", "DATA_TYPE": "SHORT_INTEGER",
        "DESC.CHAN_1": "command", "UNITS.CHAN_1": "V", "DESC.CHAN_2": "stroke_ref",
        "UNITS.CHAN_2": "m", "LOWER_LIMIT.CHAN_1": "-1.0", "UPPER_LIMIT.CHAN_1": "1.0",
        "SD.NUM_POINTS": str(N_ODD), "SAMPLES": str(N_ODD), "INT_FULL_SCALE": "32768",
    }
    assert {k: h[k] for k in expected} == expected
    assert float(h["DELTA_T"]) == 1 / FS
    raw = path.read_bytes()
    n_blocks = int(h["NUM_HEADER_BLOCKS"])
    assert int(h["NUM_PARAMS"]) <= 4 * n_blocks
    # header blocks of 512 bytes, then frames x channels x ppf 16-bit integers, no padding
    assert len(raw) == 512 * n_blocks + N_ODD * 2 * 2
    ints = np.frombuffer(raw[512 * n_blocks:], "<i2").reshape(frames, 2, ppf)
    ch1 = ints[:, 0, :].ravel()
    assert np.abs(ch1).max() == round(FULL_SCALE_COUNT * np.abs(sig.data[0]).max()
                                      / full_scale(sig, 0))


def test_txt_round_trip_to_nine_digits_with_sidecar(tmp_path):
    sig = CommandSignal(ramped(), FS, ["command"], ["V"], t0=-1.25, metadata=METADATA)
    path = write_command(sig, tmp_path / "c.txt")
    assert sidecar_path(path).name == "c.txt.json"
    back = read_command(path)
    assert_same_except_samples(sig, back)
    # %.9g keeps 9 significant digits: relative error <= 5e-9
    np.testing.assert_allclose(back.data, sig.data, rtol=5e-9, atol=0)
    first_line = path.read_text().splitlines()[0]
    assert float(first_line) == 0.0  # plain numbers, one a line


def test_txt_needs_the_sample_rate_from_sidecar_or_argument(tmp_path):
    p = tmp_path / "plain.txt"
    np.savetxt(p, ramped(n=50))
    with pytest.raises(InputError, match="fs"):
        read_command(p)
    sig = read_command(p, fs=100.0)
    assert sig.fs == 100.0 and sig.n_samples == 50 and sig.channels == ["command"]


def test_txt_refuses_several_channels_and_leaves_nothing(tmp_path):
    with pytest.raises(InputError, match="one channel"):
        write_command(two_channel(), tmp_path / "c.txt")
    assert list(tmp_path.iterdir()) == []


def test_one_sample_and_exactly_one_frame_round_trip(tmp_path):
    for n in (1, 1024):
        sig = CommandSignal(np.linspace(0.0, 1.0, n), 50.0, ["u"], ["V"])
        back = read_command(write_command(sig, tmp_path / f"c{n}.rsp"))
        assert back.n_samples == n
        np.testing.assert_allclose(back.data, sig.data, atol=1.0 / FULL_SCALE_COUNT / 2 + 1e-15)


# ------------------------------------------------------------------------ independent writers


def test_reads_rpc3_file_written_by_another_tool():
    path = shared("rpc3", "test1.rsp")
    sig = read_command(path)
    expected = [
        ("FDO_54xLoc_sh", "N", 241.96, -220.723),
        ("ACC_76zGlob", "m/s^2", 115.302, 88.133),
        ("FFG_78zGlob", "N", 123.996, 93.503),
        ("FAD_7yknc", "N", 155.183, 103.831),
        ("D_23magLo", "mm", 1001.466, -85.577),
    ]
    assert sig.channels == [e[0] for e in expected]
    assert sig.units == [e[1] for e in expected]
    for x, (_, _, hi, lo) in zip(sig.data, expected, strict=True):
        assert round(x.max(), 3) == hi
        assert round(x.min(), 3) == lo
    # 2 frames of 1024 at dt = 4 ms: SOURCE.md's 8.188 s is the last sample's time
    # (len * dt = 8.192 s, within the 0.1 % its own test allows)
    assert sig.fs == 250.0 and sig.n_samples == 2048
    assert round(sig.time[-1], 3) == 8.188
    assert sig.duration_s == pytest.approx(8.188, rel=1e-3)
    assert sig.metadata["rpc3_header"]["OPERATION"] == "nCode File Creation"


def test_reads_numpy_savetxt_csv_with_header(tmp_path):
    t = np.arange(300) / 200.0 - 0.5
    x = np.sin(2 * np.pi * 3 * t)
    p = tmp_path / "np.csv"
    np.savetxt(p, np.column_stack([t, x, 2 * x]), delimiter=",",
               header="time_s,command [V],other [mm]", comments="")
    sig = read_command(p)
    assert sig.channels == ["command", "other"] and sig.units == ["V", "mm"]
    assert sig.fs == 200.0 and sig.t0 == -0.5
    np.testing.assert_allclose(sig.data[0], x, rtol=1e-15, atol=1e-17)
    # numpy's default "# " comment header, and no header at all
    np.savetxt(p, np.column_stack([t, x]), delimiter=",", header="time,u [V]")
    assert read_command(p).channels == ["u"]
    np.savetxt(p, np.column_stack([t, x]), delimiter=",")
    assert read_command(p).channels == ["ch1"]


def test_csv_with_nonuniform_time_is_refused(tmp_path):
    t = np.arange(100) / 100.0
    t[50] += 0.004
    p = tmp_path / "jitter.csv"
    np.savetxt(p, np.column_stack([t, t]), delimiter=",", header="time_s,u", comments="")
    with pytest.raises(InputError, match="not uniformly sampled"):
        read_command(p)


def test_reads_hand_made_hdf5(tmp_path):
    p = tmp_path / "hand.h5"
    x = ramped(n=400)
    with h5py.File(p, "w") as f:
        d = f.create_dataset("command/drive", data=x)
        d.attrs["unit"] = "V"
        d.attrs["fs_hz"] = 100.0
        d.attrs["t0_s"] = -2.0
    sig = read_command(p)
    assert (sig.channels, sig.units, sig.fs, sig.t0, sig.metadata) == \
        (["drive"], ["V"], 100.0, -2.0, {})
    np.testing.assert_array_equal(sig.data[0], x)


def test_reads_scipy_savemat_file_with_a_column_vector(tmp_path):
    p = tmp_path / "m.mat"
    x = ramped(n=333)
    savemat(p, {"command": x[:, None], "fs": 100.0})  # MATLAB users save n x 1 columns
    sig = read_command(p)
    assert sig.channels == ["command"] and sig.fs == 100.0 and sig.t0 == 0.0
    np.testing.assert_array_equal(sig.data[0], x)


@pytest.mark.parametrize("name, content", [
    ("bad.drv", b"FORMAT"),
    ("bad.rsp", b"\0" * 600),
    ("bad.h5", b"not hdf5 at all"),
    ("bad.mat", b"not a mat file"),
    ("bad.csv", b"time_s,u\n0,1\n0.1,x\n"),
])
def test_corrupt_files_are_one_line_input_errors(tmp_path, name, content):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(InputError) as info:
        read_command(p)
    assert name in str(info.value) and "\n" not in str(info.value)


def test_truncated_rpc3_data_is_refused(tmp_path):
    p = write_command(two_channel(), tmp_path / "c.drv")
    p.write_bytes(p.read_bytes()[:-100])
    with pytest.raises(InputError, match="truncated"):
        read_command(p)


def test_csv_whose_sidecar_fs_disagrees_with_its_time_column_is_refused(tmp_path):
    p = write_command(two_channel(), tmp_path / "c.csv")
    side = sidecar_path(p)
    side.write_text(side.read_text().replace('"fs_hz": 100.0', '"fs_hz": 200.0'))
    with pytest.raises(InputError, match="disagrees with fs_hz 200"):
        read_command(p)


def test_csv_whose_fs_comment_disagrees_with_its_time_column_is_refused(tmp_path):
    p = write_old_csv(two_channel(), tmp_path / "c.csv")
    p.write_text(p.read_text().replace("# fs_hz: 100.0", "# fs_hz: 200.0"))
    with pytest.raises(InputError, match="disagrees with fs_hz 200"):
        read_command(p)


def test_an_empty_command_is_not_written(tmp_path):
    with pytest.raises(InputError, match="no samples"):
        write_command(CommandSignal(np.zeros((1, 0)), FS, ["command"], ["V"]), tmp_path / "e.csv")
    assert list(tmp_path.iterdir()) == []


def test_missing_file_and_unknown_suffix(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_command(tmp_path / "nothere.csv")
    with pytest.raises(InputError, match="suffix"):
        read_command(tmp_path / "x.wav")


# ------------------------------------------------------------------------------- atomic writes


def test_never_overwrites_without_force(tmp_path):
    sig = two_channel()
    p = write_command(sig, tmp_path / "c.h5")
    before = p.read_bytes()
    with pytest.raises(InputError, match="`force`"):
        write_command(sig.copy(data=sig.data * 0.5), p)
    assert p.read_bytes() == before
    write_command(sig.copy(data=sig.data * 0.5), p, force=True)
    np.testing.assert_array_equal(read_command(p).data, sig.data * 0.5)
    assert [q.name for q in tmp_path.iterdir()] == ["c.h5"]  # no temporary file left


def test_txt_sidecar_is_not_overwritten_either(tmp_path):
    sig = CommandSignal(ramped(), FS, ["command"], ["V"])
    p = tmp_path / "c.txt"
    sidecar_path(p).write_text("{}")
    with pytest.raises(InputError, match="c.txt.json"):
        write_command(sig, p)
    assert [q.name for q in tmp_path.iterdir()] == ["c.txt.json"]


def test_a_writer_failing_midway_leaves_no_file(tmp_path, monkeypatch):
    from shakerdesign.export import formats

    def broken(signal, path):
        path.write_bytes(b"half a file")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(formats, "_write_h5", broken)
    with pytest.raises(InputError, match="No space left"):
        write_command(two_channel(), tmp_path / "c.h5")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------- rig limits

RIG = RigProfile(name="test", fs_hz=100.0, channel="command", unit="V", range=(-10.0, 10.0),
                 max_rate=200.0, max_duration_s=600.0, ramp_in_s=1.0, ramp_out_s=1.0,
                 max_stroke_m=0.15)


def cmd(x, fs=FS, **kw):
    return CommandSignal(x, fs, ["command"], ["V"], **kw)


def spiked(k, value):
    x = ramped()
    x[k] = value
    return x


@pytest.mark.parametrize("signal, limit, time_s", [
    (cmd(spiked(1234, 12.0)), "range", 12.34),
    (cmd(spiked(1000, ramped()[1000] + 2.5)), "rate", 10.0),  # 2.5 V in 10 ms = 250 V/s
    (cmd(ramped() + 0.5 * (np.arange(N_ODD) > 0)), "ramp_in", 0.01),  # a step on
    (cmd(spiked(700, np.nan)), "finite", 7.0),
    (cmd(ramped(fs=200.0), fs=200.0), "fs", None),
    (cmd(ramped(n=60_001)), "duration", 600.0),
    (cmd(ramped(ramp_s=0.01)), "ramp_in", None),
    (cmd(ramped(), metadata={"predicted": {"stroke_peak_m": 0.2}}), "stroke", None),
])
def test_each_violation_refuses_to_write_and_leaves_the_folder_empty(tmp_path, signal, limit,
                                                                     time_s):
    for name in ("c.csv", "c.txt", "c.h5", "c.mat", "c.drv"):
        with pytest.raises(RigLimitError) as info:
            write_command(signal, tmp_path / name, rig=RIG)
        assert list(tmp_path.iterdir()) == []
    v = info.value.violations[0]
    assert v.limit == limit
    assert v.excess > 0
    if time_s is not None:
        assert v.time_s == pytest.approx(time_s, abs=1e-9)
    assert limit.split("_")[0] in str(info.value)


def test_a_nan_is_refused_even_without_a_rig(tmp_path):
    with pytest.raises(RigLimitError, match="non-finite"):
        write_command(cmd(spiked(5, np.inf)), tmp_path / "c.csv")
    assert list(tmp_path.iterdir()) == []


def test_violation_message_names_limit_excess_time_and_sample():
    v = check_command(cmd(spiked(1234, 13.2)), RIG)[0]
    assert v.message() == "command exceeds range [-10, 10] V by 3.2 V at t = 12.34 s (sample 1234)"
    assert (v.value, v.allowed, v.sample) == (13.2, [-10.0, 10.0], 1234)


def test_a_clean_command_passes_and_records_the_rig(tmp_path):
    sig = cmd(ramped(), metadata={"predicted": {"stroke_peak_m": 0.1}})
    assert check_command(sig, RIG) == []
    back = read_command(write_command(sig, tmp_path / "c.drv", rig=RIG))
    assert back.metadata["rig"]["range"] == [-10.0, 10.0]


def test_ramp_criterion_accepts_linear_and_cosine_ramps_of_the_required_length():
    t = np.arange(1000) / FS
    # peaks of 5 V at every whole second, within the ramps and after them (the criterion is
    # relative to the command's overall peak)
    carrier = 5 * np.cos(2 * np.pi * 1.0 * t)
    for shape in (lambda tau: tau, lambda tau: 0.5 * (1 - np.cos(np.pi * tau))):
        env = shape(np.clip(np.minimum(t, t[-1] - t) / 1.0, 0, 1))
        assert check_command(cmd(carrier * env), RIG) == []
        short = shape(np.clip(np.minimum(t, t[-1] - t) / 0.5, 0, 1))  # half the length
        assert {v.limit for v in check_command(cmd(carrier * short), RIG)} \
            == {"ramp_in", "ramp_out"}
    assert ramp_envelope(np.array([0.0, 0.25, 0.75, 1.0, 2.0])) == pytest.approx(
        [0.0, 0.25, 0.5 * (1 + math.sqrt(0.5)), 1.0, 1.0])


def test_wrong_channel_or_unit_is_a_violation():
    assert check_command(CommandSignal(ramped(), FS, ["u"], ["V"]), RIG)[0].limit == "channel"
    assert check_command(CommandSignal(ramped(), FS, ["command"], ["mV"]), RIG)[0].limit \
        == "unit"


def test_resampling_keeps_a_sines_amplitude_and_frequency():
    fs_in, f = 100.0, 4.0
    t = np.arange(3000) / fs_in
    sig = cmd(2.0 * np.sin(2 * np.pi * f * t), t0=-1.0)
    out = resample_command(sig, 256.0)  # ratio 64/25
    assert out.fs == 256.0 and out.t0 == -1.0 and out.n_samples == 3000 * 256 // 100
    y = out.data[0][256:-256]  # away from the zero-padded ends
    tt = out.time[256:-256]
    # least-squares fit of the sine at f: amplitude and phase as sampled before
    a, b = np.linalg.lstsq(np.column_stack([np.sin(2 * np.pi * f * (tt + 1)),
                                            np.cos(2 * np.pi * f * (tt + 1))]), y,
                           rcond=None)[0]
    assert math.hypot(a, b) == pytest.approx(2.0, rel=1e-4)  # Kaiser beta 10 passband
    assert abs(b) < 2e-3  # no time shift
    spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    freq = np.fft.rfftfreq(y.size, 1 / 256.0)
    assert freq[np.argmax(spectrum)] == pytest.approx(f, abs=256.0 / y.size)
    assert out.metadata["resampled_from_fs_hz"] == 100.0


def test_rig_with_resample_writes_at_the_rigs_rate(tmp_path):
    rig = RigProfile(**{**RIG.__dict__, "resample": True})
    sig = cmd(ramped(n=1000, fs=50.0, ramp_s=2.0), fs=50.0)
    back = read_command(write_command(sig, tmp_path / "c.h5", rig=rig))
    assert back.fs == 100.0 and back.n_samples == 2000


def test_the_shipped_tower_hmd_profiles_load_with_the_issues_numbers():
    cli = Path(__file__).parents[2] / "cli"
    volts = load_rig(cli / "rig-tower5-hmd-voltage.toml")
    assert (volts.fs_hz, volts.channel, volts.unit, volts.range) == (100.0, "command", "V",
                                                                     (-10, 10))
    assert (volts.ramp_in_s, volts.ramp_out_s, volts.max_rate, volts.max_duration_s) \
        == (1.0, 1.0, 200.0, 600.0)
    accel = load_rig(cli / "rig-tower5-hmd.toml")
    for rig in (volts, accel):  # stroke +/-0.4 m, HMD acceleration +/-3 m/s^2
        assert (rig.max_stroke_m, rig.max_accel_m_s2) == (0.4, 3.0)
    assert accel.unit == "m/s^2"


def test_rig_errors_name_the_file_and_key(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text("fs_hz = 100\nmax_strok_m = 0.1\n")
    with pytest.raises(InputError, match=r"rig\.toml.*max_strok_m"):
        load_rig(p)
    p.write_text("[rig]\nrange = [10, -10]\n")
    with pytest.raises(InputError, match=r"\[rig\]: range"):
        load_rig(p)
    with pytest.raises(InputError, match="job.toml: fs_hz"):
        rig_from_dict({"fs_hz": "100 Hz"}, "job.toml")
    p.write_text("fs_hz = \n")
    with pytest.raises(InputError, match="TOML"):
        load_rig(p)


# ------------------------------------------------------------------- sample count and SHA-256


@pytest.mark.parametrize("name", ["c.csv", "c.h5", "c.mat", "c.drv", "c.rpc3"])
def test_every_format_records_its_sample_count_and_checksum(tmp_path, name):
    from shakerdesign.export.signal import samples_sha256

    path = write_command(two_channel(), tmp_path / name)
    back = read_command(path)  # the check passes on an intact file
    raw = (sidecar_path(path) if name.endswith(".csv") else path).read_bytes()
    assert samples_sha256(back.data).encode() in raw or name.endswith(".mat")
    assert back.n_samples == N_ODD


def test_txt_sidecar_records_the_checksum_of_the_nine_digit_samples(tmp_path):
    from shakerdesign.export.signal import samples_sha256

    sig = CommandSignal(ramped(), FS, ["command"], ["V"])
    path = write_command(sig, tmp_path / "c.txt")
    side = json.loads(sidecar_path(path).read_text())
    assert side["n_samples"] == N_ODD
    assert side["sha256"] == samples_sha256(read_command(path).data)


def test_csv_cut_at_a_row_boundary_is_refused(tmp_path):
    path = write_command(two_channel(), tmp_path / "c.csv")
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:-300]))  # 300 whole rows gone: still a valid-looking CSV
    with pytest.raises(InputError, match=f"{N_ODD - 300} samples per channel but the file "
                                         f"records {N_ODD}: it is truncated"):
        read_command(path)


def test_csv_with_one_edited_sample_is_refused(tmp_path):
    path = write_command(two_channel(), tmp_path / "c.csv")
    lines = path.read_text().splitlines(keepends=True)
    cells = lines[-500].split(",")
    cells[1] = "9.5"
    lines[-500] = ",".join(cells)
    path.write_text("".join(lines))
    with pytest.raises(InputError, match="samples do not match the SHA-256"):
        read_command(path)


def test_hdf5_with_overwritten_sample_bytes_is_refused(tmp_path):
    path = write_command(two_channel(), tmp_path / "c.h5")
    with h5py.File(path, "r") as f:
        offset = f["command/command"].id.get_offset()
    raw = bytearray(path.read_bytes())
    raw[offset + 800: offset + 808] = b"\x7f" * 8  # one float64 becomes ~1.4e306
    path.write_bytes(bytes(raw))
    with pytest.raises(InputError, match="c.h5: samples do not match the SHA-256"):
        read_command(path)


def test_rpc3_with_flipped_data_bytes_is_refused(tmp_path):
    path = write_command(two_channel(), tmp_path / "c.drv")
    raw = bytearray(path.read_bytes())
    raw[-5000] ^= 0xFF
    path.write_bytes(bytes(raw))
    with pytest.raises(InputError, match="samples do not match the SHA-256"):
        read_command(path)


def test_txt_with_a_line_dropped_is_refused(tmp_path):
    path = write_command(CommandSignal(ramped(), FS, ["command"], ["V"]), tmp_path / "c.txt")
    path.write_text("".join(path.read_text().splitlines(keepends=True)[:-1]))
    with pytest.raises(InputError, match="truncated or was edited"):
        read_command(path)


def test_mat_whose_samples_changed_is_refused(tmp_path):
    from scipy.io import loadmat

    path = write_command(two_channel(), tmp_path / "c.mat")
    contents = {k: v for k, v in loadmat(path).items() if not k.startswith("__")}
    contents["command_V"] = contents["command_V"] * 2.0
    savemat(path, contents)
    with pytest.raises(InputError, match="samples do not match the SHA-256"):
        read_command(path)


def test_foreign_files_without_a_checksum_are_still_read(tmp_path):
    p = tmp_path / "plain.csv"
    p.write_text("time_s,u [V]\n0,0\n0.01,1\n0.02,0\n")
    assert read_command(p).n_samples == 3


@pytest.mark.parametrize("name", ["e.csv", "e.txt", "e.h5", "e.mat", "e.drv"])
def test_an_empty_file_is_named_as_empty_not_as_a_column_count(tmp_path, name):
    p = tmp_path / name
    p.write_bytes(b"")
    with pytest.raises(InputError, match=f"{name}: empty file \\(0 bytes\\)"):
        read_command(p, fs=100.0)


def test_a_txt_with_only_comments_has_no_samples(tmp_path):
    p = tmp_path / "c.txt"
    p.write_text("# nothing here\n")
    with pytest.raises(InputError, match="no samples"):
        read_command(p, fs=100.0)


def test_rpc3_suffix_that_export_writes_is_read(tmp_path):
    path = write_command(two_channel(), tmp_path / "c.rpc3")
    assert read_command(path).channels == ["command", "stroke_ref"]


# ----------------------------------------------------------------------------- atomic writes


def test_writing_onto_a_folder_is_refused_and_writes_nothing(tmp_path):
    (tmp_path / "out").mkdir()
    with pytest.raises(InputError, match="out: is a folder"):
        write_command(two_channel(), tmp_path / "out", "csv", force=True)
    assert list((tmp_path / "out").iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_folder_that_cannot_be_written_is_one_input_error(tmp_path, monkeypatch):
    from shakerdesign.export import atomic

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    # root ignores chmod, so the refusal of the file system is simulated where it happens
    monkeypatch.setattr(atomic, "open", refuse, raising=False)
    with pytest.raises(InputError, match="cannot write in .* \\(Permission denied\\)"):
        write_command(two_channel(), tmp_path / "c.csv")
    assert list(tmp_path.iterdir()) == []


def _dead_pid() -> int:
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temporaries_of_dead_runs_are_removed_live_ones_kept(tmp_path):
    import os

    stale = tmp_path / f".c.csv.{_dead_pid()}-0123456789ab.tmp"
    live = tmp_path / f".c.csv.{os.getpid()}-0123456789ab.tmp"
    other = tmp_path / ".c.csv.tmp"  # not our naming: never touched
    for p in (stale, live, other):
        p.write_bytes(b"x" * 10)
    write_command(two_channel(), tmp_path / "c.csv")
    assert not stale.exists()
    assert live.exists() and other.exists()


def test_sigterm_during_a_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    import os
    import signal

    from shakerdesign.export import atomic, formats

    def killed(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)

    previous = atomic.install_sigterm_handler()
    try:
        monkeypatch.setattr(formats, "write_csv", killed)
        with pytest.raises(KeyboardInterrupt):
            write_command(two_channel(), tmp_path / "c.csv")
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert list(tmp_path.iterdir()) == []


def test_limit_error_lists_every_violated_check(tmp_path):
    rig = RigProfile(range=(-1.0, 1.0), max_rate=1.0, max_stroke_m=0.01)
    with pytest.raises(RigLimitError) as info:
        write_command(two_channel(), tmp_path / "c.csv", rig=rig)
    text = str(info.value)
    assert "more)" not in text and "\n" not in text
    assert "rig limits violated: (1)" in text
    for limit in ("exceeds range", "rate", "stroke"):
        assert limit in text
    assert len(info.value.violations) == text.count("; (") + 1


def test_a_reversed_daq_range_is_named_reversed_with_the_order_to_write():
    from shakerdesign.export.rig import check_range

    with pytest.raises(InputError, match=r"\[rig\].range: \[10, -10\] is reversed \(lo above "
                                         r"hi\); expected \[-10, 10\]"):
        check_range([10, -10], "[rig].range")
    with pytest.raises(InputError, match="is reversed"):
        rig_from_dict({"range": [5.0, -5.0]}, "rig.toml")
    assert check_range([-10, 10], "r") == (-10.0, 10.0)


def test_temporaries_of_the_earlier_naming_are_removed_once_an_hour_old(tmp_path):
    import os
    import time

    old = tmp_path / ".c.csv.0123456789ab.tmp"  # a pid-less temporary an hour old
    fresh = tmp_path / ".d.csv.ba9876543210.tmp"
    for p in (old, fresh):
        p.write_bytes(b"x")
    two_hours_ago = time.time() - 7200
    os.utime(old, (two_hours_ago, two_hours_ago))
    write_command(two_channel(), tmp_path / "c.csv")
    assert not old.exists() and fresh.exists()


def test_a_process_killed_by_sigterm_mid_write_leaves_no_temporary(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    script = (
        "import numpy as np\n"
        "from shakerdesign.export import CommandSignal, write_command\n"
        "from shakerdesign.export.atomic import install_sigterm_handler\n"
        "install_sigterm_handler()\n"
        "x = np.sin(np.arange(3_000_000) / 50.0)\n"
        f"write_command(CommandSignal(x, 100.0, ['command'], ['V']), {str(tmp_path / 'c.csv')!r})\n"
    )
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parents[2] / "src"))
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not any(p.name.endswith(".tmp") for p in tmp_path.iterdir()):
        assert proc.poll() is None, "the write finished before it could be interrupted"
        assert time.monotonic() < deadline
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode != 0 and b"KeyboardInterrupt" in proc.stderr.read()
    assert list(tmp_path.iterdir()) == []  # neither the temporary nor a partial c.csv


# ---------------------------------------------------- files other tools take as they are


def test_csv_is_one_header_row_then_numbers_with_time_to_the_sample(tmp_path):
    """What a spreadsheet or a CSV import with one header line reads: no comment lines, the
    time at the sample's resolution (100 Hz from -5 s: two decimals), the rest in a sidecar."""
    path = write_command(two_channel(), tmp_path / "c.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "time_s,command [V],stroke_ref [m]"
    assert not any(line.startswith("#") for line in lines)
    assert [line.split(",")[0] for line in lines[1:4]] == ["-5.00", "-4.99", "-4.98"]
    assert lines[-1].split(",")[0] == f"{-5 + (N_ODD - 1) / FS:.2f}"
    assert max(len(line) for line in lines) < 60  # no 2 kB JSON line
    side = json.loads(sidecar_path(path).read_text())
    assert (side["fs_hz"], side["t0_s"], side["n_samples"]) == (FS, -5.0, N_ODD)
    assert side["channels"] == ["command", "stroke_ref"] and side["units"] == ["V", "m"]
    assert side["metadata"] == json.loads(json.dumps(METADATA))
    table = np.loadtxt(path, delimiter=",", skiprows=1)  # a plain reader, no comment handling
    np.testing.assert_array_equal(table[:, 1:].T, two_channel().data)
    np.testing.assert_allclose(table[:, 0], two_channel().time, rtol=0, atol=1e-12)


@pytest.mark.parametrize("fs, t0, decimals", [(100.0, -42.5, 2), (1024.0, 0.0, 9),
                                              (200.0, -0.0125, 4), (3.0, 0.0, 7)])
def test_csv_time_decimals_are_the_fewest_that_hold_the_sample_times(fs, t0, decimals):
    from shakerdesign.export.text import time_decimals

    sig = CommandSignal(np.zeros((1, 50)), fs, ["u"], ["V"], t0=t0)
    assert time_decimals(sig) == decimals


def test_csv_without_its_sidecar_is_read_as_a_plain_table(tmp_path):
    sig = two_channel()
    path = write_command(sig, tmp_path / "c.csv")
    sidecar_path(path).unlink()
    back = read_command(path)  # rate and t0 from the time column; no provenance
    assert back.fs == pytest.approx(FS, rel=1e-9) and back.t0 == pytest.approx(-5.0, abs=1e-12)
    np.testing.assert_array_equal(back.data, sig.data)
    assert back.metadata == {}


def test_csv_of_the_older_commented_layout_still_reads_with_its_checks(tmp_path):
    sig = two_channel()
    path = write_old_csv(sig, tmp_path / "old.csv")
    back = read_command(path)
    assert_same_except_samples(sig, back)
    np.testing.assert_array_equal(back.data, sig.data)
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:-10]))
    with pytest.raises(InputError, match="truncated"):
        read_command(path)


def test_csv_sidecar_is_written_and_replaced_with_the_file(tmp_path):
    sig = two_channel()
    path = write_command(sig, tmp_path / "c.csv")
    with pytest.raises(InputError, match="c.csv: already exists"):
        write_command(sig, path)
    write_command(sig.copy(data=sig.data * 0.5), path, force=True)
    np.testing.assert_array_equal(read_command(path).data, sig.data * 0.5)
    assert sorted(q.name for q in tmp_path.iterdir()) == ["c.csv", "c.csv.json"]


def test_hdf5_holds_the_time_vector_as_the_channels_dimension_scale(tmp_path):
    sig = two_channel()
    path = write_command(sig, tmp_path / "c.h5")
    with h5py.File(path, "r") as f:
        time = f["time_s"][()]
        np.testing.assert_array_equal(time, sig.time)
        assert f["time_s"].attrs["unit"] == "s"
        for name in sig.channels:
            d = f["command"][name]
            assert d.dims[0][0].name == "/time_s"
            np.testing.assert_array_equal(d[()], sig.channel(name))
        assert f.attrs["fs_hz"] == FS and f.attrs["t0_s"] == -5.0


def test_mat_is_named_n_by_1_columns_with_the_time_beside_them(tmp_path):
    """What MATLAB's ``load`` gives: one column vector per channel named for it and its unit,
    ``time_s`` beside them, the rate and the names as scalars and strings."""
    from scipy.io import loadmat

    sig = two_channel()
    path = write_command(sig, tmp_path / "c.mat")
    m = loadmat(path)
    assert m["time_s"].shape == (N_ODD, 1) and m["command_V"].shape == (N_ODD, 1)
    np.testing.assert_array_equal(m["time_s"][:, 0], sig.time)
    np.testing.assert_array_equal(m["command_V"][:, 0], sig.channel("command"))
    np.testing.assert_array_equal(m["stroke_ref_m"][:, 0], sig.channel("stroke_ref"))
    assert float(m["fs_hz"].squeeze()) == FS and float(m["t0_s"].squeeze()) == -5.0
    assert [str(v.squeeze()) for v in m["variables"].ravel()] == ["command_V", "stroke_ref_m"]
    assert [str(v.squeeze()) for v in m["channels"].ravel()] == sig.channels
    assert str(m["format"].squeeze()) == "shakerdesign-command"
    assert json.loads(str(m["metadata_json"].squeeze())) == json.loads(json.dumps(METADATA))


def test_mat_variable_names_are_matlab_identifiers_for_any_channel(tmp_path):
    from shakerdesign.export.formats import mat_variable_names

    sig = CommandSignal(np.zeros((4, 3)), FS, ["5:acceleration", "hmd", "time", "hmd 2"],
                        ["m/s^2", "m/s^2", "s", ""])
    names = mat_variable_names(sig)
    assert names == ["floor5_acceleration_m_s2", "hmd_m_s2", "time_s_2", "hmd_2"]
    back = read_command(write_command(sig, tmp_path / "c.mat"))
    assert back.channels == sig.channels and back.units == sig.units


def test_mat_of_the_older_matrix_layout_still_reads(tmp_path):
    sig = two_channel()
    path = tmp_path / "old.mat"
    savemat(path, {"command": sig.data, "fs": FS, "t0": -5.0,
                   "channels": np.array(sig.channels, dtype=object),
                   "units": np.array(sig.units, dtype=object)})
    back = read_command(path)
    np.testing.assert_array_equal(back.data, sig.data)
    assert back.channels == sig.channels and back.t0 == -5.0


@pytest.mark.parametrize("name", ["c.h5", "c.mat"])
def test_an_edited_time_vector_is_refused(tmp_path, name):
    from scipy.io import loadmat

    path = write_command(two_channel(), tmp_path / name)
    if name.endswith(".h5"):
        with h5py.File(path, "r+") as f:
            f["time_s"][100] = 7.0
    else:
        contents = {k: v for k, v in loadmat(path).items() if not k.startswith("__")}
        contents["time_s"][100, 0] = 7.0
        savemat(path, contents)
    with pytest.raises(InputError, match=r"time_s\[100\] = 7 s but fs_hz 100 Hz"):
        read_command(path)
