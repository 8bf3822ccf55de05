"""The mission clock: when a frame's time is due on the wall clock, and how far a loop lags.

Mission time is the source's (frame timestamps); the clock maps it to the wall clock at `rate`
times real time from an anchor (wall w0, mission t0) set on first use: mission time t is due at
w0 + (t - t0) / rate, and at wall time w the loop is (w - w0) rate - (t - t0) seconds of mission
time behind. Pausing, seeking or changing the rate re-anchors (`restart`), so time resumes from
where it is instead of rushing to catch up. A rate of None runs as fast as the CPU allows.
Headless runs, `uavgcs fly` and the console all pace with this one clock.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable


class MissionClock:
    """Paces mission time at `rate` x the wall clock (None: never waits)."""

    def __init__(
        self, rate: float | None = None, *, now: Callable[[], float] = time.monotonic
    ) -> None:
        self._rate = rate
        self._now = now
        self._anchor: tuple[float, float] | None = None  # (wall, mission) at the last (re)start

    @property
    def rate(self) -> float | None:
        return self._rate

    @rate.setter
    def rate(self, rate: float | None) -> None:
        self._rate, self._anchor = rate, None

    def restart(self) -> None:
        """Forget the anchor: the next mission time asked about is due now."""
        self._anchor = None

    def anchor(self, t: float) -> None:
        """Make mission time `t` now, unless the clock is already running."""
        if self._anchor is None:
            self._anchor = (self._now(), t)

    def due_in(self, t: float) -> float:
        """Wall seconds until mission time `t` is due (<= 0: due); anchors at `t` if unanchored."""
        if not self._rate:
            return 0.0
        if self._anchor is None:
            self._anchor = (self._now(), t)
        wall0, t0 = self._anchor
        return wall0 + (t - t0) / self._rate - self._now()

    def wait(self, t: float, wake: threading.Event | None = None) -> None:
        """Sleep until mission time `t` is due, or until `wake` is set (then clear it)."""
        delay = self.due_in(t)
        if delay <= 0:
            return
        if wake is None:
            time.sleep(delay)
        else:
            wake.wait(delay)
            wake.clear()

    def behind(self, t: float) -> float:
        """How many seconds of mission time a loop at `t` lags the wall clock (0 unanchored)."""
        if not self._rate or math.isinf(self._rate) or self._anchor is None:
            return 0.0  # as fast as the CPU allows is never behind
        wall0, t0 = self._anchor
        return (self._now() - wall0) * self._rate - (t - t0)
