"""The colony's compiled inner loops: ants building tours (eq. 8) and the blending crossover.

Randomness comes from numba's own generator, seeded per call, so a colony is deterministic for its
seed. Weights are tau^alpha * eta^beta with eta^beta precomputed by the caller (static) or computed
from the intercept time at the ant's current time (moving targets).
"""

# numba compiles only the legacy np.random API (seeded per call here), not np.random.Generator
# ruff: noqa: NPY002

from __future__ import annotations

import numba as nb
import numpy as np

from pipeline.intercept import HX, HY, SX, SY, leg, mission_time_nb
from pipeline.localsearch import local_search, moving_local_search


@nb.njit(cache=True, inline="always")
def _weight(tau: float, eta_b: float, alpha: float) -> float:
    return (tau if alpha == 1.0 else tau**alpha) * eta_b


@nb.njit(cache=True, inline="always")
def _roulette(w: np.ndarray, k: int, total: float) -> int:
    """Index in w[:k] drawn with probability w / total (eq. 8)."""
    r = np.random.random() * total
    last = -1
    for q in range(k):
        if w[q] > 0.0:
            last = q
            r -= w[q]
            if r <= 0.0:
                return q
    return last


@nb.njit(cache=True, nogil=True)
def static_ants(
    tau: np.ndarray,
    eta_b: np.ndarray,
    alpha: float,
    cand: np.ndarray,
    use_cand: bool,
    d: np.ndarray,
    neigh: np.ndarray,
    ls_mode: int,
    seed: int,
    tours: np.ndarray,
    lengths: np.ndarray,
) -> None:
    """Each ant (row of `tours`) builds a tour by eq. 8, then local search (0 none, 1 2-opt, 2 +Or).

    With candidate lists an ant draws among its unvisited candidates and, only when all of them are
    visited, takes the unvisited node of largest weight (as in ACS/MMAS codes).
    """
    np.random.seed(seed)
    n_ants, n = tours.shape
    visited = np.zeros(n, dtype=np.bool_)
    w = np.empty(n)
    active = np.ones(n, dtype=np.bool_)
    for k in range(n_ants):
        visited[:] = False
        cur = np.random.randint(n)
        tours[k, 0] = cur
        visited[cur] = True
        for step in range(1, n):
            nxt = -1
            if use_cand:
                total = 0.0
                nc = cand.shape[1]
                for q in range(nc):
                    j = cand[cur, q]
                    w[q] = 0.0 if visited[j] else _weight(tau[cur, j], eta_b[cur, j], alpha)
                    total += w[q]
                if total > 0.0:
                    nxt = cand[cur, _roulette(w, nc, total)]
                else:
                    best = -1.0
                    for j in range(n):
                        if not visited[j]:
                            v = _weight(tau[cur, j], eta_b[cur, j], alpha)
                            if v > best:
                                best, nxt = v, j
            else:
                total = 0.0
                for j in range(n):
                    w[j] = 0.0 if visited[j] else _weight(tau[cur, j], eta_b[cur, j], alpha)
                    total += w[j]
                if total > 0.0:
                    nxt = _roulette(w, n, total)
                else:
                    for j in range(n):
                        if not visited[j]:
                            nxt = j
                            break
            tours[k, step] = nxt
            visited[nxt] = True
            cur = nxt
        if ls_mode > 0:
            active[:] = True
            local_search(tours[k], d, neigh, ls_mode == 2, active)
        total_len = d[tours[k, n - 1], tours[k, 0]]
        for i in range(n - 1):
            total_len += d[tours[k, i], tours[k, i + 1]]
        lengths[k] = total_len


