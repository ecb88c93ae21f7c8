"""Where a sweep's cases run: in this process, on joblib's loky workers, or on a Dask cluster.

The cases go to the workers in batches (:func:`batches`), not one task per case: a worker keeps
its imports, its BLAS setting and the per-model work it computed (``core.shared_work``) from one
batch to the next, and a task's round trip is paid per batch. The batches shrink towards the end
(guided scheduling: each about the remaining cases over twice the workers) so that no worker is
left with a long batch while the others are idle.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

from shakerdesign.core.errors import InputError

#: Each batch holds about the remaining cases over this many times the workers.
BATCHES_PER_WORKER = 2


def batches(tasks: list, workers: int) -> list[list]:
    """``tasks`` in consecutive batches, largest first, for ``workers`` workers.

    Examples
    --------
    >>> [len(b) for b in batches(list(range(40)), 2)]
    [10, 8, 6, 4, 3, 3, 2, 1, 1, 1, 1]
    >>> batches([1, 2, 3], 1)
    [[1, 2], [3]]
    """
    out, start = [], 0
    while start < len(tasks):
        size = max(1, math.ceil((len(tasks) - start) / (BATCHES_PER_WORKER * workers)))
        out.append(tasks[start:start + size])
        start += size
    return out


def iter_joblib(run_batch: Callable, tasks: list, workers: int, threads: int) -> Iterator:
    """The records of ``tasks`` as they finish: in this process for one worker (case by
    case), else on ``workers`` loky processes in batches."""
    if workers == 1:
        for task in tasks:
            yield from run_batch([task])
        return
    from joblib import Parallel, delayed, parallel_config

    with parallel_config(backend="loky", inner_max_num_threads=threads):
        for records in Parallel(n_jobs=workers, batch_size=1,
                                return_as="generator_unordered")(
                delayed(run_batch)(b) for b in batches(tasks, workers)):
            yield from records


def iter_dask(run_batch: Callable, tasks: list, options, say) -> Iterator:
    """The records of ``tasks`` run in batches on a Dask ``LocalCluster`` of
    ``options.workers`` processes (``options.scheduler == "local"``) or on the workers of the
    scheduler at that address."""
    scheduler, threads = options.scheduler, options.threads
    try:
        import dask
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError(f"`scheduler` {scheduler}: Dask is not installed; pip install "
                         "'shakerdesign[sweep]' (dask[distributed]), or run without `scheduler` "
                         "(joblib)") from None

    from shakerdesign.study._threads import blas_env

    cluster = None
    if scheduler == "local":
        with dask.config.set({"distributed.nanny.pre-spawn-environ": blas_env(threads)}):
            cluster = LocalCluster(n_workers=options.workers, threads_per_worker=1,
                                   processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"`scheduler` {scheduler}: cannot reach the Dask scheduler "
                             f"({exc})") from None
    try:
        slots = client.nthreads()  # {worker: threads}: the cases it runs side by side
        say(f"  dask: {len(slots)} workers at {client.scheduler.address}")
        futures = client.map(run_batch, batches(tasks, max(1, sum(slots.values()))),
                             pure=False)
        for future in as_completed(futures):
            yield from future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
