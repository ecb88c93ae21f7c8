"""Sweeps: grid expansion, failures as rows, --resume, joblib and Dask giving the same table."""

import json

import pytest

from shakerdesign.cli import main
from shakerdesign.core.errors import InputError
from shakerdesign.jobs.job import job_from_dict
from shakerdesign.pipeline.run import design
from shakerdesign.study.sweep import (
    SweepOptions,
    grid_from_dict,
    load_grid,
    read_sweep_table,
    run_sweep,
)

BASE = {
    "name": "short quake",
    "model": {"builtin": "tower5"},
    "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
    "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 20.0, "fs_hz": 100.0,
             "seed": 1, "pga_g": 0.002},
    "design": {"targets": ["5:acceleration"], "bandstop": "none", "band_limit_hz": [0.3, 8.0],
               "envelope_s": [2.0, 5.0]},
    # the HMD's acceleration range: the 0.05 g quake needs ~20 m/s^2 and is refused
    "rig": {"range": [-3.0, 3.0]},
}


def small_grid(**grid):
    return grid_from_dict({"base": BASE, "grid": grid or {
        "load.pga_g": [0.002, 0.05], "design.targets": [["3:acceleration"], ["5:acceleration"]]},
        "sweep": {"name": "small"}}, where="test grid")


def test_grid_expands_to_the_product_of_its_lists_last_key_fastest():
    grid = small_grid()
    cases = grid.cases()
    assert [c.id for c in cases] == ["case-0001", "case-0002", "case-0003", "case-0004"]
    assert [(c.job["load"]["pga_g"], c.job["design"]["targets"]) for c in cases] == [
        (0.002, ["3:acceleration"]), (0.002, ["5:acceleration"]),
        (0.05, ["3:acceleration"]), (0.05, ["5:acceleration"])]
    assert BASE["load"]["pga_g"] == 0.002  # the base job itself is not changed
    assert cases[0].job_sha256 != cases[1].job_sha256


def test_grid_file_names_its_base_job_file_relative_to_itself(tmp_path):
    (tmp_path / "jobs").mkdir()
    (tmp_path / "jobs" / "base.toml").write_text(
        '[model]\nbuiltin = "tower5"\n[exciter]\ntype = "hmd"\nfloor = 5\nmass_kg = 1500.0\n')
    (tmp_path / "grid.toml").write_text(
        'base = "jobs/base.toml"\n[grid]\n"exciter.floor" = [4, 5]\n"rig" = [{}]\n')
    grid = load_grid(tmp_path / "grid.toml")
    assert grid.base_dir == tmp_path / "jobs"
    assert [c.job["exciter"]["floor"] for c in grid.cases()] == [4, 5]
    assert grid.cases()[0].job["rig"] == {}


@pytest.mark.parametrize("raw, message", [
    ({"base": BASE}, "missing \\[grid\\]"),
    ({"base": BASE, "grid": {"load.pga_g": 0.05}}, "non-empty list"),
    ({"base": BASE, "grid": {"name.first": [1]}}, "'name' is not a table"),
    ({"grid": {"load.pga_g": [0.05]}}, "missing 'base'"),
    ({"base": "nowhere.toml", "grid": {"load.pga_g": [0.05]}}, "nowhere.toml"),
])
def test_bad_grids_are_one_line_input_errors(raw, message):
    with pytest.raises(InputError, match=message):
        grid_from_dict(raw, where="g.toml")


def test_a_case_the_rig_refuses_is_a_row_with_its_reason_and_the_sweep_goes_on(tmp_path):
    result = run_sweep(small_grid(), tmp_path / "sw")
    rows = read_sweep_table(tmp_path / "sw" / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "failed"]
    assert "exceeds" in rows[2]["reason"] and "[-3, 3]" in rows[2]["reason"]
    assert rows[2]["target_rel_rms"] == ""
    ok = rows[1]
    assert ok["load.pga_g"] == "0.002" and ok["design.targets"] == '["5:acceleration"]'
    run = design(**job_from_dict(small_grid().cases()[1].job))  # the same job designed directly
    direct = run.errors.get(5, "acceleration")
    assert float(ok["target_rel_rms"]) == direct["rel_rms"]  # written with repr: exact
    assert float(ok["stroke_peak_m"]) == run.actuator_summary()["stroke_peak_m"]
    assert float(ok["command_peak"]) < 3.0
    assert (tmp_path / "sw" / "cases" / "case-0002" / "summary.json").is_file()
    assert not (tmp_path / "sw" / "cases" / "case-0003" / "summary.json").exists()
    assert result.counts() == {"ok": 2, "failed": 2, "error": 0}


