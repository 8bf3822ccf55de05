"""Exact tours by Held-Karp dynamic programming over subsets: the oracle for tests and benchmarks.

O(2^n n^2) time and O(2^n n) memory, so it is limited to `MAX_NODES` visited nodes. The static
version works on a distance matrix with node 0 the start; the moving-target version minimises the
chained-intercept mission time. The latter is exact for the point model because, for a drone
faster than every target, meeting a target earlier never hurts: the drone could shadow the target
until any later time, so keeping only the earliest arrival per (visited set, last target) loses
nothing. With turns paid (a finite acceleration) the heading of that earliest arrival is kept with
it, and the result is a very good tour rather than a proven optimum.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from pipeline.aco_problem import MovingTargets, Tour, check_matrix, rotate_to_zero
from pipeline.errors import ConfigError
from pipeline.intercept import HX, HY, SX, SY, home_dt, leg

MAX_NODES = 16  # visited nodes besides the start: 2^16 * 16 states is ~8 MB and well under a second


@nb.njit(cache=True, nogil=True)
def _held_karp_static(d: np.ndarray) -> tuple[np.ndarray, float]:
    """dp[S, j]: shortest path from node 0 through set S of cities 1..m ending at city j+1."""
    m = d.shape[0] - 1
    full = (1 << m) - 1
    dp = np.full((1 << m, m), np.inf)
    parent = np.full((1 << m, m), -1, dtype=np.int64)
    for j in range(m):
        dp[1 << j, j] = d[0, j + 1]
    for S in range(1, full + 1):
        for j in range(m):
            cur = dp[S, j]
            if cur == np.inf or not (S >> j) & 1:
                continue
            for k in range(m):
                if (S >> k) & 1:
                    continue
                T = S | (1 << k)
                c = cur + d[j + 1, k + 1]
                if c < dp[T, k]:
                    dp[T, k] = c
                    parent[T, k] = j
    best, last = np.inf, -1
    for j in range(m):
        c = dp[full, j] + d[j + 1, 0]
        if c < best:
            best, last = c, j
    return _unwind(parent, full, last, m), best


@nb.njit(cache=True, nogil=True)
def _held_karp_moving(
    drone: np.ndarray, speed: float, knots: np.ndarray, first: np.ndarray
) -> tuple[np.ndarray, float]:
    """dp[S, j]: earliest time (from t0) target j is met having met exactly the set S; (px, py)
    where the drone is then (the capture radius short of j) and (hx, hy) its heading, which the
    next turn pays for."""
    m = first.shape[0] - 1
    full = (1 << m) - 1
    dp = np.full((1 << m, m), np.inf)
    px = np.zeros((1 << m, m))
    py = np.zeros((1 << m, m))
    hx = np.zeros((1 << m, m))
    hy = np.zeros((1 << m, m))
    parent = np.full((1 << m, m), -1, dtype=np.int64)
    for j in range(m):
        dp[1 << j, j], px[1 << j, j], py[1 << j, j], hx[1 << j, j], hy[1 << j, j] = leg(
            knots, first, j, 0.0, drone[SX], drone[SY], drone[HX], drone[HY], speed, drone
        )
    for S in range(1, full + 1):
        for j in range(m):
            t = dp[S, j]
            if t == np.inf or not (S >> j) & 1:
                continue
            for k in range(m):
                if (S >> k) & 1:
                    continue
                dt, nx, ny, nhx, nhy = leg(
                    knots, first, k, t, px[S, j], py[S, j], hx[S, j], hy[S, j], speed, drone
                )
                c = t + dt
                T = S | (1 << k)
                if c < dp[T, k]:
                    dp[T, k] = c
                    parent[T, k] = j
                    px[T, k], py[T, k], hx[T, k], hy[T, k] = nx, ny, nhx, nhy
    best, last = np.inf, -1
    for j in range(m):
        t = dp[full, j]
        if t == np.inf:
            continue
        c = t + home_dt(px[full, j], py[full, j], hx[full, j], hy[full, j], speed, drone)
        if c < best:
            best, last = c, j
    return _unwind(parent, full, last, m), best


@nb.njit(cache=True, nogil=True)
def _unwind(parent: np.ndarray, full: int, last: int, m: int) -> np.ndarray:
    """Follow parent pointers back from the full set; indices are 0-based cities."""
    order = np.empty(m, dtype=np.int64)
    S, j = full, last
    for k in range(m - 1, -1, -1):
        order[k] = j
        if j < 0:
            break
        prev = parent[S, j]
        S &= ~(1 << j)
        j = prev
    return order


def held_karp(dist: np.ndarray) -> Tour:
    """The optimal closed tour on a square distance matrix, listed from node 0."""
    d = check_matrix(dist)
    n = d.shape[0]
    if n - 1 > MAX_NODES:
        raise ConfigError(f"Held-Karp is limited to {MAX_NODES + 1} nodes, got {n}")
    if n <= 3:
        order = tuple(range(n))
        return Tour(
            order, float(sum(d[order[i - 1], order[i]] for i in range(n))) if n > 1 else 0.0
        )
    cities, length = _held_karp_static(d)
    return Tour(rotate_to_zero(np.concatenate(([0], cities + 1))), float(length))


def held_karp_moving(problem: MovingTargets) -> Tour:
    """The order of targets (0-based indices) with the least mission time, and that time.

    `Tour.order` here lists target indices only (the start is implicit before and after) and
    `Tour.length` is the mission time in seconds from the start time; inf when a target escapes.
    """
    m = problem.n
    if m > MAX_NODES:
        raise ConfigError(f"Held-Karp is limited to {MAX_NODES} targets, got {m}")
    if m == 0:
        return Tour((), 0.0)
    order, t = _held_karp_moving(problem.drone, problem.speed, problem.knots, problem.first)
    if not math.isfinite(t):
        return Tour(tuple(range(m)), math.inf)
    return Tour(tuple(int(v) for v in order), float(t))
