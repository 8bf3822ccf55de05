"""Where a batch runs: in this process, on a `LocalCluster` of worker processes, or on an
existing Dask cluster (`dask scheduler` and `dask worker` anywhere the project is installed).

Workers are processes with one thread each: the engine and its numba kernels are single-threaded
Python, so processes, not threads, are what use more cores. A worker plugin prepares the numba
kernels once per worker as it starts (`gcs.kernels.prepare_kernels`), loading numba's on-disk
cache (`cache=True`) where it has one, so no unit pays for compilation, and gives the worker's
memory allocator back the behaviour of a plain process (`allocate_as_a_plain_process`).
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib.util
import io
import logging
import os
import signal
import threading
from collections.abc import Iterator
from typing import TYPE_CHECKING

from rich.console import Console

from gcs.batch.runner import Backend, DaskBackend, SerialBackend
from pipeline.errors import ConfigError, GcsError

if TYPE_CHECKING:
    from distributed import Client, WorkerPlugin

CONNECT_TIMEOUT_S = 5.0  # an unreachable scheduler is an error after this long, not a hang
# glibc's mallopt parameters, and the ceiling its adaptive mmap threshold rises to on 64-bit
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD_MAX = 32 * 1024 * 1024


def allocate_as_a_plain_process() -> bool:
    """Undo, in this worker, the allocator setting Dask's nanny gives every worker it starts.

    The nanny sets MALLOC_TRIM_THRESHOLD_=65536 (`distributed.nanny.pre-spawn-environ`), and any
    trim threshold switches off glibc's adaptive mmap threshold: every allocation over 128 KB (a
    frame, a tracker's feature stack, an FFT) is then a fresh mmap whose pages the kernel zeroes,
    faults in and unmaps again, each time. A tracker scene took 40 CPU-s in such a process, 15 of
    them in the kernel, against 23.5 in a plain one (the same mission, to the bit). Fixed
    thresholds at the adaptive ones' ceiling (mmap at 32 MB, trim at twice that, as the adaptive
    rule sets them) give 22.6. Done only where the variable is set (a worker without a nanny, or
    with the setting removed, allocates as it should); True if it was done. A no-op where the C
    library has no mallopt."""
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ:
        return False
    mallopt = getattr(ctypes.CDLL(None), "mallopt", None)
    if mallopt is None:
        return False
    return bool(
        mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX)
        and mallopt(_M_TRIM_THRESHOLD, 2 * _MMAP_THRESHOLD_MAX)
    )


def _worker_plugin() -> WorkerPlugin:
    from distributed import WorkerPlugin

    class WarmKernels(WorkerPlugin):
        """Prepares every worker as it joins, before it takes a unit: its allocator, and the
        numba kernels."""

        name = "uavgcs-warm-kernels"

        def setup(self, worker: object) -> None:
            from gcs.kernels import prepare_kernels

            allocate_as_a_plain_process()
            # quiet: the command has prepared them in its own process, so these load from cache
            prepare_kernels(tracker=True, stream=io.StringIO())

    return WarmKernels()


@contextlib.contextmanager
def open_backend(
    workers: int | None = None, scheduler: str | None = None, console: Console | None = None
) -> Iterator[Backend]:
    """The backend for `--workers N` / `--scheduler ADDRESS`; neither: in this process."""
    if workers is not None and scheduler is not None:
        raise ConfigError("give --workers (a local cluster) or --scheduler (an existing one)")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    if workers is None and scheduler is None:
        yield SerialBackend()
        return
    console = console or Console(stderr=True, highlight=False)
    with _client(workers, scheduler) as client:
        client.register_plugin(_worker_plugin())
        count = len(client.scheduler_info().get("workers", {}))
        where = "a local cluster" if workers else scheduler
        line = f"dask: {where}, {count} workers; dashboard {_dashboard(client)}"
        console.print(line, soft_wrap=True)
        if count == 0:
            console.print("dask: the scheduler has no workers yet; units wait for one to join")
        yield DaskBackend(client)


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None) -> Iterator[Client]:
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise GcsError(
                f"cannot reach the Dask scheduler at {scheduler} within "
                f"{CONNECT_TIMEOUT_S:.0f} s (is `dask scheduler` running there?)"
            ) from exc
        except ValueError as exc:  # a malformed address or an unknown protocol
            raise ConfigError(f"--scheduler {scheduler}: {exc}") from exc
        with client:
            yield client
        return
    # A loaded machine (the cores shared with other work) stalls event loops for seconds: give
    # its connections longer than the default 30 s before they count as dead.
    with dask.config.set({"distributed.comm.timeouts.tcp": "300s"}):
        with _sigint_ignored():  # the workers inherit it; Ctrl-C is this process's to handle
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # any free port: other clusters may run on this machine
                silence_logs=logging.ERROR,
            )
        with cluster, Client(cluster, set_as_default=False) as client:
            yield client


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT while worker processes start, so they inherit that: a Ctrl-C in the
    terminal reaches the whole process group, and workers killed by it mid-task would print
    tracebacks; the batch instead stops them itself after writing what finished."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _dashboard(client: Client) -> str:
    """The dashboard's address; its pages need bokeh where the scheduler runs (a lambda, so the
    scheduler need not have uavgcs installed to answer)."""
    served = "dashboard" in client.scheduler_info().get("services", {})
    if not served or not client.run_on_scheduler(lambda: bool(importlib.util.find_spec("bokeh"))):
        return "none (needs bokeh where the scheduler runs)"
    return str(client.dashboard_link)