@pytest.mark.slow
def test_resume_after_an_interrupted_sweep_runs_only_the_missing_cases(tmp_path):
    grid = small_grid()
    done = []

    def interrupt_after_two(rec):
        done.append(rec["case"])
        if len(done) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(grid, tmp_path / "sw", on_case=interrupt_after_two)
    # the table so far, marked unfinished
    assert len(read_sweep_table(tmp_path / "sw" / "results.partial.csv")) == 2
    with pytest.raises(InputError, match="`resume`"):
        run_sweep(grid, tmp_path / "sw")
    resumed = run_sweep(grid, tmp_path / "sw", SweepOptions(resume=True))
    assert resumed.skipped == done
    assert resumed.ran == sorted(set(c.id for c in grid.cases()) - set(done))
    again = run_sweep(grid, tmp_path / "sw", SweepOptions(resume=True))
    assert again.ran == [] and len(again.skipped) == 4
    whole = run_sweep(grid, tmp_path / "whole")
    assert (tmp_path / "sw" / "results.csv").read_text() == \
        (tmp_path / "whole" / "results.csv").read_text()
    assert whole.ran == [c.id for c in grid.cases()]


@pytest.mark.slow
def test_model_samples_are_a_grid_dimension_with_their_own_columns(tmp_path):
    grid = grid_from_dict({"base": {**BASE, "robustness": {"samples": 12, "damping_cov": 0.2}},
                           "grid": {"robustness.seed": [1, 2]}}, where="g")
    run_sweep(grid, tmp_path / "sw")
    rows = read_sweep_table(tmp_path / "sw" / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "ok"]
    medians = [float(r["samples_target_rel_rms_median"]) for r in rows]
    p90 = [float(r["samples_target_rel_rms_p90"]) for r in rows]
    assert medians[0] != medians[1]  # other samples, the same design
    assert rows[0]["target_rel_rms"] == rows[1]["target_rel_rms"]
    assert all(m <= p for m, p in zip(medians, p90, strict=True))
    doc = json.loads((tmp_path / "sw" / "cases" / "case-0002" / "robustness.json").read_text())
    assert doc["settings"]["seed"] == 2 and doc["settings"]["n_samples"] == 12
    assert doc["target_nominal"]["5:acceleration"]["rel_rms"]["median"] == medians[1]


@pytest.mark.slow
def test_resume_runs_a_case_again_when_its_job_changed(tmp_path):
    run_sweep(small_grid(**{"load.pga_g": [0.002]}), tmp_path / "sw")
    changed = small_grid(**{"load.pga_g": [0.003]})
    assert run_sweep(changed, tmp_path / "sw", SweepOptions(resume=True)).ran == ["case-0001"]
    assert (tmp_path / "sw" / "sweep.png").is_file()


def test_a_sweep_without_its_figure_writes_the_table_only(tmp_path):
    result = run_sweep(small_grid(**{"load.pga_g": [0.002]}), tmp_path / "sw",
                       SweepOptions(figure=False))
    assert (tmp_path / "sw" / "results.csv").is_file()
    assert not (tmp_path / "sw" / "sweep.png").exists()
    assert "sweep.png" not in {p.name for p in result.written}


@pytest.mark.slow
def test_joblib_and_a_dask_localcluster_of_two_workers_give_identical_tables(tmp_path):
    """5-20 s: most of it starting the worker processes (loky, then the Dask cluster)."""
    pytest.importorskip("dask.distributed")
    grid = small_grid()
    a = run_sweep(grid, tmp_path / "joblib", SweepOptions(workers=2))
    b = run_sweep(grid, tmp_path / "dask", SweepOptions(workers=2, scheduler="local"))
    assert a.settings["engine"] == "joblib" and b.settings["engine"] == "dask (local)"
    assert (tmp_path / "joblib" / "results.csv").read_text() == \
        (tmp_path / "dask" / "results.csv").read_text()
    timing = json.loads((tmp_path / "dask" / "sweep.json").read_text())
    assert timing["counts"] == {"ok": 2, "failed": 2, "error": 0}


