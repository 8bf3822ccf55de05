"""Intercept maths: when a drone at constant speed first meets a moving target.

The closed form is for a target at constant velocity; a target on a piecewise-linear trajectory
(a velocity trusted up to a horizon, or a synthetic scene's true future) is met on the segment
where the drone's reach first covers it. The moving-target tour (Helvig, Robins and Zelikovsky)
is costed by chaining these intercepts along a visiting order: the drone leaves the start, meets
each target where it will be, and flies back to the start. Coordinates are ground metres (east,
north), times seconds. The numba kernels here are shared by the exact solver, the ant colony and
the greedy baseline, so every solver costs a tour the same way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba as nb
import numpy as np

from pipeline.errors import ConfigError

# -- piecewise-linear target motion --------------------------------------------------------------
#
# Every solver costs tours on the same representation of where each target will be: a
# piecewise-linear trajectory. Target j owns knot rows first[j] .. first[j + 1] - 1 of `knots`,
# each row (t_k, x_k, y_k, vx_k, vy_k): on [t_k, t_{k+1}) the target is at p_k + v_k (t - t_k).
# The first segment also runs backwards and the last forwards for ever. One knot is the classic
# constant-velocity target; two (the second with v = 0) a velocity trusted only up to a horizon;
# a knot per video frame the true future of a synthetic scene. Times count from the plan's start.


@nb.njit(cache=True, inline="always")
def segment_at(knots: np.ndarray, first: np.ndarray, j: int, t: float) -> int:
    """Row of target j's knot whose segment holds time t: the last t_k <= t (binary search)."""
    lo, hi = first[j], first[j + 1] - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if knots[mid, 0] <= t:
            lo = mid
        else:
            hi = mid - 1
    return lo


@nb.njit(cache=True, inline="always")
def _line_at(knots: np.ndarray, k: int, t: float) -> tuple[float, float]:
    """Segment k's line at time t, extended beyond the segment: p_k + v_k (t - t_k)."""
    dt = t - knots[k, 0]
    return knots[k, 1] + knots[k, 3] * dt, knots[k, 2] + knots[k, 4] * dt


@nb.njit(cache=True, inline="always")
def position_at(knots: np.ndarray, first: np.ndarray, j: int, t: float) -> tuple[float, float]:
    """Target j's position at time t, on the segment holding t."""
    return _line_at(knots, segment_at(knots, first, j, t), t)


@nb.njit(cache=True, inline="always")
def _segment_meet(
    knots: np.ndarray,
    k: int,
    t: float,
    x: float,
    y: float,
    speed: float,
    radius: float,
    a: float,
    b: float,
) -> float:
    """First dt in [a, b] at which a drone at (x, y) at time t, at `speed`, can come within
    `radius` of segment k's line (p_k + v_k (u - t_k) at u = t + dt); inf if it cannot.

    With q the line's position at time t relative to the drone, the drone reaches it by dt iff
    |q + v dt| <= s dt + r, i.e. f(dt) = (v.v - s^2) dt^2 + 2 (q.v - s r) dt + q.q - r^2 <= 0 for
    dt >= 0. A line slower than the drone is reached from its larger root on; a faster one only
    between its two roots (it overtakes the drone's reach, then outruns it again), so a fast
    segment is met only if that interval overlaps the segment's own time span [a, b]. A line
    already within r (f(0) <= 0) is reached at once if slower, and until its larger root if not.
    """
    px, py = _line_at(knots, k, t)
    qx, qy, vx, vy = px - x, py - y, knots[k, 3], knots[k, 4]
    c = qx * qx + qy * qy - radius * radius
    quad = vx * vx + vy * vy - speed * speed
    lin = 2.0 * (qx * vx + qy * vy - speed * radius)
    if c <= 0.0:
        if quad <= 0.0:
            return a
        hi = (-lin + math.sqrt(lin * lin - 4.0 * quad * c)) / (2.0 * quad)  # c <= 0: real roots
        return a if a <= min(hi, b) else np.inf
    if abs(quad) < 1e-12 * max(speed * speed, 1e-300):
        # |v| = s: f is linear, lin dt + c <= 0 from -c / lin on when closing in
        lo, hi = (-c / lin, np.inf) if lin < 0.0 else (np.inf, np.inf)
    else:
        disc = lin * lin - 4.0 * quad * c
        if disc < 0.0:
            return np.inf  # slower lines always have real roots (quad c < 0): this one escapes
        sq = math.sqrt(disc)
        w = -0.5 * (lin + sq) if lin >= 0.0 else -0.5 * (lin - sq)  # stable roots w / quad, c / w
        r1 = w / quad
        r2 = c / w if w != 0.0 else r1
        small, large = min(r1, r2), max(r1, r2)
        lo, hi = (large, np.inf) if quad < 0.0 else (small, large)
    first = max(lo, a, 0.0)
    return first if first <= min(hi, b) else np.inf


