"""Device files (TOML) of the floor devices and the simple Bouc–Wen damper.

One table names the device: ``[tld]`` (length_m, width_m, depth_m, count), ``[tlcd]``
(length_m, horizontal_m, area_m2, head_loss, count), ``[tlmd]`` (tmd_zeta, head_loss: Table
2.4's device, :mod:`shakerdesign.device.tlmd`), or ``[bouc-wen]`` (preset = "eq-4.13",
current_A); ``band_hz = [lo, hi]`` at the top level is the band the device must be tuned
inside. Every error is one line naming the file and the entry.
"""

from __future__ import annotations

from pathlib import Path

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
    if band is not None and kind != "bouc-wen":
        if not (isinstance(band, list) and len(band) == 2):
            raise InputError(f"{where} band_hz = {band!r}: expected [lo, hi] in Hz")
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

        return TLMD.table_2_4(tmd_zeta=float(t.get("tmd_zeta", 0.08)),
                              head_loss=float(t.get("head_loss", 20.0)))
    from shakerdesign.device.boucwen import BoucWen, at_current

    if t.get("preset", "eq-4.13") != "eq-4.13":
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
