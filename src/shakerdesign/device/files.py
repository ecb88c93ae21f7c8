"""Device files (TOML) of the floor devices and the simple Bouc–Wen damper.

One table names the device: ``[tld]`` (length_m, width_m, depth_m, count), ``[tlcd]``
(length_m, horizontal_m, area_m2, head_loss, count), ``[tlmd]`` (tmd_zeta, head_loss: Table
2.4's device, :mod:`shakerdesign.device.tlmd`), or ``[bouc-wen]`` (preset = "eq-4.13",
current_A); ``band_hz = [lo, hi]`` at the top level is the band the device must be tuned
inside. Every error is one line naming the file and the entry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shakerdesign.core.errors import InputError

KEYS = {"tld": ("length_m", "width_m", "depth_m", "count", "tank_mass_kg"),
        "tlcd": ("length_m", "horizontal_m", "area_m2", "head_loss", "count", "tank_mass_kg"),
        "tlmd": ("tmd_zeta", "head_loss"),
        "bouc-wen": ("preset", "current_A")}
TOP = ("name", "band_hz", *KEYS)


def _number(where: str, v):
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InputError(f"{where} = {v!r}: expected a number")
    return v


def device_from_dict(raw: dict, where: str = "device"):
    """The device a parsed device file describes.

    Examples
    --------
    >>> device_from_dict({"tld": {"length_m": 0.28, "width_m": 0.6, "depth_m": -0.046}})
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: device [tld].depth_m = -0.046: expected a positive length
    """
    import difflib

    for k in raw:
        if k not in TOP:
            close = difflib.get_close_matches(k, TOP, n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise InputError(f"{where}: unknown entry {k!r}{hint}")
    kinds = [k for k in KEYS if k in raw]
    if len(kinds) != 1:
        raise InputError(f"{where}: expected exactly one of [tld], [tlcd], [tlmd], [bouc-wen]")
    kind = kinds[0]
    table = raw[kind]
    if not isinstance(table, dict):
        raise InputError(f"{where} [{kind}]: expected a table")
    for k, v in table.items():
        if k not in KEYS[kind]:
            raise InputError(f"{where} [{kind}].{k}: unknown key; expected "
                             f"{', '.join(KEYS[kind])}")
        if k != "preset":
            _number(f"{where} [{kind}].{k}", v)
    try:
        dev = _build(kind, table)
    except InputError as exc:
        raise InputError(f"{where} {exc}") from None
    except TypeError as exc:
        raise InputError(f"{where} [{kind}]: {exc}") from None
    band = raw.get("band_hz")
    if band is not None and kind == "bouc-wen":
        raise InputError(f"{where} band_hz: the Bouc-Wen damper is not tuned; band_hz is for "
                         "[tld], [tlcd] and [tlmd]")
    if band is not None:
        if not (isinstance(band, list) and len(band) == 2
                and all(isinstance(b, int | float) and not isinstance(b, bool) for b in band)
                and 0 <= band[0] < band[1]):
            raise InputError(f"{where} band_hz = {band!r}: expected [lo, hi] in Hz, "
                             "0 <= lo < hi")
        for f, label in _tuned(dev):
            if not band[0] <= f <= band[1]:
                raise InputError(f"{where}: the {label} frequency {f:.3g} Hz is outside "
                                 f"band_hz {band}")
    return dev


def _tuned(dev):
    if hasattr(dev, "x"):
        return [(dev.x.equivalent_tmd().freq_hz, "TMD direction's"),
                (dev.y.equivalent_tmd().freq_hz, "TLCD direction's")]
    return [(dev.equivalent_tmd().freq_hz, "sloshing" if hasattr(dev, "depth_m")
             else "column's")]


def _build(kind: str, t: dict):
    if kind == "tld":
        from shakerdesign.device.tld import TLD

        return TLD(**t)
    if kind == "tlcd":
        from shakerdesign.device.tlcd import TLCD

        return TLCD(**t)
    if kind == "tlmd":
        from shakerdesign.device.tlmd import TLMD

        zeta, loss = float(t.get("tmd_zeta", 0.08)), float(t.get("head_loss", 20.0))
        if not 0 <= zeta < 1:
            raise InputError(f"[tlmd].tmd_zeta = {zeta:g}: expected a damping ratio, 0 <= "
                             "zeta < 1")
        if not loss >= 0:
            raise InputError(f"[tlmd].head_loss = {loss:g}: expected >= 0")
        return TLMD.table_2_4(tmd_zeta=zeta, head_loss=loss)
    from shakerdesign.device.boucwen import BoucWen, at_current

    if t.get("preset", "eq-4.13") != "eq-4.13":  # also a preset that is not a string
        raise InputError(f"[bouc-wen].preset = {t['preset']!r}: expected \"eq-4.13\"")
    try:
        return at_current(float(t.get("current_A", 0.0)), BoucWen.eq_4_13())
    except InputError as exc:
        raise InputError(f"[bouc-wen].current_A: {exc}") from None


def load_device_file(path):
    """Read a device file (see the module doc).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d) / "tlcd.toml"
    ...     _ = p.write_text("[tlcd]\\nlength_m = 0.5\\nhorizontal_m = 0.6\\narea_m2 = 0.01\\n"
    ...                      "head_loss = 10.0\\n")
    ...     load_device_file(p)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: ...tlcd.toml [tlcd].length_m = 0.5: the liquid column ...
    """
    from shakerdesign.core.readers import read_toml

    path = Path(path)
    return device_from_dict(read_toml(path, "device file"), str(path))


#: the modified Bouc–Wen damper's tables (:func:`shakerdesign.device.mrdamper.load_device`)
MR_DAMPER_TABLES = ("damper", "installation")


def device_kind(raw: dict) -> str:
    """The kind of device a parsed device file describes: ``"tld"``, ``"tlcd"``, ``"tlmd"``,
    ``"bouc-wen"`` (this module's tables) or ``"mr-damper"`` (a ``[damper]`` table: the
    modified Bouc–Wen damper of :mod:`shakerdesign.device.mrdamper`).

    Examples
    --------
    >>> device_kind({"tlcd": {}}), device_kind({"damper": {}, "installation": {}})
    ('tlcd', 'mr-damper')
    """
    kinds = [k for k in KEYS if k in raw]
    if not kinds and any(k in raw for k in MR_DAMPER_TABLES):
        return "mr-damper"
    return kinds[0] if len(kinds) == 1 else ""


@dataclass(frozen=True)
class DeviceFile:
    """A device file of either form: its kind (:func:`device_kind`), the device (the model of
    :func:`device_from_dict`, or a :class:`~shakerdesign.device.mrdamper.DeviceSpec`), the
    kind's table as written, and where it was read."""

    kind: str
    device: Any
    table: dict
    path: str


def load_any_device(path) -> DeviceFile:
    """Read a device file of either form (:func:`device_kind`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d) / "tld.toml"
    ...     _ = p.write_text("[tld]\\nlength_m = 0.28\\nwidth_m = 0.6\\ndepth_m = 0.046\\n")
    ...     f = load_any_device(p)
    >>> f.kind, round(f.device.freq_hz, 2)
    ('tld', 1.15)
    """
    from shakerdesign.core.readers import read_toml

    path = Path(path)
    raw = read_toml(path, "device file")
    kind = device_kind(raw)
    if kind == "mr-damper":
        from shakerdesign.device.mrdamper import device_from_dict as mr_device_from_dict

        return DeviceFile(kind, mr_device_from_dict(raw, where=str(path)), raw, str(path))
    dev = device_from_dict(raw, str(path))
    return DeviceFile(device_kind(raw), dev, dict(raw[device_kind(raw)]), str(path))
