"""The device test of the devices of :mod:`shakerdesign.device.files`: a TLD, a TLCD or the
TLMD on its floor, or the simple Bouc–Wen MR damper (Eqs. 4.10–4.16) between a floor and the
one below, in the job's building under the ground record or an exciter's command (the
pseudo-test), beside the building without the device under the same excitation.

The simulations are the conventional (monolithic) tests the hybrid studies compare with:
:func:`~shakerdesign.device.liquid.simulate_coupled` for the floor devices and
:func:`~shakerdesign.hybrid.device_tests.monolithic_drift_device` for the damper. Under a
command the ground is at rest and the command is a force on the exciter's floor (an HMD's
−m a_cmd, an LMS's −F); an ATMD's mass, on its spring, joins the structure as one more DOF.
The TLMD's two directions do not couple (:mod:`shakerdesign.device.tlmd`): the job's building
stands for both plan directions, each under the same excitation, x with the TMD, y with the
TLCD.

The device's own state goes with the response (the sloshing mass's or the column's
displacement, the wall's free-surface elevation, the damper's deformation and current), and a
response beyond the model's stated validity (:meth:`TLD.validity`, :meth:`TLCD.validity`,
:meth:`TMD.validity`) is flagged, never passed off as within it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.device.files import DeviceFile
from shakerdesign.device.testrun import DeviceExcitation, write_device_run
from shakerdesign.model.building import BuildingModel

#: what each kind is called in a message, and the controllers it takes
DEVICE_NAMES = {"tld": "tuned liquid damper (TLD)", "tlcd": "tuned liquid column damper (TLCD)",
                "tlmd": "tuned liquid mass damper (TLMD)",
                "bouc-wen": "simple Bouc-Wen MR damper"}
LIQUID = ("tld", "tlcd", "tlmd")
BOUC_WEN_CONTROLLERS = "passive:CURRENT_A (0-3 A), co, co:thesis or mhf:GAIN_N_PER_M"
SUBSTEPS = 4


def choose_device_controller(kind: str, controller: str | None, table: dict):
    """The ch. 4 controller (:class:`~shakerdesign.device.semiactive.ControllerChoice`) of a
    Bouc–Wen damper, or None for a passive liquid device; a controller the device cannot take
    is refused naming the device and what it takes.

    Parameters
    ----------
    kind : str
        The device file's kind (:func:`~shakerdesign.device.files.device_kind`).
    controller : str or None
        The controller asked for; None: the device's own (the damper's file current).
    table : dict
        The device file's table (``current_A`` of a Bouc–Wen damper).

    Returns
    -------
    ControllerChoice or None

    Examples
    --------
    >>> choose_device_controller("tld", "none", {}) is None
    True
    >>> choose_device_controller("tlcd", "co", {})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: `controller` 'co': a tuned liquid column damper ...
    >>> choose_device_controller("bouc-wen", None, {"current_A": 1.0}).label
    'passive 1 A'
    """
    from shakerdesign.device.semiactive import parse_semiactive

    if kind in LIQUID:
        if controller in (None, "none", "passive"):
            return None
        raise InputError(f"`controller` {controller!r}: a {DEVICE_NAMES[kind]} is passive and "
                         "takes no controller; expected none")
    if controller is None:
        controller = f"passive:{float(table.get('current_A', 0.0)):g}"
    kind_text = str(controller).partition(":")[0]
    if str(controller).lower().endswith(".toml") or kind_text not in ("passive", "co", "mhf"):
        raise InputError(f"`controller` {controller!r}: the {DEVICE_NAMES[kind]} takes "
                         f"{BOUC_WEN_CONTROLLERS}")
    return parse_semiactive(controller)


def structure_under(model: BuildingModel, exciter) -> tuple:
    """``(M, C, K), pattern``: the structure the pseudo-test drives and the force its command
    puts on each DOF (N per unit command); ``pattern`` None without an exciter (the ground
    moves). A moving mass on a spring (ATMD) is one more DOF; a free one (LMS, HMD) only
    passes the command's force to its floor.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> m = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> (M, C, K), p = structure_under(m.with_damping(0.01 * m.K), sd.HMD(50.0, 2))
    >>> M.shape, p.tolist()
    ((2, 2), [0.0, -50.0])
    """
    M, C, K = (np.asarray(a, float) for a in (model.M, model.C, model.K))
    if exciter is None:
        return (M, C, K), None
    n = model.n_dofs
    f = model.index(exciter.floor)
    k_t, c_t, b_floor, b_dev = exciter.device_matrices()
    if k_t == 0 and c_t == 0:
        p = np.zeros(n)
        p[f] = b_floor
        return (M, C, K), p
    e = np.zeros(n + 1)
    e[f], e[n] = -1.0, 1.0
    pad = [(0, 1), (0, 1)]
    Ma = np.pad(M, pad)
    Ma[n, n] = exciter.mass_kg
    Ka, Ca = np.pad(K, pad) + k_t * np.outer(e, e), np.pad(C, pad) + c_t * np.outer(e, e)
    p = np.zeros(n + 1)
    p[f], p[n] = b_floor, b_dev
    return (Ma, Ca, Ka), p


def check_controller(choice, model: BuildingModel, exciter, floor: int | None) -> None:
    """Refuse, before any work, a damper controller the structure cannot take (the printed
    K_c of ``co:thesis`` on another model than the five-story tower).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> from shakerdesign.device.semiactive import parse_semiactive
    >>> m = sd.shear_building([1000.0], [1e6])
    >>> check_controller(parse_semiactive("co:thesis"), m.with_damping(0.01 * m.K), None, 1)
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: `controller` co:thesis: the printed K_c has 10 states; ...
    """
    from shakerdesign.device.semiactive import make_semiactive

    if choice is None:
        return
    (M, C, K), _ = structure_under(model, exciter)
    row = model.index(1 if floor is None else floor)
    h = np.zeros(M.shape[0])
    h[row] = -1.0
    if row > 0:
        h[row - 1] = 1.0
    make_semiactive(choice, M, C, K, h)


@dataclass
class DirectionRun:
    """One direction of a device test: the building's floors with and without the device
    (displacement relative to the ground, m; absolute acceleration, m/s²; each (floors, N)),
    the device's force on its floor (N), its own state (name -> (unit, (N,) array)), the
    current (A) of a damper, and the model's validity."""

    label: str
    controller: str
    displacement: np.ndarray
    acceleration: np.ndarray
    bare_displacement: np.ndarray
    bare_acceleration: np.ndarray
    force_N: np.ndarray
    state: dict
    validity: dict
    current_A: np.ndarray | None = None
    device: dict = field(default_factory=dict)

    def indices(self, row: int) -> dict:
        """J_disp (the device floor's peak displacement with / without) and J_acc (the peak
        absolute acceleration over all floors with / without), Figs. 3.37–3.40."""
        peak = lambda a: float(np.max(np.abs(a)))  # noqa: E731
        return {"J_disp": peak(self.displacement[row]) / peak(self.bare_displacement[row]),
                "J_acc": peak(self.acceleration) / peak(self.bare_acceleration)}


