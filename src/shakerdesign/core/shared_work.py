"""Per-model work shared by many designs on one model (a sweep's cases), keyed by its matrices.

A sweep designs tens to thousands of cases on one building: the same modal decomposition, the
same frequency responses on the same grid and the same block-diagonal form of the QP's state
matrix each time. Inside :func:`shared_work` those results are kept and handed to every later
call with the same inputs; the key is a SHA-1 of the input arrays' bytes, shapes and dtypes (and
of the scalars that change the result), so an equal model built again in another case finds
them, and a model differing in one entry does not. Outside :func:`shared_work` nothing is kept
and every call computes afresh, so a single design is unchanged.

The store lives in the process (a worker keeps it from one batch of cases to the next), holds
at most :data:`MAX_ENTRIES` results and :data:`MAX_BYTES` of arrays, and drops the least
recently used. Results handed out are shared: the callers treat them as read-only (the
array-valued ones are marked so).
"""

from __future__ import annotations

import contextlib
import hashlib
import threading
from collections import Counter, OrderedDict
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

#: Results kept at most (a few models' decompositions and grids; least recently used dropped).
MAX_ENTRIES = 64
#: Array bytes kept at most (a 400-DOF model's modal form alone is about 20 MB).
MAX_BYTES = 256 * 2**20

_lock = threading.Lock()
_store: OrderedDict[tuple[str, str], tuple[Any, int]] = OrderedDict()
_active = 0
#: Computations (misses) and reuses (hits) by kind, since the process started.
computed: Counter[str] = Counter()
reused: Counter[str] = Counter()


def content_key(arrays: Iterable, extra: tuple = ()) -> str:
    """SHA-1 of the arrays (bytes, shape, dtype; None allowed) and of ``repr(extra)``.

    Examples
    --------
    >>> import numpy as np
    >>> a = np.eye(2)
    >>> content_key([a]) == content_key([a.copy()]) != content_key([2 * a])
    True
    """
    h = hashlib.sha1()
    for a in arrays:
        if a is None:
            h.update(b"none;")
            continue
        if hasattr(a, "tocsr"):  # a sparse matrix: its CSR arrays
            a = a.tocsr()
            h.update(f"csr{a.shape};".encode())
            for part in (a.data, a.indices, a.indptr):
                h.update(np.ascontiguousarray(part).tobytes())
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape};".encode())
        h.update(a.tobytes())
    h.update(repr(extra).encode())
    return h.hexdigest()


def sharing() -> bool:
    """Whether this call is inside :func:`shared_work`."""
    return _active > 0


@contextlib.contextmanager
def shared_work():
    """Share per-model work between the calls inside the block (nestable).

    Examples
    --------
    >>> calls = []
    >>> def work():
    ...     calls.append(1)
    ...     return 42
    >>> with shared_work():
    ...     [shared("doc-example", [np.arange(3.0)], work) for _ in range(3)]
    [42, 42, 42]
    >>> len(calls)
    1
    """
    global _active
    with _lock:
        _active += 1
    try:
        yield
    finally:
        with _lock:
            _active -= 1


def shared(kind: str, arrays: Iterable, compute: Callable[[], T], extra: tuple = ()) -> T:
    """``compute()``, or the result kept for the same ``kind`` and inputs inside
    :func:`shared_work` (``arrays`` and ``extra`` are everything the result depends on)."""
    if not sharing():
        return compute()
    key = (kind, content_key(arrays, extra))
    with _lock:
        if key in _store:
            _store.move_to_end(key)
            reused[kind] += 1
            return _store[key][0]
    value = compute()
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
    size = _nbytes(value)
    with _lock:
        computed[kind] += 1
        if size <= MAX_BYTES:
            _store[key] = (value, size)
        while len(_store) > MAX_ENTRIES or sum(n for _, n in _store.values()) > MAX_BYTES:
            _store.popitem(last=False)
    return value


def _nbytes(value, depth: int = 0) -> int:
    """The array bytes a result holds (arrays, sparse matrices, and those in its tuples,
    lists and attributes, two levels deep)."""
    if isinstance(value, np.ndarray):
        return value.nbytes
    if hasattr(value, "tocsr") and hasattr(value, "data"):
        return int(value.data.nbytes)
    if depth >= 2:
        return 0
    if isinstance(value, tuple | list):
        return sum(_nbytes(v, depth + 1) for v in value)
    if hasattr(value, "__dict__"):
        return sum(_nbytes(v, depth + 1) for v in vars(value).values())
    return 0


def release() -> None:
    """Forget every kept result (the counts stay)."""
    with _lock:
        _store.clear()


def clear() -> None:
    """Forget every kept result (and the counts)."""
    with _lock:
        _store.clear()
        computed.clear()
        reused.clear()
