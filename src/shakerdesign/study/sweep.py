"""Sweeps: a grid over job keys expanded into designs, run on joblib or a Dask cluster.

A grid file (TOML) names a base job and the values to sweep::

    # GRID.toml
    base = "../cli/tower5-elcentro-hmd.toml"   # a job file, or an inline [base] table

    [sweep]                                    # optional
    name = "records x floors"
    figures = false                            # each case's design figures (default: false)

    [grid]                                     # dotted job keys -> lists of values
    "load.file" = ["${SHAKERDESIGN_DATA}/ground_motions/elcentro_1940_ns.txt",
                   "${SHAKERDESIGN_DATA}/ground_motions/kobe_1995_ns.txt"]
    "design.targets" = [["3:acceleration"], ["5:acceleration"]]
    "design.band_limit_hz" = [[0.15, 8.0], [0.3, 8.0]]

The cases are the Cartesian product of the [grid] lists in their order (the last key varies
fastest), numbered ``case-0001`` ...; a value replaces the entry at its dotted key in a copy of the
base job (a table value replaces the whole table, e.g. ``"limits" = [{}]``; a missing table is
created). Relative paths resolve from the base job's folder (the grid file's folder for an inline
[base]); ``${SHAKERDESIGN_DATA}`` expands to the shared data path.

Model samples: a ``robustness`` table in the base job (or swept keys such as
``"robustness.seed" = [1, 2, 3]``) with ``samples``, ``seed``, ``freq_cov``, ``damping_cov``,
``shape_cov``, ``modes`` (an identification's modes.json), ``robust_samples`` and ``check`` runs
:func:`~shakerdesign.study.robustness.robustness_study` on each case's design: its files land in
the case's folder, and the median and 90th percentile of the target rel_rms over the sampled
buildings join the table.

Each case writes its design's normal outputs into ``DIR/cases/case-NNNN/`` and, last,
``case.json`` with its status: ``ok``, ``failed`` (the design or the rig refused it: the reason is
the one-line error) or ``error`` (an unexpected exception, with its type). A case that fails is a
row of the table, never the end of the sweep. ``resume`` skips every case whose ``case.json``
holds the same job (a SHA-256 of it); until every case is done the table is
``DIR/results.partial.csv`` and ``sweep.json`` says ``"complete": false``. The results table
``DIR/results.csv`` (and
``results.parquet`` when pandas and pyarrow are installed) has one row per case, in case order:
its grid values, status and reason, target errors (e_t Eq. 3.8, e_f Eq. 3.9, rel_rms; the worst
over the targets, against the full unfiltered load) and the exciter's peaks. Wall times live in
``sweep.json`` and each ``case.json``, so two runs of the same grid give identical tables.

The cases run in this process (one worker), on joblib's loky workers or on a Dask cluster
(``scheduler``), in batches of consecutive cases that shrink towards the end; each worker caps
its BLAS threads (threadpoolctl, ``threads``) so that two workers do not oversubscribe two
cores, and shares the per-model work between the cases it runs (the modal decomposition, the
frequency responses on the design grid, the QP's block-diagonal form:
:mod:`shakerdesign.core.shared_work`, keyed by a hash of the matrices). The numbers are those of
each case designed alone.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import itertools
import json
import math
import os
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

from shakerdesign.core.data_path import expand
from shakerdesign.core.errors import InputError, SolverError
from shakerdesign.core.jsonio import jsonable
from shakerdesign.core.progress import Progress, as_progress
from shakerdesign.core.readers import read_toml
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.study._engines import iter_dask, iter_joblib
from shakerdesign.study._io import csv_text

CASE_FILE = "case.json"
TABLE_FILE = "results.csv"
#: The table of an unfinished sweep (interrupted, or cases still to run): never read as done.
PARTIAL_TABLE_FILE = "results.partial.csv"
PEAK_KEYS = ("stroke_peak_m", "stroke_velocity_peak_m_s", "device_acceleration_peak_m_s2",
             "force_peak_N", "command_peak")
METRIC_KEYS = ("target_e_t", "target_e_f", "target_rel_rms", "target_nrms_eq323")


# --------------------------------------------------------------------------------------------
# The grid
# --------------------------------------------------------------------------------------------
@dataclass
class Grid:
    """A parsed grid: the base job dict, the folder its paths resolve from, the swept keys."""

    base: dict
    base_dir: Path
    keys: list[str]
    values: list[list]
    name: str = ""
    figures: bool = False
    source: str = "grid"

    @property
    def n_cases(self) -> int:
        return math.prod(len(v) for v in self.values)

    def cases(self) -> list[Case]:
        """Every case of the grid, numbered from 1 in product order."""
        out = []
        width = max(4, len(str(self.n_cases)))
        for i, combo in enumerate(itertools.product(*self.values), start=1):
            job = copy.deepcopy(self.base)
            for key, value in zip(self.keys, combo, strict=True):
                _set_dotted(job, key, copy.deepcopy(value), f"{self.source} [grid] {key!r}")
            job.setdefault("name", self.name or "sweep case")
            job["name"] = f"{job['name']} [case-{i:0{width}d}]"
            out.append(Case(f"case-{i:0{width}d}", dict(zip(self.keys, combo, strict=True)),
                            job))
        return out

    def to_dict(self) -> dict:
        return {"name": self.name, "source": self.source, "base_dir": str(self.base_dir),
                "keys": self.keys, "values": self.values, "n_cases": self.n_cases,
                "figures": self.figures}


@dataclass
class Case:
    """One job of a sweep: its id, its grid values and the full job dict."""

    id: str
    values: dict
    job: dict

    @property
    def job_sha256(self) -> str:
        text = json.dumps(jsonable(self.job), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _set_dotted(job: dict, key: str, value, where: str) -> None:
    parts = key.split(".")
    if not all(parts):
        raise InputError(f"{where}: expected a dotted job key like 'load.pga_g'")
    node = job
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise InputError(f"{where}: {part!r} is not a table in the base job")
        node = child
    node[parts[-1]] = value


def load_grid(path) -> Grid:
    """Read and check a grid file (see the module docstring for its format).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     _ = (Path(tmp) / "grid.toml").write_text(
    ...         '[base.model]\\nbuiltin = "tower5"\\n[grid]\\n"load.pga_g" = [0.01, 0.02]\\n')
    ...     grid = load_grid(Path(tmp) / "grid.toml")
    >>> grid.keys, grid.n_cases
    (['load.pga_g'], 2)
    """
    path = Path(path)
    return grid_from_dict(read_toml(path, "grid file"), base_dir=path.parent, where=str(path))


def grid_from_dict(raw: dict, base_dir: Path = Path("."), where: str = "grid") -> Grid:
    """A :class:`Grid` from a parsed grid dict; errors name ``where`` and the entry.

    Examples
    --------
    >>> grid = grid_from_dict({"base": {"model": {"builtin": "tower5"}},
    ...                        "grid": {"load.pga_g": [0.01, 0.02], "exciter.floor": [4, 5]}})
    >>> [(c.id, c.values["load.pga_g"], c.values["exciter.floor"]) for c in grid.cases()]
    [('case-0001', 0.01, 4), ('case-0002', 0.01, 5), ('case-0003', 0.02, 4), ('case-0004', 0.02, 5)]
    """
    unknown = set(raw) - {"base", "grid", "sweep"}
    if unknown:
        raise InputError(f"{where}: unknown entries {', '.join(sorted(unknown))}; expected "
                         "base, [grid] and [sweep]")
    base = raw.get("base")
    if isinstance(base, str):
        base_file = expand(base)
        base_file = base_file if base_file.is_absolute() else Path(base_dir) / base_file
        if not base_file.is_file():
            raise InputError(f"{where}: base = {base!r}: job file {base_file} not found")
        base_job = read_toml(base_file, "base job file")
        job_dir = base_file.parent
    elif isinstance(base, dict):
        base_job, job_dir = base, Path(base_dir)
    else:
        raise InputError(f"{where}: missing 'base' (a job file, or an inline [base] table)")
    grid = raw.get("grid")
    if not isinstance(grid, dict) or not grid:
        raise InputError(f"{where}: missing [grid] table of dotted job keys -> lists of values")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise InputError(f"{where} [grid] {key!r}: expected a non-empty list of values")
    sweep = raw.get("sweep", {})
    if not isinstance(sweep, dict):
        raise InputError(f"{where}: [sweep] must be a table")
    bad = set(sweep) - {"name", "figures"}
    if bad:
        raise InputError(f"{where} [sweep]: unknown keys {', '.join(sorted(bad))}; expected "
                         "name, figures")
    n_cases = math.prod(len(v) for v in grid.values())
    if n_cases > MAX_CASES:  # a design each: refused, not attempted for hours
        raise InputError(f"{where} [grid]: {n_cases} cases; at most {MAX_CASES} are run (split "
                         "the grid)")
    from shakerdesign.jobs.schema import TABLES, _suggest

    for key in grid:
        table, _, name = str(key).partition(".")
        known = {f.name for f in fields(TABLES[table])} if table in TABLES else None
        if known is not None and name and "." not in name and name not in known:
            # a typo would fail every case, one row at a time: refused here, once
            raise InputError(f"{where} [grid] {key!r}: [{table}] has no key {name!r}"
                             f"{_suggest(name, sorted(known))}")
    out = Grid(base_job, job_dir, list(grid), [list(v) for v in grid.values()],
               name=str(sweep.get("name", "")), figures=bool(sweep.get("figures", False)),
               source=where)
    out.cases()  # every key lands in a table of the base job (else an InputError naming it)
    return out


# --------------------------------------------------------------------------------------------
# One case (runs in a worker process)
# --------------------------------------------------------------------------------------------
def _cell(value) -> str | float | int | bool:
    """A grid value as a table cell: numbers and strings as they are, the rest as JSON."""
    if isinstance(value, bool | int | float | str):
        return value
    return json.dumps(jsonable(value))


def _row_from_run(job, run) -> dict:
    targets = list(run.design.targets)
    worst: dict = {k: None for k in METRIC_KEYS}
    for name in targets:
        quantity, floor = name.split(":")
        errs = run.errors.get(int(floor), quantity)
        for key in METRIC_KEYS:
            value = errs.get(key.removeprefix("target_"))
            if value is not None and (worst[key] is None or abs(value) > abs(worst[key])):
                worst[key] = value
    act = run.actuator_summary()
    row = {"targets": ";".join(targets), **worst}
    row.update({k: act.get(k) for k in PEAK_KEYS})
    row["command_unit"] = act.get("command_unit")
    row["preroll_s"] = run.design.preroll_s
    row["command_duration_s"] = run.design.command.size / run.design.fs
    row["rig_scale_applied"] = run.scale
    peak = max(abs(float(run.load.data.max())), abs(float(run.load.data.min())))
    row["load_peak_SI"] = peak  # PGA in m/s^2 for a ground motion, the largest force (N) else
    row["rig_policy"] = run.policy
    return row


def run_case(task: dict) -> dict:
    """Design one case and write its folder; never raises for a case that fails.

    ``task``: ``{"id", "values", "job", "job_sha256", "base_dir", "out", "figures",
    "threads"}`` (``threads`` is applied by :func:`run_batch`). Returns the case record
    written to ``case.json``.
    """
    from shakerdesign.jobs.job import job_from_dict, job_toml
    from shakerdesign.pipeline.run import design

    t0 = time.perf_counter()
    out = Path(task["out"])
    out.mkdir(parents=True, exist_ok=True)
    (out / CASE_FILE).unlink(missing_ok=True)
    record = {"case": task["id"], "values": task["values"], "job_sha256": task["job_sha256"]}
    try:
        job_dict = dict(task["job"])
        study = job_dict.pop("robustness", None)
        job = job_from_dict(job_dict, base=Path(task["base_dir"]), where=f"{task['id']}")
        run = design(**job)
        figures = task.get("figures", False)
        run.save(out, force=True, figures=figures, formats=job.formats,
                 job_toml=job_toml(job), report=figures)
        row = _row_from_run(job, run)
        if study is not None:
            row.update(_case_robustness(run, study, Path(task["base_dir"]), out,
                                        task["id"], task.get("figures", False)))
        record.update(status="ok", reason="", result=row)
    except (InputError, SolverError) as exc:
        record.update(status="failed", reason=str(exc), result={})
    except Exception as exc:  # a bug must not end the sweep: record it with its type
        record.update(status="error", reason=f"{type(exc).__name__}: {exc}", result={})
    record["elapsed_s"] = time.perf_counter() - t0
    write_text_atomic(out / CASE_FILE,
                      json.dumps(jsonable(record, finite_only=True), indent=2) + "\n",
                      force=True)
    return record


def run_batch(tasks: list[dict]) -> list[dict]:
    """Run consecutive cases in this process (a worker's batch): BLAS capped at the tasks'
    ``threads``, the per-model work shared between them and with the worker's earlier batches
    (:func:`~shakerdesign.core.shared_work.shared_work`). Returns their records in order."""
    from shakerdesign.core.shared_work import shared_work
    from shakerdesign.study._threads import blas_threads

    if not tasks:
        return []
    with blas_threads(tasks[0].get("threads")), shared_work():
        return [run_case(task) for task in tasks]


ROBUSTNESS_KEYS = {"samples": int, "seed": int, "freq_cov": float, "damping_cov": float,
                   "shape_cov": float, "modes": str, "robust_samples": int, "check": int}
ROBUSTNESS_COLUMNS = ("samples_target_rel_rms_median", "samples_target_rel_rms_p90",
                      "samples_target_e_t_p90", "samples_stroke_peak_max_m",
                      "robust_target_rel_rms_median", "robust_target_rel_rms_p90")


def _case_robustness(run, table: dict, base_dir: Path, out: Path, where: str,
                     figures: bool) -> dict:
    """A case's ``[robustness]`` table (samples, seed, freq_cov, damping_cov, shape_cov,
    modes, robust_samples, check): the study on the case's design, written beside it, and its
    target numbers for the table."""
    from shakerdesign.model.building import modal_analysis
    from shakerdesign.model.plant import channel_name, parse_output
    from shakerdesign.study.robustness import (
        RobustnessOptions,
        modal_uncertainty,
        robustness_study,
    )

    if not isinstance(table, dict):
        raise InputError(f"{where} [robustness]: expected a table")
    opts = {}
    for key, value in table.items():
        if key not in ROBUSTNESS_KEYS:
            raise InputError(f"{where} [robustness].{key}: unknown; expected one of "
                             f"{', '.join(ROBUSTNESS_KEYS)}")
        try:
            opts[key] = ROBUSTNESS_KEYS[key](value)
        except (TypeError, ValueError):
            raise InputError(f"{where} [robustness].{key} = {value!r}: expected "
                             f"{ROBUSTNESS_KEYS[key].__name__}") from None
    modes = opts.get("modes")
    if modes is not None:
        modes = expand(modes) if expand(modes).is_absolute() else base_dir / expand(modes)
    cov = modal_uncertainty(modal_analysis(run.model).omega.size, opts.get("freq_cov", 0.01),
                            opts.get("damping_cov", 0.2), opts.get("shape_cov", 0.0), modes)
    options = RobustnessOptions(n_samples=opts.get("samples", 100), seed=opts.get("seed", 0),
                                robust_samples=opts.get("robust_samples", 0),
                                check_samples=opts.get("check", 0), threads=None)
    result = robustness_study(run, cov, options)
    result.save(out, figures=figures, force=True)
    target = result.targets[0]
    nominal = result.target_summary()[channel_name(*parse_output(target))]
    row = {"samples_target_rel_rms_median": nominal["rel_rms"]["median"],
           "samples_target_rel_rms_p90": nominal["rel_rms"]["p90"],
           "samples_target_e_t_p90": nominal["e_t"]["p90"],
           "samples_stroke_peak_max_m": float(result.peaks["nominal"]["stroke_peak_m"].max())
           if "stroke_peak_m" in result.peaks["nominal"] else None}
    if result.robust_errors is not None:
        robust = result.target_summary(result.robust_errors)[
            channel_name(*parse_output(target))]["rel_rms"]
        row["robust_target_rel_rms_median"] = robust["median"]
        row["robust_target_rel_rms_p90"] = robust["p90"]
    return row


# --------------------------------------------------------------------------------------------
# The sweep
# --------------------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """The sweep's records (one per case, in case order) and how it ran."""

    grid: Grid
    records: list[dict]
    ran: list[str]
    skipped: list[str]
    settings: dict
    elapsed_s: float
    written: list[Path] = field(default_factory=list)

    def table(self) -> list[dict]:
        """One row per case: id, grid values, status, reason, target errors, peaks (and, when
        the cases ran a robustness study, its target numbers)."""
        columns: tuple[str, ...] = _RESULT_COLUMNS
        if any("samples_target_rel_rms_median" in r.get("result", {}) for r in self.records):
            columns = (*columns, *ROBUSTNESS_COLUMNS)
        rows = []
        for rec in self.records:
            row: dict = {"case": rec["case"]}
            row.update({k: _cell(rec["values"].get(k)) for k in self.grid.keys})
            row["status"], row["reason"] = rec["status"], rec["reason"]
            row.update({k: rec.get("result", {}).get(k) for k in columns})
            rows.append(row)
        return rows

    @property
    def complete(self) -> bool:
        """Whether every case of the grid has a record (the sweep is finished)."""
        return len(self.records) == self.grid.n_cases

    def counts(self) -> dict:
        out = {"ok": 0, "failed": 0, "error": 0}
        for rec in self.records:
            out[rec["status"]] = out.get(rec["status"], 0) + 1
        return out

    def to_dict(self) -> dict:
        return {"grid": self.grid.to_dict(), "settings": self.settings, "counts": self.counts(),
                "complete": self.complete, "n_cases": self.grid.n_cases,
                "n_done": len(self.records),
                "ran": self.ran, "skipped": self.skipped, "elapsed_s": self.elapsed_s,
                "cases_per_s": len(self.ran) / self.elapsed_s if self.elapsed_s else None,
                "case_elapsed_s": {r["case"]: r.get("elapsed_s") for r in self.records}}