def _liquid_run(label, dev, structure, load, fs, row) -> DirectionRun:
    from shakerdesign.device.liquid import simulate_coupled
    from shakerdesign.device.tld import TLD

    M, C, K = structure
    conv = simulate_coupled(M, C, K, load, fs, device=dev, floor_index=row, substeps=SUBSTEPS)
    bare = simulate_coupled(M, C, K, load, fs)
    u = np.asarray(conv.device_u)
    if isinstance(dev, TLD):
        # the first sloshing mode's surface η0 sin(πx/L) moves the water's centre of mass by
        # 2 η0 L / (π² h): the NSD mass's u (Yu et al.) is that centre's displacement
        state = {"sloshing_displacement": ("m", u),
                 "wall_free_surface": ("m", math.pi ** 2 * dev.depth_m * u
                                       / (2 * dev.length_m))}
    elif hasattr(dev, "head_loss"):
        state = {"column_displacement": ("m", u)}
    else:
        state = {"mass_displacement": ("m", u)}
    return DirectionRun(label, "none", conv.displacement, conv.acceleration,
                        bare.displacement, bare.acceleration, np.asarray(conv.device_force),
                        state, dict(conv.validity or {}), device=dev.describe())


def _damper_run(choice, structure, load, fs, row) -> DirectionRun:
    from shakerdesign.device.boucwen import CURRENT_RANGE_A, EQ_4_13, BoucWen
    from shakerdesign.device.liquid import simulate_coupled
    from shakerdesign.hybrid.device_tests import monolithic_drift_device

    M, C, K = structure
    mono = monolithic_drift_device(structure, row, choice, load, fs, SUBSTEPS,
                                   BoucWen.eq_4_13())
    bare = simulate_coupled(M, C, K, load, fs)
    cur = np.asarray(mono.current)
    lo, hi = CURRENT_RANGE_A
    val = {"measure": "current", "value_A": float(np.max(cur)), "limit_A": [lo, hi],
           "within": bool(lo <= np.min(cur) and np.max(cur) <= hi)}
    return DirectionRun("", choice.label, mono.displacement, mono.acceleration,
                        bare.displacement, bare.acceleration, mono.force,
                        {"deformation": ("m", mono.reference)}, val, cur,
                        {"type": "bouc-wen", "preset": "eq-4.13", **EQ_4_13})


