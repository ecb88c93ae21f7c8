"""UFF58 input and output (pyuff): round trips of the tower's FRFs and of time records."""

import numpy as np
import pytest

from tests.conftest import shared

pytest.importorskip("pyuff")

from shakerdesign.cli import main  # noqa: E402
from shakerdesign.core.errors import InputError  # noqa: E402
from shakerdesign.fe_update.frf import lowpass, segment_spectra  # noqa: E402
from shakerdesign.fe_update.testdata import TestRecord, read_tower5_whitenoise  # noqa: E402
from shakerdesign.fe_update.uff import (  # noqa: E402
    read_uff58,
    write_uff58_frf,
    write_uff58_records,
)

FLOORS = [f"{i}:acceleration" for i in range(1, 6)]


@pytest.fixture(scope="module")
def tower_frf():
    rec = read_tower5_whitenoise(shared("tower5", "whitenoise_01.dat"))
    x = lowpass(rec.channel("hmd"), rec.fs, 8.0)
    y = lowpass(np.vstack([rec.channel(n) for n in FLOORS]), rec.fs, 8.0)
    return segment_spectra(x, y, rec.fs, nperseg=8192, input_name="hmd",
                           output_names=FLOORS).frf()


def test_uff58_round_trip_of_the_tower_frfs_is_exact_to_the_format_precision(tower_frf,
                                                                            tmp_path):
    path = write_uff58_frf(tmp_path / "frf.uff", tower_frf)
    back = read_uff58(path)
    assert back.output_names == FLOORS and back.input_name == "hmd"
    assert back.n_averages == tower_frf.n_averages
    # Ordinates: 12 significant digits (E20.11) -> 5e-12 relative per real/imaginary part.
    for part in (np.real, np.imag):
        np.testing.assert_allclose(part(back.h1), part(tower_frf.h1), rtol=5e-12, atol=0)
    np.testing.assert_allclose(back.coherence, tower_frf.coherence, rtol=5e-12, atol=1e-300)
    # Abscissa: an even grid stored as minimum and increment with 6 digits (E13.5):
    # df = 0.01220703125 Hz is stored as 1.22070e-02, 2.6e-6 relative.
    np.testing.assert_allclose(back.freq, tower_frf.freq, rtol=3e-6)


@pytest.mark.slow
def test_identify_from_a_uff_frf_file_finds_the_same_lscf_modes(tower_frf, tmp_path, capsys):
    from shakerdesign.fe_update.identify import IdentifyOptions, identify_test

    path = write_uff58_frf(tmp_path / "frf.uff", tower_frf)
    direct = identify_test(tower_frf, IdentifyOptions(f_range=(0.15, 8.0))).ident
    via_uff = identify_test(read_uff58(path), IdentifyOptions(f_range=(0.15, 8.0))).ident
    np.testing.assert_allclose(via_uff.natural_freq_hz, direct.natural_freq_hz, rtol=1e-5)
    rc = main(["identify", str(path), "--range", "0.15-8", "--out", str(tmp_path / "o"),
               "--no-figures", "--quiet", "--uff"])
    assert rc == 0, capsys.readouterr().err
    assert (tmp_path / "o" / "modes.uff").stat().st_size > 0


def test_identified_modes_written_as_uff55_read_back_with_their_frequencies_and_shapes(
        tower_frf, tmp_path):
    import pyuff

    from shakerdesign.fe_update.identify import IdentifyOptions, identify_test
    from shakerdesign.fe_update.uff import write_uff55_modes

    ident = identify_test(tower_frf, IdentifyOptions(f_range=(0.15, 8.0))).ident
    sets = pyuff.UFF(str(write_uff55_modes(tmp_path / "modes.uff", ident))).read_sets()
    sets = sets if isinstance(sets, list) else [sets]
    assert [int(s["type"]) for s in sets] == [55] * len(ident.counted_modes)  # no candidate
    for s, m in zip(sets, ident.counted_modes, strict=True):
        assert list(s["node_nums"]) == ident.dofs
        # Dataset 55 writes the frequency and the shape values with 6 digits (E13.5).
        assert s["freq"] == pytest.approx(m.natural_freq_hz, rel=1e-5)
        np.testing.assert_allclose(s["r1"], m.mode_shape, rtol=1e-5, atol=1e-6)


def test_time_records_round_trip_through_uff58(tmp_path):
    rng = np.random.default_rng(0)
    rec = TestRecord(data=rng.standard_normal((3, 500)), fs=100.0,
                     channels=["hmd", "1:acceleration", "2:acceleration"], units=["m/s^2"] * 3)
    back = read_uff58(write_uff58_records(tmp_path / "rec.uff", rec))
    assert back.channels == rec.channels and back.units == rec.units and back.fs == 100.0


def test_a_uff_file_with_floorN_channels_reads_them_as_floor_quantity(tmp_path):
    rec = TestRecord(data=np.ones((2, 50)), fs=100.0, channels=["hmd", "floor3"],
                     units=["m/s^2"] * 2)
    back = read_uff58(write_uff58_records(tmp_path / "old.uff", rec))
    assert back.channels == ["hmd", "3:acceleration"]
    np.testing.assert_allclose(back.data, rec.data, rtol=5e-12, atol=1e-300)


def test_a_file_that_is_not_uff_is_refused_with_its_name(tmp_path):
    path = tmp_path / "junk.uff"
    path.write_text("this is not a universal file\n")
    with pytest.raises(InputError, match="junk.uff"):
        read_uff58(path)