@pytest.mark.slow
def test_a_dask_scheduler_address_runs_the_cases_on_its_workers(tmp_path):
    """5-15 s: a cluster of two workers started here stands for a research group's scheduler."""
    distributed = pytest.importorskip("dask.distributed")
    grid = small_grid(**{"design.targets": [["3:acceleration"], ["5:acceleration"]]})
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        result = run_sweep(grid, tmp_path / "remote",
                           SweepOptions(scheduler=cluster.scheduler_address))
    assert result.settings["engine"] == f"dask ({cluster.scheduler_address})"
    assert result.counts() == {"ok": 2, "failed": 0, "error": 0}
    run_sweep(grid, tmp_path / "here")
    assert (tmp_path / "remote" / "results.csv").read_text() == \
        (tmp_path / "here" / "results.csv").read_text()


def test_sweep_help_names_the_dask_scheduler_option(capsys):
    assert main(["sweep", "--help"]) == 0
    text = capsys.readouterr().out
    assert "--scheduler" in text and "Dask" in text and "tcp://" in text


def test_cli_sweep_bad_inputs_exit_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "grid.toml"
    bad.write_text('base = "missing.toml"\n[grid]\n"load.pga_g" = [0.05]\n')
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    good = tmp_path / "good.toml"
    good.write_text('[base.model]\nbuiltin = "tower5"\n[grid]\n"load.pga_g" = [0.05]\n')
    assert main(["sweep", str(good), "--out", str(tmp_path / "o"), "--scheduler", "nowhere"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("shakerdesign sweep: error:") for line in lines)
    assert "missing.toml" in lines[0] and "tcp://" in lines[1]


@pytest.mark.slow
def test_study_notebook_runs_the_50_case_sweep_on_both_engines_and_its_checks_pass(
        tmp_path, monkeypatch):
    """About a minute: 50 designs twice (joblib, then a Dask LocalCluster)."""
    from tests.conftest import run_notebook, shared

    shared("ground_motions", "mexico_1985.txt")
    text = run_notebook("study.ipynb", tmp_path, monkeypatch)
    assert "all checks passed" in text, text[-2000:]
    assert "joblib and Dask tables identical: True" in text


def test_an_interrupted_sweep_leaves_a_table_marked_unfinished_until_resumed(tmp_path):
    import json

    grid = small_grid()

    def interrupt(rec):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(grid, tmp_path / "sw", on_case=interrupt)
    sw = tmp_path / "sw"
    assert not (sw / "results.csv").exists() and (sw / "results.partial.csv").is_file()
    meta = json.loads((sw / "sweep.json").read_text())
    assert meta["complete"] is False and meta["n_done"] == 1 and meta["n_cases"] == 4
    run_sweep(grid, sw, SweepOptions(resume=True))
    assert (sw / "results.csv").is_file() and not (sw / "results.partial.csv").exists()
    assert json.loads((sw / "sweep.json").read_text())["complete"] is True


def _counting(calls, name, fn):
    def wrapped(*args, **kwargs):
        calls[name] += 1
        return fn(*args, **kwargs)
    return wrapped


@pytest.mark.slow
def test_a_sweep_on_one_model_decomposes_it_once_and_matches_the_designs_made_alone(
        tmp_path, monkeypatch):
    """2-4 s (nine designs). Four records (scale x seed) on the tower: one eigen-decomposition
    of M, K and one modal form per state matrix for the whole sweep; every number as designed
    alone."""
    from collections import Counter

    from shakerdesign.core import shared_work
    from shakerdesign.model import building, plant

    calls: Counter = Counter()
    monkeypatch.setattr(building, "_decompose", _counting(calls, "eigh", building._decompose))
    monkeypatch.setattr(plant, "modal_form", _counting(calls, "modal_form", plant.modal_form))
    grid = small_grid(**{"load.pga_g": [0.001, 0.002], "load.seed": [1, 2]})
    shared_work.clear()
    with shared_work.shared_work():  # what one case needs, shared within itself
        design(**job_from_dict(grid.cases()[0].job))
    one_case = dict(calls)
    shared_work.clear()
    calls.clear()
    run_sweep(grid, tmp_path / "sw")
    assert calls["eigh"] == 1
    assert calls["modal_form"] == one_case["modal_form"]
    assert shared_work.reused["modal_analysis"] >= 4 and shared_work.reused["discrete_frf"] >= 3
    rows = read_sweep_table(tmp_path / "sw" / "results.csv")
    assert [r["status"] for r in rows] == ["ok"] * 4
    calls.clear()
    for case, row in zip(grid.cases(), rows, strict=True):  # outside a sweep: nothing shared
        run = design(**job_from_dict(case.job))
        errs = run.errors.get(5, "acceleration")
        for key, value in (("target_rel_rms", errs["rel_rms"]), ("target_e_t", errs["e_t"]),
                           ("stroke_peak_m", run.actuator_summary()["stroke_peak_m"])):
            assert float(row[key]) == pytest.approx(value, rel=1e-12, abs=0.0)
    assert calls["eigh"] > 4  # each design decomposes the model again


@pytest.fixture
def tcp_cluster_address():
    """A `dask scheduler` and two `dask worker` processes on 127.0.0.1 (free ports), stopped
    in the helper's ``finally``."""
    pytest.importorskip("dask.distributed", reason="dask[distributed] is not installed "
                        "(pip install 'shakerdesign[sweep]')")
    import os
    from pathlib import Path

    import shakerdesign
    from benchmarks.dask_cluster import tcp_cluster

    src = str(Path(shakerdesign.__file__).parents[1])  # the workers import this tree
    path = os.pathsep.join(p for p in (src, os.environ.get("PYTHONPATH")) if p)
    with tcp_cluster(2, env={"PYTHONPATH": path}) as address:
        yield address


@pytest.mark.slow
def test_a_two_worker_tcp_cluster_started_as_processes_gives_the_sequential_table(
        tmp_path, tcp_cluster_address, capsys):
    """10-20 s: a scheduler and two workers as separate processes, the sweep through the CLI."""
    grid = tmp_path / "grid.toml"
    grid.write_text(
        'base = "job.toml"\n[grid]\n"load.seed" = [1, 2, 3]\n'
        '"design.targets" = [["3:acceleration"], ["5:acceleration"]]\n')
    import tomli_w

    (tmp_path / "job.toml").write_text(tomli_w.dumps(BASE))
    assert main(["sweep", str(grid), "--out", str(tmp_path / "tcp"),
                 "--scheduler", tcp_cluster_address, "--quiet"]) == 0
    assert "dask (tcp://127.0.0.1:" in (tmp_path / "tcp" / "sweep.json").read_text()
    assert main(["sweep", str(grid), "--out", str(tmp_path / "seq"), "--quiet"]) == 0
    table = (tmp_path / "tcp" / "results.csv").read_text()
    assert table == (tmp_path / "seq" / "results.csv").read_text()
    assert [r["status"] for r in read_sweep_table(tmp_path / "tcp" / "results.csv")] == \
        ["ok"] * 6


def test_a_worker_batch_runs_on_one_blas_thread_sharing_the_model_work(monkeypatch):
    """What two workers on two cores need: no BLAS pool of more threads than asked for."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from shakerdesign.core import shared_work
    from shakerdesign.study import sweep

    seen = []

    def fake_case(task):
        pools = [p["num_threads"] for p in threadpoolctl.threadpool_info()
                 if p["user_api"] == "blas"]
        seen.append((task["id"], max(pools, default=1), shared_work.sharing()))
        return {"case": task["id"]}

    monkeypatch.setattr(sweep, "run_case", fake_case)
    records = sweep.run_batch([{"id": "case-0001", "threads": 1},
                               {"id": "case-0002", "threads": 1}])
    assert [r["case"] for r in records] == ["case-0001", "case-0002"]
    assert seen == [("case-0001", 1, True), ("case-0002", 1, True)]
    assert not shared_work.sharing()