def run_file_device_test(device_file: DeviceFile, model: BuildingModel, controller: str | None,
                         excitation: DeviceExcitation, *, floor: int | None = None,
                         progress: Progress | None = None) -> FileDeviceTest:
    """The device of ``device_file`` in ``model`` on ``floor`` under ``excitation``, beside the
    building alone (see the module doc).

    Parameters
    ----------
    device_file : DeviceFile
        From :func:`~shakerdesign.device.files.load_any_device` (not an MR-damper file: that
        is :func:`~shakerdesign.device.testrun.run_device_test`'s).
    model : BuildingModel
        The building.
    controller : str or None
        ``none`` for a liquid device; the damper's ch. 4 controller
        (:func:`choose_device_controller`).
    excitation : DeviceExcitation
        The ground record, or an exciter's command and the exciter.
    floor : int, optional
        The device's floor (the top floor for a liquid device, 1 for the damper, which acts
        between it and the floor below, or the ground).
    progress : Progress, optional
        A line before the simulation. None: silent.

    Returns
    -------
    FileDeviceTest

    Examples
    --------
    A 2 % TMD-like TLCD on a one-storey frame shaken at its 1.23 Hz:

    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> from shakerdesign.device.files import DeviceFile
    >>> from shakerdesign.device.tlcd import TLCD
    >>> frame = sd.BuildingModel([[169.7]], [[9914.3]], [[14.6]])
    >>> tlcd = DeviceFile("tlcd", TLCD(0.3285, 0.2628, 0.01218, 5.0), {}, "")
    >>> g = 0.02 * np.sin(2 * np.pi * 1.23 * np.arange(1000) / 100.0)
    >>> r = run_file_device_test(tlcd, frame, None, DeviceExcitation(g, 100.0))
    >>> bool(r.runs[0].indices(0)["J_disp"] < 0.7), r.flags
    (True, [])
    """
    kind = device_file.kind
    if kind not in DEVICE_NAMES:
        raise InputError(f"{device_file.path}: not a device of {', '.join(DEVICE_NAMES)}")
    choice = choose_device_controller(kind, controller, device_file.table)
    floor = (model.dofs[-1] if kind in LIQUID else 1) if floor is None else floor
    row = model.index(floor)
    structure, pattern = structure_under(model, excitation.exciter)
    from shakerdesign.device.liquid import ForcedExcitation

    samples = np.asarray(excitation.samples, float)
    load: np.ndarray | ForcedExcitation = (samples if pattern is None
                                           else ForcedExcitation(samples, pattern))
    progress = as_progress(progress)
    progress.note(f"simulating {np.size(excitation.samples)} samples ...")
    dev = device_file.device
    fs = excitation.fs
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging run is refused below
        if kind == "tlmd":
            runs = [_liquid_run("x", dev.x, structure, load, fs, row),
                    _liquid_run("y", dev.y, structure, load, fs, row)]
        elif kind in LIQUID:
            runs = [_liquid_run("", dev, structure, load, fs, row)]
        else:
            runs = [_damper_run(choice, structure, load, fs, row)]
    n = model.n_dofs
    for r in runs:
        for key in ("displacement", "acceleration", "bare_displacement", "bare_acceleration"):
            setattr(r, key, getattr(r, key)[:n])  # an ATMD's own DOF is not a floor
        if not (np.all(np.isfinite(r.acceleration)) and np.all(np.isfinite(r.force_N))):
            raise InputError(f"{device_file.path}: the simulated response is not finite at "
                             f"{fs:g} Hz; check the device's parameters")
    return FileDeviceTest(kind, runs, list(model.dofs), floor, excitation.fs, excitation.t0,
                          {"device_file": device_file.path})


