"""Per-model work shared inside `shared_work`, keyed by the inputs' content."""

import numpy as np

from shakerdesign.core import shared_work
from shakerdesign.core.shared_work import shared


def test_work_is_kept_only_inside_the_block_and_only_for_equal_inputs():
    calls = []

    def work(a):
        calls.append(1)
        return a.sum()

    a = np.arange(4.0)
    shared_work.clear()
    assert [shared("t", [a], lambda: work(a)) for _ in range(2)] == [6.0, 6.0]
    assert len(calls) == 2  # outside: computed every time
    with shared_work.shared_work():
        shared("t", [a], lambda: work(a))
        shared("t", [a.copy()], lambda: work(a))  # an equal copy finds it
        b = a.copy()
        b[0] = 1e-300  # one entry differs: computed again
        shared("t", [b], lambda: work(b))
        shared("t", [a.reshape(2, 2)], lambda: work(a))  # another shape: computed again
    assert len(calls) == 5
    assert shared_work.computed["t"] == 3 and shared_work.reused["t"] == 1
    assert not shared_work.sharing()


def test_kept_arrays_are_read_only_and_the_store_is_bounded():
    shared_work.clear()
    with shared_work.shared_work():
        out = shared("r", [np.zeros(1)], lambda: np.ones(3))
        assert not out.flags.writeable
        for i in range(shared_work.MAX_ENTRIES + 5):
            shared("r", [np.full(1, float(i))], lambda: 0)
    assert len(shared_work._store) == shared_work.MAX_ENTRIES
    shared_work.clear()


def test_results_past_the_byte_bound_are_computed_but_not_kept(monkeypatch):
    shared_work.clear()
    monkeypatch.setattr(shared_work, "MAX_BYTES", 1000)
    with shared_work.shared_work():
        for _ in range(2):
            shared("big", [np.zeros(1)], lambda: np.zeros(200))  # 1600 bytes
        shared("small", [np.zeros(1)], lambda: np.zeros(10))
    assert shared_work.computed["big"] == 2 and len(shared_work._store) == 1
    shared_work.release()
    assert not shared_work._store and shared_work.computed["small"] == 1
