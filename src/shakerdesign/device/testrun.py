"""One device test: the building with the dampers and one controller under one excitation
(the ground motion itself, or a pseudo-test command played through the exciter), against the
same building without dampers under the same excitation."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.core.readers import read_toml
from shakerdesign.device.controllers import (
    Passive,
    controller_settings,
    make_controller,
    parse_controller,
)
from shakerdesign.device.mrdamper import DeviceSpec
from shakerdesign.device.nonlinear import DeviceResponse, DeviceSimulator, Sensors, indices
from shakerdesign.model.building import BuildingModel


@dataclass
class ControllerChoice:
    """A controller kind, its passive current, and the settings (defaults ← device file ←
    controller file)."""

    kind: str
    current_A: float | None
    settings: dict
    source: str = ""

    @property
    def label(self) -> str:
        return f"passive {self.current_A:.2f} A" if self.kind == "passive" else self.kind.upper()


def choose_controller(controller: str, device: DeviceSpec) -> ControllerChoice:
    """``passive:1.0``, ``co``, ``lyap``, ``meda``, ``snc``, or a controller TOML file with
    ``type = "co"`` (``current_A`` for passive) and tables overriding the settings."""
    text = str(controller)
    if text.lower().endswith(".toml"):
        path = Path(text)
        raw = read_toml(path, "controller file")
        kind = raw.get("type")
        if not isinstance(kind, str):
            raise InputError(f"{path}: missing type = \"passive\" | \"co\" | \"lyap\" | "
                             "\"meda\" | \"snc\"")
        if kind.lower() == "passive":
            if "current_A" not in raw:
                raise InputError(f"{path}: a passive controller needs current_A (A)")
            kind_spec = f"passive:{raw['current_A']}"
        else:
            kind_spec = kind
        try:
            kind, current = parse_controller(kind_spec)
        except InputError as exc:
            raise InputError(f"{path}: type: {exc}") from None
        settings = controller_settings(device, raw, where=str(path))
        return ControllerChoice(kind, current, settings, str(path))
    kind, current = parse_controller(text)
    if kind == "passive":  # refused now, before any work or progress line
        Passive(float(current or 0.0), device.params.max_current_A)
    return ControllerChoice(kind, current, controller_settings(device), "")


@dataclass
class DeviceTestResult:
    """The controlled and uncontrolled responses and the two indices (Figs. 3.37–3.40)."""

    controlled: DeviceResponse
    uncontrolled: DeviceResponse
    indices: dict
    floors: list
    damper_floor: int
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {**self.info, "indices": self.indices,
                "indices_definition": {
                    "J_disp": f"peak |displacement:{self.damper_floor}| with dampers / without",
                    "J_acc": "peak |absolute acceleration| over all floors with dampers / "
                             "without"},
                "controlled": self.controlled.to_dict(self.floors),
                "uncontrolled": self.uncontrolled.to_dict(self.floors)}

    def save(self, out_dir, *, force: bool = False) -> list[Path]:
        """summary.json, response.csv and device_test.png, written into a staging folder and
        swapped in as ``out_dir`` complete (:mod:`shakerdesign.export.folders`); a folder
        holding another test without ``force``, or other files, is refused, nothing written."""
        c, u = self.controlled, self.uncontrolled
        # FLOOR:QUANTITY [UNIT] columns, the frame in the quantity's name (the spellings every
        # channel reader takes): displacement relative to the ground, absolute acceleration, as
        # the floors move under the ground motion
        cols = {"time [s]": c.time}
        for name in [f"displacement:{self.damper_floor}"] + [f"acceleration:{f}"
                                                             for f in self.floors]:
            q, fl = name.split(":")
            label = (f"{fl}:relative_displacement" if q == "displacement"
                     else f"{fl}:absolute_acceleration")
            unit = "m" if q == "displacement" else "m/s^2"
            cols[f"{label} [{unit}]"] = c.outputs[name]
            cols[f"{label} (uncontrolled) [{unit}]"] = u.outputs[name]
        cols["damper_force [N]"] = c.force_N
        cols["current [A]"] = c.current_A
        cols["current_command [A]"] = c.command_A
        return write_device_run(out_dir, force, cols, self.to_dict(),
                                lambda path: device_test_figure(self, path))


def write_device_run(out_dir, force: bool, columns: dict, summary: dict, draw) -> list[Path]:
    """A device test's folder, staged and swapped in as ``out_dir`` complete
    (:mod:`shakerdesign.export.folders`).

    Parameters
    ----------
    out_dir : path
        The run folder.
    force : bool
        Replace what an earlier run wrote there.
    columns : dict of str to ndarray
        ``response.csv``'s columns in order, each named ``NAME [UNIT]``.
    summary : dict
        ``summary.json`` (non-finite numbers written as null).
    draw : callable
        ``draw(path)`` writes ``device_test.png``.

    Returns
    -------
    list of Path
        ``response.csv``, ``device_test.png`` and ``summary.json`` in ``out_dir``.
    """
    from shakerdesign.export.atomic import write_text_atomic
    from shakerdesign.export.folders import staged

    out = Path(out_dir)
    with staged(out, force) as stage:
        np.savetxt(stage / "response.csv", np.column_stack(list(columns.values())),
                   delimiter=",", header=",".join(columns), comments="", fmt="%.9g")
        draw(stage / "device_test.png")
        write_text_atomic(stage / "summary.json",
                          json.dumps(jsonable(summary, finite_only=True), indent=2))
    return [out / "response.csv", out / "device_test.png", out / "summary.json"]


@dataclass(frozen=True)
class DeviceExcitation:
    """What a device test is driven by: ground acceleration, or with ``exciter`` its command.

    Attributes
    ----------
    samples : ndarray, shape (N,)
        Ground acceleration (no exciter) or the exciter's command, m/s².
    fs : float
        Sample rate, Hz.
    exciter : HMD, optional
        Plays ``samples`` (the pseudo-test); the building then stands on a fixed ground.
    t0 : float
        Time of the first sample, s.
    """

    samples: np.ndarray
    fs: float
    exciter: Any = None
    t0: float = 0.0


def run_device_test(model: BuildingModel, device: DeviceSpec, choice: ControllerChoice,
                    excitation: DeviceExcitation, *, sensors: Sensors | None = None,
                    info: dict | None = None,
                    progress: Progress | None = None) -> DeviceTestResult:
    """The dampers with the chosen controller under ``excitation`` (the ground motion, or a
    command its exciter plays), and the bare building under the same.

    Parameters
    ----------
    model, device : BuildingModel, DeviceSpec
        The building and the dampers installed in it.
    choice : ControllerChoice
        From :func:`choose_controller`.
    excitation : DeviceExcitation
        The samples, their rate and first time, and the exciter that plays them (if any).
    sensors : Sensors, optional
        Sensor noise and driver lag (default: the controller settings' ``[sensors]``).
    info : dict, optional
        Provenance stored with the result.
    progress : Progress, optional
        A line before the SNC network's training and before the simulation. None: silent.

    Returns
    -------
    DeviceTestResult
    """
    excitation_samples, fs = excitation.samples, excitation.fs
    exciter, t0 = excitation.exciter, excitation.t0
    from shakerdesign.device.fidelity import train_snc

    progress = as_progress(progress)
    sensors = sensors or Sensors(**choice.settings["sensors"])
    sim = DeviceSimulator(model, device.params, device.installation, exciter, fs)
    trainer = None
    if choice.kind == "snc":
        progress.note("training the SNC network on the model ...")
        ground = sim if exciter is None else DeviceSimulator(model, device.params,
                                                             device.installation, None, fs)
        trainer = train_snc(ground, choice.settings)
    ctrl = make_controller(choice.kind, device, model, fs, current_A=choice.current_A,
                           settings=choice.settings, trainer=trainer)
    progress.note(f"simulating {excitation_samples.size} samples ...")
    bare = sim.run(excitation_samples, None, t0=t0, label="no dampers")
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging run is refused below
        resp = sim.run(excitation_samples, ctrl, sensors=sensors, t0=t0, label=choice.label)
    floor = device.installation.floor
    j = indices(resp, bare, floor, model.dofs)
    if not (all(np.isfinite(v) for v in j.values() if isinstance(v, (int, float)))
            and np.all(np.isfinite(resp.force_N))):
        raise InputError(
            f"{device.installation.count} damper(s) on floor {floor}: the simulated response "
            f"is not finite at {fs:g} Hz (the dampers' force overwhelms the building's "
            "integration step); check `installation.count` and the damper parameters")
    meta = {"controller": {"kind": choice.kind, "current_A": choice.current_A,
                           "file": choice.source or None, "settings": choice.settings},
            "device": device.to_dict(), "sensors": sensors.__dict__, **(info or {})}
    return DeviceTestResult(resp, bare, j, list(model.dofs), floor, meta)


def device_test_figure(result: DeviceTestResult, path) -> Path:
    """Floor-1 displacement with and without dampers (and the difference), peak acceleration
    by floor, the dampers' force–displacement loop, and the current."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c, u = result.controlled, result.uncontrolled
    fl = result.damper_floor
    t = c.time
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    ax = axes[0, 0]
    ax.plot(t, u.outputs[f"displacement:{fl}"] * 1e3, color="0.5", lw=0.8, label="no dampers")
    ax.plot(t, c.outputs[f"displacement:{fl}"] * 1e3, color="tab:blue", lw=0.8,
            label=c.label)
    ax.plot(t, (c.outputs[f"displacement:{fl}"] - u.outputs[f"displacement:{fl}"]) * 1e3,
            color="tab:red", lw=0.6, alpha=0.7, label="difference")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"floor {fl} displacement [mm]")
    ax.set_title(f"J_disp = {result.indices['J_disp']:.3f}")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    floors = result.floors
    pc = [c.peak(f"acceleration:{f}") for f in floors]
    pu = [u.peak(f"acceleration:{f}") for f in floors]
    ax.barh(np.array(floors) - 0.2, pu, height=0.4, color="0.6", label="no dampers")
    ax.barh(np.array(floors) + 0.2, pc, height=0.4, color="tab:blue", label=c.label)
    ax.plot(np.array(pc) - np.array(pu), floors, "r.-", label="difference")
    ax.set_yticks(floors)
    ax.set_ylabel("floor")
    ax.set_xlabel("peak absolute acceleration [m/s²]")
    ax.set_title(f"J_acc = {result.indices['J_acc']:.3f}")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    ax.plot(c.outputs[f"displacement:{fl}"] * 1e3, c.force_N / 1e3, lw=0.5)
    ax.set_xlabel(f"damper displacement (floor {fl} − ground) [mm]")
    ax.set_ylabel("total damper force on the floor [kN]")
    ax = axes[1, 1]
    ax.plot(t, c.command_A, color="0.6", lw=0.5, label="commanded")
    ax.plot(t, c.current_A, color="tab:green", lw=0.8, label="delivered")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("current [A]")
    ax.legend(fontsize=8)
    for a in axes.flat:
        a.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)
    return path
