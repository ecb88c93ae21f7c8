"""Unit factors to SI, applied only at the edges (readers, writers, CLI flags).

Each table maps a unit name, as a user writes it, to the factor that converts a value in that
unit to SI. Names are matched case-sensitively except for the aliases listed. ``G0`` (``sd.G0``)
is standard gravity in m/s^2, the factor of the unit ``"g"``.

Examples
--------
>>> import shakerdesign as sd
>>> sd.G0, ACCELERATION["g"] == sd.G0
(9.80665, True)
>>> round(0.05 * sd.G0, 7)                  # a 0.05 g record's peak, m/s^2
0.4903325
"""

from __future__ import annotations

import math

from shakerdesign.core.errors import InputError

G0 = 9.80665  # standard gravity, m/s^2

MASS = {"kg": 1.0, "t": 1e3, "tonne": 1e3}
STIFFNESS = {"N/m": 1.0, "kN/m": 1e3, "MN/m": 1e6}
DAMPING = {"N*s/m": 1.0, "N.s/m": 1.0, "Ns/m": 1.0, "kN*s/m": 1e3, "kN.s/m": 1e3, "kNs/m": 1e3}
FORCE = {"N": 1.0, "kN": 1e3, "MN": 1e6}
LENGTH = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
ACCELERATION = {"m/s^2": 1.0, "m/s2": 1.0, "cm/s^2": 1e-2, "cm/s2": 1e-2, "gal": 1e-2, "g": G0}

_TABLES = {
    "mass": MASS,
    "stiffness": STIFFNESS,
    "damping": DAMPING,
    "force": FORCE,
    "length": LENGTH,
    "acceleration": ACCELERATION,
}


def to_si(quantity: str, unit: str, where: str = "") -> float:
    """Factor converting ``unit`` of ``quantity`` to SI; InputError naming ``where`` if unknown."""
    table = _TABLES[quantity]
    if unit not in table:
        place = f"{where}: " if where else ""
        raise InputError(
            f"{place}unknown {quantity} unit {unit!r}; expected one of {', '.join(table)}"
        )
    return table[unit]


# ------------------------------------------------------------------------- console numbers

# Units that take an SI prefix in print (11.9 MN, 5 mm, 20 ms); compound units do not.
PREFIXED_UNITS = frozenset({"N", "m", "s", "V", "A", "Hz", "Pa", "W", "J", "N/m", "N*s/m"})
_PREFIXES = {-9: "n", -6: "µ", -3: "m", 0: "", 3: "k", 6: "M", 9: "G", 12: "T"}
# Values from 0.1 to 999 print without a prefix ("0.4 m", not "400 mm").
_PLAIN_BELOW = 0.1


def format_number(value: float, digits: int = 3) -> str:
    """``value`` to ``digits`` significant digits, without exponent for 1e-4 <= |x| < 1e9.

    Trailing zeros are dropped (``0.4``, ``3``); NaN prints as ``n/a`` (never ``nan %``).
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    value = float(value)
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0:
        return "0"
    exponent = math.floor(math.log10(abs(float(f"{abs(value):.{digits}g}"))))
    if not -4 <= exponent < 9:
        mantissa, exp = f"{value:.{digits - 1}e}".split("e")
        mantissa = mantissa.rstrip("0").rstrip(".") if "." in mantissa else mantissa
        return f"{mantissa}e{int(exp)}"
    places = digits - 1 - exponent  # negative: round to tens, hundreds...
    text = f"{round(value, places):.{max(places, 0)}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def format_quantity(value: float, unit: str, digits: int = 3) -> str:
    """A number with its unit for a person to read: ``11.9 MN``, ``6.06 kN``, ``0.4 m``.

    Units in :data:`PREFIXED_UNITS` take an engineering prefix (power of 1000) outside
    0.1..999, so the mantissa has at most three integer digits; others print as they are
    (``3 m/s^2``, ``1.19e4 kg`` is avoided only by the caller choosing ``t``). The value is in
    ``unit`` (SI inside the program).
    """
    if value is None or not math.isfinite(float(value)) or unit not in PREFIXED_UNITS:
        return f"{format_number(value, digits)} {unit}".rstrip()
    value = float(value)
    magnitude = abs(value)
    if value == 0 or _PLAIN_BELOW <= magnitude < 1e3:
        # round first: 999.96 with 3 digits is 1000, which must move to the next prefix
        if float(format_number(magnitude, digits)) < 1e3:
            return f"{format_number(value, digits)} {unit}"
    power = 3 * math.floor(math.log10(magnitude) / 3)
    power = min(max(power, min(_PREFIXES)), max(_PREFIXES))
    scaled = value / 10.0**power
    if abs(float(format_number(scaled, digits))) >= 1e3 and power + 3 in _PREFIXES:
        power += 3
        scaled = value / 10.0**power
    return f"{format_number(scaled, digits)} {_PREFIXES[power]}{unit}"


def format_band(lo: float, hi: float, unit: str = "Hz", digits: int = 4) -> str:
    """A frequency band to ``digits`` significant digits: ``1.234-1.457 Hz``."""
    return f"{format_number(lo, digits)}-{format_number(hi, digits)} {unit}"