@nb.njit(cache=True, nogil=True)
def meet_dt(
    knots: np.ndarray, first: np.ndarray, j: int, t: float, x: float, y: float, speed: float,
    radius: float = 0.0,
) -> float:  # fmt: skip
    """Smallest dt >= 0 at which a drone at (x, y) at time t can come within `radius` of target
    j (meet it: a visit); inf if never.

    With g(u) = |p(u) - (x, y)| - s (u - t) - r, the meeting is a root of g. Bisecting the knots
    after t for one where g <= 0 always ends on a segment whose start has g > 0 and whose end
    g <= 0;
    g is convex on a segment (a norm of an affine map minus a linear one), so it crosses zero
    there exactly once: the intercept of that segment (`_segment_meet`). On a target slower than
    the drone on every segment g falls strictly, so that is the first meeting; where segments are
    faster (a jittery recorded track), it is a meeting, perhaps not the first (`first_meet_dt`
    finds that by a scan). No knot with g <= 0: the last segment, extended for ever, decides.
    """
    k0 = segment_at(knots, first, j, t)
    lo, hi = k0 + 1, first[j + 1]  # a knot after t with g <= 0 is in [lo, hi]; hi: none
    while lo < hi:
        mid = (lo + hi) // 2
        gap = math.hypot(knots[mid, 1] - x, knots[mid, 2] - y)
        if gap <= speed * (knots[mid, 0] - t) + radius:
            hi = mid
        else:
            lo = mid + 1
    k = lo - 1
    a = 0.0 if k == k0 else knots[k, 0] - t  # the segment holding t (the first also runs back)
    if lo == first[j + 1]:
        return _segment_meet(knots, k, t, x, y, speed, radius, a, np.inf)
    b = knots[lo, 0] - t
    dt = _segment_meet(knots, k, t, x, y, speed, radius, a, b)
    return dt if dt < np.inf else b  # g(b) <= 0: only round-off can miss it


@nb.njit(cache=True, nogil=True)
def first_meet_dt(
    knots: np.ndarray, first: np.ndarray, j: int, t: float, x: float, y: float, speed: float,
    radius: float = 0.0,
) -> float:  # fmt: skip
    """The earliest dt >= 0 at which the drone can meet target j, segment by segment (inf if on
    none): exact however fast single segments are, at the cost of a scan (`meet_dt` bisects)."""
    k0 = segment_at(knots, first, j, t)
    last = first[j + 1] - 1
    for k in range(k0, last + 1):
        a = 0.0 if k == k0 else knots[k, 0] - t
        b = knots[k + 1, 0] - t if k < last else np.inf
        dt = _segment_meet(knots, k, t, x, y, speed, radius, a, b)
        if dt < np.inf:
            return dt
    return np.inf


# -- the drone's side of a leg ----------------------------------------------------------------
#
# The solvers see the drone as one float array `drone`: where the tour starts (SX, SY), the drone's
# heading there (HX, HY: its velocity, zero at rest), where the tour ends (GX, GY: home) and its
# acceleration limit (ACCEL; inf: turns are free, the classic point model) and the capture radius
# (RADIUS: a target is visited this close; 0, the classic model, meets it at its point).
SX, SY, HX, HY, GX, GY, ACCEL, RADIUS = range(8)


@nb.njit(cache=True, inline="always")
def turn_s(vx: float, vy: float, dx: float, dy: float, speed: float, accel: float) -> float:
    """Seconds a drone flying velocity v loses changing it to `speed` along direction d (0 if d is
    zero). Changing velocity v0 -> v1 at acceleration a takes |v1 - v0| / a and leaves the drone
    |v1 - v0|^2 / (2 a) short of having flown v1 all along, |v1 - v0|^2 / (2 a s) seconds: for
    v0 and v1 both of size s, |v1 - v0|^2 = 2 s^2 (1 - cos theta) and the loss is
    s (1 - cos theta) / a; from rest (v0 = 0) it is s / (2 a), the take-off's acceleration."""
    nd = math.hypot(dx, dy)
    if nd == 0.0 or accel == np.inf:
        return 0.0
    ex, ey = speed * dx / nd - vx, speed * dy / nd - vy
    return (ex * ex + ey * ey) / (2.0 * accel * speed)


