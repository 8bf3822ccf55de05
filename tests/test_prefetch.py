"""Reading ahead in a thread: same items in the same order, errors where they happened, a
bounded lead, and a worker that stops (and lets its source clean up) when the reader does."""

from __future__ import annotations

import threading
import time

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
    produced = []

    def source():
        for i in range(100):
            produced.append(i)
            yield i

    stream = prefetched(source(), depth=4)
    assert next(stream) == 0
    time.sleep(0.3)  # time enough to run far ahead if it could
    assert len(produced) <= 1 + 4 + 1  # the one taken, a full queue, one waiting to be put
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
