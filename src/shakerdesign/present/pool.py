"""A run's figures drawn by worker processes while the command files are written.

matplotlib draws on one core, and a design run's six figures took longer than the design
itself (1.4 s of CPU against 0.8 s for the demo). :class:`FigurePool` starts a ``forkserver``
that imports matplotlib and this package in the background while the job loads and designs on
the main process, so neither import waits for the other; when the design is done its figures
are split over two workers forked from that server and drawn side by side while the main
process writes the command files and the summary. The files are the same bytes as those drawn
in-process (``tests/test_figure_pool.py``).

Where there is one core, no ``forkserver`` (Windows) or a worker dies, the figures are drawn
in-process as before. Library calls (``DesignResult.save`` from a notebook) draw in-process
unless given a pool; the CLI gives one to every run that writes figures.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import sys
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

#: Worker processes (at most the cores this process may use); the environment variable
#: ``SHAKERDESIGN_FIGURE_WORKERS`` overrides it, and 0 or 1 draws every figure in-process.
WORKERS = 2
WORKERS_ENV = "SHAKERDESIGN_FIGURE_WORKERS"
#: Relative drawing cost of each figure (measured on the demo: a floors figure has ten panels),
#: used to split the figures evenly over the workers.
COST = {"floors.png": 3.8, "floors_displacement.png": 3.8, "command.png": 2.5,
        "transfer_function.png": 1.6, "refinement.png": 1.4, "errors.png": 1.1,
        # an identification's (``identify``), measured on whitenoise_01
        "frf_fit.png": 3.2, "frf_coherence.png": 1.7, "mode_shapes.png": 1.5,
        "quality.png": 1.0, "stabilisation.png": 0.9}
#: The design's figures: the module the server preloads and the function that draws them.
DESIGN_PRELOAD = "shakerdesign.present._worker"
DESIGN_RENDER = "shakerdesign.present.figures:render_design_figures"


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _workers_from_env() -> int:
    from shakerdesign.core.errors import InputError

    text = os.environ.get(WORKERS_ENV, "").strip()
    if not text:
        return WORKERS
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise InputError(f"environment {WORKERS_ENV}={text!r}: expected a whole number >= 0 "
                         "(0 or 1 draws the figures in-process)")
    return value


def split(names: list[str], n: int) -> list[list[str]]:
    """``names`` in ``n`` groups of about equal cost (largest first onto the lightest group)."""
    groups: list[list[str]] = [[] for _ in range(n)]
    load = [0.0] * n
    for name in sorted(names, key=lambda nm: -COST.get(nm, 1.0)):
        k = load.index(min(load))
        groups[k].append(name)
        load[k] += COST.get(name, 1.0)
    return [g for g in groups if g]


def _renderer(spec: str):
    """``"module:function"`` -> the function (a name pickles where a function might not)."""
    import importlib

    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


def draw(payload: bytes, out_dir: str, names: list[str], render: str = DESIGN_RENDER
         ) -> list[str]:
    """In a worker: write the figures ``names`` of the pickled run ``payload`` into
    ``out_dir`` with ``render`` (``"module:function"``, called as ``(run, out_dir, names)``);
    their paths."""
    run = pickle.loads(payload)
    return [str(p) for p in _renderer(render)(run, out_dir, names)]


@contextlib.contextmanager
def _quiet_std_streams():
    """The server (and so its workers) gets /dev/null for stdout and stderr, not ours: a pipe
    reading this command's output ends when the command does, not when the server has torn
    down matplotlib (0.2 s later). The workers' errors come back through their results."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


