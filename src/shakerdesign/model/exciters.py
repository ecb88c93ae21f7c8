"""Exciters coupled to the building: linear mass shaker, active TMD, hybrid mass damper.

Each exciter adds one degree of freedom x_d (the moving mass, absolute displacement) on its
floor and one command input:

* :class:`LMS` — a free mass m pushed by the actuator force u (N); the reaction −u acts on the
  floor (§3.1.1). The mass is carried on the floor but not added to its mass.
* :class:`ATMD` — mass, spring k_t = m ω_t² and damper c_t = 2 ζ_t m ω_t plus the actuator force u
  between mass and floor (Eq. 3.11).
* :class:`HMD` — the command is the moving mass's absolute acceleration ü_h (m/s², Eq. 3.19); the
  floor feels the inertial reaction −m ü_h. The actuator's own dynamics (volts → ü_h) are
  compensated separately (:mod:`shakerdesign.model.actuator`, §3.2.5).

Outputs of the coupled plant: every floor's displacement, velocity and absolute acceleration
(``"<quantity>:<floor>"``), and ``stroke`` (x_d − x_floor, m), ``stroke_velocity`` (m/s),
``device_acceleration`` (absolute, m/s²) and ``force`` (the actuator force, N); the ATMD also has
``effective_force`` (the force the whole device applies to the structure, N).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.plant import QUANTITY_UNITS, StateSpacePlant, _require_damping, output_name

#: The lightest exciter, as a fraction of its floor's mass: below it the command that moves
#: the building is out of any rig's reach (and the coupled model ill-conditioned).
MIN_MASS_RATIO = 1e-9


@dataclass
class Exciter:
    """An exciter on one floor of the building: a moving mass and what drives it.

    The concrete exciters are :class:`LMS`, :class:`ATMD` and :class:`HMD`; each couples itself
    to a :class:`~shakerdesign.model.building.BuildingModel` (``couple``) and names its command
    (``command_name``, ``command_unit``).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> isinstance(sd.HMD(1500.0, 5), sd.Exciter)
    True
    """

    mass_kg: float
    floor: int

    type = ""
    command_name = "command"
    command_unit = "N"

    def __post_init__(self):
        if not np.isfinite(self.mass_kg) or self.mass_kg <= 0:
            raise InputError(f"exciter {self.type}: mass_kg = {self.mass_kg}; expected > 0")
        floor = self.floor
        if isinstance(floor, bool) or not isinstance(floor, (int, np.integer, float)) \
                or not float(floor).is_integer():
            raise InputError(f"exciter {self.type}: floor = {floor!r}; expected a floor number "
                             "(an integer)")
        self.floor = int(floor)

    def _device_matrices(self):
        """(k_t, c_t, b) of the device DOF: spring, damper, command influence on (floor, device)."""
        raise NotImplementedError

    def device_matrices(self) -> tuple[float, float, float, float]:
        """(k_t N/m, c_t N s/m, b_floor, b_device): the moving mass's spring and damper to its
        floor, and the force the command puts on the floor and on the mass per unit command.

        Examples
        --------
        >>> import shakerdesign as sd
        >>> sd.HMD(1500.0, 5).device_matrices()
        (0.0, 0.0, -1500.0, 1500.0)
        """
        return self._device_matrices()

    def to_dict(self) -> dict:
        return {"type": self.type, **asdict(self), "command_unit": self.command_unit}

    def couple(self, model: BuildingModel) -> StateSpacePlant:
        """The building with this exciter, one input ``"command"``, no external load."""
        _require_damping(model)
        n = model.n_dofs
        f = model.index(self.floor)
        floor_mass = float(model.M[f, f])
        if self.mass_kg < MIN_MASS_RATIO * floor_mass:
            raise InputError(f"exciter {self.type}: mass_kg = {self.mass_kg:g} is "
                             f"{self.mass_kg / floor_mass:.3g} of floor {self.floor}'s mass "
                             f"{floor_mass:g} kg; expected at least {MIN_MASS_RATIO:g} of it "
                             "(a mass the command could not move the building with)")
        k_t, c_t, b_floor, b_dev = self._device_matrices()
        e = np.zeros(n + 1)
        e[f], e[n] = -1.0, 1.0  # relative motion device − floor
        Ma = np.zeros((n + 1, n + 1))
        Ma[:n, :n] = model.M
        Ma[n, n] = self.mass_kg
        Ka = np.zeros_like(Ma)
        Ka[:n, :n] = model.K
        Ka += k_t * np.outer(e, e)
        Ca = np.zeros_like(Ma)
        Ca[:n, :n] = model.C
        Ca += c_t * np.outer(e, e)
        b = np.zeros(n + 1)
        b[f], b[n] = b_floor, b_dev
        Ma_inv = np.linalg.inv(Ma)
        na = n + 1
        A = np.block([[np.zeros((na, na)), np.eye(na)], [-Ma_inv @ Ka, -Ma_inv @ Ca]])
        B = np.concatenate([np.zeros(na), Ma_inv @ b])[:, None]
        acc_C = np.hstack([-Ma_inv @ Ka, -Ma_inv @ Ca])
        acc_D = Ma_inv @ b
        names, rows, feed = [], [], []
        # no ground motion on the test building: its relative and absolute accelerations agree
        for q in ("displacement", "velocity", "acceleration", "relative_acceleration"):
            for i, floor in enumerate(model.dofs):
                names.append(output_name(floor, q))
                if q.endswith("acceleration"):
                    rows.append(acc_C[i])
                    feed.append(acc_D[i])
                else:
                    row = np.zeros(2 * na)
                    row[i + (na if q == "velocity" else 0)] = 1.0
                    rows.append(row)
                    feed.append(0.0)
        stroke = np.concatenate([e, np.zeros(na)])
        stroke_vel = np.concatenate([np.zeros(na), e])
        for name, row, d in (
            ("stroke", stroke, 0.0),
            ("stroke_velocity", stroke_vel, 0.0),
            ("device_acceleration", acc_C[n], acc_D[n]),
        ):
            names.append(name)
            rows.append(row)
            feed.append(d)
        names.append("force")
        rows.append(np.zeros(2 * na))
        feed.append(self.mass_kg if self.command_unit == "m/s^2" else 1.0)
        if k_t or c_t:
            # Force of the device on the structure: spring + damper minus the actuator's reaction.
            names.append("effective_force")
            rows.append(k_t * stroke + c_t * stroke_vel)
            feed.append(-1.0)
        units = {nm: QUANTITY_UNITS.get(nm.split(":")[0], "") for nm in names}
        units.update(stroke="m", stroke_velocity="m/s", device_acceleration="m/s^2", force="N",
                     effective_force="N")
        return StateSpacePlant(A, B, np.array(rows), np.array(feed)[:, None], ["command"], names,
                               {"command": self.command_unit}, units)


@dataclass
class LMS(Exciter):
    """Linear mass shaker: free mass pushed by the actuator force (N), reaction on its floor.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> lms = sd.LMS(500e3, 76)           # 500 t pushed by a force on floor 76
    >>> lms.type, lms.command_unit
    ('lms', 'N')
    """

    type = "lms"

    def _device_matrices(self):
        return 0.0, 0.0, -1.0, 1.0


@dataclass
class ATMD(Exciter):
    """Active tuned mass damper (Eq. 3.11): tuned spring and damper plus actuator force (N).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> atmd = sd.ATMD(500e3, 76, freq_hz=0.16, damping_ratio=0.2)
    >>> atmd.type, atmd.command_unit
    ('atmd', 'N')
    """

    freq_hz: float = 0.16
    damping_ratio: float = 0.2
    type = "atmd"

    def __post_init__(self):
        super().__post_init__()
        if not self.freq_hz > 0 or not 0 <= self.damping_ratio < 1:
            raise InputError(f"exciter atmd: freq_hz = {self.freq_hz}, damping_ratio = "
                             f"{self.damping_ratio}; expected freq_hz > 0 and 0 <= ratio < 1")

    def _device_matrices(self):
        w = 2 * np.pi * self.freq_hz
        return self.mass_kg * w**2, 2 * self.damping_ratio * self.mass_kg * w, -1.0, 1.0


@dataclass
class HMD(Exciter):
    """Hybrid mass damper whose command is the mass's absolute acceleration (Eq. 3.19).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> hmd = sd.HMD(1500.0, 5)           # the command is the moving mass's absolute acceleration
    >>> hmd.type, hmd.command_unit
    ('hmd', 'm/s^2')
    """

    type = "hmd"
    command_unit = "m/s^2"

    def _device_matrices(self):
        # m ü_d = m a_h on the device; −m a_h on the floor: ü_d equals the command exactly.
        return 0.0, 0.0, -self.mass_kg, self.mass_kg


EXCITERS = {"lms": LMS, "atmd": ATMD, "hmd": HMD}


def make_exciter(spec: dict, where: str = "exciter") -> Exciter:
    """An exciter from a job table: ``{type, floor, mass_kg, [freq_hz, damping_ratio]}``."""
    kind = str(spec.get("type", "")).lower()
    if kind not in EXCITERS:
        raise InputError(f"{where}.type = {spec.get('type')!r}; expected one of "
                         f"{', '.join(EXCITERS)}")
    for key in ("floor", "mass_kg"):
        if key not in spec:
            raise InputError(f"{where}: missing {key!r}")
    try:
        kwargs = {"mass_kg": float(spec["mass_kg"]), "floor": spec["floor"]}
    except (TypeError, ValueError):
        raise InputError(f"{where}.mass_kg = {spec['mass_kg']!r}: expected a mass in kg") \
            from None
    if kind == "atmd":
        for key in ("freq_hz", "damping_ratio"):
            if key in spec:
                kwargs[key] = float(spec[key])
    return EXCITERS[kind](**kwargs)
