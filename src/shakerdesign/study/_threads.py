"""Cap the BLAS threads of this process (studies run many small products, often side by side).

Small matrix products split over several BLAS threads are slower than on one, and far slower
when other processes hold the cores: a study of 300 sampled buildings took 3 s on one thread and
77 s on two threads of a busy two-core machine, and two sweep workers of two BLAS threads each
oversubscribe two cores. ``threadpoolctl`` sets every BLAS (and OpenMP) pool loaded in the
process, including those of a Dask worker started by hand, which no environment variable
reaches once it runs.
"""

from __future__ import annotations

import contextlib

ENV_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def blas_env(threads: int) -> dict:
    """Environment variables that cap BLAS threads in a process started with them."""
    return {name: str(int(threads)) for name in ENV_VARS}


@contextlib.contextmanager
def blas_threads(threads: int | None):
    """Run the block with at most ``threads`` BLAS threads (None: leave as is)."""
    if threads is None:
        yield
        return
    import numpy  # noqa: F401  (loads numpy's BLAS, so that threadpoolctl finds it)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=int(threads), user_api="blas"):
        yield