class PendingFigures:
    """Figures being drawn; :meth:`result` waits for them and returns their paths in
    :func:`~shakerdesign.present.figures.design_figure_names` order."""

    def __init__(self, run, out_dir: Path, names: list[str], futures: list[Future] | None,
                 render: str = DESIGN_RENDER):
        self._run, self._out, self._names, self._futures = run, out_dir, names, futures
        self._render = render

    @property
    def parallel(self) -> bool:
        """Whether worker processes draw them (False: drawn here by :meth:`result`)."""
        return self._futures is not None

    def result(self) -> list[Path]:
        render = _renderer(self._render)
        if self._futures is None:
            return render(self._run, self._out, self._names)
        done: list[str] = []
        try:
            for future in self._futures:
                done.extend(future.result())
        except BrokenProcessPool:  # a worker died (out of memory, killed): draw them here
            return render(self._run, self._out, self._names)
        by_name = {Path(p).name: Path(p) for p in done}
        return [by_name[name] for name in self._names]

    def settle(self) -> None:
        """Wait for the workers without their results (the run failed; its folder goes)."""
        for future in self._futures or []:
            future.cancel()
        for future in self._futures or []:
            try:
                future.exception()
            except BaseException:  # noqa: BLE001 - cancelled or broken: nothing more to wait for
                pass


#: How often a figure worker looks whether the run that started it is still alive (s).
PARENT_POLL_S = 0.5


def exit_with_parent(pid: int, poll_s: float = PARENT_POLL_S) -> None:
    """In a worker: a daemon thread that ends the process once process ``pid`` is gone.

    A forkserver worker's parent is the server, not the run: a run killed by SIGKILL runs no
    cleanup, and its workers (about 140 MB each) would go on drawing into a removed folder.
    """
    import threading

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # the pid was reused by another user's process
                os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


class FigurePool:
    """Worker processes for a run's figures, their server started at once (see the module).

    Use as a context manager around the design and its ``save``::

        with FigurePool() as pool:
            result = sd.design(**job)
            result.save(out, pool=pool)
    """

    def __init__(self, workers: int | None = None, *, preload: str = DESIGN_PRELOAD):
        if workers is None:
            workers = _workers_from_env()
        self.workers = max(1, min(workers, _cores()))
        self._ctx: Any = None
        self._executor: ProcessPoolExecutor | None = None
        #: the module the server imports once (:data:`DESIGN_PRELOAD` for a design's figures)
        self.preload = preload
        if self.workers > 1 and "forkserver" in multiprocessing.get_all_start_methods():
            self._start_server()

    def _start_server(self) -> None:
        from multiprocessing import forkserver

        ctx = multiprocessing.get_context("forkserver")
        # the server imports these once, in the background (this returns at once); every
        # worker is forked from it with them loaded
        ctx.set_forkserver_preload([self.preload])
        try:
            with _quiet_std_streams():
                forkserver.ensure_running()
        except OSError:  # no processes to be had: the figures are drawn here
            return
        self._ctx = ctx

    @property
    def parallel(self) -> bool:
        return self._ctx is not None

    def submit(self, run, out_dir, names: list[str] | None = None,
               render: str = DESIGN_RENDER) -> PendingFigures:
        """Start drawing ``run``'s figures ``names`` into ``out_dir`` with ``render``
        (``"module:function"``, see :func:`draw`; default a design's figures, ``names``
        default all it gets)."""
        out = Path(out_dir)
        if names is None:
            from shakerdesign.present.figures import design_figure_names

            names = design_figure_names(run)
        names = list(names)
        if self._ctx is None or len(names) < 2:
            return PendingFigures(run, out, names, None, render)
        groups = split(names, self.workers)
        try:
            payload = pickle.dumps(run, protocol=pickle.HIGHEST_PROTOCOL)  # once, for all
        except Exception:  # noqa: BLE001 - a run that does not pickle is drawn here
            return PendingFigures(run, out, names, None, render)
        try:
            if self._executor is None:
                self._executor = ProcessPoolExecutor(len(groups), mp_context=self._ctx,
                                                     initializer=exit_with_parent,
                                                     initargs=(os.getpid(),))
            futures = [self._executor.submit(draw, payload, str(out), group, render)
                       for group in groups]
        except (BrokenProcessPool, OSError, RuntimeError):
            futures = None
        return PendingFigures(run, out, names, futures, render)

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def __enter__(self) -> FigurePool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
