"""The rig's limits: one frozen object from the rig file to the solver, and its one error.

:class:`RigProfile` holds what a test rig accepts: its sample rate, command channel, unit and
range, the rate, length and ramps of the command, and the exciter's force, stroke, velocity and
acceleration limits. It is read from a rig file or a job's ``[rig]`` table by
:func:`rig_from_dict`; the command-file check, the rig policy, the QP refinement, the figures,
the loop and the studies all read its fields by attribute.

:data:`EXCITER_LIMITS` describes each exciter limit once (:class:`ExciterLimit`): the field of
:class:`RigProfile` that holds it, the limit's name and unit, the predicted device output it is
measured on, the summary key of that output's peak and the command file's header key of it.
:class:`RigLimitError` is raised for every command that breaks a limit, by a writer (nothing
written) or by the rig policy (nothing designed).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from shakerdesign.core.errors import InputError


@dataclass(frozen=True)
class ExciterLimit:
    """One limit of the exciter, measured on a predicted device output.

    Attributes
    ----------
    key : str
        The :class:`RigProfile` field (and rig-file key) holding the limit.
    name : str
        The limit's name in checks and messages ("stroke").
    output : str
        The design's predicted device output it bounds ("stroke").
    unit : str
        SI unit of the limit and the output.
    peak_key : str
        Key of the output's peak in a run's summary.
    header_key : str
        Key of the predicted peak in a command file's ``metadata["predicted"]``.
    label : str
        The limit in a figure's legend.
    """

    key: str
    name: str
    output: str
    unit: str
    peak_key: str
    header_key: str
    label: str


FORCE = ExciterLimit("max_force_N", "force", "force", "N", "force_peak_N", "force_peak_N",
                     "force")
STROKE = ExciterLimit("max_stroke_m", "stroke", "stroke", "m", "stroke_peak_m", "stroke_peak_m",
                      "stroke")
VELOCITY = ExciterLimit("max_velocity_m_s", "velocity", "stroke_velocity", "m/s",
                        "stroke_velocity_peak_m_s", "velocity_peak_m_s", "stroke velocity")
ACCELERATION = ExciterLimit("max_accel_m_s2", "acceleration", "device_acceleration", "m/s^2",
                            "device_acceleration_peak_m_s2", "accel_peak_m_s2",
                            "moving-mass acceleration")
#: The exciter limits a rig may set, in the order they are checked and reported.
EXCITER_LIMITS = (FORCE, STROKE, VELOCITY, ACCELERATION)
#: The reserve a job keeps on every exciter limit unless its ``[rig]`` says otherwise: 5 %, what
#: a rig operator keeps for what the design model does not know (the building's modal
#: frequencies within their identification's 1-2 %, damping within 20-30 %, the actuator's
#: tracking). A job gives ``margin = 0`` to use the limits as they are.
DEFAULT_MARGIN = 0.05
#: The :class:`RigProfile` field of the command-rate limit.
RATE_KEY = "max_rate"

#: Every rig-file key, with what it means (the message of an unknown or malformed key).
RIG_KEYS = {
    "name": "a label for the rig",
    "fs_hz": "sample rate the rig plays, Hz",
    "channel": "name of the command channel",
    "unit": "unit of the command channel",
    "range": "[lo, hi] command range in the command unit",
    "max_force_N": "actuator force limit, N",
    "max_stroke_m": "actuator stroke limit, m",
    "max_velocity_m_s": "actuator velocity limit, m/s",
    "max_accel_m_s2": "moving-mass (absolute) acceleration limit, m/s^2",
    "max_rate": "command rate limit, command unit per second",
    "max_duration_s": "maximum command length, s",
    "ramp_in_s": "required ramp from zero at the start, s",
    "ramp_out_s": "required ramp to zero at the end, s",
    "zero_tol": "how close to zero first/last samples must be, command unit",
    "resample": "resample to fs_hz instead of refusing a wrong sample rate (true/false)",
    "margin": "fraction of every exciter limit kept in reserve (0 <= margin < 1)",
}
_POSITIVE = ("fs_hz", *(lim.key for lim in EXCITER_LIMITS), RATE_KEY, "max_duration_s")
#: Keys of a ``[refine]`` table that are limits (``max_rate_N_s`` is the rate limit).
_REFINE_ALIASES = {"max_rate_N_s": RATE_KEY}
#: The keys of a ``[refine]`` table that :func:`limits_from_table` reads as limits.
REFINE_LIMIT_KEYS = frozenset({*(lim.key for lim in EXCITER_LIMITS), RATE_KEY, "ramp_in_s",
                               "ramp_out_s", *_REFINE_ALIASES})


def _positive_or_none(value, what: str) -> float | None:
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} = {value!r}: expected a positive number") from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{what} = {value!r}: expected a finite limit > 0")
    return v


@dataclass(frozen=True)
class RigProfile:
    """The limits of one rig (SI units; ``None``: not limited); see
    :mod:`shakerdesign.export.rig` for the ramp criterion.

    Attributes
    ----------
    name : str
        A label for the rig.
    fs_hz : float, optional
        Sample rate the rig plays, Hz.
    channel, unit : str, optional
        Name and unit of the command channel.
    range : (lo, hi), optional
        Command range in the command unit (the DAQ's).
    max_force_N, max_stroke_m, max_velocity_m_s, max_accel_m_s2 : float, optional
        The exciter's limits (:data:`EXCITER_LIMITS`): force (for an HMD it bounds mass x
        command), stroke either side of centre, stroke velocity, moving-mass acceleration.
    max_rate : float, optional
        Command rate, command unit per s.
    max_duration_s : float, optional
        Longest command, s.
    ramp_in_s, ramp_out_s : float
        Required ramps from and to zero, s (0: none; a refinement then keeps the design's
        envelope).
    zero_tol : float, optional
        How close to zero the first and last samples must be, command unit.
    resample : bool
        Resample to ``fs_hz`` instead of refusing another sample rate.
    margin : float
        Fraction of every exciter limit kept in reserve (0: the limits as given).
    source : str
        Where the profile was read.

    Examples
    --------
    >>> from shakerdesign.core.limits import RigProfile
    >>> rig = RigProfile(name="hmd", max_stroke_m=0.4, max_accel_m_s2=3.0)
    >>> rig.command_limit("m/s^2", 1500.0), rig.any
    (3.0, True)
    >>> [lim.name for lim in rig.exciter_limits()]
    ['stroke', 'acceleration']
    """

    name: str = ""
    fs_hz: float | None = None
    channel: str | None = None
    unit: str | None = None
    range: tuple[float, float] | None = None
    max_force_N: float | None = None
    max_stroke_m: float | None = None
    max_velocity_m_s: float | None = None
    max_accel_m_s2: float | None = None
    max_rate: float | None = None
    max_duration_s: float | None = None
    ramp_in_s: float = 0.0
    ramp_out_s: float = 0.0
    zero_tol: float | None = None
    resample: bool = False
    margin: float = 0.0
    source: str = field(default="", compare=False)

    def __post_init__(self):
        for key in (*(lim.key for lim in EXCITER_LIMITS), RATE_KEY):
            object.__setattr__(self, key, _positive_or_none(getattr(self, key), f"limit {key}"))
        for key in ("ramp_in_s", "ramp_out_s"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"limit {key} = {v!r}: expected a ramp length >= 0 s")
        if not (isinstance(self.margin, (int, float)) and 0 <= self.margin < 1):
            raise InputError(f"rig margin = {self.margin!r}: expected a fraction 0 <= margin < 1")

    def allowed(self, limit: ExciterLimit) -> float | None:
        """The bound held on ``limit``'s output: the rig's limit less its ``margin``."""
        value = getattr(self, limit.key)
        return None if value is None else value * (1.0 - self.margin)

    def exciter_limits(self) -> list[ExciterLimit]:
        """The exciter limits this rig sets, in :data:`EXCITER_LIMITS` order."""
        return [lim for lim in EXCITER_LIMITS if getattr(self, lim.key) is not None]

    def exciter_values(self) -> dict[str, float]:
        """The exciter limits it sets, by field name (a record's table of limits)."""
        return {lim.key: getattr(self, lim.key) for lim in self.exciter_limits()}

    @property
    def any(self) -> bool:
        """True if at least one amplitude limit (exciter or rate) is set; ramps limit nothing."""
        return bool(self.exciter_limits()) or self.max_rate is not None

    def command_limit(self, command_unit: str, mass_kg: float) -> float | None:
        """The bound on |command|: the force for N, the acceleration for m/s^2 (HMD), less the
        ``margin``.

        For an HMD both a force and an acceleration limit bound the command (force = mass x
        command); the tighter one holds.
        """
        force, accel = self.allowed(FORCE), self.allowed(ACCELERATION)
        given = [accel, None if force is None else force / mass_kg] \
            if command_unit == "m/s^2" else [force]
        cands = [float(c) for c in given if c is not None]
        return min(cands) if cands else None

    def without_exciter_limits(self) -> RigProfile:
        """The DAQ's part of the profile: every exciter limit unset."""
        unset: dict[str, Any] = {lim.key: None for lim in EXCITER_LIMITS}
        return replace(self, **unset)

    def over(self, other: RigProfile | None) -> RigProfile:
        """These limits with ``other``'s amplitude limits, (non-zero) ramps and margin on top."""
        if other is None:
            return self
        given = {k: getattr(other, k) for k in (*(lim.key for lim in EXCITER_LIMITS), RATE_KEY)
                 if getattr(other, k) is not None}
        given.update({k: getattr(other, k) for k in ("ramp_in_s", "ramp_out_s")
                      if getattr(other, k)})
        # the reserve belongs with the limits it is kept on: the larger one holds
        return replace(self, **given, margin=max(self.margin, other.margin))

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("source")
        if d["margin"] == 0.0:
            d.pop("margin")
        if d["range"] is not None:
            d["range"] = list(d["range"])
        return {k: v for k, v in d.items() if v is not None}

    def with_range(self, lo: float, hi: float) -> RigProfile:
        """A copy with another command range (`range` over the profile's)."""
        return replace(self, range=check_range([lo, hi], "`range`"))


def limits_from_table(table: dict) -> tuple[RigProfile, dict]:
    """The limits in a ``[refine]``-like table, and the table's other entries.

    Examples
    --------
    >>> limits, rest = limits_from_table({"method": "qp", "max_stroke_m": 0.1})
    >>> limits.max_stroke_m, rest
    (0.1, {'method': 'qp'})
    """
    names = REFINE_LIMIT_KEYS
    given = {_REFINE_ALIASES.get(k, k): v for k, v in table.items()
             if k in names and v is not None and k not in _REFINE_ALIASES}
    for alias, key in _REFINE_ALIASES.items():
        if table.get(alias) is not None:
            given.setdefault(key, table[alias])
    rest = {k: v for k, v in table.items() if k not in names}
    return RigProfile(**given), rest


def refinement_record(command: float | None, stroke: float | None, velocity: float | None,
                      rate: float | None, command_unit: str) -> dict:
    """The limits a refinement held, as its record stores them.

    Parameters
    ----------
    command : float or None
        The bound on |command|, command unit (stored as ``max_command``).
    stroke, velocity : float or None
        The stroke and stroke-velocity bounds, m and m/s (stored by their rig fields).
    rate : float or None
        The command-rate bound, command unit per s.
    command_unit : str
        "N" or "m/s^2".

    Returns
    -------
    dict

    Examples
    --------
    >>> refinement_record(3.0, 0.4, None, None, "m/s^2")["max_command"]
    3.0
    """
    return {"max_command": command, STROKE.key: stroke, VELOCITY.key: velocity,
            "max_rate_per_s": rate, "command_unit": command_unit}


def check_range(value, where) -> tuple[float, float]:
    """A command range ``[lo, hi]`` (two finite numbers, lo < hi); InputError naming ``where``.

    A reversed range (``[10, -10]``) is named as such, with the order to write instead.
    """
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise InputError(f"{where}: expected [lo, hi], two numbers, got {value!r}")
    lo, hi = float(value[0]), float(value[1])
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"{where}: expected finite lo < hi, got [{lo:g}, {hi:g}]")
    if lo > hi:
        raise InputError(f"{where}: [{lo:g}, {hi:g}] is reversed (lo above hi); expected "
                         f"[{hi:g}, {lo:g}]")
    if lo == hi:
        raise InputError(f"{where}: [{lo:g}, {hi:g}] is empty; expected lo < hi")
    return lo, hi


