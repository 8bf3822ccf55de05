"""Forecasts: what the engine tells the planner about where each target will be.

One engine, two forecasts. `KalmanForecast` is the flight one: the target's filtered position and
velocity, held (the paper's constant-velocity prediction), but kept on the ground the camera sees.
`ClairvoyantForecast` knows a synthetic scene's true future: an upper bound for experiments
(what the best possible prediction would buy), never for flight.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Protocol

import numba as nb
import numpy as np

from pipeline.errors import ConfigError
from pipeline.motion import Motion
from pipeline.prediction import Prediction


class Forecast(Protocol):
    def motion(
        self, t: float, prediction: Prediction, truth_id: int | None, area: np.ndarray | None
    ) -> Motion:
        """Where the target will be from time t on, given its filter's belief at t, the scene's
        id for it (synthetic scenes only) and the ground the camera sees (a convex polygon, m)."""
        ...


@dataclass(frozen=True)
class KalmanForecast:
    """The filter's position and velocity, held: p(u) = p + v (u - t), inside the camera's view.

    A target is only ever tracked inside the footprint: one that stays tracked turns before the
    edge (one that leaves drops out of the plan), so holding its velocity past the edge costs
    intercepts where it will never be. With `area` given the forecast slides along the edge it
    meets instead, at the same speed (`roll_out`), for `horizon_s` in steps of `step_s`.
    `use_velocity=False` costs every target where it is now (the paper's comparison drone).
    """

    use_velocity: bool = True
    horizon_s: float = 90.0
    step_s: float = 0.25

    def motion(
        self, t: float, prediction: Prediction, truth_id: int | None, area: np.ndarray | None
    ) -> Motion:
        v = prediction.velocity if self.use_velocity else np.zeros(2)
        if area is None or not v.any():
            return Motion.constant_velocity(t, prediction.position, v)
        steps = max(1, math.ceil(self.horizon_s / self.step_s))
        p = np.asarray(prediction.position, dtype=np.float64)
        poly = np.ascontiguousarray(area, dtype=np.float64)
        points = roll_out(p[0], p[1], v[0], v[1], poly, self.step_s, steps)
        return Motion.through(t + self.step_s * np.arange(steps + 1), points)


class ClairvoyantForecast:
    """The true future trajectory of every target: an upper bound for experiments, never flight.

    `tracks[i, k]` is truth target k's ground position at `times[i]` (a synthetic scene knows
    them all in advance); each target's motion is the polyline through them.
    """

    def __init__(self, times: np.ndarray, tracks: np.ndarray) -> None:
        self._motions = [Motion.through(times, tracks[:, k]) for k in range(tracks.shape[1])]

    def motion(
        self, t: float, prediction: Prediction, truth_id: int | None, area: np.ndarray | None
    ) -> Motion:
        if truth_id is None or not 0 <= truth_id < len(self._motions):
            raise ConfigError("the clairvoyant forecast needs targets bound to the scene's truth")
        return self._motions[truth_id]


@nb.njit(cache=True)
def roll_out(
    x: float,
    y: float,
    vx: float,
    vy: float,
    area: np.ndarray,
    step: float,
    steps: int,
) -> np.ndarray:
    """Positions (steps + 1, 2), `step` seconds apart, of a target held at velocity v that slides
    along the edges of the convex polygon `area` instead of leaving it.

    Each step moves p += v h. A point that ends outside edge (a, b), with outward unit normal n
    and unit direction d, is put back on it (p -= (n.(p - a)) n) and the velocity turned along
    the edge at the same speed, v = sign(v.d) |v| d; nearly head-on (|v.d| < |v| / 10) it turns
    the way towards the polygon's centre.
    """
    m = area.shape[0]
    cx, cy = 0.0, 0.0
    for i in range(m):
        cx += area[i, 0] / m
        cy += area[i, 1] / m
    nx = np.empty(m)
    ny = np.empty(m)
    for i in range(m):  # outward unit normals: pointing away from the centre
        j = (i + 1) % m
        ex, ey = area[j, 0] - area[i, 0], area[j, 1] - area[i, 1]
        ne = math.hypot(ex, ey)
        nx[i], ny[i] = ey / ne, -ex / ne
        if nx[i] * (cx - area[i, 0]) + ny[i] * (cy - area[i, 1]) > 0.0:
            nx[i], ny[i] = -nx[i], -ny[i]
    speed = math.hypot(vx, vy)
    points = np.empty((steps + 1, 2))
    points[0, 0], points[0, 1] = x, y
    for k in range(1, steps + 1):
        x += vx * step
        y += vy * step
        for _ in range(m):  # a corner may take one projection per edge it violates
            worst, out = -1, 0.0
            for i in range(m):
                o = nx[i] * (x - area[i, 0]) + ny[i] * (y - area[i, 1])
                if o > out:
                    worst, out = i, o
            if worst < 0:
                break
            x -= out * nx[worst]
            y -= out * ny[worst]
            dx, dy = -ny[worst], nx[worst]  # the edge's direction
            along = vx * dx + vy * dy
            if abs(along) < 0.1 * speed:
                along = dx * (cx - x) + dy * (cy - y)
            sign = 1.0 if along >= 0.0 else -1.0
            vx, vy = sign * speed * dx, sign * speed * dy
        points[k, 0], points[k, 1] = x, y
    return points


@functools.cache
def compile_kernels() -> None:
    """Compile (or load from numba's cache) `roll_out` before any live run times a plan."""
    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    roll_out(5.0, 5.0, 1.0, 0.0, square, 1.0, 8)
