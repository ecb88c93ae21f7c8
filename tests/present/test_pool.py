"""The figure pool: the figures its workers draw are the bytes drawn in-process, an error in a
worker is the run's error (nothing written), and where it cannot run the figures are drawn
in-process."""

import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.present import figures
from shakerdesign.present import pool as figure_pool
from tests.conftest import tower5_quake_job


@pytest.fixture(scope="module")
def run(small_lms_run):
    return small_lms_run


def test_split_puts_every_figure_in_one_group_and_balances_the_cost():
    names = list(figure_pool.COST)
    for n in (1, 2, 3):
        groups = figure_pool.split(names, n)
        assert sorted(sum(groups, [])) == sorted(names)
        cost = [sum(figure_pool.COST[nm] for nm in g) for g in groups]
        # greedy largest-first: no group exceeds another by more than its largest figure
        assert max(cost) - min(cost) <= max(figure_pool.COST.values()) + 1e-12
    assert figure_pool.split(["errors.png"], 2) == [["errors.png"]]


@pytest.mark.slow
def test_the_pool_draws_the_same_bytes_as_in_process(run, tmp_path):
    for sub in ("here", "pool"):
        (tmp_path / sub).mkdir()
    names = ["errors.png", "command.png", "transfer_function.png"]  # two workers' worth
    here = figures.render_design_figures(run, tmp_path / "here", names)
    with figure_pool.FigurePool(workers=2) as pool:
        if not pool.parallel:
            pytest.skip("no forkserver or a single core here: the pool draws in-process")
        pending = pool.submit(run, tmp_path / "pool", names)
        assert pending.parallel
        drawn = pending.result()
    assert [p.name for p in drawn] == [p.name for p in here] == names
    for a, b in zip(here, drawn, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


@pytest.mark.slow
def test_an_error_in_a_worker_fails_the_save_and_leaves_nothing(run, tmp_path, monkeypatch):
    out = tmp_path / "run"
    # a figure no worker knows: the KeyError raised in the worker is the save's error
    monkeypatch.setattr(figures, "design_figure_names",
                        lambda _run: ["errors.png", "no-such-figure.png"])
    with figure_pool.FigurePool(workers=2) as pool:
        if not pool.parallel:
            pytest.skip("no forkserver or a single core here: the pool draws in-process")
        with pytest.raises(KeyError, match="no-such-figure"):
            run.save(out, pool=pool)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no .partial folder left beside it


@pytest.mark.slow
def test_one_worker_or_an_unpicklable_run_draws_in_process(run, tmp_path):
    (tmp_path / "one").mkdir()
    with figure_pool.FigurePool(workers=1) as pool:
        assert not pool.parallel
        pending = pool.submit(run, tmp_path / "one", ["errors.png", "command.png"])
        assert not pending.parallel
        assert [p.name for p in pending.result()] == ["errors.png", "command.png"]

    class Unpicklable:
        def __reduce__(self):
            raise TypeError("not this one")

        def __getattr__(self, name):
            return getattr(run, name)

    (tmp_path / "two").mkdir()
    with figure_pool.FigurePool(workers=2) as pool:
        pending = pool.submit(Unpicklable(), tmp_path / "two", ["errors.png"])
        assert not pending.parallel
        assert [p.name for p in pending.result()] == ["errors.png"]


@pytest.mark.parametrize("value, workers", [("0", 1), ("1", 1), (" 2 ", 2)])
def test_the_environment_sets_the_workers(monkeypatch, value, workers):
    monkeypatch.setenv(figure_pool.WORKERS_ENV, value)
    monkeypatch.setattr(figure_pool, "_cores", lambda: 4)
    monkeypatch.setattr(figure_pool.FigurePool, "_start_server", lambda self: None)
    assert figure_pool.FigurePool().workers == workers


@pytest.mark.parametrize("value", ["two", "-1", "1.5"])
def test_a_bad_worker_count_in_the_environment_is_refused(monkeypatch, value):
    monkeypatch.setenv(figure_pool.WORKERS_ENV, value)
    with pytest.raises(InputError, match=f"{figure_pool.WORKERS_ENV}=.*whole number >= 0"):
        figure_pool.FigurePool()


@pytest.mark.slow
def test_a_cli_design_draws_its_figures_in_the_workers(main, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(figure_pool.WORKERS_ENV, "2")
    if not figure_pool.FigurePool().parallel:
        pytest.skip("no forkserver or a single core here: the pool draws in-process")
    job = tmp_path / "job.toml"
    job.write_text(tower5_quake_job(seed=1, pga_g=0.005))
    assert main(["design", str(job), "--out", str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    assert "figures (2 worker processes)" in err
    names = sorted(p.name for p in (tmp_path / "run").glob("*.png"))
    assert names == sorted(n for n in figures.DESIGN_FIGURES if n != "refinement.png")


def _worker_pid() -> int:
    import os

    return os.getpid()


@pytest.mark.slow
def test_a_figure_worker_exits_when_the_run_that_started_it_dies():
    import multiprocessing
    import os
    import subprocess
    import time
    from concurrent.futures import ProcessPoolExecutor

    from shakerdesign.present.pool import exit_with_parent

    run = subprocess.Popen(["sleep", "60"])  # stands for the run, killed with SIGKILL below
    ctx = multiprocessing.get_context("forkserver")
    pool = ProcessPoolExecutor(1, mp_context=ctx, initializer=exit_with_parent,
                               initargs=(run.pid, 0.05))
    try:
        worker = pool.submit(_worker_pid).result(timeout=60)
        os.kill(worker, 0)  # alive while the run is
        run.kill()
        run.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                os.kill(worker, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            pytest.fail(f"worker {worker} still running 10 s after its run died")
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


@pytest.mark.slow  # a server importing matplotlib and the identification: seconds
def test_the_pool_draws_an_identifications_figures_as_in_process(tmp_path):
    from shakerdesign.fe_update.identify import (
        IdentifyOptions,
        identify_test,
        save_identification,
    )
    from shakerdesign.fe_update.simulated_test import modal_frf

    frf = modal_frf([1.0, 2.5], [0.02, 0.02], [[0.5, 1.0], [1.0, -0.5]])
    run = identify_test(frf, IdentifyOptions(f_range=(0.5, 4.0)))
    for sub in ("here", "pool"):
        (tmp_path / sub).mkdir()
    here = save_identification(run, tmp_path / "here")
    with figure_pool.FigurePool(workers=2,
                                preload="shakerdesign.present._identify_worker") as pool:
        if not pool.parallel:
            pytest.skip("no forkserver or a single core here: the pool draws in-process")
        drawn = save_identification(run, tmp_path / "pool", pool=pool)
    assert [p.name for p in drawn] == [p.name for p in here]
    for a, b in zip(here, drawn, strict=True):
        if a.suffix == ".png":
            assert a.read_bytes() == b.read_bytes(), a.name
