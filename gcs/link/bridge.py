"""The thread/asyncio bridge: an asyncio event loop in its own thread, called from sync code.

MAVSDK's client is asyncio and the engine steps synchronously, once per frame. `LoopThread` runs
one event loop in a daemon thread for the link's whole life; the caller's thread runs a coroutine
on it and waits for the result with a timeout (`run`), pokes it (`call_soon`), or stops it
(`close`). Nothing else crosses between the two threads but the link's locked state.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import threading
from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

from pipeline.errors import VehicleError

T = TypeVar("T")


class LoopThread:
    """One asyncio loop in a daemon thread named `name`."""

    def __init__(self, name: str) -> None:
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self.loop.run_forever, name=name, daemon=True)
        self._thread.start()
        self.closed = False
        self._lock = threading.Lock()
        self._running: set[concurrent.futures.Future] = set()  # what run() callers wait on

    def run(self, coro: Coroutine[Any, Any, T], timeout: float) -> T:
        """Run `coro` on the loop and wait for its result; a VehicleError after `timeout` s."""
        if self.closed:
            coro.close()
            raise VehicleError("the vehicle link is closed")
        fut = asyncio.run_coroutine_threadsafe(coro, self.loop)
        with self._lock:
            self._running.add(fut)
        try:
            return fut.result(timeout)
        except TimeoutError:
            fut.cancel()
            raise VehicleError(f"the vehicle did not answer within {timeout:g} s") from None
        except concurrent.futures.CancelledError:
            raise VehicleError("stopped: the run is ending") from None
        except BaseException:  # a stop signal: a take-off left running would fly on after it
            fut.cancel()
            raise
        finally:
            with self._lock:
                self._running.discard(fut)

    def cancel_running(self) -> None:
        """Cancel every coroutine a `run()` caller waits on (their callers get a VehicleError)."""
        with self._lock:
            running = list(self._running)
        for fut in running:
            fut.cancel()

    def call_soon(self, fn: Callable[[], object]) -> None:
        """Run `fn` on the loop's thread at its next turn."""
        self.loop.call_soon_threadsafe(fn)

    def close(self, shutdown: Coroutine[Any, Any, None], timeout: float = 5.0) -> None:
        """Run `shutdown` on the loop (at most `timeout` s), then stop the loop and its thread."""
        if self.closed:
            shutdown.close()
            return
        self.closed = True
        if self.loop.is_running():
            with contextlib.suppress(Exception):
                asyncio.run_coroutine_threadsafe(shutdown, self.loop).result(timeout)
            # MAVSDK's blocking calls ran on the loop's default executor: join its threads
            # here, so a closed link leaves no thread behind (loop.close would only let them go).
            with contextlib.suppress(Exception):
                done = asyncio.run_coroutine_threadsafe(
                    self.loop.shutdown_default_executor(), self.loop
                )
                done.result(timeout)
            self.loop.call_soon_threadsafe(self.loop.stop)
            self._thread.join(timeout=timeout)
        else:
            shutdown.close()
        if not self.loop.is_running():
            self.loop.close()
