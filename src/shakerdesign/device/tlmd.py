"""The bidirectional tuned liquid mass damper (§2.4, Table 2.4): a TLCD in one direction (y),
a TMD on rubber columns in the other (x), both at once on a two-direction floor.

Table 2.4 as used here: TLCD direction liquid length 0.98 m and 35 kg; TMD direction rubber
stiffness 1,990 N/m and 75 kg (0.82 Hz by Eq. 2.33). The text's 32 kg for the TLCD is not used:
Table 2.6's 0.8 % effective mass of the 4,250 kg model is 34 kg, so the table's 35 kg is taken as
the TLCD's *effective* (tuned) mass ρ A B² / L, with the horizontal part B = 0.8 L (a choice;
the liquid mass is then 35 / 0.64 = 54.7 kg). The printed 0.98 m gives 0.712 Hz by Eq. 2.34,
not the printed 0.73 Hz (L = 0.933 m would); the printed length is kept.

In x the whole device (75 kg) is the tuned mass; in y the device moves with the floor
(m_tot = 75 kg) and only the liquid column is tuned. The two directions do not couple (small
motion, a symmetric device).
"""

from __future__ import annotations

from dataclasses import dataclass

from shakerdesign.device.liquid import RHO_WATER, TMD
from shakerdesign.device.tlcd import TLCD

TABLE_2_4 = {"tlcd_length_m": 0.98, "tlcd_freq_hz": 0.73, "tlcd_mass_kg": 35.0,
             "tmd_k_N_m": 1990.0, "tmd_freq_hz": 0.82, "tmd_mass_kg": 75.0}
HORIZONTAL_RATIO = 0.8


@dataclass(frozen=True)
class TLMD:
    """The two directions: ``x`` a :class:`~shakerdesign.device.liquid.TMD`, ``y`` a
    :class:`~shakerdesign.device.tlcd.TLCD` (with the TMD's mass moving with the floor).

    Examples
    --------
    >>> d = TLMD.table_2_4(tmd_zeta=0.08, head_loss=20.0)
    >>> round(d.x.equivalent_tmd().freq_hz, 3), round(d.y.equivalent_tmd().mass_kg, 1)
    (0.82, 35.0)
    """

    x: TMD
    y: TLCD

    @classmethod
    def table_2_4(cls, *, tmd_zeta: float, head_loss: float,
                  horizontal_ratio: float = HORIZONTAL_RATIO) -> TLMD:
        t = TABLE_2_4
        L = t["tlcd_length_m"]
        B = horizontal_ratio * L
        liquid = t["tlcd_mass_kg"] / horizontal_ratio ** 2
        area = liquid / (RHO_WATER * L)
        return cls(TMD(t["tmd_mass_kg"], t["tmd_k_N_m"], tmd_zeta),
                   TLCD(L, B, area, head_loss, tank_mass_kg=t["tmd_mass_kg"] - liquid))

    def direction(self, name: str):
        return {"x": self.x, "y": self.y}[name]

    def describe(self) -> dict:
        return {"type": "tlmd", "x": self.x.describe(), "y": self.y.describe()}
