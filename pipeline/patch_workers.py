"""Threads that share one frame's patch work between the cores.

Sampling a patch (OpenCV's warpAffine), its features (numba kernels compiled nogil) and its FFT
(scipy's pocketfft) all release the GIL, and every patch is independent of the others, so the
patches of a frame split into contiguous chunks run on two cores at once and give the same
numbers as one batch. Ten targets at 640x480 spend most of their frame there.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")


@functools.cache
def _pool(helpers: int, role: str = "chunks") -> ThreadPoolExecutor:
    """A pool per role: a chunk never queues behind the overlapped task of `run_both`."""
    return ThreadPoolExecutor(max_workers=helpers, thread_name_prefix=f"kcf-{role}")


def map_chunks(fn: Callable[[Sequence[T]], R], items: Sequence[T], workers: int) -> list[R]:
    """`fn` over up to `workers` contiguous chunks of `items` (the calling thread runs the
    first), results in the chunks' order. One chunk, on the calling thread, when there is only
    one item or one worker."""
    n = min(workers, len(items))
    if n <= 1:
        return [fn(items)]
    bounds = [len(items) * k // n for k in range(n + 1)]
    chunks = [items[bounds[k] : bounds[k + 1]] for k in range(n)]
    futures = [_pool(n - 1).submit(fn, chunk) for chunk in chunks[1:]]
    first = fn(chunks[0])
    return [first, *(f.result() for f in futures)]


def run_both(first: Callable[[], R], second: Callable[[], T], workers: int) -> tuple[R, T]:
    """`first()` on the calling thread while `second()` runs on a worker (one after the other
    with a single worker); the two must not touch the same state."""
    if workers <= 1:
        return first(), second()
    future = _pool(1, "overlap").submit(second)
    return first(), future.result()