_RESULT_COLUMNS = ("targets", *METRIC_KEYS, *PEAK_KEYS, "command_unit", "preroll_s",
                   "command_duration_s", "rig_scale_applied", "load_peak_SI", "rig_policy")


def _read_record(folder: Path) -> dict | None:
    try:
        return json.loads((folder / CASE_FILE).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _eta_line(done: int, total: int, t0: float, rec: dict) -> str:
    el = time.perf_counter() - t0
    eta = el / done * (total - done) if done else float("nan")
    reason = f": {rec['reason']}" if rec["status"] != "ok" else ""
    return (f"  [{done}/{total}] {rec['case']} {rec['status']} ({rec.get('elapsed_s', 0):.1f} s)"
            f"{reason[:160]} | elapsed {el:.0f} s, ETA {eta:.0f} s")


#: The most cases a grid may expand to (each is a design of seconds).
MAX_CASES = 10_000


@dataclass(frozen=True)
class SweepOptions:
    """Where and how a sweep's cases run.

    Attributes
    ----------
    workers : int
        Worker processes (joblib's loky on this machine; with ``scheduler="local"`` the size
        of the Dask ``LocalCluster``). 1 with no scheduler runs in this process.
    scheduler : None | "local" | "tcp://HOST:PORT"
        None: joblib. ``"local"``: a Dask ``LocalCluster``; an address: that Dask scheduler
        (its workers need shakerdesign installed and the data path).
    resume : bool
        Skip cases whose ``case.json`` holds the same job.
    retry_failed : bool
        With ``resume``, run the failed cases again too.
    threads : int
        BLAS threads per worker (set with threadpoolctl in each worker, for each batch).
    figure : bool
        Draw the summary figure ``sweep.png`` (rel_rms and stroke of every case).

    Examples
    --------
    >>> SweepOptions(workers=2).scheduler is None
    True
    """

    workers: int = 1
    scheduler: str | None = None
    resume: bool = False
    retry_failed: bool = False
    threads: int = 1
    figure: bool = True

    def check(self) -> None:
        """Refuse bad options in one line, before any case runs."""
        workers, scheduler, threads = self.workers, self.scheduler, self.threads
        if workers < 1:
            raise InputError(f"`workers` {workers}: expected at least 1")
        cores = os.cpu_count() or 1
        if scheduler in (None, "local") and workers > 4 * cores:  # processes on this machine
            raise InputError(f"`workers` {workers}: this machine has {cores} cores; at most "
                             f"{4 * cores} worker processes")
        if self.retry_failed and not self.resume:
            raise InputError("`retry_failed`: only with `resume` (it re-runs a previous run's "
                             "failed cases)")
        if threads < 1:
            raise InputError(f"`threads` {threads}: expected at least 1")
        if scheduler is not None and scheduler != "local" and "://" not in scheduler:
            raise InputError(f"`scheduler` {scheduler!r}: expected 'local' or an address like "
                             "tcp://10.0.0.5:8786")


def run_sweep(grid: Grid, out_dir, options: SweepOptions | None = None, *,
              progress: Progress | None = None,
              on_case=None) -> SweepResult:
    """Run every case of ``grid`` into ``out_dir``; write the results table.

    Parameters
    ----------
    grid : Grid
        The parsed grid (:func:`load_grid`).
    out_dir : path-like
        The sweep folder: ``cases/<id>/``, ``results.csv`` (and ``.parquet``), ``sweep.json``.
    options : SweepOptions, optional
        Workers, scheduler, resume and BLAS threads (default: ``SweepOptions()``, one case
        after the other in this process).
    progress : Progress, optional
        One line per event (count, ETA); None: silent.
    on_case : callable, optional
        Called with each finished case's record (e.g. to stop a sweep in a test).

    Returns
    -------
    SweepResult

    Examples
    --------
    Two cases on the shipped tower: a short synthetic quake on the 5th floor, and a target on
    a floor the tower does not have (a row with its reason, not the end of the sweep):

    >>> import tempfile
    >>> base = {"model": {"builtin": "tower5"},
    ...         "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
    ...         "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 20.0,
    ...                  "fs_hz": 100.0, "seed": 1, "pga_g": 0.001},
    ...         "design": {"bandstop": "none", "band_limit_hz": [0.3, 8.0],
    ...                    "envelope_s": [2.0, 5.0]}}
    >>> targets = [["5:acceleration"], ["9:acceleration"]]
    >>> grid = grid_from_dict({"base": base, "grid": {"design.targets": targets}})
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     result = run_sweep(grid, f"{tmp}/sweep", SweepOptions(figure=False))
    ...     [(r["case"], r["status"]) for r in result.table()]
    [('case-0001', 'ok'), ('case-0002', 'failed')]
    """
    options = SweepOptions() if options is None else options
    options.check()
    workers, scheduler, threads = options.workers, options.scheduler, options.threads
    resume, retry_failed = options.resume, options.retry_failed
    say = as_progress(progress).say
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"`out_dir` {out}: exists and is not a folder")
    cases = grid.cases()
    records: dict[str, dict] = {}
    tasks, skipped = [], []
    for case in cases:
        folder = out / "cases" / case.id
        sha = case.job_sha256
        if resume:
            rec = _read_record(folder)
            if rec and rec.get("job_sha256") == sha and not (
                    retry_failed and rec.get("status") != "ok"):
                records[case.id] = rec
                skipped.append(case.id)
                continue
        tasks.append({"id": case.id, "values": case.values, "job": case.job, "job_sha256": sha,
                      "base_dir": str(grid.base_dir), "out": str(folder),
                      "figures": grid.figures, "threads": threads})
    held = [n for n in (TABLE_FILE, PARTIAL_TABLE_FILE) if (out / n).exists()]
    if not resume and held:
        raise InputError(f"`out_dir` {out}: already holds a sweep ({held[0]}); pass "
                         "`resume` to finish it, or choose another folder")
    out.mkdir(parents=True, exist_ok=True)
    engine = "joblib" if scheduler is None else f"dask ({scheduler})"
    pool = "" if scheduler not in (None, "local") else f" with {workers} worker(s)"
    say(f"shakerdesign sweep: {len(cases)} cases, {len(skipped)} finished before, "
        f"{len(tasks)} to run on {engine}{pool}")
    settings = {"engine": engine, "workers": workers, "blas_threads": threads,
                "resume": resume}
    t0 = time.perf_counter()
    ran: list[str] = []
    try:
        if tasks:
            stream = (iter_joblib(run_batch, tasks, workers, threads) if scheduler is None
                      else iter_dask(run_batch, tasks, options, say))
            for rec in stream:
                records[rec["case"]] = rec
                ran.append(rec["case"])
                say(_eta_line(len(ran), len(tasks), t0, rec))
                if on_case is not None:
                    on_case(rec)
    finally:
        if scheduler is None and workers == 1:
            from shakerdesign.core.shared_work import release

            release()  # the cases ran here: this process keeps no model's work after them
        result = SweepResult(grid, [records[c.id] for c in cases if c.id in records],
                             sorted(ran), skipped, settings, time.perf_counter() - t0)
        result.written = write_results(result, out, figure=options.figure)
    return result


