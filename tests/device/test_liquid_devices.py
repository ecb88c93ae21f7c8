"""The floor devices (§2.2–2.4): linear limit, amplitude dependence, validity, device files."""

import math

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.device.files import device_from_dict, load_device_file
from shakerdesign.device.liquid import TMD, simulate_coupled
from shakerdesign.device.tlcd import TLCD
from shakerdesign.device.tld import TLD, length_for
from shakerdesign.device.tlmd import TLMD

M1, C1, K1 = np.array([[169.7]]), np.array([[14.6]]), np.array([[9914.3]])


def _tiny_ground(fs=100.0, seconds=60.0):
    rng = np.random.default_rng(3)
    return 1e-5 * rng.standard_normal(int(fs * seconds))


def _nrms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


def test_tld_linear_limit_is_its_equivalent_tmd():
    tld = TLD(length_for(1.23, 0.05), 0.25, 0.05)
    e = tld.equivalent_tmd()
    assert e.freq_hz == pytest.approx(1.23, rel=1e-6)
    assert e.mass_kg == pytest.approx(tld.water_mass_kg, rel=1e-12)
    g = _tiny_ground()
    a = simulate_coupled(M1, C1, K1, g, 100.0, device=tld).acceleration[0]
    tmd = TMD(e.mass_kg, e.mass_kg * (2 * math.pi * e.freq_hz) ** 2, e.zeta)
    b = simulate_coupled(M1, C1, K1, g, 100.0, device=tmd).acceleration[0]
    assert _nrms(a, b) < 0.01
    # the amplitude-dependent frequency at small amplitude within 1 % of the TMD's
    assert tld.at_amplitude(1e-4)[0] == pytest.approx(e.freq_hz, rel=0.01)


def test_tlcd_linear_limit_is_a_tmd_of_mass_rho_a_b2_over_l():
    L = 2 * 9.81 / (2 * math.pi * 1.23) ** 2
    tlcd = TLCD(L, 0.8 * L, 4.0 / (1000 * L), 5.0)
    e = tlcd.equivalent_tmd()
    assert e.freq_hz == pytest.approx(1.23, rel=1e-9)  # Eq. 2.34
    assert e.mass_kg == pytest.approx(0.64 * 4.0, rel=1e-9)
    g = _tiny_ground()
    a = simulate_coupled(M1, C1, K1, g, 100.0, device=tlcd).acceleration[0]
    rigid = tlcd.liquid_mass_kg - e.mass_kg
    tmd = TMD(e.mass_kg, e.mass_kg * (2 * math.pi * e.freq_hz) ** 2, 0.0)
    b = simulate_coupled(M1 + rigid, C1, K1, g, 100.0, device=tmd).acceleration[0]
    assert _nrms(a, b) < 0.01


def test_amplitude_dependence_hardens_the_tld_and_damps_the_tlcd():
    tld = TLD(0.28, 0.6, 0.046)
    f = [tld.at_amplitude(lam)[0] for lam in (1e-4, 0.01, 0.05, 0.1)]
    z = [tld.at_amplitude(lam)[1] for lam in (1e-4, 0.01, 0.05, 0.1)]
    assert f == sorted(f) and f[-1] / f[0] > 1.1
    assert z == sorted(z) and z[-1] > 0.1
    tlcd = TLCD(0.98, 0.784, 0.0558, 8.0)
    assert tlcd.at_amplitude(0.02)[1] > tlcd.at_amplitude(0.005)[1]


def test_a_response_beyond_the_validity_is_flagged():
    tld = TLD(0.27, 0.25, 0.05)
    t = np.arange(3000) / 100.0
    big = simulate_coupled(M1, C1, K1, 3.0 * np.sin(2 * np.pi * 1.23 * t), 100.0, device=tld)
    small = simulate_coupled(M1, C1, K1, 0.01 * np.sin(2 * np.pi * 1.23 * t), 100.0,
                             device=tld)
    assert not big.validity["within"] and small.validity["within"]


def test_tlmd_table_2_4_in_both_directions():
    d = TLMD.table_2_4(tmd_zeta=0.08, head_loss=8.0)
    assert d.x.equivalent_tmd().freq_hz == pytest.approx(0.82, abs=0.005)
    assert d.y.equivalent_tmd().mass_kg == pytest.approx(35.0, rel=1e-9)
    assert d.y.equivalent_tmd().freq_hz == pytest.approx(0.712, abs=0.001)  # Eq. 2.34, 0.98 m


@pytest.mark.parametrize("raw, message", [
    ({"tld": {"length_m": 0.28, "width_m": 0.6, "depth_m": -0.046}}, "depth_m = -0.046"),
    ({"tlcd": {"length_m": 0.5, "horizontal_m": 0.6, "area_m2": 0.01, "head_loss": 1.0}},
     "not longer than its horizontal part"),
    ({"band_hz": [0.1, 1.0], "tld": {"length_m": 0.28, "width_m": 0.6, "depth_m": 0.046}},
     "outside band_hz"),
    ({"bouc-wen": {"current_A": 3.5}}, "outside the calibrated range"),
    ({"tld": {"length_m": 0.28, "width_m": 0.6, "depht_m": 0.046}}, "unknown key"),
])
def test_bad_device_files_one_line(raw, message):
    with pytest.raises(InputError) as exc:
        device_from_dict(raw, "dev.toml")
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_shipped_device_files_load():
    for name in ("tld-1story", "tld-3story", "tlcd-1story", "tlmd", "mr-bouc-wen"):
        assert load_device_file(f"cli/{name}.toml") is not None
