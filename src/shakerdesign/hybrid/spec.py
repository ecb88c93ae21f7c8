"""Hybrid-test job files: ``[model]`` and ``[load]`` as in every job, ``[hybrid]`` beside them.

Tables (keys, units and defaults in the dataclasses below; an unknown key is refused naming
the table and the closest key, as :mod:`shakerdesign.jobs.schema` does):

* ``[hybrid]``: the partition, the controller and its rate;
* ``[hybrid.transfer]``: the table or actuator (a preset, a rational function, a state-space
  model, or a white-noise record to fit);
* ``[hybrid.device]``: the device of a ``"drift"`` partition;
* ``[hybrid.sensors]``: sensor noise, DAQ quantisation, the seed;
* ``[rig]`` (optional): ``file`` = a rig profile whose limit saturates the command in the
  rehearsal; a UTM test whose command (the drift), its rate or the force goes past the rig's
  stroke, velocity or force is refused (:func:`shakerdesign.hybrid.run.run_hybrid`).

:func:`load_hybrid_job` reads and validates a job and returns a :class:`HybridJob` whose
:meth:`~HybridJob.design` builds the test (:func:`shakerdesign.hybrid.design.design_hybrid`).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.jobs.schema import LoadSpec, ModelSpec, key, parse_table

TOP_LEVEL = ("name", "model", "load", "hybrid", "rig")


def _suggest(name: str, valid) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return f"; did you mean [{close[0]}]?" if close else f"; expected {', '.join(valid)}"


@dataclass(frozen=True)
class HybridSpec:
    """``[hybrid]``: the partition, the controller and its rate."""

    partition: str = key("str", "upper floors on a table, or a device in a storey",
                         "table", choices=("table", "drift"))
    interface_floor: int = key("int", "table: the top numerical floor; drift: the device's "
                               "floor", 0)
    force_from: str = key("str", "table: the interface force from the experimental floors' "
                          "accelerations (Eq. 2.10) or a load cell", "accelerations",
                          choices=("accelerations", "load_cell"))
    inertia_compensation: bool = key("bool", "table: carry the experimental mass numerically",
                                     False)
    controller: str = key("str", "compensation", "itrf", choices=("itrf", "feedforward"))
    itrf: str = key("str", "the ITRF: a preset or a fit of 1/G", "fit",
                    choices=("eq-2.35", "eq-4.8", "fit"))
    itrf_order: tuple = key("floats", "fit: numerator and denominator degrees", (2.0, 2.0),
                            check="nonneg")
    fs_hz: float = key("float", "controller rate", 1000.0, unit="Hz", check="positive")
    band_hz: tuple = key("pair", "the band the compensation covers", (0.1, 10.0), unit="Hz",
                         check="nonneg")
    delay_s: float = key("float", "extra delay beyond the computation sample", 0.0, unit="s",
                         check="nonneg")
    tail_s: float = key("float", "rest after the record (the rehearsal's stability verdict)",
                        20.0, unit="s", check="nonneg")
    record_scale: float = key("float", "factor on the [load] record", 1.0, check="positive")
    sine_hz: float | None = key("float", "a sine ground motion instead of the record", None,
                                unit="Hz", check="positive")
    sine_amplitude_m_s2: float | None = key("float", "the sine's amplitude", None,
                                            unit="m/s^2", check="positive")
    sine_duration_s: float = key("float", "the sine's length", 40.0, unit="s",
                                 check="positive")
    transfer: dict | None = key("table", "[hybrid.transfer]")
    device: dict | None = key("table", "[hybrid.device]")
    sensors: dict | None = key("table", "[hybrid.sensors]")


@dataclass(frozen=True)
class TransferSpec:
    """``[hybrid.transfer]``: the table or actuator from command to interface motion."""

    preset: str | None = key("str", "a shipped model", None,
                             choices=("table-eq-2.35", "utm-servo", "perfect-acceleration"))
    quantity: str | None = key("str", "what it imposes", None,
                               choices=("acceleration", "displacement"))
    numerator: tuple | None = key("floats", "rational G(s): numerator, highest power first")
    denominator: tuple | None = key("floats", "rational G(s): denominator")
    record: str | None = key("str", "a white-noise test: CSV with columns command, measured")
    record_fs_hz: float | None = key("float", "the record's rate", None, unit="Hz",
                                     check="positive")
    order: tuple = key("floats", "record fit: numerator and denominator degrees", (2.0, 2.0),
                       check="nonneg")
    delay_s: float = key("float", "a pure delay", 0.0, unit="s", check="nonneg")


@dataclass(frozen=True)
class DeviceSpec:
    """``[hybrid.device]``: the device of a drift partition (N, m, s)."""

    type: str = key("str", "the device model", "bouc-wen",
                    choices=("bouc-wen", "linear", "mr-damper"))
    file: str | None = key("str", "mr-damper: a device file (e.g. cli/mr-damper-1t.toml)")
    current_A: float = key("float", "mr-damper: the coil current, held", 0.0, unit="A",
                           check="nonneg")
    count: int | None = key("int", "mr-damper: dampers (default: the file's installation)",
                            None, check="positive")
    preset: str | None = key("str", "Bouc-Wen parameters", None, choices=("eq-4.13",))
    alpha_N_m: float | None = key("float", "Bouc-Wen alpha", None, unit="N/m")
    c_Ns_m: float | None = key("float", "viscous coefficient", None, unit="N*s/m",
                               check="nonneg")
    k_N_m: float | None = key("float", "stiffness", None, unit="N/m", check="nonneg")
    f0_N: float | None = key("float", "Bouc-Wen offset force", None, unit="N")
    n: float | None = key("float", "Bouc-Wen exponent", None, check="positive")
    gamma_1_mn: float | None = key("float", "Bouc-Wen gamma", None, unit="1/m^n")
    beta_1_mn: float | None = key("float", "Bouc-Wen beta", None, unit="1/m^n")
    A: float | None = key("float", "Bouc-Wen A", None, check="positive")


@dataclass(frozen=True)
class SensorsSpec:
    """``[hybrid.sensors]``: noise RMS by unit, DAQ bits and ranges, seed."""

    noise_m_s2: float = key("float", "accelerometer noise RMS", 0.0, unit="m/s^2",
                            check="nonneg")
    noise_N: float = key("float", "load cell noise RMS", 0.0, unit="N", check="nonneg")
    noise_m: float = key("float", "displacement noise RMS", 0.0, unit="m", check="nonneg")
    adc_bits: int | None = key("int", "DAQ resolution", None, check="positive")
    range_m_s2: float | None = key("float", "accelerometer range (+/-)", None, unit="m/s^2",
                                   check="positive")
    range_N: float | None = key("float", "load cell range (+/-)", None, unit="N",
                                check="positive")
    range_m: float | None = key("float", "displacement range (+/-)", None, unit="m",
                                check="positive")
    seed: int = key("int", "noise seed", 0, check="nonneg")


def _whole(values, where: str) -> tuple[int, int]:
    out = []
    for v in values:
        if not float(v).is_integer():
            raise InputError(f"{where} = {list(values)}: expected two whole degrees")
        out.append(int(v))
    if len(out) != 2:
        raise InputError(f"{where} = {list(values)}: expected [nb, na]")
    return out[0], out[1]


@dataclass(frozen=True)
class HybridJob:
    """A validated hybrid job: the model, the ground motion and the [hybrid] tables."""

    name: str
    path: Path
    model: Any
    ground: Any
    hybrid: HybridSpec
    transfer: TransferSpec
    device: DeviceSpec | None
    sensors: SensorsSpec
    rig: Any = None
    base: Path = Path(".")

    def options(self, *, controller: str | None = None, extra_delay_s: float | None = None):
        from shakerdesign.hybrid.design import HybridOptions

        h = self.hybrid
        itrf = None if h.itrf == "fit" else h.itrf
        return HybridOptions(
            fs=h.fs_hz, controller=controller or h.controller, itrf=itrf,
            itrf_order=_whole(h.itrf_order, "[hybrid].itrf_order"), band_hz=tuple(h.band_hz),
            extra_delay_s=h.delay_s if extra_delay_s is None else extra_delay_s)

    def partition(self):
        from shakerdesign.hybrid.substructure import drift_partition, table_partition

        h = self.hybrid
        if h.partition == "table":
            return table_partition(self.model, h.interface_floor, force_from=h.force_from,
                                   inertia_compensation=h.inertia_compensation)
        return drift_partition(self.model, h.interface_floor)

    def specimen(self, partition):
        from shakerdesign.hybrid.specimen import EQ_4_13, BoucWen, LinearDevice, TableSpecimen

        if partition.kind == "table":
            return TableSpecimen(partition.M_E, partition.C_E, partition.K_E,
                                 partition.experimental_floors, partition.force_from)
        d = self.device or DeviceSpec(preset="eq-4.13")
        if d.type == "mr-damper":
            return self._mr_damper(d)
        given = {f.name: getattr(d, f.name) for f in fields(d)
                 if f.name not in ("type", "preset", "file", "current_A", "count")
                 and getattr(d, f.name) is not None}
        if d.type == "linear":
            return LinearDevice(given.get("k_N_m", 0.0), given.get("c_Ns_m", 0.0))
        base = dict(EQ_4_13) if d.preset == "eq-4.13" else {}
        base.update(given)
        missing = [k for k in EQ_4_13 if k not in base]
        if missing:
            raise InputError(f"{self.path} [hybrid.device]: missing {', '.join(missing)} (or "
                             "preset = \"eq-4.13\")")
        return BoucWen(**base)

    def _mr_damper(self, d: DeviceSpec):
        from shakerdesign.core.data_path import expand
        from shakerdesign.device.mrdamper import load_device
        from shakerdesign.hybrid.specimen import MRDamperDevice

        if d.file is None:
            raise InputError(f"{self.path} [hybrid.device]: type = \"mr-damper\" needs file = "
                             "a device file (e.g. mr-damper-1t.toml)")
        path = expand(d.file)
        spec = load_device(path if path.is_absolute() else self.base / path)
        if d.current_A > spec.params.max_current_A:
            raise InputError(f"{self.path} [hybrid.device].current_A = {d.current_A:g}: above "
                             f"the damper's {spec.params.max_current_A:g} A")
        return MRDamperDevice(spec.params, d.current_A, d.count or spec.installation.count)

    def transfer_system(self):
        from shakerdesign.hybrid.transfer import (
            identify_transfer,
            preset_transfer,
            transfer_from_rational,
        )

        t = self.transfer
        where = f"{self.path} [hybrid.transfer]"
        if t.preset is not None:
            tr = preset_transfer(t.preset)
        elif t.numerator is not None or t.denominator is not None:
            if t.numerator is None or t.denominator is None or t.quantity is None:
                raise InputError(f"{where}: give numerator, denominator and quantity")
            tr = transfer_from_rational(t.numerator, t.denominator, t.quantity)
        elif t.record is not None:
            if t.quantity is None or t.record_fs_hz is None:
                raise InputError(f"{where}: a record needs quantity and record_fs_hz")
            from shakerdesign.core.data_path import expand

            path = expand(t.record)
            path = path if path.is_absolute() else self.base / path
            try:
                data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
            except (OSError, ValueError) as exc:
                raise InputError(f"{where}.record {path}: {exc}") from None
            if data.shape[1] != 2:
                raise InputError(f"{where}.record {path}: {data.shape[1]} columns; expected "
                                 "command, measured")
            tr = identify_transfer(data[:, 0], data[:, 1], t.record_fs_hz, t.quantity,
                                   order=_whole(t.order, f"{where}.order"),
                                   band_hz=tuple(self.hybrid.band_hz))
        else:
            raise InputError(f"{where}: give preset, numerator/denominator or record")
        return tr.with_delay(t.delay_s) if t.delay_s else tr

    def sensors_for(self, noise_factor: float = 1.0, seed: int | None = None, limit=None):
        from shakerdesign.hybrid.rehearsal import Sensors

        s = self.sensors
        noise = {"m/s^2": s.noise_m_s2, "N": s.noise_N, "m": s.noise_m}
        ranges = {u: r for u, r in (("m/s^2", s.range_m_s2), ("N", s.range_N),
                                    ("m", s.range_m)) if r is not None}
        sens = Sensors(noise, s.adc_bits, ranges, s.seed if seed is None else seed, limit)
        return sens.scaled(noise_factor)

    def ground_motion(self) -> tuple[np.ndarray, float, str]:
        """(m/s² samples, rate Hz, label) of the test's ground motion."""
        h = self.hybrid
        if h.sine_hz is not None:
            if h.sine_amplitude_m_s2 is None:
                raise InputError(f"{self.path} [hybrid]: sine_hz needs sine_amplitude_m_s2")
            fs = 100.0
            t = np.arange(int(round(h.sine_duration_s * fs))) / fs
            return (h.sine_amplitude_m_s2 * np.sin(2 * math.pi * h.sine_hz * t), fs,
                    f"sine {h.sine_hz:g} Hz, {h.sine_amplitude_m_s2:g} m/s^2")
        accel, fs, name = self.ground
        return accel * h.record_scale, fs, f"{name} x {h.record_scale:g}"


