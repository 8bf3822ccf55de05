"""Reading ahead in a thread: same items in the same order, errors where they happened, a
bounded lead, and a worker that stops (and lets its source clean up) when the reader does."""

from __future__ import annotations

import threading

import pytest

from pipeline.prefetch import prefetched


def test_items_arrive_in_order_and_all_of_them() -> None:
    assert list(prefetched(range(1000), depth=3)) == list(range(1000))
    assert list(prefetched([])) == []


def test_a_source_error_is_raised_after_the_good_items() -> None:
    def source():
        yield from (1, 2, 3)
        raise OSError("disk gone")

    got: list[int] = []
    with pytest.raises(OSError, match="disk gone"):
        got.extend(prefetched(source()))
    assert got == [1, 2, 3]


def test_the_worker_stays_at_most_depth_ahead() -> None:
    depth, n = 4, 30
    taken, produced = 0, 0
    ahead: list[int] = []  # how far ahead of the consumer each item was produced
    changed = threading.Condition()

    def source():
        nonlocal produced
        for i in range(n):
            with changed:
                ahead.append(i - taken)
                produced = i + 1
                changed.notify_all()
            yield i

    stream = prefetched(source(), depth=depth)
    for k in range(n):
        assert next(stream) == k
        with changed:
            taken = k + 1
            # Before the next take the worker runs as far as it can: the ones taken, a full
            # queue and one waiting to be put (or the end of the source).
            full = min(n, taken + depth + 1)
            assert changed.wait_for(lambda f=full: produced >= f, timeout=10)
    assert max(ahead) <= depth + 1
    stream.close()


def test_closing_early_stops_the_worker_and_finishes_the_source() -> None:
    finished = threading.Event()

    def source():
        try:
            yield from range(10**9)
        finally:
            finished.set()

    stream = prefetched(source(), depth=2)
    assert [next(stream) for _ in range(5)] == [0, 1, 2, 3, 4]
    stream.close()
    assert finished.is_set()  # close() returned after the source's own clean-up
    assert not [t for t in threading.enumerate() if t.name == "frame-prefetch"]


def test_depth_must_be_positive() -> None:
    with pytest.raises(ValueError, match="at least 1"):
        prefetched([1], depth=0)
