"""The device test (thesis §3.3): MR dampers under the true earthquake and under the
pseudo-earthquake, and whether the pseudo-test tells the truth about them.

For each record the pseudo-test command is designed on the bare building (the thesis's target,
the 5th-floor acceleration; the dampers' own input, the 1st-floor drift; or both by weighted
least squares, Eqs. 3.21–3.22), the record is scaled
so that every command stays within the HMD's rig profile (the commands are linear in the record,
so one design gives the largest fitting scale), and the same scaled record drives the true
earthquake. Every case is scored by the thesis's two indices (Figs. 3.37–3.40): the peak
1st-floor displacement and the peak acceleration over all floors, each over the uncontrolled
building's under the same excitation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shakerdesign.core.data_path import data_file
from shakerdesign.core.errors import InputError
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.device.controllers import controller_settings, make_controller
from shakerdesign.device.mrdamper import DeviceSpec
from shakerdesign.device.nonlinear import DeviceResponse, DeviceSimulator, Sensors, indices
from shakerdesign.loads.groundmotion import GroundMotion, kanai_tajimi, read_record
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.exciters import HMD

RECORD_FILES = {
    "El Centro": "elcentro_1940_ns.txt",
    "Hachinohe": "hachinohe_1968_ns.txt",
    "Kobe": "kobe_1995_ns.txt",
    "Northridge": "northridge_1994_ns.txt",
}
KANAI_TAJIMI_NAME, KANAI_TAJIMI_DURATION_S, KANAI_TAJIMI_SEED = "Kanai-Tajimi", 40.0, 17
# Pseudo-test targets: the thesis's, the dampers' own input (the 1st-floor drift; its velocity
# follows), and both at once in the weighted least-squares sense (each weighted by 1 / its peak²
# under the record, so that neither unit dominates).
TARGETS = {"5th-floor acceleration": "5:acceleration", "1st-floor drift": "1:displacement",
           "drift + 5th-floor acceleration": ("1:displacement", "5:acceleration")}
# The study's cases: (label, kind, current). "none" = no dampers (the normaliser).
CASES = (("none", "none", None), ("passive 0.0 A", "passive", 0.0),
         ("passive 1.0 A", "passive", 1.0), ("passive 3.0 A", "passive", 3.0),
         ("CO", "co", None), ("LYAP", "lyap", None), ("MEDA", "meda", None),
         ("SNC", "snc", None))
# Ranked in the fidelity table: passive-off, passive-optimal (1.0 A, §3.3.7) and the four
# algorithms.
RANKED = ("passive 0.0 A", "passive 1.0 A", "CO", "LYAP", "MEDA", "SNC")


@dataclass(frozen=True)
class PseudoTestDesign:
    """How the pseudo-test commands are shaped, and the rig profile they must fit.

    Attributes
    ----------
    band_limit_hz, bands, envelope_s
        A design job's ``[design]`` band limit, band-stop and envelope (thesis Eqs. 3.5–3.7).
    rig : RigProfile
        The HMD's rig profile: every command fits its stroke and acceleration limits.
    """

    band_limit_hz: Any
    bands: Any
    envelope_s: tuple[float, float]
    rig: Any

    @classmethod
    def from_job(cls, job=None) -> PseudoTestDesign:
        """The shaping and the rig of a design job (a :class:`~shakerdesign.jobs.job.Job`);
        default: the embedded demo job (:func:`shakerdesign.demo_job`: the tower's 1.5 t HMD
        on floor 5, 0.15-8 Hz, no notches, envelope 2/5 s, within the shipped HMD profile).

        Examples
        --------
        >>> d = PseudoTestDesign.from_job()
        >>> d.envelope_s, d.rig.name
        ((2.0, 5.0), 'tower5-hmd')
        """
        if job is None:
            from shakerdesign.jobs.job import demo_job

            job = demo_job()
        if job.rig is None:
            raise InputError(f"{job.name}: the pseudo-test needs the job's [rig] (the HMD's "
                             "stroke and acceleration limits)")
        band = None if job.band_limit_hz is None else tuple(job.band_limit_hz)
        return cls(band, job.bands, tuple(job.envelope_s), job.rig)


@dataclass
class PseudoCommand:
    """An HMD acceleration command (m/s²) designed on the bare building for one record."""

    target: str
    command: np.ndarray
    fs: float
    preroll_s: float
    stroke_peak_m: float
    accel_peak_m_s2: float

    def scaled(self, factor: float) -> PseudoCommand:
        return PseudoCommand(self.target, self.command * factor, self.fs, self.preroll_s,
                             self.stroke_peak_m * factor, self.accel_peak_m_s2 * factor)


def design_pseudo_command(model: BuildingModel, exciter: HMD, record: GroundMotion, targets,
                          weights=None, design: PseudoTestDesign | None = None
                          ) -> PseudoCommand:
    """The command for ``exciter`` that reproduces ``targets`` of the bare ``model`` under
    ``record`` (inverse transfer function, Eqs. 3.21–3.22).

    Parameters
    ----------
    model : BuildingModel
        The bare building the command is designed on.
    exciter : HMD
        The exciter that plays it.
    record : GroundMotion
        The earthquake whose response is the target.
    targets : str or sequence of str
        One output, or several in the weighted least-squares sense.
    weights : sequence of float, optional
        The targets' weights (several targets).
    design : PseudoTestDesign, optional
        The command's shaping (default :meth:`PseudoTestDesign.from_job`).

    Returns
    -------
    PseudoCommand
    """
    from shakerdesign.pipeline.run import run_design

    design = PseudoTestDesign.from_job() if design is None else design
    targets = [targets] if isinstance(targets, str) else list(targets)
    run = run_design(model, exciter, record, targets, weights=weights, bands=design.bands,
                     band_limit_hz=design.band_limit_hz, envelope_s=design.envelope_s)
    act = run.actuator_summary()
    return PseudoCommand("+".join(targets), run.design.command.copy(), run.design.fs,
                         run.design.preroll_s, act["stroke_peak_m"],
                         act["device_acceleration_peak_m_s2"])


def thesis_records() -> dict[str, GroundMotion]:
    """The four historical records (m/s², from the shared data) and the seeded Kanai–Tajimi
    artificial one (§3.3.4), unscaled."""
    out = {}
    for name, fname in RECORD_FILES.items():
        path = data_file("ground_motions", fname)
        if not path.exists():
            raise InputError(f"{path}: ground-motion record not found (set SHAKERDESIGN_DATA)")
        out[name] = read_record(path, dt=0.01, unit="cm/s^2", name=name)
    out[KANAI_TAJIMI_NAME] = kanai_tajimi(KANAI_TAJIMI_DURATION_S, 100.0, seed=KANAI_TAJIMI_SEED,
                                          name=KANAI_TAJIMI_NAME)
    return out


def target_weights(model: BuildingModel, record: GroundMotion, targets) -> list | None:
    """1 / peak² of each target of the bare building under ``record`` (None for one target):
    the normalised weights of a least-squares design over outputs of different units."""
    if isinstance(targets, str):
        return None
    from shakerdesign.model.plant import building_plant, parse_output

    names = [f"{q}:{f}" for f, q in (parse_output(t) for t in targets)]
    plant = building_plant(model, "ground").select(names).discretize(1.0 / record.fs)
    peaks = np.max(np.abs(plant.simulate(record.accel)), axis=1)
    return [float(1.0 / p**2) for p in peaks]


def fitting_scale(commands, rig=None) -> float:
    """The largest factor on the record at which every command stays within the rig's stroke
    and acceleration (default: the shipped HMD profile, :func:`shakerdesign.hmd_rig`)."""
    if rig is None:
        from shakerdesign.model.tower5 import hmd_rig

        rig = hmd_rig()
    return min(min(rig.max_stroke_m / c.stroke_peak_m,
                   rig.max_accel_m_s2 / c.accel_peak_m_s2) for c in commands)


@dataclass
class ScaledRecord:
    name: str
    record: GroundMotion  # scaled
    factor: float  # on the unscaled record
    commands: dict  # target name -> PseudoCommand (scaled)

    def to_dict(self) -> dict:
        return {"record": self.name, "scale": self.factor, "pga_m_s2": self.record.pga,
                "pga_g": self.record.pga / 9.80665, "commands": {
                    k: {"stroke_peak_m": c.stroke_peak_m, "accel_peak_m_s2": c.accel_peak_m_s2,
                        "preroll_s": c.preroll_s, "duration_s": c.command.size / c.fs}
                    for k, c in self.commands.items()}}


def scale_records(model: BuildingModel, exciter: HMD, records: dict, targets=TARGETS,
                  design: PseudoTestDesign | None = None,
                  margin: float = 0.98) -> list[ScaledRecord]:
    """Design every target's command at the record's own level, then scale record and commands
    by ``margin`` × the largest fitting factor (one design suffices: the design is linear).

    Parameters
    ----------
    model : BuildingModel
        The bare building the pseudo-test commands are designed on.
    exciter : HMD
        The HMD that plays them.
    records : dict
        Name -> GroundMotion.
    targets : dict
        Label -> target output(s) of the pseudo-test commands.
    design : PseudoTestDesign, optional
        The commands' shaping and the HMD's rig profile they fit (default:
        :meth:`PseudoTestDesign.from_job`).
    margin : float
        Fraction of the largest fitting scale used.

    Returns
    -------
    list of ScaledRecord
        One per record: the scaled record, its scale and every target's scaled command.
    """
    design = PseudoTestDesign.from_job() if design is None else design
    out = []
    for name, gm in records.items():
        cmds = {label: design_pseudo_command(model, exciter, gm, t,
                                             target_weights(model, gm, t), design)
                for label, t in targets.items()}
        factor = margin * fitting_scale(cmds.values(), design.rig)
        scaled = GroundMotion(gm.accel * factor, gm.fs, gm.name,
                              {**gm.source, "scale_to_hmd_profile": factor})
        out.append(ScaledRecord(name, scaled, factor,
                                {k: c.scaled(factor) for k, c in cmds.items()}))
    return out


def train_snc(simulator: DeviceSimulator, settings: dict):
    """A trainer for :class:`NeuroSNC`: online gradient descent over seeded Kanai–Tajimi
    training records (other seeds than the test record), ``epochs`` passes."""
    t = settings["snc"]

    def trainer(ctrl) -> None:
        records = [kanai_tajimi(t["train_duration_s"], simulator.fs, pga=t["train_pga_m_s2"],
                                seed=1000 + j).accel for j in range(int(t["train_records"]))]
        ctrl.training = True
        for _ in range(int(t["epochs"])):
            for e in records:
                simulator.run(e, ctrl)
        ctrl.training = False

    return trainer


@dataclass
class CaseResult:
    record: str
    case: str
    excitation: str  # "ground" or the pseudo-test target name
    J_disp: float
    J_acc: float
    peak_disp_m: float
    peak_acc_m_s2: float
    peak_force_N: float
    mean_current_A: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class StudyResult:
    scales: list
    rows: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    responses: dict = field(default_factory=dict)  # (record, case, excitation) -> DeviceResponse

    def get(self, record, case, excitation) -> CaseResult:
        for r in self.rows:
            if (r.record, r.case, r.excitation) == (record, case, excitation):
                return r
        raise KeyError((record, case, excitation))

    def fidelity(self, target: str, cases=RANKED) -> list[dict]:
        """Per record: each index's pseudo-test error (pseudo − earthquake) per case and
        Kendall's τ between the rankings of ``cases`` under the two excitations."""
        from scipy.stats import kendalltau

        out = []
        for sc in self.scales:
            row = {"record": sc.name, "target": target}
            for key in ("J_disp", "J_acc"):
                a = np.array([getattr(self.get(sc.name, c, "ground"), key) for c in cases])
                b = np.array([getattr(self.get(sc.name, c, target), key) for c in cases])
                row[f"{key}_error"] = dict(zip(cases, (b - a).tolist(), strict=True))
                row[f"{key}_max_abs_error"] = float(np.max(np.abs(b - a)))
                row[f"{key}_tau"] = float(kendalltau(a, b).statistic)
            out.append(row)
        return out

    def to_dict(self) -> dict:
        targets = sorted({r.excitation for r in self.rows} - {"ground"})
        return {"scales": [s.to_dict() for s in self.scales],
                "rows": [r.to_dict() for r in self.rows],
                "fidelity": {t: self.fidelity(t) for t in targets},
                "timings_s": self.timings}


