"""Intercept maths: when a drone at constant speed first meets a target moving at constant velocity.

The moving-target tour (Helvig, Robins and Zelikovsky) is costed by chaining these intercepts
along a visiting order: the drone leaves the start, meets each target where it will be, and flies
back to the start. Coordinates are ground metres (east, north), times seconds. The numba kernels
here are shared by the exact solver and the ant colony so every solver costs a tour the same way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba as nb
import numpy as np

from pipeline.errors import ConfigError


@nb.njit(cache=True, inline="always")
def intercept_dt(px: float, py: float, vx: float, vy: float, speed: float) -> float:
    """Smallest t >= 0 with |p + v t| = s t for relative position p; inf when there is none.

    Squaring gives (v.v - s^2) t^2 + 2 (p.v) t + p.p = 0; the roots come from the numerically stable
    form q = -(b + sign(b) sqrt(D)) / 2, t = q / a or c / q.
    """
    c = px * px + py * py
    if c == 0.0:
        return 0.0
    a = vx * vx + vy * vy - speed * speed
    b = 2.0 * (px * vx + py * vy)
    if abs(a) < 1e-12 * max(speed * speed, 1e-300):
        # |v| = s: the linear equation b t + c = 0 has a positive root only when closing in.
        return -c / b if b < 0.0 else np.inf
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return np.inf
    sq = math.sqrt(disc)
    q = -0.5 * (b + sq) if b >= 0.0 else -0.5 * (b - sq)
    best = np.inf
    if a != 0.0:
        r1 = q / a
        if 0.0 <= r1 < best:
            best = r1
    if q != 0.0:
        r2 = c / q
        if 0.0 <= r2 < best:
            best = r2
    return best


@nb.njit(cache=True)
def fly(
    order: np.ndarray,
    f: int,
    r: int,
    t: float,
    x: float,
    y: float,
    speed: float,
    pos: np.ndarray,
    vel: np.ndarray,
    bound: float = np.inf,
) -> tuple[float, float, float]:
    """State (time, x, y) after visiting order[f:r], starting from state (t, x, y).

    Gives up (time inf) once the time reaches `bound`: times only grow along the way.
    """
    for k in range(f, r):
        j = order[k]
        dt = intercept_dt(pos[j, 0] + vel[j, 0] * t - x, pos[j, 1] + vel[j, 1] * t - y,
                          vel[j, 0], vel[j, 1], speed)  # fmt: skip
        t += dt
        if t >= bound or dt == np.inf:
            return np.inf, x, y
        x = pos[j, 0] + vel[j, 0] * t
        y = pos[j, 1] + vel[j, 1] * t
    return t, x, y


@nb.njit(cache=True)
def mission_time_nb(
    order: np.ndarray, start: np.ndarray, speed: float, pos: np.ndarray, vel: np.ndarray
) -> float:
    """Mission time of start -> targets in `order` -> start; inf if one escapes.

    Times count from the start; `pos` are the targets' positions then and `vel` their velocities.
    """
    t, x, y = fly(order, 0, order.shape[0], 0.0, start[0], start[1], speed, pos, vel)
    return t + math.hypot(start[0] - x, start[1] - y) / speed


def intercept_time(
    drone_pos: np.ndarray | Sequence[float],
    speed: float,
    target_pos: np.ndarray | Sequence[float],
    target_vel: np.ndarray | Sequence[float],
) -> float | None:
    """Earliest time t >= 0 (from now) at which the drone can meet the target; None if it cannot.

    Solves |p + v t| = s t with p the target's position relative to the drone and v its velocity.
    None means the target outruns the drone from here (it is faster and not coming towards it).
    """
    d = check_point(drone_pos, "drone position")
    p = check_point(target_pos, "target position") - d
    v = check_point(target_vel, "target velocity")
    s = check_speed(speed)
    t = float(intercept_dt(p[0], p[1], v[0], v[1], s))
    return None if math.isinf(t) else t


@dataclass(frozen=True)
class InterceptChain:
    """A tour flown against moving targets: when and where each is met, and the return home."""

    times: tuple[float, ...]  # absolute intercept times, in visiting order
    points: tuple[np.ndarray, ...]  # ground points (east, north) where each target is met
    mission_time: float  # absolute time back at the start
    length_m: float  # flown distance including the return leg
    unreachable_at: int | None = None  # position in the order of the first target that escapes

    @property
    def feasible(self) -> bool:
        return self.unreachable_at is None


def chain_intercepts(
    start_pos: np.ndarray | Sequence[float],
    start_time: float,
    speed: float,
    positions: np.ndarray,
    velocities: np.ndarray,
    order: Sequence[int],
    ref_time: float | None = None,
) -> InterceptChain:
    """Fly start -> positions[order[0]] -> ... -> start, meeting every target where it will be.

    `positions` (n, 2) are the targets' positions at `ref_time` (default `start_time`) and
    `velocities` (n, 2) their constant velocities. If a target cannot be caught, the chain stops
    there with `unreachable_at` set and an infinite mission time.
    """
    start = check_point(start_pos, "start position")
    s = check_speed(speed)
    pos, vel = check_targets(positions, velocities)
    t_ref = start_time if ref_time is None else float(ref_time)
    if not math.isfinite(start_time) or not math.isfinite(t_ref):
        raise ConfigError("start and reference times must be finite")
    here, t = start.copy(), float(start_time)
    times: list[float] = []
    points: list[np.ndarray] = []
    length = 0.0
    for k, j in enumerate(order):
        if not 0 <= j < len(pos):
            raise ConfigError(f"order names target index {j}, but there are {len(pos)} targets")
        now = pos[j] + vel[j] * (t - t_ref)
        dt = intercept_dt(*(now - here), *vel[j], s)
        if math.isinf(dt):
            return InterceptChain(tuple(times), tuple(points), math.inf, math.inf, k)
        t += dt
        meet = pos[j] + vel[j] * (t - t_ref)
        length += dt * s
        times.append(t)
        points.append(meet)
        here = meet
    back = float(np.hypot(*(start - here)))
    return InterceptChain(tuple(times), tuple(points), t + back / s, length + back)


@nb.njit(cache=True)
def greedy_order_nb(
    start: np.ndarray, speed: float, pos: np.ndarray, vel: np.ndarray
) -> np.ndarray:
    """Nearest-intercept order; targets that cannot be caught go last, in index order."""
    m = pos.shape[0]
    order = np.empty(m, dtype=np.int64)
    done = np.zeros(m, dtype=np.bool_)
    x, y, t = start[0], start[1], 0.0
    for step in range(m):
        best, nxt = np.inf, -1
        for j in range(m):
            if not done[j]:
                dt = intercept_dt(pos[j, 0] + vel[j, 0] * t - x, pos[j, 1] + vel[j, 1] * t - y,
                                  vel[j, 0], vel[j, 1], speed)  # fmt: skip
                if nxt < 0 or dt < best:
                    best, nxt = dt, j
        order[step] = nxt
        done[nxt] = True
        if best < np.inf:
            t += best
            x = pos[nxt, 0] + vel[nxt, 0] * t
            y = pos[nxt, 1] + vel[nxt, 1] * t
    return order


def greedy_intercept_order(
    start_pos: np.ndarray, speed: float, positions: np.ndarray, velocities: np.ndarray
) -> list[int]:
    """Nearest-intercept order: always chase the target that can be caught soonest from here.

    Targets that cannot be caught from where the drone is go last, in index order.
    """
    pos, vel = check_targets(positions, velocities)
    order = greedy_order_nb(check_point(start_pos, "start position"), check_speed(speed), pos, vel)
    return [int(j) for j in order]


def check_point(value: np.ndarray | Sequence[float], what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{what} must be two finite numbers (east, north), got {value!r}")
    return arr


def check_speed(speed: float) -> float:
    s = float(speed)
    if not (s > 0.0 and math.isfinite(s)):
        raise ConfigError(f"drone speed must be positive and finite, got {speed!r}")
    return s


def check_targets(positions: np.ndarray, velocities: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate (n, 2) finite position and velocity arrays of the same length."""
    pos = np.asarray(positions, dtype=np.float64)
    vel = np.asarray(velocities, dtype=np.float64)
    if pos.size == 0 and vel.size == 0:
        return pos.reshape(0, 2), vel.reshape(0, 2)
    if pos.ndim != 2 or pos.shape[1] != 2 or vel.ndim != 2 or vel.shape[1] != 2:
        raise ConfigError("target positions and velocities must be (n, 2) arrays")
    if pos.shape != vel.shape:
        raise ConfigError(f"{len(pos)} target positions but {len(vel)} velocities")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
        raise ConfigError("target positions and velocities must be finite")
    return pos, vel
