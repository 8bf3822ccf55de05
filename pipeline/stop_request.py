"""A request to stop a loop at its next step, and the loop's word on where it is.

An operator's Ctrl-C (or a supervisor's SIGTERM) must not cut a loop inside a write: a recording
cut half-way through a record is not a recording any more. So the stop is a flag that the loop
reads between its steps (`requested`); it then ends the way it would at the end of its input,
closing what it writes. The loop also says where it is, so whoever asked can tell whether it
can be stopped harder (`gcs.interrupt.stop_requested`) when it does not stop by itself (a stalled
stream, a long wait): before it `listen`s there is nothing to close; while it is `stepping` it
must not be cut; once it has `acknowledge`d (seen the request, or ended) what is left is bounded.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


class StopRequest:
    """Set once by whoever wants the loop to stop; read by the loop between its steps."""

    def __init__(self) -> None:
        self._requested = threading.Event()
        self._listening = threading.Event()
        self._acknowledged = threading.Event()
        # set with the request, for a wait that should end early (MissionClock.wait clears it)
        self.wakeup = threading.Event()
        self.stepping = False  # inside a step: a write may be under way
        self.reason: str | None = None  # what asked, for the summary ("SIGTERM")

    def request(self, reason: str) -> None:
        """Ask the loop to stop; the first reason is the one kept."""
        if not self._requested.is_set():
            self.reason = reason
            self._requested.set()
            self.wakeup.set()

    @property
    def requested(self) -> bool:
        return self._requested.is_set()

    def listen(self) -> None:
        """A loop has started and reads the request between its steps."""
        self._listening.set()

    @property
    def listening(self) -> bool:
        return self._listening.is_set()

    @contextlib.contextmanager
    def step(self) -> Iterator[None]:
        """Around one step of the loop: the part that must not be cut short."""
        self.stepping = True
        try:
            yield
        finally:
            self.stepping = False

    def acknowledge(self) -> None:
        """The loop has seen the request, or has ended: what is left of the run is bounded."""
        self._acknowledged.set()

    @property
    def acknowledged(self) -> bool:
        return self._acknowledged.is_set()

    def wait_acknowledged(self, timeout: float) -> bool:
        return self._acknowledged.wait(timeout)

    def steps(self, items: Iterable[T]) -> Iterator[T]:
        """`items` until a stop is requested, for a loop that is nothing more: it listens from
        the first, the caller's work on each item is a step, and it acknowledges at the end."""
        self.listen()
        try:
            for item in items:  # the wait for the next item is not a step: it may be cut
                with self.step():
                    if self.requested:
                        return
                    yield item
        finally:
            self.acknowledge()
