"""Unit factors to SI, applied only at the edges (readers, writers, CLI flags).

Each table maps a unit name, as a user writes it, to the factor that converts a value in that
unit to SI. Names are matched case-sensitively except for the aliases listed.
"""

from __future__ import annotations

from .errors import InputError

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