def hybrid_job_from_dict(raw: dict, base: Path = Path("."), where: str = "job") -> HybridJob:
    """A :class:`HybridJob` from a parsed TOML dict; errors name ``where`` and the entry.

    Examples
    --------
    >>> raw = {"model": {"builtin": "tower5"}, "hybrid": {"partition": "drift",
    ...        "interface_floor": 1, "fs_hz": 1000.0, "sine_hz": 0.52,
    ...        "sine_amplitude_m_s2": 5.0, "transfer": {"preset": "utm-servo"}}}
    >>> job = hybrid_job_from_dict(raw)
    >>> job.partition().reference
    'displacement'
    >>> hybrid_job_from_dict({**raw, "hybrid": {"fs_Hz": 100.0}})
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: job [hybrid].fs_Hz: unknown key; did you mean `fs_hz`?
    """
    from shakerdesign.jobs.job import build_load, build_model

    if not isinstance(raw, dict):
        raise InputError(f"{where}: expected TOML tables")
    for k in raw:
        if k not in TOP_LEVEL:
            raise InputError(f"{where}: unknown table [{k}]{_suggest(k, TOP_LEVEL)}")
    for t in ("model", "hybrid"):
        if t not in raw:
            raise InputError(f"{where}: missing [{t}] table")
    h = parse_table(HybridSpec, raw["hybrid"], "hybrid", where)
    model = build_model(parse_table(ModelSpec, raw["model"], "model", where), base,
                        f"{where} [model]")
    if h.interface_floor not in model.dofs:
        raise InputError(f"{where} [hybrid].interface_floor = {h.interface_floor}: not a floor "
                         f"of the model (floors {model.dofs[0]}..{model.dofs[-1]})")
    ground = None
    if "load" in raw:
        load = parse_table(LoadSpec, raw["load"], "load", where)
        if load.type != "ground":
            raise InputError(f"{where} [load].type = {load.type!r}: a hybrid test takes a "
                             "ground motion")
        built = build_load(load, base, f"{where} [load]", model)
        ground = (np.asarray(built.data[0], float), float(built.fs), built.name)
    elif h.sine_hz is None:
        raise InputError(f"{where}: missing [load] table (or [hybrid].sine_hz)")
    tr = parse_table(TransferSpec, h.transfer or {}, "hybrid.transfer", where)
    dev = (parse_table(DeviceSpec, h.device, "hybrid.device", where)
           if h.device is not None else None)
    sens = parse_table(SensorsSpec, h.sensors or {}, "hybrid.sensors", where)
    rig = None
    if "rig" in raw:
        from shakerdesign.export.rig import load_rig

        r = raw["rig"]
        if not isinstance(r, dict) or set(r) != {"file"}:
            raise InputError(f"{where} [rig]: expected only file = \"RIG.toml\"")
        path = Path(str(r["file"]))
        rig = load_rig(path if path.is_absolute() else base / path)
    name = raw.get("name", where)
    return HybridJob(str(name), Path(where), model, ground, replace(h), tr, dev, sens, rig,
                     Path(base))


def load_hybrid_job(path) -> HybridJob:
    """Read and validate a hybrid job file (TOML).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> text = '''[model]
    ... builtin = "tower5"
    ... [hybrid]
    ... partition = "drift"
    ... interface_floor = 1
    ... sine_hz = 0.52
    ... sine_amplitude_m_s2 = 5.0
    ... [hybrid.transfer]
    ... preset = "utm-servo"
    ... '''
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d) / "job.toml"
    ...     _ = p.write_text(text)
    ...     job = load_hybrid_job(p)
    >>> job.hybrid.fs_hz, job.transfer_system().name
    (1000.0, 'utm-servo')
    """
    from shakerdesign.core.readers import read_toml

    path = Path(path)
    return hybrid_job_from_dict(read_toml(path, "job file"), base=path.parent, where=str(path))
