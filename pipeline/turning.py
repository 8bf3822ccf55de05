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
    """Turn rate in rad/s, counter-clockwise (east towards north) positive; 0 until known.

    Runs once per fix for every target, so the least-squares line is kept as running sums over
    the window (headings unwrapped as they come) rather than refitted from the samples.
    """

    def __init__(self, window_s: float, max_rate_deg_s: float, min_speed: float = 0.5) -> None:
        if not (window_s > 0 and math.isfinite(window_s)):
            raise ConfigError(f"turn_window_s must be positive, got {window_s}")
        if not (max_rate_deg_s >= 0 and math.isfinite(max_rate_deg_s)):
            raise ConfigError(f"max_turn_rate_deg_s must be >= 0, got {max_rate_deg_s}")
        self.window_s = float(window_s)
        self.max_rate = math.radians(max_rate_deg_s)
        self.min_speed = float(min_speed)
        self._samples: deque[tuple[float, float]] = deque()  # (t - t0, unwrapped heading)
        self._clear()

    def _clear(self) -> None:
        self._samples.clear()
        self._t0: float | None = None
        self._sums = [0.0] * 5  # n, sum u, sum h, sum u^2, sum u h

    def _add(self, u: float, h: float, sign: float) -> None:
        for i, value in enumerate((1.0, u, h, u * u, u * h)):
            self._sums[i] += sign * value

    def observe(self, t: float, velocity: np.ndarray, steady: bool = True) -> None:
        """Note the filter's velocity at time t; `steady=False` (turning back at an edge) forgets
        what was gathered so far."""
        if not steady:
            self._clear()
            return
        vx, vy = float(velocity[0]), float(velocity[1])
        if math.hypot(vx, vy) >= self.min_speed:
            if self._t0 is None:
                self._t0 = float(t)
            h = math.atan2(vy, vx)
            if self._samples:  # unwrap: the step from the last heading, taken in (-pi, pi]
                last = self._samples[-1][1]
                h = last + math.remainder(h - last, math.tau)
            u = float(t) - self._t0
            self._samples.append((u, h))
            self._add(u, h, 1.0)
        t0 = self._t0
        while t0 is not None and self._samples and self._samples[0][0] < t - t0 - self.window_s:
            self._add(*self._samples.popleft(), -1.0)

    @property
    def rate(self) -> float:
        s = self._samples
        if len(s) < MIN_SAMPLES or s[-1][0] - s[0][0] < MIN_SPAN * self.window_s:
            return 0.0
        n, su, sh, suu, suh = self._sums
        # the slope of the least-squares line heading = a + rate t
        slope = (n * suh - su * sh) / (n * suu - su * su)
        return max(-self.max_rate, min(self.max_rate, slope))