def _flag(run: DirectionRun) -> str | None:
    v = run.validity
    if not v or v.get("within", True):
        return None
    value = v.get("value_m", v.get("value"))
    limit = v.get("limit_m", v.get("limit"))
    where = f"{run.label}: " if run.label else ""
    unit = " m" if "value_m" in v else ""
    return (f"{where}{v['measure']} {value:.3g}{unit} is beyond the model's validity "
            f"({limit:.3g}{unit}): the response there is extrapolated")


@dataclass
class FileDeviceTest:
    """A device test of a device file's TLD, TLCD, TLMD or Bouc–Wen damper: one
    :class:`DirectionRun` per direction (two for the TLMD), the floors, the device's floor."""

    kind: str
    runs: list
    floors: list
    floor: int
    fs: float
    t0: float
    info: dict = field(default_factory=dict)

    @property
    def flags(self) -> list[str]:
        """One line per direction whose response left the model's stated validity."""
        return [f for f in (_flag(r) for r in self.runs) if f]

    def columns(self) -> dict:
        """Column name -> (unit, what it is, controlled values): ``FLOOR:QUANTITY`` with and
        without the device, then the device's force and state (prefixed by the direction of a
        TLMD)."""
        from shakerdesign.model.plant import QUANTITY_UNITS, channel_name, describe_quantity

        out: dict = {}
        for r in self.runs:
            pre = f"{r.label}:" if r.label else ""
            for q in ("displacement", "acceleration"):
                unit = QUANTITY_UNITS[q]
                for i, f in enumerate(self.floors):
                    ch = f"{pre}{channel_name(f, q)}"
                    out[ch] = (unit, f"floor {f} {describe_quantity(q)}, with the device",
                               getattr(r, q)[i])
                    out[f"{ch} uncontrolled"] = (unit, f"floor {f} {describe_quantity(q)}, "
                                                 "without the device",
                                                 getattr(r, f"bare_{q}")[i])
            out[f"{pre}device:force"] = ("N", f"the device's force on floor {self.floor}",
                                         r.force_N)
            for name, (unit, values) in r.state.items():
                out[f"{pre}device:{name}"] = (unit, STATE_DOC[name], values)
            if r.current_A is not None:
                out[f"{pre}device:current"] = ("A", "current the damper follows", r.current_A)
        return out

    def to_dict(self) -> dict:
        from shakerdesign.model.plant import frames

        row = self.floors.index(self.floor)
        per = {}
        for r in self.runs:
            per[r.label] = {
                "controller": r.controller, "device": r.device, "indices": r.indices(row),
                "validity": r.validity,
                **{k: {str(f): float(np.max(np.abs(v[i]))) for i, f in enumerate(self.floors)}
                   for k, v in (("peak_displacement_m", r.displacement),
                                ("peak_acceleration_m_s2", r.acceleration),
                                ("uncontrolled_peak_displacement_m", r.bare_displacement),
                                ("uncontrolled_peak_acceleration_m_s2", r.bare_acceleration))},
                "peak_device_force_N": float(np.max(np.abs(r.force_N))),
                "peak_device_state": {k: {"unit": u, "value": float(np.max(np.abs(v)))}
                                      for k, (u, v) in r.state.items()}}
            if r.current_A is not None:
                per[r.label]["mean_current_A"] = float(np.mean(r.current_A))
        body = per[""] if list(per) == [""] else {"directions": per}
        return {**self.info, "device_kind": self.kind, "device_floor": self.floor,
                "fs_hz": self.fs, "t0_s": self.t0, "frames": frames(),
                "columns": {k: {"unit": u, "what": w} for k, (u, w, _) in
                            self.columns().items()},
                "indices_definition": {
                    "J_disp": f"peak |{self.floor}:displacement| with the device / without",
                    "J_acc": "peak absolute acceleration over all floors with the device / "
                             "without"},
                **body, "flags": self.flags}

    def save(self, out_dir, *, force: bool = False) -> list[Path]:
        """summary.json, response.csv (``NAME [UNIT]`` columns) and device_test.png, staged
        and swapped in as ``out_dir`` complete (``testrun.write_device_run``)."""
        cols = self.columns()
        n = len(next(iter(cols.values()))[2])
        table = {"time [s]": self.t0 + np.arange(n) / self.fs}
        table.update({f"{k} [{u}]": v for k, (u, _, v) in cols.items()})
        return write_device_run(out_dir, force, table, self.to_dict(),
                                lambda path: file_device_figure(self, path))