@nb.njit(cache=True, nogil=True)
def moving_ants(
    tau: np.ndarray,
    alpha: float,
    beta: float,
    drone: np.ndarray,
    speed: float,
    knots: np.ndarray,
    first: np.ndarray,
    ls_mode: int,
    ls_best: int,
    near: np.ndarray,
    seed: int,
    tours: np.ndarray,
    lengths: np.ndarray,
    stop: np.ndarray,
) -> None:
    """Ants build start -> targets orders by eq. 8 with eta = 1 / intercept time from the ant's
    current place and time (node 0 is the start, target j is node j + 1); then the `ls_best`
    shortest of them get local search (every intercept-cost move is dear, most ants' are wasted).

    `stop[0]` set (by another thread: the GIL is released) cuts the work short: an ant still
    building takes its remaining targets in index order, and local search ends where it is, so
    every tour stays a valid, costed permutation.
    """
    np.random.seed(seed)
    n_ants, n = tours.shape
    m = n - 1
    visited = np.zeros(m, dtype=np.bool_)
    w = np.empty(m)
    dts = np.empty(m)
    ends = np.empty((m, 4))  # the drone's state after each candidate leg: x, y, hx, hy
    order = np.empty(m, dtype=np.int64)
    for k in range(n_ants):
        visited[:] = False
        cur, t, x, y, hx, hy = 0, 0.0, drone[SX], drone[SY], drone[HX], drone[HY]
        for step in range(m):
            if stop[0]:  # out of time: the rest in index order
                pos = step + 1
                for j in range(m):
                    if not visited[j]:
                        tours[k, pos] = j + 1
                        visited[j] = True
                        pos += 1
                break
            total = 0.0
            for j in range(m):
                w[j] = 0.0
                dts[j] = np.inf
                if not visited[j]:
                    dts[j], ends[j, 0], ends[j, 1], ends[j, 2], ends[j, 3] = leg(
                        knots, first, j, t, x, y, hx, hy, speed, drone
                    )
                    if dts[j] < np.inf:
                        w[j] = _weight(tau[cur, j + 1], (1.0 / (dts[j] + 1e-9)) ** beta, alpha)
                total += w[j]
            nxt = _roulette(w, m, total) if total > 0.0 else -1
            if nxt < 0:
                for j in range(m):
                    if not visited[j]:
                        nxt = j
                        break
            if dts[nxt] < np.inf:
                t += dts[nxt]
                x, y, hx, hy = ends[nxt, 0], ends[nxt, 1], ends[nxt, 2], ends[nxt, 3]
            tours[k, step + 1] = nxt + 1
            visited[nxt] = True
            cur = nxt + 1
        tours[k, 0] = 0
        for step in range(m):
            order[step] = tours[k, step + 1] - 1
        lengths[k] = mission_time_nb(order, drone, speed, knots, first)
    if ls_mode == 0:
        return
    ranked = np.argsort(lengths)
    awake = np.ones(m, dtype=np.bool_)
    for r in range(min(ls_best, n_ants)):
        k = ranked[r]
        for step in range(m):
            order[step] = tours[k, step + 1] - 1
        lengths[k] = moving_local_search(order, drone, speed, knots, first, ls_mode == 2, near,
                                         awake, stop)  # fmt: skip
        for step in range(m):
            tours[k, step + 1] = order[step] + 1


@nb.njit(cache=True, nogil=True)
def blend(
    pa: np.ndarray,
    pb: np.ndarray,
    d: np.ndarray,
    neigh: np.ndarray,
    directed: bool,
    child: np.ndarray,
    active: np.ndarray,
) -> None:
    """ "Blending inheritance": a child tour that keeps the parents' edges wherever it can.

    Greedy edge crossover: from the current node take an edge both parents share, else the shorter
    of the parents' edges, else the nearest unvisited neighbour. `active` marks the nodes next to
    edges that are not common to both parents, where the child's local search should start.
    """
    n = pa.shape[0]
    sa = np.empty(n, dtype=np.int64)
    ra = np.empty(n, dtype=np.int64)
    sb = np.empty(n, dtype=np.int64)
    rb = np.empty(n, dtype=np.int64)
    for i in range(n):
        sa[pa[i]], ra[pa[(i + 1) % n]] = pa[(i + 1) % n], pa[i]
        sb[pb[i]], rb[pb[(i + 1) % n]] = pb[(i + 1) % n], pb[i]
    visited = np.zeros(n, dtype=np.bool_)
    active[:] = False
    cur = pa[0]
    child[0] = cur
    visited[cur] = True
    cands = np.empty(4, dtype=np.int64)
    for step in range(1, n):
        cands[0], cands[1] = sa[cur], sb[cur]
        cands[2], cands[3] = (-1, -1) if directed else (ra[cur], rb[cur])
        nxt, shared, best = -1, False, np.inf
        for q in range(4):
            j = cands[q]
            if j < 0 or visited[j]:
                continue
            common = j == sb[cur] or (not directed and j == rb[cur])
            common = common and (j == sa[cur] or (not directed and j == ra[cur]))
            if (common and not shared) or (common == shared and d[cur, j] < best):
                nxt, shared, best = j, common, d[cur, j]
        if nxt < 0:
            for q in range(neigh.shape[1]):
                if not visited[neigh[cur, q]]:
                    nxt = neigh[cur, q]
                    break
        if nxt < 0:
            for j in range(n):
                if not visited[j] and d[cur, j] < best:
                    nxt, best = j, d[cur, j]
        if not shared:
            active[cur] = True
            active[nxt] = True
        child[step] = nxt
        visited[nxt] = True
        cur = nxt
