"""Console numbers: engineering prefixes with units, significant digits, no `nan %`."""

import pytest

from shakerdesign.core.units import format_band, format_number, format_quantity


@pytest.mark.parametrize("value, unit, text", [
    (11.93e6, "N", "11.9 MN"),     # not 1.193e+04 kN
    (6.06e3, "N", "6.06 kN"),
    (0.4, "m", "0.4 m"),           # 0.1..999 keep the plain unit
    (3.0, "m/s^2", "3 m/s^2"),     # compound units take no prefix
    (0.05, "m", "50 mm"),
    (-2.5e4, "N", "-25 kN"),
    (999.96e3, "N", "1 MN"),       # rounding to 3 digits moves to the next prefix
    (0.0, "m", "0 m"),
    (1.193e4, "kg", "11900 kg"),   # three significant digits without a prefix
])
def test_quantities_print_with_engineering_prefixes_and_three_digits(value, unit, text):
    assert format_quantity(value, unit) == text


def test_nan_is_not_a_number_a_person_reads():
    assert format_quantity(float("nan"), "%") == "n/a %"
    assert format_number(float("nan")) == "n/a"


def test_bands_print_to_four_significant_digits():
    assert format_band(1.23456, 11.2345) == "1.235-11.23 Hz"
    assert format_band(0.16, 0.765) == "0.16-0.765 Hz"


def test_very_small_or_large_plain_numbers_use_a_short_exponent():
    assert format_number(1.2345e-5) == "1.23e-5"
    assert format_number(6.02e23, 4) == "6.02e23"