@nb.njit(cache=True, nogil=True)
def leg(
    knots: np.ndarray,
    first: np.ndarray,
    j: int,
    t: float,
    x: float,
    y: float,
    hx: float,
    hy: float,
    speed: float,
    drone: np.ndarray,
) -> tuple[float, float, float, float, float]:
    """One leg from (t, x, y), velocity h, to target j: (dt, x, y, hx, hy) when and where the
    drone is once it has met j, and its velocity then (`speed` along the leg); dt inf (the state
    unchanged) if j escapes.

    The turn onto the leg is paid first (the drone counts as waiting `turn_s`), then the straight
    intercept from there. A visit needs only the capture radius r (RADIUS): the drone is then r
    short of the target on its line of flight, which is where the next leg starts; at 2 m/s a
    4 m radius is 2 s of every leg, enough to change which order is quickest.
    """
    accel, r = drone[ACCEL], drone[RADIUS]
    dt = meet_dt(knots, first, j, t, x, y, speed, r)
    if dt == np.inf:
        return np.inf, x, y, hx, hy
    mx, my = position_at(knots, first, j, t + dt)
    if accel != np.inf:
        loss = turn_s(hx, hy, mx - x, my - y, speed, accel)
        if loss != 0.0:
            dt = loss + meet_dt(knots, first, j, t + loss, x, y, speed, r)
            mx, my = position_at(knots, first, j, t + dt)
    dx, dy = mx - x, my - y
    d = math.hypot(dx, dy)
    if d <= r:  # met without moving
        return dt, x, y, hx, hy
    k = 1.0 - r / d
    return dt, x + dx * k, y + dy * k, dx * speed / d, dy * speed / d


@nb.njit(cache=True, inline="always")
def home_dt(x: float, y: float, hx: float, hy: float, speed: float, drone: np.ndarray) -> float:
    """The last leg: turn towards home, then fly there."""
    dx, dy = drone[GX] - x, drone[GY] - y
    return turn_s(hx, hy, dx, dy, speed, drone[ACCEL]) + math.hypot(dx, dy) / speed


@nb.njit(cache=True, nogil=True)
def fly(
    order: np.ndarray,
    f: int,
    r: int,
    t: float,
    x: float,
    y: float,
    hx: float,
    hy: float,
    speed: float,
    drone: np.ndarray,
    knots: np.ndarray,
    first: np.ndarray,
    bound: float = np.inf,
) -> tuple[float, float, float, float, float]:
    """State (time, x, y, heading) after visiting order[f:r], starting from that state.

    Gives up (time inf) once the time reaches `bound`: times only grow along the way.
    """
    for k in range(f, r):
        dt, nx, ny, nhx, nhy = leg(knots, first, order[k], t, x, y, hx, hy, speed, drone)
        t += dt
        if t >= bound or dt == np.inf:
            return np.inf, x, y, hx, hy
        x, y, hx, hy = nx, ny, nhx, nhy
    return t, x, y, hx, hy


@nb.njit(cache=True, nogil=True)
def mission_time_nb(
    order: np.ndarray, drone: np.ndarray, speed: float, knots: np.ndarray, first: np.ndarray
) -> float:
    """Mission time of start -> targets in `order` -> home; inf if one escapes.

    Times count from the start, as do the knot times.
    """
    t, x, y, hx, hy = fly(order, 0, order.shape[0], 0.0, drone[SX], drone[SY], drone[HX],
                          drone[HY], speed, drone, knots, first)  # fmt: skip
    return t + home_dt(x, y, hx, hy, speed, drone)


@dataclass(frozen=True)
class InterceptChain:
    """A tour flown against moving targets: when and where each is met, and the return home."""

    times: tuple[float, ...]  # absolute intercept times, in visiting order
    points: tuple[np.ndarray, ...]  # ground points (east, north) where each target is when met
    home_time: float  # absolute time back at the start
    length_m: float  # flown distance including the return leg
    unreachable_at: int | None = None  # position in the order of the first target that escapes


