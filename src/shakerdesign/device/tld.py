"""The tuned liquid damper (§2.2): a rectangular tank, Yu et al. (1999)'s non-linear stiffness
and damping (NSD) equivalent TMD.

The tank (length L along the motion, width b, still-water depth h, ``count`` tanks) sloshes in
its first mode at f_w = (1/2π) sqrt(π g / L · tanh(π h / L)) (linear wave theory). The NSD model
is a tuned mass m_w (the whole water mass) whose stiffness and damping depend on the
non-dimensional excitation amplitude Λ = X₀ / L:

    k_d = κ(Λ) k_w,  κ = 1.075 Λ^0.007 (Λ ≤ 0.03),  2.52 Λ^0.25 (Λ > 0.03),
    ζ_d = 0.5 Λ^0.35  (hardening and amplitude-dependent damping, from Yu et al.'s tests),

with k_w = m_w (2π f_w)². Below Λ ≈ 3.3·10⁻⁵ the stiffness ratio is held at 1 (κ ≥ 1) and the
damping at the viscous boundary-layer value of Sun et al. (1992), ζ_v = (1/(2h)) sqrt(ν/(2ω_w))
(1 + 2h/b + S), S = 1: the linear limit is the classic TMD of mass m_w at f_w.

In the time domain Λ is taken from the sloshing mass's own amplitude a = sqrt(u² + (u̇/ω_w)²)
(low-passed over one period): near resonance the base amplitude is X₀ = 2 ζ_d a, which with
ζ_d = 0.5 Λ^0.35 gives Λ = (a / L)^(1/0.65).

Validity (stated, flagged): Yu et al.'s tests cover Λ up to about 0.1 and shallow tanks
(h/L ≲ 0.2); beyond Λ = 0.1 the response is flagged as extrapolated (wave breaking and
slamming, Fig. 2.41).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shakerdesign.core.errors import InputError
from shakerdesign.device.liquid import RHO_WATER, DeviceMasses, EquivalentTMD, G

NU_WATER = 1.0e-6
LAMBDA_MAX = 0.1
LAMBDA_LINEAR = math.exp(math.log(1 / 1.075) / 0.007)


def sloshing_freq_hz(length_m: float, depth_m: float) -> float:
    """First sloshing frequency of a rectangular tank (linear wave theory).

    Examples
    --------
    >>> round(sloshing_freq_hz(0.29, 0.046), 3)
    1.114
    """
    return math.sqrt(math.pi * G / length_m * math.tanh(math.pi * depth_m / length_m)) / (
        2 * math.pi)


def length_for(freq_hz: float, depth_m: float) -> float:
    """The tank length that sloshes at ``freq_hz`` with ``depth_m`` of water."""
    from scipy.optimize import brentq

    return float(brentq(lambda L: sloshing_freq_hz(L, depth_m) - freq_hz, 1e-3, 50.0))


def stiffness_ratio(lam: float) -> float:
    """κ(Λ) of the NSD model, held at >= 1 in the linear limit."""
    if lam <= 0.03:
        return max(1.0, 1.075 * max(lam, 1e-300) ** 0.007)
    return 2.52 * lam ** 0.25


def damping_ratio(lam: float, zeta_viscous: float) -> float:
    """ζ_d(Λ) = 0.5 Λ^0.35, never below the viscous value."""
    return max(zeta_viscous, 0.5 * max(lam, 0.0) ** 0.35)


class TLDState:
    """The NSD tuned mass's amplitude estimate and the largest Λ met."""

    def __init__(self, tld: TLD):
        self.tld = tld
        m = tld.masses
        self.w = math.sqrt(m.k_lin / m.m_d)
        self.a = 0.0
        self.lam_max = 0.0
        self._k, self._c = m.k_lin, m.c_lin
        self._m = m.m_d
        self.lam = 0.0

    def force(self, u: float, ud: float) -> float:
        """(k_d − k_w) u + (c_d − c_v) u̇ at the current amplitude."""
        lam = self.lam
        kap = stiffness_ratio(lam)
        zeta = damping_ratio(lam, self.tld.zeta_viscous)
        wd = self.w * math.sqrt(kap)
        return (kap - 1.0) * self._k * u + (2 * zeta * self._m * wd - self._c) * ud

    def update(self, u: float, ud: float, dt: float) -> None:
        a_now = math.hypot(u, ud / self.w)
        rate = min(1.0, dt * self.w / (2 * math.pi))
        self.a += (a_now - self.a) * rate
        self.lam = (self.a / self.tld.length_m) ** (1 / 0.65)
        self.lam_max = max(self.lam_max, self.lam)


@dataclass(frozen=True)
class TLD:
    """``count`` rectangular tanks, length (along the motion), width, still-water depth (m).

    Examples
    --------
    >>> t = TLD(0.29, 0.6, 0.046, count=1)
    >>> e = t.equivalent_tmd()
    >>> round(e.freq_hz, 3), round(e.mass_kg, 2)
    (1.114, 8.0)
    """

    length_m: float
    width_m: float
    depth_m: float
    count: int = 1
    tank_mass_kg: float = 0.0

    def __post_init__(self):
        for k in ("length_m", "width_m", "depth_m"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"[tld].{k} = {v:g}: expected a positive length")
        if isinstance(self.count, bool) or int(self.count) != self.count or self.count < 1:
            raise InputError(f"[tld].count = {self.count}: expected a whole number of tanks, "
                             "at least 1")
        if not (math.isfinite(self.tank_mass_kg) and self.tank_mass_kg >= 0):
            raise InputError(f"[tld].tank_mass_kg = {self.tank_mass_kg:g}: expected >= 0 kg")

    @property
    def water_mass_kg(self) -> float:
        return RHO_WATER * self.length_m * self.width_m * self.depth_m * self.count

    @property
    def freq_hz(self) -> float:
        return sloshing_freq_hz(self.length_m, self.depth_m)

    @property
    def zeta_viscous(self) -> float:
        w = 2 * math.pi * self.freq_hz
        h, b = self.depth_m, self.width_m
        return math.sqrt(NU_WATER / (2 * w)) * (1 + 2 * h / b + 1.0) / (2 * h)

    @property
    def masses(self) -> DeviceMasses:
        m = self.water_mass_kg
        w = 2 * math.pi * self.freq_hz
        return DeviceMasses(m + self.tank_mass_kg, m, m, m * w * w,
                            2 * self.zeta_viscous * m * w)

    def equivalent_tmd(self) -> EquivalentTMD:
        return self.masses.equivalent

    def state(self) -> TLDState:
        return TLDState(self)

    def at_amplitude(self, lam: float) -> tuple[float, float]:
        """(frequency Hz, damping ratio) of the NSD model at excitation amplitude Λ."""
        return (self.freq_hz * math.sqrt(stiffness_ratio(lam)),
                damping_ratio(lam, self.zeta_viscous))

    def validity(self, state: TLDState) -> dict:
        return {"measure": "Lambda = X0/L", "value": state.lam_max, "limit": LAMBDA_MAX,
                "within": state.lam_max <= LAMBDA_MAX}

    def describe(self) -> dict:
        e = self.equivalent_tmd()
        return {"type": "tld", "length_m": self.length_m, "width_m": self.width_m,
                "depth_m": self.depth_m, "count": self.count,
                "water_mass_kg": self.water_mass_kg, "freq_hz": e.freq_hz,
                "zeta_viscous": self.zeta_viscous}