def write_results(result: SweepResult, out: Path, *, figure: bool = True) -> list[Path]:
    """results.csv (always), results.parquet (pandas + pyarrow), sweep.json, sweep.png.

    Until every case has a record the table is ``results.partial.csv`` (no parquet) and
    ``sweep.json`` says ``"complete": false``: an interrupted sweep's table is never taken for
    the finished one.
    """
    rows = result.table()
    written = []
    if not result.complete:
        written.append(write_text_atomic(out / PARTIAL_TABLE_FILE, csv_text(rows), force=True))
        (out / TABLE_FILE).unlink(missing_ok=True)
        (out / "results.parquet").unlink(missing_ok=True)
        written.append(write_text_atomic(out / "sweep.json", json.dumps(
            jsonable(result.to_dict(), finite_only=True), indent=2) + "\n", force=True))
        return written
    written.append(write_text_atomic(out / TABLE_FILE, csv_text(rows), force=True))
    (out / PARTIAL_TABLE_FILE).unlink(missing_ok=True)
    try:
        import pandas as pd
        import pyarrow  # noqa: F401
    except ImportError:
        pass
    else:
        from shakerdesign.export.atomic import publish, temp_beside

        with temp_beside(out / "results.parquet") as tmp:
            pd.DataFrame(rows).to_parquet(tmp)
            publish(tmp, out / "results.parquet", force=True)
        written.append(out / "results.parquet")
    written.append(write_text_atomic(out / "sweep.json", json.dumps(
        jsonable(result.to_dict(), finite_only=True), indent=2) + "\n", force=True))
    if rows and figure:
        written.append(sweep_figure(result, out / "sweep.png"))
    return written


