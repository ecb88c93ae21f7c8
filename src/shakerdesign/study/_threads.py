"""Cap the BLAS threads of this process (studies run many small products, often side by side).

Small matrix products split over several BLAS threads are slower than on one, and far slower
when other processes hold the cores: a study of 300 sampled buildings took 3 s on one thread and
77 s on two threads of a busy two-core machine. ``threadpoolctl`` does this for every BLAS; when
it is not installed, the OpenBLAS libraries numpy and scipy ship are set through their own
``*_set_num_threads`` entry points (Linux), and anything else is left alone.
"""

from __future__ import annotations

import contextlib
import ctypes
import os

ENV_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def blas_env(threads: int) -> dict:
    """Environment variables that cap BLAS threads in a process started with them."""
    return {name: str(int(threads)) for name in ENV_VARS}


def _openblas_handles() -> list:
    """(get, set) entry points of every OpenBLAS loaded in this process."""
    try:
        with open("/proc/self/maps") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line.lower()}
    except OSError:
        return []
    handles = []
    for path in sorted(paths):
        if not os.path.isfile(path):
            continue
        lib = ctypes.CDLL(path)
        for stem in ("scipy_openblas", "openblas"):
            for suffix in ("64_", ""):
                get = getattr(lib, f"{stem}_get_num_threads{suffix}", None)
                put = getattr(lib, f"{stem}_set_num_threads{suffix}", None)
                if get is not None and put is not None:
                    handles.append((get, put))
                    break
            else:
                continue
            break
    return handles


@contextlib.contextmanager
def blas_threads(threads: int | None):
    """Run the block with at most ``threads`` BLAS threads (None: leave as is)."""
    if threads is None:
        yield
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        threadpool_limits = None
    if threadpool_limits is not None:
        with threadpool_limits(limits=int(threads), user_api="blas"):
            yield
        return
    import numpy  # noqa: F401  (loads numpy's OpenBLAS so that it can be found)

    handles = _openblas_handles()
    before = [get() for get, _ in handles]
    for _, put in handles:
        put(int(threads))
    try:
        yield
    finally:
        for (_, put), n in zip(handles, before, strict=True):
            put(n)
