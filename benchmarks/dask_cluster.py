"""A Dask cluster of separate processes on this machine: a ``dask scheduler`` and ``dask worker``
processes talking TCP on localhost, as a research group's cluster does across machines.

Used to check the sweep's ``scheduler`` address path end to end (``bench_sweep.py`` and
``tests/study/test_sweep.py``): unlike a ``LocalCluster``, nothing is shared with the calling
process but the sockets and the files.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Seconds to wait for the scheduler's address file and for the workers to register.
START_TIMEOUT_S = 60.0


def _dask(*args: str) -> list[str]:
    return [sys.executable, "-m", "dask", *args]


def _stop(procs: list[subprocess.Popen]) -> None:
    for proc in reversed(procs):  # workers first, the scheduler last
        if proc.poll() is None:
            proc.terminate()
    for proc in procs:
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def _address(info: Path) -> str | None:
    try:
        return json.loads(info.read_text())["address"]
    except (OSError, ValueError, KeyError):  # not written yet, or half written
        return None


def _wait_for(check, what: str, procs: list[subprocess.Popen], log: Path):
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        if any(p.poll() is not None for p in procs):
            break
        time.sleep(0.2)
    raise RuntimeError(f"dask cluster: {what} did not come up; its log:\n"
                       f"{log.read_text()[-3000:]}")


@contextlib.contextmanager
def tcp_cluster(n_workers: int = 2, *, threads: int = 1, env: dict | None = None):
    """Start a scheduler and ``n_workers`` single-threaded worker processes on 127.0.0.1 (free
    ports chosen by the system), yield the scheduler's ``tcp://`` address, stop them all.

    ``env``: extra environment of the processes (the data path, ``PYTHONPATH``); the workers'
    BLAS threads are capped at ``threads`` (the sweep caps them again per batch).
    """
    from dask.distributed import Client

    from shakerdesign.study._threads import blas_env

    procs: list[subprocess.Popen] = []
    with tempfile.TemporaryDirectory(prefix="sd-dask-") as tmp:
        folder = Path(tmp)
        info, log = folder / "scheduler.json", folder / "cluster.log"
        child_env = {**os.environ, **blas_env(threads), **(env or {})}
        with open(log, "wb") as out:
            try:
                procs.append(subprocess.Popen(
                    _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                          "--scheduler-file", str(info), "--idle-timeout", "3600"),
                    stdout=out, stderr=subprocess.STDOUT, env=child_env, cwd=tmp))
                address = _wait_for(lambda: _address(info), "the scheduler", procs, log)
                for _ in range(n_workers):
                    procs.append(subprocess.Popen(
                        _dask("worker", "--scheduler-file", str(info), "--host", "127.0.0.1",
                              "--nthreads", "1", "--no-nanny", "--no-dashboard",
                              "--memory-limit", "0", "--death-timeout", "60",
                              "--local-directory", tmp),
                        stdout=out, stderr=subprocess.STDOUT, env=child_env, cwd=tmp))
                with Client(address, timeout="20s") as client:
                    _wait_for(lambda: len(client.nthreads()) >= n_workers,
                              f"{n_workers} workers", procs, log)
                yield address
            finally:
                _stop(procs)