def cv_knots(
    positions: np.ndarray, velocities: np.ndarray, t_ref: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Knots of constant-velocity targets, one each: at `positions` at t_ref, then `velocities`."""
    pos, vel = check_targets(positions, velocities)
    n = len(pos)
    knots = np.column_stack([np.full(n, float(t_ref)), pos, vel]).reshape(n, 5)
    return np.ascontiguousarray(knots), np.arange(n + 1, dtype=np.int64)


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
    t_ref = start_time if ref_time is None else float(ref_time)
    if not math.isfinite(start_time) or not math.isfinite(t_ref):
        raise ConfigError("start and reference times must be finite")
    knots, first = cv_knots(positions, velocities, t_ref - start_time)
    return chain_knots(drone_state(start_pos), start_time, speed, knots, first, order)


def chain_knots(
    drone: np.ndarray,
    start_time: float,
    speed: float,
    knots: np.ndarray,
    first: np.ndarray,
    order: Sequence[int],
) -> InterceptChain:
    """`chain_intercepts` for a `drone_state` and targets on knots whose times count from
    `start_time`; the tour ends at the drone's home."""
    s = check_speed(speed)
    n = len(first) - 1
    x, y, hx, hy, t = drone[SX], drone[SY], drone[HX], drone[HY], 0.0
    times: list[float] = []
    points: list[np.ndarray] = []
    length = 0.0
    for k, j in enumerate(order):
        if not 0 <= j < n:
            raise ConfigError(f"order names target index {j}, but there are {n} targets")
        dt, nx, ny, hx, hy = leg(knots, first, j, t, x, y, hx, hy, s, drone)
        if math.isinf(dt):
            return InterceptChain(tuple(times), tuple(points), math.inf, math.inf, k)
        t += dt
        length += math.hypot(nx - x, ny - y)
        x, y = nx, ny
        times.append(start_time + t)
        points.append(np.array(position_at(knots, first, j, t)))
    back = math.hypot(drone[GX] - x, drone[GY] - y)
    end = start_time + t + home_dt(x, y, hx, hy, s, drone)
    return InterceptChain(tuple(times), tuple(points), end, length + back)


def drone_state(
    start: np.ndarray | Sequence[float],
    heading: np.ndarray | Sequence[float] = (0.0, 0.0),
    home: np.ndarray | Sequence[float] | None = None,
    accel: float = math.inf,
    radius: float = 0.0,
) -> np.ndarray:
    """The solvers' `drone` array (SX .. RADIUS). Defaults: at rest, home where it starts, turns
    free and targets met at their point (the point model)."""
    p = check_point(start, "start position")
    h = check_point(heading, "drone heading")
    g = p if home is None else check_point(home, "home position")
    if not accel > 0:
        raise ConfigError(f"drone acceleration must be positive, got {accel}")
    if not (radius >= 0 and math.isfinite(radius)):
        raise ConfigError(f"capture radius must be finite and not negative, got {radius}")
    return np.array([*p, *h, *g, float(accel), float(radius)])


@nb.njit(cache=True, nogil=True)
def greedy_order_nb(
    drone: np.ndarray, speed: float, knots: np.ndarray, first: np.ndarray
) -> np.ndarray:
    """Nearest-intercept order; targets that cannot be caught go last, in index order."""
    m = first.shape[0] - 1
    order = np.empty(m, dtype=np.int64)
    done = np.zeros(m, dtype=np.bool_)
    x, y, hx, hy, t = drone[SX], drone[SY], drone[HX], drone[HY], 0.0
    for step in range(m):
        best, nxt, bx, by, bhx, bhy = np.inf, -1, x, y, hx, hy
        for j in range(m):
            if not done[j]:
                dt, nx, ny, nhx, nhy = leg(knots, first, j, t, x, y, hx, hy, speed, drone)
                if nxt < 0 or dt < best:
                    best, nxt, bx, by, bhx, bhy = dt, j, nx, ny, nhx, nhy
        order[step] = nxt
        done[nxt] = True
        if best < np.inf:
            t += best
            x, y, hx, hy = bx, by, bhx, bhy
    return order


def greedy_intercept_order(
    start_pos: np.ndarray, speed: float, positions: np.ndarray, velocities: np.ndarray
) -> list[int]:
    """Nearest-intercept order: always chase the target that can be caught soonest from here.

    Targets that cannot be caught from where the drone is go last, in index order.
    """
    knots, first = cv_knots(positions, velocities)
    order = greedy_order_nb(drone_state(start_pos), check_speed(speed), knots, first)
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
