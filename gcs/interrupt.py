"""Stop signals: SIGINT, SIGTERM and SIGHUP end a run the same way, through one exception.

A run can be blocked anywhere when the operator presses Ctrl-C, a supervisor sends SIGTERM or the
terminal closes (SIGHUP): pacing the clock, waiting for a take-off, reading a frame. Python runs
signal handlers in the main thread between bytecodes and wakes blocking waits for them, so
raising from the handler reaches the run wherever it is, and its safe-stop path (command the
vehicle home, write the summary, close recordings) runs from there. Only the first signal
raises: a second one while that path runs must not cut it short (it is bounded in time anyway).

A run that writes as it goes (`replay --out`, `record-sequence`) is not cut at an arbitrary
bytecode: `stop_requested` turns the first signal into a `StopRequest` that its loop reads between
steps, so the recording is closed whole. Only if the loop has not seen the request within
`GRACE_S` (a stalled stream, a long wait) is `Interrupted` raised, between its steps.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

from pipeline.stop_request import StopRequest

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
GRACE_S = 2.0  # how long a loop has to see a stop request before it is interrupted between steps
FORCING_THREAD = "uavgcs-stop-forcing"  # the thread that interrupts a loop past the grace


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


def exit_code(stop: StopRequest) -> int:
    """128 + the number of the signal that asked `stop` (its reason is the signal's name)."""
    assert stop.reason is not None
    return 128 + signal.Signals[stop.reason].value


@contextlib.contextmanager
def stop_requested(command: str, grace_s: float = GRACE_S) -> Iterator[StopRequest]:
    """Within the block, the first stop signal asks the yielded `StopRequest` (its reason: the
    signal's name), which a loop reads between its steps.

    Before any loop listens there is nothing to close: the process ends at once with 128 + the
    signal's number, saying so on stderr as `command` (an exception could land inside numba's
    compiler, which swallows it). A loop that has not acknowledged the request within `grace_s`
    (it waits for a frame that does not come) is interrupted (`Interrupted`) between its steps,
    never inside one. Once acknowledged, later signals are ignored: the loop is closing its
    files. The previous handlers come back at the end.
    """
    stop = StopRequest()
    ended = threading.Event()
    sending = threading.Lock()  # held by the forcing thread while it looks and signals
    raised: list[int] = []

    def handler(signum: int, _frame: object) -> None:
        name = signal.Signals(signum).name
        if ended.is_set():
            return  # the block is over (the forcing thread's last signal)
        if not stop.listening:
            print(f"{command}: {name} before the run began: stopped", file=sys.stderr, flush=True)
            sys.stdout.flush()
            os._exit(128 + signum)
        if not stop.requested:
            stop.request(name)
            threading.Thread(
                target=_force,
                args=(stop, signum, grace_s, ended, sending),
                name=FORCING_THREAD,
                daemon=True,
            ).start()
        elif not (stop.acknowledged or stop.stepping or raised):
            raised.append(signum)
            raise Interrupted(signal.Signals[stop.reason or name].value)

    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield stop
    finally:
        ended.set()
        with sending:  # no signal of the forcing thread arrives once the old handlers are back
            for s, old in previous.items():
                signal.signal(s, old)


def _force(
    stop: StopRequest,
    signum: int,
    grace_s: float,
    ended: threading.Event,
    sending: threading.Lock,
) -> None:
    """After `grace_s`, interrupt the main thread whenever it is between steps, until its loop
    has acknowledged the request (or the block ended). The handler looks again in the main
    thread, so a step that began meanwhile is not cut either."""
    main = threading.main_thread().ident
    assert main is not None
    if stop.wait_acknowledged(grace_s):
        return
    while True:
        with sending:
            if stop.acknowledged or ended.is_set():
                return
            if not stop.stepping:  # a real signal: it also wakes a blocking wait (a lock)
                signal.pthread_kill(main, signum)
        stop.wait_acknowledged(0.25)
