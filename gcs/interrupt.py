"""Stop signals: SIGINT, SIGTERM and SIGHUP end a run the same way, through one exception.

A run can be blocked anywhere when the operator presses Ctrl-C, a supervisor sends SIGTERM or the
terminal closes (SIGHUP): pacing the clock, waiting for a take-off, reading a frame. Python runs
signal handlers in the main thread between bytecodes and wakes blocking waits for them, so
raising from the handler reaches the run wherever it is, and its safe-stop path (command the
vehicle home, write the summary, close recordings) runs from there. Only the first signal
raises: a second one while that path runs must not cut it short (it is bounded in time anyway).
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """A stop signal arrived. A KeyboardInterrupt, so `except Exception` does not swallow it."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        self.name = signal.Signals(signum).name
        super().__init__(self.name)

    @property
    def exit_code(self) -> int:
        """The shell's convention for a process ended by a signal: 128 + its number."""
        return 128 + self.signum


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, the first stop signal raises `Interrupted` in the main thread; later
    ones are ignored. The previous handlers come back when the block ends."""
    fired: list[int] = []

    def handler(signum: int, _frame: object) -> None:
        if not fired:
            fired.append(signum)
            raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)
