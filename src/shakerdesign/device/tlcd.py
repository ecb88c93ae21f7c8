"""The tuned liquid column damper (§2.3): a U-tube of liquid with an orifice.

Liquid length L (along the column), horizontal length B, cross-section A (uniform), head-loss
coefficient ξ (Sakai et al. 1989; Yalla 2001):

    ρ A L ü + ½ ρ A ξ |u̇| u̇ + 2 ρ A g u = −ρ A B ÿ_floor,   F_floor = −(m_tot ÿ_floor + ρ A B ü),

tuned at ω = sqrt(2 g / L) (Eq. 2.34). The linear limit (|u̇| → 0) is a TMD of mass
ρ A B² / L = α² m_l at that frequency, undamped; the head loss gives an amplitude-dependent
equivalent damping ζ_eq = 2 ξ U / (3π L) at column amplitude U (harmonic linearisation,
:meth:`TLCD.at_amplitude`).

Validity: the liquid must stay in the vertical columns, |u| ≤ (L − B)/2 (flagged beyond).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shakerdesign.core.errors import InputError
from shakerdesign.device.liquid import RHO_WATER, DeviceMasses, EquivalentTMD, G


class TLCDState:
    """The head-loss force and the largest column displacement met."""

    def __init__(self, tlcd: TLCD):
        self.coef = 0.5 * RHO_WATER * tlcd.area_m2 * tlcd.head_loss * tlcd.count
        self.peak = 0.0

    def force(self, u: float, ud: float) -> float:  # noqa: ARG002 - the device protocol
        return self.coef * abs(ud) * ud

    def update(self, u: float, ud: float, dt: float) -> None:  # noqa: ARG002
        self.peak = max(self.peak, abs(u))


@dataclass(frozen=True)
class TLCD:
    """``count`` U-tubes: liquid length, horizontal length (m), section (m²), head loss ξ.

    Examples
    --------
    >>> t = TLCD(0.98, 0.78, 0.0449, 10.0)
    >>> e = t.equivalent_tmd()
    >>> round(e.freq_hz, 3), round(e.mass_kg, 1)
    (0.712, 27.9)
    """

    length_m: float
    horizontal_m: float
    area_m2: float
    head_loss: float
    count: int = 1
    tank_mass_kg: float = 0.0

    def __post_init__(self):
        for k in ("length_m", "horizontal_m", "area_m2"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"[tlcd].{k} = {v:g}: expected a positive number")
        if not (math.isfinite(self.head_loss) and self.head_loss >= 0):
            raise InputError(f"[tlcd].head_loss = {self.head_loss:g}: expected >= 0")
        if isinstance(self.count, bool) or int(self.count) != self.count or self.count < 1:
            raise InputError(f"[tlcd].count = {self.count}: expected a whole number of columns, "
                             "at least 1")
        if not (math.isfinite(self.tank_mass_kg) and self.tank_mass_kg >= 0):
            raise InputError(f"[tlcd].tank_mass_kg = {self.tank_mass_kg:g}: expected >= 0 kg")
        if self.length_m <= self.horizontal_m:
            raise InputError(f"[tlcd].length_m = {self.length_m:g}: the liquid column is not "
                             f"longer than its horizontal part ({self.horizontal_m:g} m)")

    @property
    def liquid_mass_kg(self) -> float:
        return RHO_WATER * self.area_m2 * self.length_m * self.count

    @property
    def freq_hz(self) -> float:
        """Eq. 2.34: ω = sqrt(2 g / L)."""
        return math.sqrt(2 * G / self.length_m) / (2 * math.pi)

    @property
    def masses(self) -> DeviceMasses:
        ra = RHO_WATER * self.area_m2 * self.count
        return DeviceMasses(self.liquid_mass_kg + self.tank_mass_kg, ra * self.horizontal_m,
                            ra * self.length_m, 2 * ra * G, 0.0)

    def equivalent_tmd(self) -> EquivalentTMD:
        return self.masses.equivalent

    def state(self) -> TLCDState:
        return TLCDState(self)

    def at_amplitude(self, u_amp_m: float) -> tuple[float, float]:
        """(frequency Hz, equivalent damping ratio) at a column amplitude U (harmonic
        linearisation of ½ ρ A ξ |u̇| u̇: c_eq = (4 / 3π) ρ A ξ ω U, so
        ζ_eq = 2 ξ U / (3π L)); the frequency does not depend on U."""
        return self.freq_hz, 2 * self.head_loss * u_amp_m / (3 * math.pi * self.length_m)

    def optimal_head_loss(self, u_amp_m: float, zeta: float) -> float:
        """ξ that gives ``zeta`` at column amplitude ``u_amp_m``."""
        return zeta * 3 * math.pi * self.length_m / (2 * u_amp_m)

    @property
    def stroke_m(self) -> float:
        return 0.5 * (self.length_m - self.horizontal_m)

    def validity(self, state: TLCDState) -> dict:
        return {"measure": "peak column displacement", "value_m": state.peak,
                "limit_m": self.stroke_m, "within": state.peak <= self.stroke_m}

    def describe(self) -> dict:
        e = self.equivalent_tmd()
        return {"type": "tlcd", "length_m": self.length_m, "horizontal_m": self.horizontal_m,
                "area_m2": self.area_m2, "head_loss": self.head_loss, "count": self.count,
                "liquid_mass_kg": self.liquid_mass_kg, "freq_hz": e.freq_hz,
                "effective_mass_kg": e.mass_kg}
