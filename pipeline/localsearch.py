"""Local search for ants' tours, compiled with numba: 2-opt and Or-opt.

Static tours (a symmetric distance matrix) use neighbour lists and don't-look bits kept as a FIFO
queue of active nodes (Bentley 1992): only moves that add an edge to one of a node's nearest
neighbours are tried, and a node is looked at again only after one of its tour edges changed. A tour
is an array of nodes plus its inverse `pos`, so a 2-opt move is one segment reversal (the shorter
side) and an Or-opt move (1-3 nodes moved elsewhere, either way round) one O(n) rebuild.

Moving-target tours are costed by chained intercepts, which is neither symmetric nor additive over
edges, so there every 2-opt and Or-opt move is evaluated exactly from the first changed position on.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from pipeline.intercept import intercept_dt

_EPS = 1e-9  # improvements smaller than this are noise and could make the search cycle
OR_MAX = 3  # longest segment an Or-opt move relocates


@nb.njit(cache=True, inline="always")
def _succ(tour: np.ndarray, pos: np.ndarray, a: int) -> int:
    n = tour.shape[0]
    return tour[(pos[a] + 1) % n]


@nb.njit(cache=True, inline="always")
def _pred(tour: np.ndarray, pos: np.ndarray, a: int) -> int:
    n = tour.shape[0]
    return tour[(pos[a] - 1 + n) % n]


@nb.njit(cache=True)
def _reverse(tour: np.ndarray, pos: np.ndarray, i: int, j: int) -> None:
    """Reverse tour positions i..j (cyclic, forward from i); reverses the complement if shorter."""
    n = tour.shape[0]
    inner = (j - i + n) % n + 1
    if 2 * inner > n:
        i, j = (j + 1) % n, (i - 1 + n) % n
        inner = n - inner
    for _ in range(inner // 2):
        a, b = tour[i], tour[j]
        tour[i], tour[j] = b, a
        pos[b], pos[a] = i, j
        i = (i + 1) % n
        j = (j - 1 + n) % n


@nb.njit(cache=True)
def _move_segment(
    tour: np.ndarray, pos: np.ndarray, buf: np.ndarray, ps: int, L: int, u: int, w: int, rev: bool
) -> None:
    """Move the L nodes from position ps between u and w (u then w once the segment is out).

    The segment goes in forward (first node next to u) unless `rev`. O(n) rebuild into `buf`.
    """
    n = tour.shape[0]
    k = 0
    p = pos[w]
    while k < n - L:
        node = tour[p]
        if (p - ps + n) % n >= L:
            buf[k] = node
            k += 1
        p = (p + 1) % n
    for q in range(L):
        buf[k + q] = tour[(ps + (L - 1 - q if rev else q)) % n]
    for q in range(n):
        tour[q] = buf[q]
        pos[buf[q]] = q


@nb.njit(cache=True, inline="always")
def _push(queue: np.ndarray, inq: np.ndarray, head_tail: np.ndarray, node: int) -> None:
    if not inq[node]:
        n = queue.shape[0]
        queue[head_tail[1]] = node
        head_tail[1] = (head_tail[1] + 1) % n
        head_tail[2] += 1
        inq[node] = True


@nb.njit(cache=True)
def _try_two_opt(
    tour: np.ndarray, pos: np.ndarray, d: np.ndarray, neigh: np.ndarray, a: int, out: np.ndarray
) -> float:
    """Best 2-opt move adding edge (a, c) for c a neighbour of a; writes a, b, c, dd to `out`."""
    best = _EPS
    for direction in range(2):
        b = _succ(tour, pos, a) if direction == 0 else _pred(tour, pos, a)
        dab = d[a, b]
        for k in range(neigh.shape[1]):
            c = neigh[a, k]
            g1 = dab - d[a, c]
            if g1 <= _EPS:
                break
            dd = _succ(tour, pos, c) if direction == 0 else _pred(tour, pos, c)
            if c == b or dd == a:
                continue
            gain = g1 + d[c, dd] - d[b, dd]
            if gain > best:
                best = gain
                out[0], out[1], out[2], out[3], out[4] = a, b, c, dd, direction
    return best if best > _EPS else 0.0


@nb.njit(cache=True)
def _try_or_opt(
    tour: np.ndarray, pos: np.ndarray, d: np.ndarray, neigh: np.ndarray, a: int, out: np.ndarray
) -> float:
    """Best Or-opt move of a 1..3-node segment that starts or ends at a, next to a neighbour.

    Writes (segment start position, length, u, w, reversed) to `out`.
    """
    n = tour.shape[0]
    best = _EPS
    for L in range(1, OR_MAX + 1):
        if n < L + 3:
            break
        for side in range(2 if L > 1 else 1):
            ps = pos[a] if side == 0 else (pos[a] - L + 1 + n) % n
            s = tour[ps]
            e = tour[(ps + L - 1) % n]
            p = tour[(ps - 1 + n) % n]
            nx = tour[(ps + L) % n]
            g0 = d[p, s] + d[e, nx] - d[p, nx]  # what removing the segment saves
            if g0 <= _EPS:
                continue
            for end in range(2):
                x = s if end == 0 else e
                y = e if end == 0 else s
                for k in range(neigh.shape[1]):
                    c = neigh[x, k]
                    if d[x, c] >= g0:
                        break
                    if (pos[c] - ps + n) % n < L:
                        continue  # c is inside the segment
                    cn = _succ(tour, pos, c)
                    if cn == s:
                        cn = nx
                    cp = _pred(tour, pos, c)
                    if cp == e:
                        cp = p
                    # c first: c x .. y cn ; c second: cp y .. x c
                    g = g0 - (d[c, x] + d[y, cn] - d[c, cn])
                    if g > best:
                        best = g
                        out[0], out[1], out[2], out[3], out[4] = ps, L, c, cn, int(x != s)
                    g = g0 - (d[cp, y] + d[x, c] - d[cp, c])
                    if g > best:
                        best = g
                        out[0], out[1], out[2], out[3], out[4] = ps, L, cp, c, int(y != s)
    return best if best > _EPS else 0.0


@nb.njit(cache=True)
def local_search(
    tour: np.ndarray, d: np.ndarray, neigh: np.ndarray, or_opt: bool, active: np.ndarray
) -> float:
    """Improve `tour` in place by 2-opt (and Or-opt) until no neighbour-list move gains.

    Returns the total gain.

    `active` marks the nodes to look at first (don't-look bits off); pass all True for a new tour.
    """
    n = tour.shape[0]
    if n < 5:
        return 0.0
    pos = np.empty(n, dtype=np.int64)
    for i in range(n):
        pos[tour[i]] = i
    queue = np.empty(n, dtype=np.int64)
    inq = np.zeros(n, dtype=np.bool_)
    ht = np.zeros(3, dtype=np.int64)  # head, tail, count
    for i in range(n):
        if active[tour[i]]:
            _push(queue, inq, ht, tour[i])
    buf = np.empty(n, dtype=np.int64)
    mv = np.empty(5, dtype=np.int64)
    total = 0.0
    while ht[2] > 0:
        a = queue[ht[0]]
        ht[0] = (ht[0] + 1) % n
        ht[2] -= 1
        inq[a] = False
        gain = _try_two_opt(tour, pos, d, neigh, a, mv)
        if gain > 0.0:
            a_, b, c, dd, direction = mv[0], mv[1], mv[2], mv[3], mv[4]
            if direction == 0:
                _reverse(tour, pos, pos[b], pos[c])
            else:
                _reverse(tour, pos, pos[a_], pos[dd])
            total += gain
            for node in (a_, b, c, dd):
                _push(queue, inq, ht, node)
            continue
        if not or_opt:
            continue
        gain = _try_or_opt(tour, pos, d, neigh, a, mv)
        if gain > 0.0:
            ps, L, u, w, rev = mv[0], mv[1], mv[2], mv[3], mv[4]
            s, e = tour[ps], tour[(ps + L - 1) % n]
            p, nx = tour[(ps - 1 + n) % n], tour[(ps + L) % n]
            _move_segment(tour, pos, buf, ps, L, u, w, rev == 1)
            total += gain
            for node in (s, e, p, nx, u, w):
                _push(queue, inq, ht, node)
    return total


@nb.njit(cache=True)
def _suffix_time(
    order: np.ndarray,
    f: int,
    t: float,
    x: float,
    y: float,
    start: np.ndarray,
    speed: float,
    pos: np.ndarray,
    vel: np.ndarray,
) -> float:
    """Mission time continuing from state (t, x, y) after the first f targets of `order`."""
    for k in range(f, order.shape[0]):
        j = order[k]
        dt = intercept_dt(
            pos[j, 0] + vel[j, 0] * t - x,
            pos[j, 1] + vel[j, 1] * t - y,
            vel[j, 0],
            vel[j, 1],
            speed,
        )
        if dt == np.inf:
            return np.inf
        t += dt
        x = pos[j, 0] + vel[j, 0] * t
        y = pos[j, 1] + vel[j, 1] * t
    return t + math.hypot(start[0] - x, start[1] - y) / speed


@nb.njit(cache=True)
def _prefix(
    order: np.ndarray,
    start: np.ndarray,
    speed: float,
    pos: np.ndarray,
    vel: np.ndarray,
    T: np.ndarray,
    X: np.ndarray,
    Y: np.ndarray,
) -> None:
    """State (time, x, y) after each prefix of `order`: index k is after k targets."""
    T[0], X[0], Y[0] = 0.0, start[0], start[1]
    for k in range(order.shape[0]):
        j = order[k]
        t = T[k] + intercept_dt(
            pos[j, 0] + vel[j, 0] * T[k] - X[k],
            pos[j, 1] + vel[j, 1] * T[k] - Y[k],
            vel[j, 0],
            vel[j, 1],
            speed,
        )
        T[k + 1] = t
        X[k + 1] = pos[j, 0] + vel[j, 0] * t
        Y[k + 1] = pos[j, 1] + vel[j, 1] * t


@nb.njit(cache=True)
def moving_local_search(
    order: np.ndarray,
    start: np.ndarray,
    speed: float,
    pos: np.ndarray,
    vel: np.ndarray,
    or_opt: bool,
) -> float:
    """First-improvement 2-opt and Or-opt on a target order under the intercept cost, in place.

    Returns the final mission time. Each candidate is costed from its first changed position, with
    the states of the unchanged prefix cached.
    """
    m = order.shape[0]
    T = np.empty(m + 1)
    X = np.empty(m + 1)
    Y = np.empty(m + 1)
    _prefix(order, start, speed, pos, vel, T, X, Y)
    cur = _suffix_time(order, m, T[m], X[m], Y[m], start, speed, pos, vel)
    tmp = order.copy()
    improved = True
    while improved:
        improved = False
        # 2-opt: reverse order[i..j]
        for i in range(m - 1):
            for j in range(i + 1, m):
                for k in range(m):
                    tmp[k] = order[k]
                for k in range(j - i + 1):
                    tmp[i + k] = order[j - k]
                c = _suffix_time(tmp, i, T[i], X[i], Y[i], start, speed, pos, vel)
                if c < cur - _EPS * max(1.0, cur):
                    order[:] = tmp
                    cur = c
                    _prefix(order, start, speed, pos, vel, T, X, Y)
                    improved = True
        if not or_opt:
            continue
        # Or-opt: take order[i..i+L-1] out and put it back before index q of the rest
        for L in range(1, min(OR_MAX, m - 1) + 1):
            for i in range(m - L + 1):
                for q in range(m - L + 1):
                    for rev in range(2 if L > 1 else 1):
                        if q == i and rev == 0:
                            continue  # the same order
                        k = 0
                        for r in range(m):
                            if r < i or r >= i + L:
                                if k == q:
                                    for z in range(L):
                                        tmp[k + z] = order[i + (L - 1 - z if rev else z)]
                                    k += L
                                tmp[k] = order[r]
                                k += 1
                        if k == q:
                            for z in range(L):
                                tmp[k + z] = order[i + (L - 1 - z if rev else z)]
                        f = min(i, q)
                        c = _suffix_time(tmp, f, T[f], X[f], Y[f], start, speed, pos, vel)
                        if c < cur - _EPS * max(1.0, cur):
                            order[:] = tmp
                            cur = c
                            _prefix(order, start, speed, pos, vel, T, X, Y)
                            improved = True
    return cur


def neighbour_lists(d: np.ndarray, k: int) -> np.ndarray:
    """Each node's k nearest other nodes, nearest first (ties by index, so deterministic)."""
    n = d.shape[0]
    k = max(1, min(k, n - 1))
    dd = d + np.diag(np.full(n, np.inf))
    return np.ascontiguousarray(np.argsort(dd, axis=1, kind="stable")[:, :k]).astype(np.int64)