def read_sweep_table(path) -> list[dict]:
    """A results.csv back as rows of strings (empty cells: '').

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     table = Path(tmp) / "results.csv"
    ...     _ = table.write_text("case,status,target_rel_rms\\ncase-0001,ok,0.0123\\n"
    ...                          "case-0002,failed,\\n")
    ...     read_sweep_table(table)[1]
    {'case': 'case-0002', 'status': 'failed', 'target_rel_rms': ''}
    """
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _as_float(value) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def sweep_figure(result: SweepResult, path) -> Path:
    """Target rel_rms and stroke peak of every case against the swept parameter (the grid's
    first numeric key; the case number otherwise); failures listed with their case."""
    from matplotlib.figure import Figure  # no pyplot: no backend switch, no global figures

    rows = result.table()
    ok = [r for r in rows if r["status"] == "ok"]
    bad = [r for r in rows if r["status"] != "ok"]
    key = next((k for k in result.grid.keys
                if ok and all(_as_float(r.get(k)) is not None for r in ok)), None)
    fig = Figure(figsize=(8, 6.5))
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    if ok:
        x = [_as_float(r[key]) if key else float(i) for i, r in enumerate(ok)]
        others = [k for k in result.grid.keys if k != key]
        ax.plot(x, [r["target_rel_rms"] for r in ok], "o", ms=4, color="tab:blue",
                label=f"{len(ok)} designed cases")
        ax2.plot(x, [r["stroke_peak_m"] for r in ok], "s", ms=4, color="tab:green",
                 label="stroke peak")
        if others:  # the other swept keys beside each point
            for r, xi, yi in zip(ok, x, (r["target_rel_rms"] for r in ok), strict=True):
                ax.annotate(", ".join(f"{r[k]}" for k in others), (xi, yi), fontsize=6,
                            alpha=0.6)
        ax.legend(fontsize=8)
        ax2.legend(fontsize=8)
    ax2.set_xlabel(f"swept parameter: {key}" if key else "case")
    ax.set_ylabel("target relative RMS error [-]\n(vs the full unfiltered load)")
    ax2.set_ylabel("exciter stroke peak [m]")
    title = result.grid.name or "sweep"
    if bad:
        title += f" - {len(bad)} failed: " + ", ".join(r["case"].removeprefix("case-")
                                                     for r in bad[:12])
    ax.set_title(title, fontsize=9)
    for a in (ax, ax2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)
