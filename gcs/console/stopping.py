"""Stop signals in the console: gone within 5 s whatever screen is open, the vehicle left safe.

Textual's exit writes to the terminal to restore it. Once the terminal is closed (SIGHUP) that
write blocks for ever: Textual's writer thread died with the terminal and its queue fills. A
handler on the event loop (`loop.add_signal_handler`) then never runs, so the process outlived
its terminal, busy, deaf to SIGTERM and SIGINT. The handlers here are process signal handlers,
which Python runs in the main thread even while it waits on a lock, and the stop runs in a thread
of its own: the vehicle commanded home or down (the mission's `safe_stop`), the mission loop
stopped (it closes the link, which stops a simulator it started), the app asked to exit the
normal way when there is a terminal to restore (SIGINT, SIGTERM; not SIGHUP), and whatever still
runs at the deadline ends with the process, exit code 128 + the signal's number.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable

from gcs.console.session import MissionSession
from gcs.interrupt import STOP_SIGNALS

STOP_BUDGET_S = 4.0  # from the signal to the process gone, the safe stop included


class ConsoleStopper:
    """Installs the stop handlers for one console run (from the main thread)."""

    def __init__(
        self,
        session: MissionSession,
        exit_app: Callable[[int], None],
        loop_done: Callable[[float], bool],
        *,
        budget_s: float = STOP_BUDGET_S,
    ) -> None:
        """`exit_app(code)` asks the app to exit (from any thread); `loop_done(timeout)` waits
        for the mission loop to have closed the link and says whether it has."""
        self._session = session
        self._exit_app = exit_app
        self._loop_done = loop_done
        self._budget_s = budget_s
        self._started = threading.Event()
        self.signal_name: str | None = None
        self.outcome: str | None = None  # what the safe stop did, for the last line printed
        self._previous = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}

    def restore(self) -> None:
        """Put the previous handlers back (the app is done)."""
        for s, old in self._previous.items():
            signal.signal(s, old)

    def _on_signal(self, signum: int, _frame: object) -> None:
        if self._started.is_set():
            return  # the stop is under way and bounded in time
        self._started.set()
        self.signal_name = signal.Signals(signum).name
        stop = threading.Thread(target=self._stop, args=(signum,), name="console-stop", daemon=True)
        stop.start()

    def _stop(self, signum: int) -> None:
        deadline = time.monotonic() + self._budget_s
        try:
            self.outcome = self._session.safe_stop()
        except Exception as exc:  # the process must end whatever the link says
            self.outcome = f"the safe stop failed: {type(exc).__name__}: {exc}"
        code = 128 + signum
        closed = self._loop_done(max(0.0, deadline - time.monotonic() - 0.5))
        if signum != signal.SIGHUP:  # a terminal to restore: let Textual exit the normal way
            with contextlib.suppress(RuntimeError):  # its loop is closed: it is exiting already
                self._exit_app(code)
            # Python's exit waits for threads it cannot stop (MAVSDK's, a reader's): at the
            # deadline the process goes, wherever its exit is.
            time.sleep(max(0.0, deadline - time.monotonic()))
        elif not closed:
            # No loop thread (or it hangs): close the link and the simulator, in a thread of its
            # own, as the close waits for a vehicle operation in flight (a take-off: a minute).
            closer = threading.Thread(target=self._session.close, name="console-close", daemon=True)
            closer.start()
            closer.join(max(0.0, deadline - time.monotonic()))
        os._exit(code)  # still here: Textual's exit is stuck on a terminal that is gone
