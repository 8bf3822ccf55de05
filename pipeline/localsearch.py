"""Local search for ants' tours, compiled with numba: 2-opt and Or-opt.

Static tours (a symmetric distance matrix) use neighbour lists and don't-look bits kept as a FIFO
queue of active nodes (Bentley 1992): only moves that add an edge to one of a node's nearest
neighbours are tried, and a node is looked at again only after one of its tour edges changed. A tour
is an array of nodes plus its inverse `pos`, so a 2-opt move is one segment reversal (the shorter
side) and an Or-opt move (1-3 nodes moved elsewhere, either way round) one O(n) rebuild.

Moving-target tours are costed by chained intercepts, which is neither symmetric nor additive over
edges, so there each 2-opt and Or-opt move is flown out from the first changed position, pruned
exactly as soon as it reaches a target later than the current order does.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from pipeline.intercept import HX, HY, SX, SY, fly, home_dt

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


@nb.njit(cache=True, nogil=True)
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


@nb.njit(cache=True, nogil=True)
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


@nb.njit(cache=True, nogil=True)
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


@nb.njit(cache=True, nogil=True)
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


@nb.njit(cache=True, nogil=True)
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


@nb.njit(cache=True, nogil=True)
def _prefix(
    order: np.ndarray,
    f: int,
    drone: np.ndarray,
    speed: float,
    knots: np.ndarray,
    first: np.ndarray,
    T: np.ndarray,
    X: np.ndarray,
    Y: np.ndarray,
) -> float:
    """States after each prefix of `order` (index k: after k targets), recomputed from prefix f;
    returns the mission time."""
    T[0], X[0], Y[0] = 0.0, drone[SX], drone[SY]
    m = order.shape[0]
    for k in range(f, m):
        hx, hy = _heading(drone, X, Y, k, speed)
        T[k + 1], X[k + 1], Y[k + 1], _, _ = fly(order, k, k + 1, T[k], X[k], Y[k], hx, hy, speed,
                                                 drone, knots, first)  # fmt: skip
    hx, hy = _heading(drone, X, Y, m, speed)
    return T[m] + home_dt(X[m], Y[m], hx, hy, speed, drone)


@nb.njit(cache=True, inline="always")
def _heading(
    drone: np.ndarray, X: np.ndarray, Y: np.ndarray, k: int, speed: float
) -> tuple[float, float]:
    """The drone's velocity after k targets: its start velocity, then `speed` along its last leg
    (`pipeline.intercept.leg`)."""
    while k > 0:  # a leg met without moving keeps the velocity before it
        dx, dy = X[k] - X[k - 1], Y[k] - Y[k - 1]
        d = math.hypot(dx, dy)
        if d > 0.0:
            return dx * speed / d, dy * speed / d
        k -= 1
    return drone[HX], drone[HY]


@nb.njit(cache=True, nogil=True)
def _try_order(
    tmp: np.ndarray,
    f: int,
    e: int,
    cur: float,
    drone: np.ndarray,
    speed: float,
    knots: np.ndarray,
    first: np.ndarray,
    T: np.ndarray,
    X: np.ndarray,
    Y: np.ndarray,
) -> float:
    """Mission time of `tmp`, which differs from the current order only at positions f..e.

    Pruning: after position e + 1 both orders have met the same targets and stand on the same
    one, so (the drone being faster than every target) the one that got there later cannot
    finish earlier: exact for the point model, nearly so when turns are paid or visits end at a
    capture radius (the headings there, and the points on the capture circle, differ). Returns
    inf for a move that cannot improve on `cur`.
    """
    m = tmp.shape[0]
    r = e + 2 if e + 1 < m else m
    bound = T[r] - _EPS * max(1.0, T[r]) if r < m else cur
    hx, hy = _heading(drone, X, Y, f, speed)
    t, x, y, hx, hy = fly(tmp, f, r, T[f], X[f], Y[f], hx, hy, speed, drone, knots, first,
                          bound)  # fmt: skip
    if t == np.inf:
        return np.inf
    if r < m:
        t, x, y, hx, hy = fly(tmp, r, m, t, x, y, hx, hy, speed, drone, knots, first, cur)
        if t == np.inf:
            return np.inf
    total = t + home_dt(x, y, hx, hy, speed, drone)
    return total if total < cur - _EPS * max(1.0, cur) else np.inf


@nb.njit(cache=True, nogil=True)
def _settle(
    order: np.ndarray,
    tmp: np.ndarray,
    f: int,
    e: int,
    keep: bool,
    drone: np.ndarray,
    speed: float,
    knots: np.ndarray,
    first: np.ndarray,
    T: np.ndarray,
    X: np.ndarray,
    Y: np.ndarray,
    cur: float,
) -> float:
    """After trying tmp[f..e]: adopt it (keep) or restore it; tmp equals order again after."""
    for k in range(f, e + 1):
        if keep:
            order[k] = tmp[k]
        else:
            tmp[k] = order[k]
    return _prefix(order, f, drone, speed, knots, first, T, X, Y) if keep else cur


@nb.njit(cache=True, nogil=True)
def _improve_at(
    i: int,
    order: np.ndarray,
    tmp: np.ndarray,
    cur: float,
    or_opt: bool,
    near: np.ndarray,
    drone: np.ndarray,
    speed: float,
    knots: np.ndarray,
    first: np.ndarray,
    T: np.ndarray,
    X: np.ndarray,
    Y: np.ndarray,
    span: np.ndarray,
) -> float:
    """First improving move touching position i: a 2-opt reversal with i at either end, or an
    Or-opt move of the 1-3 targets starting at i. Applies it, writes its span, returns the cost."""
    m = order.shape[0]
    span[0] = -1
    # 2-opt: reverse order[lo..hi]; new edges prev(lo) -> order[hi] and order[lo] -> next(hi)
    for other in range(m):
        if other == i:
            continue
        lo, hi = min(i, other), max(i, other)
        a = order[lo - 1] + 1 if lo > 0 else 0
        b = order[hi + 1] + 1 if hi + 1 < m else 0
        if not (near[a, order[hi] + 1] or near[order[lo] + 1, b]):
            continue
        for k in range(hi - lo + 1):
            tmp[lo + k] = order[hi - k]
        c = _try_order(tmp, lo, hi, cur, drone, speed, knots, first, T, X, Y)
        cur = _settle(order, tmp, lo, hi, c < np.inf, drone, speed, knots, first, T, X, Y, cur)
        if c < np.inf:
            span[0], span[1] = lo, hi
            return cur
    if not or_opt:
        return cur
    # Or-opt: take order[i..i+L-1] out, put it back before index q of the rest
    for L in range(1, min(OR_MAX, m - 1) + 1):
        if i + L > m:
            break
        s, e = order[i] + 1, order[i + L - 1] + 1
        for q in range(m - L + 1):
            # the rest's nodes either side of the insertion point (0 = the start)
            before = q - 1 if q <= i else q - 1 + L
            after = q if q < i else q + L
            u = order[before] + 1 if before >= 0 else 0
            w = order[after] + 1 if after < m else 0
            if not (near[u, s] or near[u, e] or near[s, w] or near[e, w]):
                continue
            lo, hi = min(i, q), max(i, q) + L - 1
            for rev in range(2 if L > 1 else 1):
                if q == i and rev == 0:
                    continue  # the same order
                if q < i:  # order[q..i-1] shifts right behind the segment
                    for k in range(q, i):
                        tmp[k + L] = order[k]
                elif q > i:  # order[i+L..q+L-1] shifts left into the gap
                    for k in range(i, q):
                        tmp[k] = order[k + L]
                for z in range(L):
                    tmp[q + z] = order[i + (L - 1 - z if rev else z)]
                c = _try_order(tmp, lo, hi, cur, drone, speed, knots, first, T, X, Y)
                cur = _settle(order, tmp, lo, hi, c < np.inf, drone, speed, knots, first, T, X, Y,
                              cur)  # fmt: skip
                if c < np.inf:
                    span[0], span[1] = lo, hi
                    return cur
    return cur


@nb.njit(cache=True, nogil=True)
def moving_local_search(
    order: np.ndarray,
    drone: np.ndarray,
    speed: float,
    knots: np.ndarray,
    first: np.ndarray,
    or_opt: bool,
    near: np.ndarray,
    active: np.ndarray,
    stop: np.ndarray,
) -> float:
    """2-opt and Or-opt on a target order under the intercept cost, in place; the mission time.

    `near[a, b]` (nodes: 0 the start, j + 1 target j) limits moves to those that add at least one
    near edge, like static neighbour lists (all True: every move). Don't-look bits by position:
    only positions in `active` are examined, and a move wakes up the positions around it.
    `stop[0]` set (by another thread: the GIL is released) ends the search after the position
    in hand; every applied move is whole, so the order is always a valid, costed one.
    """
    m = order.shape[0]
    T = np.empty(m + 1)
    X = np.empty(m + 1)
    Y = np.empty(m + 1)
    cur = _prefix(order, 0, drone, speed, knots, first, T, X, Y)
    tmp = order.copy()
    span = np.empty(2, dtype=np.int64)
    awake = active[:m].copy()
    pending = True
    while pending:
        pending = False
        for i in range(m):
            if stop[0]:
                return cur
            if not awake[i]:
                continue
            cur = _improve_at(i, order, tmp, cur, or_opt, near, drone, speed, knots, first, T, X, Y,
                              span)  # fmt: skip
            if span[0] < 0:
                awake[i] = False
                continue
            for k in range(max(0, span[0] - 1), min(m, span[1] + 2)):
                awake[k] = True
            pending = True
    return cur


def neighbour_lists(d: np.ndarray, k: int) -> np.ndarray:
    """Each node's k nearest other nodes, nearest first (ties by index, so deterministic)."""
    n = d.shape[0]
    k = max(1, min(k, n - 1))
    dd = d + np.diag(np.full(n, np.inf))
    return np.ascontiguousarray(np.argsort(dd, axis=1, kind="stable")[:, :k]).astype(np.int64)
