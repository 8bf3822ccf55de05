"""How often the console redraws its moving panes: as often as the mission loop can spare.

The mission loop runs in a thread of the same Python process as the screen, so every millisecond
the UI thread spends composing the screen is a millisecond the tracker may wait for the GIL. In a
real terminal a 160x45 redraw of the half-block video and map costs tens of milliseconds of
Python: at a fixed 15 Hz under tmux the UI thread took a whole core, the loop fell to about half
real time and skipped half the video to keep up with the flying drone, and targets were lost on
the skipped frames. The mission comes first, so the redraw rate is not fixed: it is the highest
rate, up to the console's maximum, at which

- the UI thread uses at most `share` of a core (what a fast terminal leaves: a cheap redraw runs
  at the maximum, an expensive one slower), and
- the mission loop keeps up with the wall clock (no lag over `LATE_S`, no video skipped).

Each `window_s` the pacer looks at both; when either fails the interval grows by `BACK_OFF`
(multiplicative decrease of the rate, so a starved loop gets its CPU back within a second or
two), and when both are comfortably met (under `RELAX` of the budget) it shrinks by `RECOVER`.
The wide band between the two keeps the rate from hunting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

LATE_S = 0.15  # the loop this far behind the wall clock is late (it skips video at 0.5 s)
BACK_OFF = 1.5  # interval growth when the UI takes too much or the loop is late
RECOVER = 0.85  # interval shrink when there is room
RELAX = 0.6  # "room": the UI under this share of its budget and the loop under this share of LATE_S


@dataclass
class ScreenPacer:
    """Decides when the moving panes (video, map) are redrawn; `observe` on every UI poll."""

    max_hz: float
    min_hz: float = 2.0
    share: float = 0.35  # of one core, for the UI thread as a whole
    window_s: float = 0.5
    interval: float = field(init=False)
    _drawn_at: float = field(init=False, default=-math.inf)
    _window: tuple[float, float, float] | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.interval = 1.0 / self.max_hz

    @property
    def hz(self) -> float:
        """The redraw rate the pacer allows now."""
        return 1.0 / self.interval

    def due(self, now: float) -> bool:
        """Whether the moving panes may be redrawn at `now` (monotonic seconds)."""
        return now - self._drawn_at >= self.interval * 0.999  # a timer tick early is on time

    def drawn(self, now: float) -> None:
        self._drawn_at = now

    def observe(self, now: float, ui_cpu_s: float, lag_s: float, skipped_s: float) -> None:
        """Adapt at the end of each window.

        `ui_cpu_s`: the UI thread's CPU time so far (`time.thread_time()` on it); `lag_s`: how far
        the mission loop is behind the wall clock now; `skipped_s`: the video it has skipped so
        far to catch up (both 0 when the loop is not paced to the wall clock).
        """
        if self._window is None:
            self._window = (now, ui_cpu_s, skipped_s)
            return
        t0, cpu0, skipped0 = self._window
        if now - t0 < self.window_s:
            return
        self._window = (now, ui_cpu_s, skipped_s)
        used = (ui_cpu_s - cpu0) / (now - t0)
        if used > self.share or lag_s > LATE_S or skipped_s > skipped0:
            self.interval = min(1.0 / self.min_hz, self.interval * BACK_OFF)
        elif used < RELAX * self.share and lag_s < RELAX * LATE_S:
            self.interval = max(1.0 / self.max_hz, self.interval * RECOVER)
