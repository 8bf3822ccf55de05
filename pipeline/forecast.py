"""Forecasts: what the engine tells the planner about where each target will be.

One engine, two forecasts. `KalmanForecast` is the flight one: the target's filtered position and
velocity (the paper's constant-velocity prediction), turning at the target's own turn rate and
turning back in at the edge of the ground the camera sees.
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

    def informed(self, prediction: Prediction) -> bool:
        """False when the motion forecast from `prediction` knows nothing yet of how the target
        moves (a velocity forecast before `Prediction.has_velocity`): an order planned on it is no
        baseline to claim a re-plan's gain against (`ReplanPolicy.decide`)."""
        ...


@dataclass(frozen=True)
class EdgeModel:
    """How a target that stays on the watched ground behaves near its edge.

    Once its heading would bring it within `margin_m` of the edge in `look_ahead_s`, it steers
    back towards the middle at up to `turn_rate_deg_s`, as a driver keeping to an area does;
    where it reaches the zone all the same it slides along it (`turn_rate_deg_s=0`: it only
    slides, a hard wall). The defaults are how the synthetic scenes' targets behave
    (`replay.synthetic`); for a real site they are an assumption, set in the mission config.
    """

    margin_m: float = 4.5
    look_ahead_s: float = 1.0
    turn_rate_deg_s: float = 90.0

    def __post_init__(self) -> None:
        for name in ("margin_m", "look_ahead_s", "turn_rate_deg_s"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ConfigError(f"edge {name} must be a finite number >= 0, got {value}")

    def heads_in(
        self, position: np.ndarray, velocity: np.ndarray, area: np.ndarray, ahead_s: float
    ) -> bool:
        """True when a target here at this velocity is bound for the edge zone within `ahead_s`:
        where its turns are this model's, not its own."""
        p, v = position, velocity
        poly = np.ascontiguousarray(area, dtype=np.float64)
        return beyond(p[0] + v[0] * ahead_s, p[1] + v[1] * ahead_s, poly, self.margin_m)[0] >= 0


@dataclass(frozen=True)
class KalmanForecast:
    """The filter's position and velocity, turning at its turn rate, inside the camera's view.

    Without a turn rate and a view this is the paper's held velocity, p(u) = p + v (u - t). The
    velocity turns at the prediction's `turn_rate` (`pipeline.turning`). With `area` given the
    target keeps to it as `edge` says: a target is only ever tracked inside the footprint, and
    one that stays tracked turns back before the edge (one that leaves drops out of the plan), so
    holding its velocity past the edge costs intercepts where it will never be. The motion is
    rolled out (`roll_out`) for `horizon_s` in steps of `step_s`. `use_velocity=False` costs every
    target where it is now (the paper's comparison drone).
    """

    use_velocity: bool = True
    horizon_s: float = 90.0
    step_s: float = 0.25
    edge: EdgeModel = EdgeModel()

    def motion(
        self, t: float, prediction: Prediction, truth_id: int | None, area: np.ndarray | None
    ) -> Motion:
        v = prediction.velocity if self.use_velocity else np.zeros(2)
        turn = prediction.turn_rate if self.use_velocity else 0.0
        if not v.any() or (area is None and turn == 0.0):
            return Motion.constant_velocity(t, prediction.position, v)
        steps = max(1, math.ceil(self.horizon_s / self.step_s))
        p = np.asarray(prediction.position, dtype=np.float64)
        poly = np.zeros((0, 2)) if area is None else np.ascontiguousarray(area, dtype=np.float64)
        e = self.edge
        points = roll_out(
            p[0], p[1], v[0], v[1], turn, poly, e.margin_m, e.look_ahead_s,
            math.radians(e.turn_rate_deg_s), self.step_s, steps,
        )  # fmt: skip
        return Motion.through(t + self.step_s * np.arange(steps + 1), points)

    def informed(self, prediction: Prediction) -> bool:
        # without velocities (the comparison drone) the position is all this forecast ever uses
        return prediction.has_velocity or not self.use_velocity


class ClairvoyantForecast:
    """The true future trajectory of every target: an upper bound for experiments, never flight.

    `tracks[i, k]` is the ground position of truth target k + 1 (ids start at 1) at `times[i]`
    (a synthetic scene knows them all in advance); each target's motion is the polyline through
    them.
    """

    def __init__(self, times: np.ndarray, tracks: np.ndarray) -> None:
        self._motions = [Motion.through(times, tracks[:, k]) for k in range(tracks.shape[1])]

    def motion(
        self, t: float, prediction: Prediction, truth_id: int | None, area: np.ndarray | None
    ) -> Motion:
        if truth_id is None or not 1 <= truth_id <= len(self._motions):
            raise ConfigError("the clairvoyant forecast needs targets bound to the scene's truth")
        return self._motions[truth_id - 1]

    def informed(self, prediction: Prediction) -> bool:
        return True  # the true future, from the first frame on


@nb.njit(cache=True, nogil=True)
def _normals(area: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Outward unit normals (pointing away from the centre) of a convex polygon's edges i ->
    i + 1, and its centre (the vertices' mean)."""
    m = area.shape[0]
    cx, cy = 0.0, 0.0
    for i in range(m):
        cx += area[i, 0] / m
        cy += area[i, 1] / m
    nx = np.empty(m)
    ny = np.empty(m)
    for i in range(m):
        j = (i + 1) % m
        ex, ey = area[j, 0] - area[i, 0], area[j, 1] - area[i, 1]
        ne = math.hypot(ex, ey)
        nx[i], ny[i] = ey / ne, -ex / ne
        if nx[i] * (cx - area[i, 0]) + ny[i] * (cy - area[i, 1]) > 0.0:
            nx[i], ny[i] = -nx[i], -ny[i]
    return nx, ny, cx, cy


@nb.njit(cache=True, nogil=True)
def _beyond(
    x: float, y: float, area: np.ndarray, nx: np.ndarray, ny: np.ndarray, margin: float
) -> tuple[int, float]:
    """The edge that (x, y) is furthest beyond, the polygon shrunk by `margin`, and by how much;
    (-1, 0) inside."""
    worst, out = -1, 0.0
    for i in range(area.shape[0]):
        o = nx[i] * (x - area[i, 0]) + ny[i] * (y - area[i, 1]) + margin
        if o > out:
            worst, out = i, o
    return worst, out


@nb.njit(cache=True, nogil=True)
def beyond(x: float, y: float, area: np.ndarray, margin: float) -> tuple[int, float]:
    """`_beyond` for a polygon given by its corners."""
    nx, ny, _, _ = _normals(area)
    return _beyond(x, y, area, nx, ny, margin)


@nb.njit(cache=True, inline="always")
def _rotate(vx: float, vy: float, c: float, s: float) -> tuple[float, float]:
    """v turned counter-clockwise by the angle whose cosine and sine are c and s."""
    return c * vx - s * vy, s * vx + c * vy


@nb.njit(cache=True, nogil=True)
def roll_out(
    x: float,
    y: float,
    vx: float,
    vy: float,
    turn: float,
    area: np.ndarray,
    margin: float,
    look_ahead: float,
    steer: float,
    step: float,
    steps: int,
) -> np.ndarray:
    """Positions (steps + 1, 2), `step` seconds apart, of a target at velocity v that turns at
    `turn` rad/s and keeps to the convex polygon `area` (no rows: anywhere) shrunk by `margin`.

    Each step p += v h along the chord of the turn (v turned by turn h / 2 before the move and
    again after it); if p + v `look_ahead` is beyond the shrunk polygon, v also steers towards
    the centre by up to `steer` h before the move (the angle from v to the centre, clipped).
    A point that ends beyond edge (a, b) of the shrunk polygon, with outward unit normal n and
    unit direction d, is put back on it (p -= overshoot n) and the velocity turned along the edge
    at the same speed, v = sign(v.d) |v| d; nearly head-on (|v.d| < |v| / 10) it turns the way
    towards the polygon's centre.
    """
    m = area.shape[0]
    nx, ny, cx, cy = _normals(area)
    speed = math.hypot(vx, vy)
    ct, st = math.cos(0.5 * turn * step), math.sin(0.5 * turn * step)  # half a step's turn
    points = np.empty((steps + 1, 2))
    points[0, 0], points[0, 1] = x, y
    for k in range(1, steps + 1):
        vx, vy = _rotate(vx, vy, ct, st)
        if m > 0 and steer > 0.0 and _beyond(x + vx * look_ahead, y + vy * look_ahead, area, nx,
                                             ny, margin)[0] >= 0:  # fmt: skip
            tx, ty = cx - x, cy - y
            angle = math.atan2(vx * ty - vy * tx, vx * tx + vy * ty)
            a = min(max(angle, -steer * step), steer * step)
            vx, vy = _rotate(vx, vy, math.cos(a), math.sin(a))
        x += vx * step
        y += vy * step
        vx, vy = _rotate(vx, vy, ct, st)
        for _ in range(m):  # a corner may take one projection per edge it violates
            worst, out = _beyond(x, y, area, nx, ny, margin)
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
    points = roll_out(5.0, 5.0, 1.0, 0.0, 0.1, square, 1.0, 1.0, 1.5, 1.0, 8)
    beyond(5.0, 5.0, square, 1.0)
    Motion.through(np.arange(9.0), points)