@dataclass(frozen=True)
class FidelityOptions:
    """What the device study runs: its controllers, pseudo-test targets, sensors and HMD.

    Attributes
    ----------
    cases : sequence of (label, kind, current)
        The controllers; kind ``"none"`` is the building without dampers (the normaliser).
    targets : dict
        Pseudo-test target name → output (``"5:acceleration"``...).
    scale_targets : dict, optional
        The targets whose commands must all fit the HMD profile (default ``targets``): each
        record's one scale, for the earthquake and every pseudo-test.
    settings : dict, optional
        Controller settings (:func:`controller_settings`; default: the device's).
    sensors : Sensors, optional
        Sensor noise and driver lag (default: the settings' ``[sensors]``).
    hmd_mass_kg, hmd_floor
        The HMD that plays the pseudo-test commands.
    keep_responses : bool
        Keep every response (``StudyResult.responses``).
    design : PseudoTestDesign, optional
        The commands' shaping and the HMD's rig (default :meth:`PseudoTestDesign.from_job`).
    """

    cases: tuple = CASES
    targets: Any = field(default_factory=lambda: dict(TARGETS))
    scale_targets: Any = None
    settings: Any = None
    sensors: Sensors | None = None
    hmd_mass_kg: float = 1500.0
    hmd_floor: int = 5
    keep_responses: bool = False
    design: PseudoTestDesign | None = None