def rig_from_dict(d: dict, where: str = "rig") -> RigProfile:
    """A :class:`RigProfile` from a dict (a TOML table); InputError naming ``where`` and the key.

    Unknown keys are refused: a misspelt limit would otherwise silently not be checked.

    Examples
    --------
    >>> rig_from_dict({"name": "lms", "max_force_N": 5000}).max_force_N
    5000.0
    """
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected a table of rig limits, got {type(d).__name__}")
    kwargs: dict[str, object] = {}
    for key, value in d.items():
        place = f"{where}: {key}"
        if key not in RIG_KEYS:
            raise InputError(f"{where}: unknown rig key {key!r}; expected one of "
                             f"{', '.join(k for k in RIG_KEYS if k != 'margin')}")
        if key in ("name", "channel", "unit"):
            if not isinstance(value, str):
                raise InputError(f"{place}: expected a string, got {value!r}")
            kwargs[key] = value
        elif key == "range":
            kwargs[key] = check_range(value, place)
        elif key == "resample":
            if not isinstance(value, bool):
                raise InputError(f"{place}: expected true or false, got {value!r}")
            kwargs[key] = value
        else:
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise InputError(f"{place}: expected a number ({RIG_KEYS[key]}), got {value!r}")
            value = float(value)
            positive = key in _POSITIVE
            if not math.isfinite(value) or value < 0 or (positive and value == 0) \
                    or (key == "margin" and value >= 1):
                need = "a positive" if positive else "a non-negative"
                raise InputError(f"{place}: expected {need} number ({RIG_KEYS[key]}), got "
                                 f"{value:g}")
            kwargs[key] = value
    return RigProfile(source=where, **kwargs)  # type: ignore[arg-type]


def violations_line(violations) -> str:
    """Every refused check on one line: ``2 rig limits violated: (1) ...; (2) ...``."""
    if not violations:
        return "limit violated"
    if len(violations) == 1:
        return violations[0].message()
    items = "; ".join(f"({i}) {v.message()}" for i, v in enumerate(violations, start=1))
    return f"{len(violations)} rig limits violated: {items}"


class RigLimitError(InputError):
    """A command breaks the rig's limits; nothing was written (CLI exit 2).

    Attributes
    ----------
    violations : list of LimitCheck
        The broken limits.
    path : path, optional
        The file a writer refused to write.
    fit_scale : float, optional
        The largest record scale at which the unrefined design fits (rig policy).

    Examples
    --------
    >>> from shakerdesign.core.limits import RigLimitError
    >>> str(RigLimitError([], path="cmd.csv"))
    'not writing cmd.csv: limit violated'
    """

    def __init__(self, violations, message: str | None = None, *, path=None,
                 fit_scale: float | None = None):
        self.violations = list(violations)
        self.path = path
        self.fit_scale = fit_scale
        if message is None:
            where = f"not writing {path}: " if path is not None else ""
            message = f"{where}{violations_line(self.violations)}"
        super().__init__(message)
