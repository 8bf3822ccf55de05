"""A target's own turn rate, from the heading of its filtered velocity.

The Kalman filter (`pipeline.prediction`) holds a constant velocity, the paper's model; a car on a
bend or a boat circling keeps turning, and a straight forecast of it is wrong within seconds. The
turn rate here is the least-squares slope of the filter's heading over the last `window_s` (eq. 6
still gives position, velocity and covariance; the forecast rotates the velocity at this rate).
Two things are not a target's steady turn and are kept out: headings of a target too slow to have
one, and turns back in at the edge of the watched ground, which the forecast's edge model already
explains (`steady=False` drops what was gathered, so the estimate starts again after the edge).
Turns sharper than `max_rate` are manoeuvres, not a rate to hold for a whole forecast: capped.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from pipeline.errors import ConfigError

MIN_SAMPLES = 5  # headings needed before a slope means anything ...
MIN_SPAN = 0.5  # ... spread over at least this share of the window


class TurnRate:
    """Turn rate in rad/s, counter-clockwise (east towards north) positive; 0 until known."""

    def __init__(self, window_s: float, max_rate_deg_s: float, min_speed: float = 0.5) -> None:
        if not (window_s > 0 and math.isfinite(window_s)):
            raise ConfigError(f"turn_window_s must be positive, got {window_s}")
        if not (max_rate_deg_s >= 0 and math.isfinite(max_rate_deg_s)):
            raise ConfigError(f"max_turn_rate_deg_s must be >= 0, got {max_rate_deg_s}")
        self.window_s = float(window_s)
        self.max_rate = math.radians(max_rate_deg_s)
        self.min_speed = float(min_speed)
        self._samples: deque[tuple[float, float]] = deque()
        self._rate: float | None = 0.0

    def observe(self, t: float, velocity: np.ndarray, steady: bool = True) -> None:
        """Note the filter's velocity at time t; `steady=False` (turning back at an edge) forgets
        what was gathered so far."""
        self._rate = None
        if not steady:
            self._samples.clear()
            return
        vx, vy = float(velocity[0]), float(velocity[1])
        if math.hypot(vx, vy) >= self.min_speed:
            self._samples.append((float(t), math.atan2(vy, vx)))
        while self._samples and self._samples[0][0] < t - self.window_s:
            self._samples.popleft()

    @property
    def rate(self) -> float:
        if self._rate is None:
            self._rate = self._fit()
        return self._rate

    def _fit(self) -> float:
        s = self._samples
        if len(s) < MIN_SAMPLES or s[-1][0] - s[0][0] < MIN_SPAN * self.window_s:
            return 0.0
        t = np.fromiter((a for a, _ in s), np.float64, len(s))
        heading = np.unwrap(np.fromiter((b for _, b in s), np.float64, len(s)))
        dt = t - t.mean()
        # the slope of the least-squares line heading = a + rate t
        slope = float(dt @ (heading - heading.mean()) / (dt @ dt))
        return max(-self.max_rate, min(self.max_rate, slope))
