"""The batch loop: submit every unit, collect results as they finish, retry a failure once.

A unit is a plain function and its arguments (both picklable: they travel to worker processes)
under a key that names it stably across runs, so a resumed run can tell which units are done. The
loop is the same whichever backend runs the units: `SerialBackend` calls them here one after the
other (what every command did before there was a batch runner), `DaskBackend` maps them over a
`distributed.Client`. Results are journalled the moment they arrive, in completion order; the
report lists them in unit order, so that a summary never depends on which worker was quicker.
"""

from __future__ import annotations

import signal
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from pipeline.errors import GcsError

if TYPE_CHECKING:
    from distributed import Client, Future

    from gcs.batch.journal import Journal
    from gcs.batch.progress import BatchProgress

ATTEMPTS = 2  # a unit that raises is run once more before it is reported as failed


@dataclass(frozen=True)
class Unit:
    """One independent piece of work: `fn(*args)` returns its JSON-able result."""

    key: str  # unique in its batch and stable across runs: what --resume matches on
    fn: Callable[..., dict[str, Any]]
    args: tuple[Any, ...] = ()


@dataclass(frozen=True)
class Outcome:
    """How one unit ended: its result, or the error of its last attempt."""

    key: str
    result: dict[str, Any] | None
    error: str | None
    attempts: int

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass
class BatchReport:
    """Every unit that finished (this run or, resumed, an earlier one), in unit order."""

    outcomes: list[Outcome]
    total: int
    resumed: int = 0  # units taken from the journal of an earlier run
    interrupted: bool = False
    stopped_by: int = signal.SIGINT  # the signal that interrupted it (Ctrl-C unless said)
    failures: list[Outcome] = field(init=False)

    def __post_init__(self) -> None:
        self.failures = [o for o in self.outcomes if not o.ok]

    @property
    def exit_code(self) -> int | None:
        """128 + the stop signal's number when interrupted (the shell's convention), else None."""
        return 128 + self.stopped_by if self.interrupted else None

    @property
    def results(self) -> dict[str, dict[str, Any]]:
        """Results of the units that succeeded, by key."""
        return {o.key: o.result for o in self.outcomes if o.result is not None}


class Backend(Protocol):
    """Where units run: `submit` queues units, `finished` yields them as they end."""

    def submit(self, units: Sequence[Unit], attempt: int) -> None: ...

    def finished(self) -> Iterator[tuple[Unit, int, dict[str, Any] | None, BaseException | None]]:
        """(unit, attempt, result, exception) per finished attempt, until none is queued."""
        ...

    def cancel(self) -> None: ...


class SerialBackend:
    """Runs the units in this process, in the order they were submitted."""

    def __init__(self) -> None:
        self._queue: deque[tuple[Unit, int]] = deque()

    def submit(self, units: Sequence[Unit], attempt: int) -> None:
        self._queue.extend((unit, attempt) for unit in units)

    def finished(self) -> Iterator[tuple[Unit, int, dict[str, Any] | None, BaseException | None]]:
        while self._queue:
            unit, attempt = self._queue.popleft()
            try:
                result = unit.fn(*unit.args)
            except Exception as exc:  # a unit's failure is reported, the batch goes on
                yield unit, attempt, None, exc
            else:
                yield unit, attempt, result, None

    def cancel(self) -> None:
        self._queue.clear()


class DaskBackend:
    """Maps the units over a `distributed.Client`: each attempt is one task on some worker."""

    def __init__(self, client: Client) -> None:
        from distributed import as_completed

        self.client = client
        self._pending: dict[Future, tuple[Unit, int]] = {}
        self._done = as_completed(loop=client.loop)

    def submit(self, units: Sequence[Unit], attempt: int) -> None:
        # One graph update for the lot (not one per unit: hundreds of those kept a loaded
        # scheduler busy enough to drop the client). pure=False: a retry is a new task, not
        # the cached failure of the first attempt.
        futures = self.client.map(call, [u.fn for u in units], [u.args for u in units], pure=False)
        for unit, future in zip(units, futures, strict=True):
            self._pending[future] = (unit, attempt)
        self._done.update(futures)

    def finished(self) -> Iterator[tuple[Unit, int, dict[str, Any] | None, BaseException | None]]:
        for future in self._done:
            unit, attempt = self._pending.pop(future)
            if future.status == "finished":
                yield unit, attempt, future.result(), None
            elif future.status == "error":
                yield unit, attempt, None, future.exception()
            elif self.client.status != "running":  # the scheduler is gone, not the unit
                raise GcsError(
                    f"lost the Dask scheduler ({self.client.status}); the units that finished "
                    "are journalled: continue with --resume"
                )
            else:  # cancelled by someone else (the dashboard, another client)
                yield unit, attempt, None, GcsError(f"task {future.status}")
            future.release()

    def cancel(self) -> None:
        self.client.cancel(list(self._pending))
        self._pending.clear()


def call(fn: Callable[..., dict[str, Any]], args: tuple[Any, ...]) -> dict[str, Any]:
    """A unit's work as one task (`Client.map` takes one function for every task)."""
    return fn(*args)


def describe(exc: BaseException) -> str:
    """One line for a unit's error: GcsErrors say it themselves, others name their type."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return text if isinstance(exc, GcsError) else f"{type(exc).__name__}: {text}".rstrip(": ")


def run_batch(
    units: Sequence[Unit],
    backend: Backend,
    *,
    journal: Journal | None = None,
    progress: BatchProgress | None = None,
) -> BatchReport:
    """Run every unit the journal does not already hold; Ctrl-C (or SIGTERM, SIGHUP: see
    `gcs.batch.run.run_units`) stops with what has finished.

    Each result is appended to the journal as it arrives. A unit that raises is submitted once
    more; if that raises too, its error is journalled and reported and the other units go on.
    """
    keys = [u.key for u in units]
    if len(set(keys)) != len(keys):
        raise GcsError("batch units must have distinct keys")
    earlier = journal.done if journal is not None else {}
    outcomes: dict[str, Outcome] = {k: o for k, o in earlier.items() if k in set(keys)}
    todo = [u for u in units if u.key not in outcomes]
    if progress is not None:
        progress.start(len(units), done=len(outcomes))
    interrupted, stopped_by = False, signal.SIGINT
    try:
        backend.submit(todo, 1)
        for unit, attempt, result, exc in backend.finished():
            if exc is not None and attempt < ATTEMPTS:
                backend.submit([unit], attempt + 1)
                continue
            outcome = Outcome(unit.key, result, None if exc is None else describe(exc), attempt)
            outcomes[unit.key] = outcome
            if journal is not None:
                journal.append(outcome)
            if progress is not None:
                progress.advance(outcome)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM/SIGHUP as gcs.interrupt raises them
        interrupted, stopped_by = True, getattr(exc, "signum", signal.SIGINT)
        backend.cancel()
    finally:
        if progress is not None:
            progress.stop()
    ordered = [outcomes[k] for k in keys if k in outcomes]
    resumed = sum(1 for k in earlier if k in set(keys))
    return BatchReport(
        ordered, len(units), resumed=resumed, interrupted=interrupted, stopped_by=stopped_by
    )