def run_study(model: BuildingModel, device: DeviceSpec, options: FidelityOptions | None = None,
              *, records: dict | None = None,
              progress: Progress | None = None) -> StudyResult:
    """Every record × case under the earthquake and under each target's pseudo-test.

    Parameters
    ----------
    model : BuildingModel
        The test building (also the controllers' and the command design's model).
    device : DeviceSpec
        The dampers and their installation (``load_device("cli/mr-damper-1t.toml")``).
    options : FidelityOptions, optional
        Cases, targets, sensors, the HMD and the pseudo-test design.
    records : dict, optional
        Name → unscaled GroundMotion; the thesis's five by default (:func:`thesis_records`).
    progress : Progress, optional
        One line per record and excitation simulated, with the time so far. None: silent.

    Returns
    -------
    StudyResult
        Scales, one :class:`CaseResult` per record × case × excitation, timings.
    """
    o = FidelityOptions() if options is None else options
    progress = as_progress(progress)
    cases, targets, scale_targets, sensors = o.cases, o.targets, o.scale_targets, o.sensors
    settings, keep_responses = o.settings, o.keep_responses
    design = PseudoTestDesign.from_job() if o.design is None else o.design
    t_start = time.perf_counter()
    settings = settings or controller_settings(device)
    sensors = sensors or Sensors(**{k: v for k, v in settings["sensors"].items()})
    records = thesis_records() if records is None else records
    exciter = HMD(o.hmd_mass_kg, o.hmd_floor)
    fs = next(iter(records.values())).fs
    scales = scale_records(model, exciter, records, {**(scale_targets or {}), **targets},
                           design)
    result = StudyResult(scales)
    result.timings["design_and_scale"] = time.perf_counter() - t_start
    sims = {"ground": DeviceSimulator(model, device.params, device.installation, None, fs)}
    for label in targets:
        sims[label] = DeviceSimulator(model, device.params, device.installation, exciter, fs)
    t0 = time.perf_counter()
    controllers = {}
    for label, kind, current in cases:
        if kind == "none":
            continue
        trainer = train_snc(sims["ground"], settings) if kind == "snc" else None
        controllers[label] = make_controller(kind, device, model, fs, current_A=current,
                                             settings=settings, trainer=trainer)
    result.timings["controllers"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    floor = device.installation.floor
    for sc in scales:
        excitations = {"ground": (sc.record.accel, 0.0)}
        for label in targets:
            cmd = sc.commands[label]
            excitations[label] = (cmd.command, -cmd.preroll_s)
        for exc, (signal, t_first) in excitations.items():
            n_tail = int(round(design.envelope_s[1] * fs)) if exc == "ground" else 0
            signal = np.concatenate([signal, np.zeros(n_tail)])
            bare = sims[exc].run(signal, None, t0=t_first, label="none")
            for label, kind, _ in cases:
                resp = bare if kind == "none" else sims[exc].run(
                    signal, controllers[label], sensors=sensors, t0=t_first, label=label)
                result.rows.append(_case_row(sc.name, label, exc, resp, bare, floor,
                                             model.dofs))
                if keep_responses:
                    result.responses[(sc.name, label, exc)] = resp
            progress.note(f"{sc.name}: {exc} done ({time.perf_counter() - t_start:.1f} s)")
    result.timings["simulations"] = time.perf_counter() - t0
    result.timings["total"] = time.perf_counter() - t_start
    return result


def _case_row(record, label, exc, resp: DeviceResponse, bare: DeviceResponse, floor,
              floors) -> CaseResult:
    j = indices(resp, bare, floor, floors)
    return CaseResult(record, label, exc, j["J_disp"], j["J_acc"],
                      resp.peak(f"displacement:{floor}"), resp.peak_acceleration(floors),
                      float(np.max(np.abs(resp.force_N))), float(np.mean(resp.current_A)))


def passive_cases(currents=(0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)) -> tuple:
    """The passive sweep of §3.3.7 (0–3 A in 0.5 A steps) as study cases."""
    return tuple((f"passive {c:.1f} A", "passive", float(c)) for c in currents)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def passive_sweep_figure(result: StudyResult, path, excitations=None) -> Path:
    """Figs. 3.37–3.38 analogue: J_disp and J_acc against the constant current, per record,
    under the earthquake (solid) and each pseudo-test (dashed, dotted)."""
    plt = _plt()
    rows = [r for r in result.rows if r.case.startswith("passive ")]
    currents = sorted({float(r.case.split()[1]) for r in rows})
    excitations = excitations or sorted({r.excitation for r in rows},
                                        key=lambda e: (e != "ground", e))
    styles = ["-", "--", ":", "-."]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = plt.get_cmap("tab10")
    for i, sc in enumerate(result.scales):
        for j, exc in enumerate(excitations):
            for ax, key in zip(axes, ("J_disp", "J_acc"), strict=True):
                vals = [getattr(result.get(sc.name, f"passive {c:.1f} A", exc), key)
                        for c in currents]
                ax.plot(currents, vals, styles[j % 4], marker="o", ms=3, color=colors(i),
                        label=f"{sc.name}, {exc}" if key == "J_disp" else None)
    axes[0].set_ylabel("J_disp: peak floor-1 displacement / uncontrolled [-]")
    axes[1].set_ylabel("J_acc: peak floor acceleration / uncontrolled [-]")
    for ax in axes:
        ax.set_xlabel("constant current [A]")
        ax.axhline(1.0, color="0.5", lw=0.8)
        ax.grid(alpha=0.3)
    fig.legend(fontsize=7, loc="lower center", ncol=len(excitations) * 2 + 1)
    fig.suptitle("passive sweep: earthquake (solid) and pseudo-tests (dashed: "
                 + ", ".join(excitations[1:]) + ")", fontsize=10)
    fig.tight_layout(rect=(0, 0.12, 1, 0.95))
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def controllers_figure(result: StudyResult, path, cases=RANKED, excitation="ground") -> Path:
    """Figs. 3.39–3.40 analogue: both indices per record and controller under one excitation,
    with the pseudo-tests' values as markers and their difference drawn as a line."""
    plt = _plt()
    others = sorted({r.excitation for r in result.rows} - {excitation})
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    n = len(cases)
    width = 0.8 / n
    colors = plt.get_cmap("tab10")
    marks = ["x", "+", "^"]
    for ax, key in zip(axes, ("J_disp", "J_acc"), strict=True):
        for k, case in enumerate(cases):
            xs = np.arange(len(result.scales)) + (k - (n - 1) / 2) * width
            a = [getattr(result.get(sc.name, case, excitation), key) for sc in result.scales]
            ax.bar(xs, a, width, color=colors(k), label=case if key == "J_disp" else None)
            for m, exc in enumerate(others):
                b = [getattr(result.get(sc.name, case, exc), key) for sc in result.scales]
                ax.plot(xs, b, marks[m % 3], color="k", ms=5,
                        label=f"pseudo-test: {exc}" if key == "J_disp" and k == 0 else None)
                ax.vlines(xs, a, b, color="k", lw=0.6)
        ax.axhline(1.0, color="0.4", lw=0.8)
        ax.set_ylabel(f"{key} [-]")
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_yscale("log")
    axes[1].set_yscale("log")
    axes[1].set_xticks(np.arange(len(result.scales)), [sc.name for sc in result.scales])
    axes[0].set_title("bars: true earthquake; markers: pseudo-tests (line: their difference)",
                      fontsize=10)
    axes[0].legend(fontsize=7, ncol=4)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def fidelity_figure(result: StudyResult, path, cases=RANKED) -> Path:
    """Each index under the pseudo-test against the earthquake's, per target: on the diagonal a
    pseudo-test tells the truth; the vertical distance is its error."""
    plt = _plt()
    targets = sorted({r.excitation for r in result.rows} - {"ground"})
    fig, axes = plt.subplots(len(targets), 2, figsize=(10, 4.2 * len(targets)), squeeze=False)
    colors = plt.get_cmap("tab10")
    for i, target in enumerate(targets):
        for j, key in enumerate(("J_disp", "J_acc")):
            ax = axes[i, j]
            for k, case in enumerate(cases):
                a = [getattr(result.get(sc.name, case, "ground"), key) for sc in result.scales]
                b = [getattr(result.get(sc.name, case, target), key) for sc in result.scales]
                ax.plot(a, b, "o", color=colors(k), label=case)
                ax.vlines(a, a, b, color=colors(k), lw=0.6)
            lo, hi = ax.get_xlim()
            lo2, hi2 = ax.get_ylim()
            lim = (min(lo, lo2), max(hi, hi2))
            ax.plot(lim, lim, color="0.4", lw=0.8)
            ax.set_xlabel(f"{key} under the earthquake [-]")
            ax.set_ylabel(f"{key} under the pseudo-test [-]")
            taus = [r[f"{key}_tau"] for r in result.fidelity(target, cases)]
            ax.set_title(f"target {target}: Kendall τ per record "
                         + " ".join(f"{t:.2f}" for t in taus), fontsize=9)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