STATE_DOC = {"sloshing_displacement": "the NSD sloshing mass's displacement relative to the "
                                      "tank (Yu et al. 1999)",
             "wall_free_surface": "free-surface elevation at the tank wall (first sloshing "
                                  "mode, linear)",
             "column_displacement": "the liquid's displacement along the column (each "
                                    "vertical free surface rises or falls by it)",
             "mass_displacement": "the tuned mass's displacement relative to its floor",
             "deformation": "the damper's deformation (its floor relative to the one below)"}


def file_device_figure(result: FileDeviceTest, path) -> Path:
    """Per direction: the device floor's displacement with and without the device, the peak
    acceleration by floor, the device's state (with its validity limit) and its force."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = result.runs
    fig, axes = plt.subplots(2 * len(runs), 2, figsize=(11, 6.5 * len(runs)), squeeze=False)
    row = result.floors.index(result.floor)
    floors = np.array(result.floors)
    for k, r in enumerate(runs):
        n = r.force_N.size
        t = result.t0 + np.arange(n) / result.fs
        pre = f"{r.label}: " if r.label else ""
        j = r.indices(row)
        ax = axes[2 * k, 0]
        ax.plot(t, r.bare_displacement[row] * 1e3, color="0.5", lw=0.8, label="no device")
        ax.plot(t, r.displacement[row] * 1e3, color="tab:blue", lw=0.8, label="with the device")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{result.floor}:displacement, relative to the ground [mm]")
        ax.set_title(f"{pre}J_disp = {j['J_disp']:.3f}")
        ax.legend(fontsize=8)
        ax = axes[2 * k, 1]
        pu = np.max(np.abs(r.bare_acceleration), axis=1)
        pc = np.max(np.abs(r.acceleration), axis=1)
        ax.barh(floors - 0.2, pu, height=0.4, color="0.6", label="no device")
        ax.barh(floors + 0.2, pc, height=0.4, color="tab:blue", label="with the device")
        ax.set_yticks(floors)
        ax.set_ylabel("floor")
        ax.set_xlabel("peak absolute acceleration [m/s²]")
        ax.set_title(f"{pre}J_acc = {j['J_acc']:.3f}")
        ax.legend(fontsize=8)
        ax = axes[2 * k + 1, 0]
        for name, (_, values) in r.state.items():
            ax.plot(t, values * 1e3, lw=0.8, label=name.replace("_", " "))
        limit = r.validity.get("limit_m")
        if limit is not None:
            for s in (-1, 1):
                ax.axhline(s * limit * 1e3, color="tab:red", lw=0.6, ls="--")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("device state [mm]")
        ax.set_title(f"{pre}within the model's validity: {r.validity.get('within', True)}")
        ax.legend(fontsize=8)
        ax = axes[2 * k + 1, 1]
        if r.current_A is not None:
            ax.plot(r.state["deformation"][1] * 1e3, r.force_N / 1e3, lw=0.5)
            ax.set_xlabel(f"damper deformation (floor {result.floor}) [mm]")
            ax.set_ylabel("damper force [kN]")
        else:
            ax.plot(t, r.force_N, lw=0.6)
            ax.set_xlabel("time [s]")
            ax.set_ylabel(f"device force on floor {result.floor} [N]")
    for a in axes.flat:
        a.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90, format="png")
    plt.close(fig)
    return path
