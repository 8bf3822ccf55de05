"""Read a frame source ahead of its consumer, in a thread, through a bounded queue.

Reading a recording (file I/O, zstd, protobuf, JPEG decoding in OpenCV) spends most of its time
outside the GIL, and so do the tracker's kernels: on a second core the next frames decode while
the engine works on this one. The queue bounds the frames held in memory; a source error reaches
the consumer as the same exception, at the point in the stream where it happened.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Generator, Iterable
from typing import TypeVar, cast

T = TypeVar("T")

_ITEM, _END, _ERROR = range(3)
_POLL_S = 0.1  # how often a producer blocked on a full queue looks whether it was stopped


def prefetched(items: Iterable[T], depth: int = 8) -> Generator[T, None, None]:
    """`items` in order, produced up to `depth` ahead by a worker thread (started on first use).

    Close the returned generator (or exhaust it) to stop the worker: closing waits for it, so
    whatever the source does when it stops (its report, closing its file) has happened after.
    """
    if depth < 1:
        raise ValueError(f"prefetch depth must be at least 1, got {depth}")
    return _prefetch(items, depth)


def _prefetch(items: Iterable[T], depth: int) -> Generator[T, None, None]:
    handover: queue.Queue[tuple[int, object]] = queue.Queue(depth)
    stop = threading.Event()

    def put(kind: int, value: object) -> bool:
        while not stop.is_set():
            try:
                handover.put((kind, value), timeout=_POLL_S)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for item in items:
                if not put(_ITEM, item):
                    return
            put(_END, None)
        except BaseException as exc:  # handed to the consumer, raised there
            put(_ERROR, exc)

    worker = threading.Thread(target=produce, name="frame-prefetch", daemon=True)
    worker.start()
    try:
        while True:
            kind, value = handover.get()
            if kind == _END:
                return
            if kind == _ERROR:
                assert isinstance(value, BaseException)
                raise value
            yield cast(T, value)
    finally:
        stop.set()
        worker.join()
