"""The improved ant colony of the paper (eq. 7-9), every improvement switchable.

Improvements over plain Ant System, each a field of `ACOParams`:
- eq. 7: pheromone starts at tau0 = m / d_min (m ants, d_min the closest pair);
- eq. 8: transitions drawn with probability tau^alpha eta^beta over unvisited nodes, optionally
  restricted to each node's candidate list;
- eq. 9: best-worst update: evaporation (1 - rho), reinforcement of the best tour and a penalty on
  the worst tour's edges of epsilon (L_worst - L_best), within MAX-MIN bounds [tau_min, tau_max];
- adaptive evaporation: rho shrinks while the search stagnates, so unused edges keep pheromone and
  ants keep exploring, and returns to its start value on every improvement;
- "blending inheritance": each iteration the best-so-far tour is crossed with the iteration best;
- local search (2-opt + Or-opt with neighbour lists and don't-look bits) on every ant's tour.
`ACOParams.ant_system()` and `ACOParams.max_min()` give the plain algorithms for comparison.

The same colony runs on a static distance matrix (`solve_tsp`) and on moving targets
(`solve_moving`, cost = chained-intercept mission time, eta = 1 / intercept time).
"""

from __future__ import annotations

import itertools
import math
import os
import threading
import time
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from pipeline.aco_kernels import blend, moving_ants, static_ants
from pipeline.aco_problem import MovingTargets, Tour, check_matrix, rotate_to_zero, tour_length
from pipeline.errors import ConfigError
from pipeline.intercept import greedy_order_nb, mission_time_nb
from pipeline.localsearch import local_search, moving_local_search, neighbour_lists

LocalSearch = Literal["none", "2opt", "2opt+oropt"]
_LS_MODE = {"none": 0, "2opt": 1, "2opt+oropt": 2}


@dataclass(frozen=True)
class ACOParams:
    """Colony settings; the defaults are the improved algorithm with every improvement on."""

    ants: int = 20  # m; capped at the number of nodes
    alpha: float = 1.0  # weight of pheromone in eq. 8
    beta: float = 3.0  # weight of the heuristic eta in eq. 8
    rho: float = 0.2  # evaporation in eq. 9
    paper_tau0: bool = (
        True  # eq. 7 tau0 = m / d_min (else 1/(rho L_nn), or m / L_nn without bounds)
    )
    best_worst: bool = True  # eq. 9 reward/penalty epsilon (L_worst - L_best)
    epsilon: float = 1.0  # eq. 9 epsilon, relative to the deposit 1 / L_best
    minmax: bool = True  # MAX-MIN bounds and iteration-best deposit (else every ant deposits)
    p_best: float = 0.05  # MAX-MIN tau_min from the chance of rebuilding the best tour
    restart_after: int = 50  # iterations without improvement before pheromone is reset (0 never)
    adaptive_rho: bool = True  # shrink rho while stagnating
    rho_min: float = 0.05
    crossover: bool = True  # blending inheritance of best-so-far and iteration-best tours
    local_search: LocalSearch = "2opt+oropt"
    neighbours: int = 10  # neighbour-list length for local search
    candidates: int = 15  # candidate-list length for construction (0: all unvisited nodes)
    ls_best: int = 2  # moving targets: only this many best ants per iteration get local search

    def __post_init__(self) -> None:
        if self.ants < 1:
            raise ConfigError(f"the colony needs at least one ant, got {self.ants}")
        if not 0.0 < self.rho < 1.0 or not 0.0 < self.rho_min <= self.rho:
            raise ConfigError(f"need 0 < rho_min <= rho < 1, got {self.rho_min}, {self.rho}")
        if self.alpha < 0 or self.beta < 0 or self.epsilon < 0:
            raise ConfigError("alpha, beta and epsilon must be non-negative")
        if not 0.0 < self.p_best < 1.0:
            raise ConfigError(f"p_best must be in (0, 1), got {self.p_best}")
        if self.local_search not in _LS_MODE:
            raise ConfigError(f"local_search must be one of {sorted(_LS_MODE)}")
        if self.neighbours < 1 or self.candidates < 0 or self.restart_after < 0:
            raise ConfigError("neighbours >= 1, candidates >= 0 and restart_after >= 0 please")
        if self.ls_best < 1:
            raise ConfigError(f"ls_best must be at least 1, got {self.ls_best}")
        if self.ls_best < 1:
            raise ConfigError(f"ls_best must be at least 1, got {self.ls_best}")

    @classmethod
    def ant_system(cls) -> ACOParams:
        """Dorigo's Ant System: every ant deposits 1/L, no bounds, no local search."""
        return cls(
            ants=20,
            alpha=1.0,
            beta=3.0,
            rho=0.5,
            paper_tau0=False,
            best_worst=False,
            minmax=False,
            restart_after=0,
            adaptive_rho=False,
            crossover=False,
            local_search="none",
            candidates=0,
        )

    @classmethod
    def max_min(cls) -> ACOParams:
        """Stützle and Hoos' MAX-MIN Ant System without local search."""
        return cls(
            ants=20,
            alpha=1.0,
            beta=3.0,
            rho=0.02,
            rho_min=0.02,
            paper_tau0=False,
            best_worst=False,
            minmax=True,
            restart_after=250,
            adaptive_rho=False,
            crossover=False,
            local_search="none",
            candidates=15,
        )

    def without(self, feature: str) -> ACOParams:
        """The same colony with one named improvement switched off (for the ablation benchmark)."""
        off: dict[str, dict[str, Any]] = {
            "tau0": {"paper_tau0": False},
            "best_worst": {"best_worst": False},
            "minmax": {"minmax": False, "restart_after": 0},
            "adaptive_rho": {"adaptive_rho": False},
            "crossover": {"crossover": False},
            "oropt": {"local_search": "2opt"},
            "local_search": {"local_search": "none"},
            "candidates": {"candidates": 0},
        }
        if feature not in off:
            raise ConfigError(f"unknown improvement {feature!r}; known: {', '.join(off)}")
        return replace(self, **off[feature])


FEATURES = (
    "tau0",
    "best_worst",
    "minmax",
    "adaptive_rho",
    "crossover",
    "oropt",
    "local_search",
    "candidates",
)


class _Static:
    """A symmetric distance matrix; tours are node permutations."""

    symmetric = True

    def __init__(self, d: np.ndarray, params: ACOParams) -> None:
        self.d = d
        self.n = d.shape[0]
        self.neigh = neighbour_lists(d, params.neighbours)
        self.cand = neighbour_lists(d, max(params.candidates, 1))
        positive = d[d > 0]
        self.d_min = float(positive.min()) if positive.size else 1.0
        # eta = 1/d (eq. 8); duplicate points (d = 0) get the closest real pair's eta, not infinity
        self.eta_b = np.maximum(d, 1e-3 * self.d_min) ** -params.beta
        self.ls_mode = _LS_MODE[params.local_search]
        # set when the time is up; static iterations are short, so only the loop polls it
        self.stop = np.zeros(1, dtype=np.bool_)

    def ants(
        self, tau: np.ndarray, p: ACOParams, seed: int, tours: np.ndarray, lengths: np.ndarray
    ) -> None:
        static_ants(
            tau,
            self.eta_b,
            p.alpha,
            self.cand,
            p.candidates > 0,
            self.d,
            self.neigh,
            self.ls_mode,
            seed,
            tours,
            lengths,
        )

    def improve(self, tour: np.ndarray, active: np.ndarray) -> float:
        if self.ls_mode:
            local_search(tour, self.d, self.neigh, self.ls_mode == 2, active)
        return tour_length(self.d, tour)

    def greedy(self) -> np.ndarray:
        """Nearest-neighbour tour from node 0, the usual L_nn reference."""
        tour, seen = [0], np.zeros(self.n, dtype=bool)
        seen[0] = True
        for _ in range(self.n - 1):
            row = np.where(seen, np.inf, self.d[tour[-1]])
            nxt = int(np.argmin(row))
            tour.append(nxt)
            seen[nxt] = True
        return np.array(tour, dtype=np.int64)


class _Moving:
    """Moving targets: node 0 is the start, node j + 1 target j; tours start at node 0."""

    symmetric = False

    def __init__(self, prob: MovingTargets, params: ACOParams) -> None:
        self.prob = prob
        self.n = prob.n + 1
        pts = np.vstack([prob.start[None, :], prob.positions])
        # time-to-reach between current positions: a proxy for neighbour lists and crossover only
        self.d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)) / prob.speed
        self.neigh = neighbour_lists(self.d, params.neighbours)
        self.near = np.zeros((self.n, self.n), dtype=bool)
        self.near[np.arange(self.n)[:, None], self.neigh] = True
        self.near |= self.near.T
        positive = self.d[self.d > 0]
        self.d_min = float(positive.min()) if positive.size else 1.0
        self.ls_mode = _LS_MODE[params.local_search]
        self.stop = np.zeros(1, dtype=np.bool_)  # set when the time is up: the kernels poll it

    def ants(
        self, tau: np.ndarray, p: ACOParams, seed: int, tours: np.ndarray, lengths: np.ndarray
    ) -> None:
        pr = self.prob
        moving_ants(tau, p.alpha, p.beta, pr.drone, pr.speed, pr.knots, pr.first,
                    self.ls_mode, p.ls_best, self.near, seed, tours, lengths,
                    self.stop)  # fmt: skip

    def improve(self, tour: np.ndarray, active: np.ndarray) -> float:
        pr = self.prob
        k = int(np.flatnonzero(tour == 0)[0])
        tour[:] = np.roll(tour, -k)
        awake = np.ascontiguousarray(active[tour[1:]])  # node flags -> flags by position
        order = tour[1:] - 1
        if self.ls_mode:
            cost = moving_local_search(order, pr.drone, pr.speed, pr.knots, pr.first,
                                       self.ls_mode == 2, self.near, awake,
                                       self.stop)  # fmt: skip
        else:
            cost = mission_time_nb(order, pr.drone, pr.speed, pr.knots, pr.first)
        tour[1:] = order + 1
        return float(cost)

    def greedy(self) -> np.ndarray:
        pr = self.prob
        order = greedy_order_nb(pr.drone, pr.speed, pr.knots, pr.first)
        return np.concatenate(([0], order + 1))


@dataclass
class ColonyResult:
    """Best tour found (node sequence), its cost, and the pheromone to warm-start the next run."""

    tour: np.ndarray
    cost: float
    tau: np.ndarray
    iterations: int
    elapsed_s: float


class _Alarm:
    """One thread that sets each colony's stop flag at its deadline (`arm`), for every colony in
    the process. A `threading.Timer` per plan started a thread each time, and `Thread.start`
    waits until the new thread runs: milliseconds on a busy machine, on every re-plan."""

    def __init__(self) -> None:
        self._due: dict[int, tuple[float, np.ndarray]] = {}  # token -> (deadline, flag)
        self._tokens = itertools.count()
        self._wake = threading.Condition()
        self._thread: threading.Thread | None = None

    def arm(self, seconds: float, flag: np.ndarray) -> int:
        """Set `flag[0]` `seconds` from now, unless disarmed first; returns the token."""
        with self._wake:
            token = next(self._tokens)
            self._due[token] = (time.perf_counter() + seconds, flag)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="colony-alarm", daemon=True)
                self._thread.start()
            self._wake.notify()
        return token

    def disarm(self, token: int) -> None:
        with self._wake:
            self._due.pop(token, None)

    def _run(self) -> None:
        with self._wake:
            while True:
                now = time.perf_counter()
                for token, (deadline, flag) in list(self._due.items()):
                    if deadline <= now:
                        flag[0] = True
                        del self._due[token]
                soonest = min((d for d, _ in self._due.values()), default=None)
                self._wake.wait(None if soonest is None else soonest - now)


_ALARM = _Alarm()


def _fresh_alarm() -> None:
    """A forked child has no alarm thread, and may hold the parent's lock: it gets its own."""
    global _ALARM
    _ALARM = _Alarm()


os.register_at_fork(after_in_child=_fresh_alarm)


def _run(
    problem: _Static | _Moving,
    params: ACOParams,
    seed: int,
    time_limit: float | None,
    iterations: int | None,
    target: float | None,
    stall_limit: int | None,
    init_tour: np.ndarray | None,
    init_tau: np.ndarray | None,
) -> ColonyResult:
    """The colony loop: ants, blending, eq. 9 update with bounds, adaptive rho, restarts.

    A `time_limit` holds inside an iteration too: an alarm sets `problem.stop`, which the moving
    kernels poll (they release the GIL for it), so a colony over many targets, whose one iteration
    can take seconds, hands back its best tour so far (at worst the greedy one) on time. Without
    a time limit nothing is timed: an iteration budget gives the same tour on every machine.
    """
    t_start = time.perf_counter()
    stop = problem.stop
    stop[0] = False
    alarm = _ALARM.arm(time_limit, stop) if time_limit is not None else None
    n, p = problem.n, params
    m = min(p.ants, n)
    rng = np.random.default_rng(seed)
    greedy = problem.greedy()
    L_nn = _cost(problem, greedy)
    best = greedy
    best_cost = L_nn
    if init_tour is not None:
        warm = init_tour.astype(np.int64).copy()
        c = problem.improve(warm, np.ones(n, dtype=bool))
        if c < best_cost:
            best, best_cost = warm, c
    rho = p.rho
    tau_max = 1.0 / (rho * best_cost) if best_cost > 0 else 1.0
    if p.paper_tau0:
        tau0 = m / problem.d_min  # eq. 7
    elif p.minmax:
        tau0 = tau_max
    else:
        tau0 = m / L_nn if L_nn > 0 else 1.0
    cap = max(tau0, tau_max)  # with eq. 7 the upper bound decays from tau0 like the pheromone
    if init_tau is not None and init_tau.shape == (n, n):
        tau = init_tau.astype(np.float64).copy()
    else:
        tau = np.full((n, n), tau0)
    tours = np.empty((m, n), dtype=np.int64)
    lengths = np.empty(m)
    child = np.empty(n, dtype=np.int64)
    active = np.empty(n, dtype=bool)
    stall = 0
    it = 0
    limit = iterations if iterations is not None else (None if time_limit else 200)
    while True:
        if limit is not None and it >= limit:
            break
        if it and time_limit is not None and time.perf_counter() - t_start >= time_limit:
            break
        if stop[0]:
            break
        if target is not None and best_cost <= target + 1e-9:
            break
        if stall_limit is not None and stall >= stall_limit:
            break
        problem.ants(tau, p, int(rng.integers(2**31 - 1)), tours, lengths)
        ib = int(np.argmin(lengths))
        iw = int(np.argmax(lengths))
        ib_tour, ib_cost = tours[ib], float(lengths[ib])
        if p.crossover and not np.array_equal(ib_tour, best):
            blend(best, ib_tour, problem.d, problem.neigh, not problem.symmetric, child, active)
            c = problem.improve(child, active)
            if c < ib_cost:
                ib_tour, ib_cost = child.copy(), c
        it += 1
        if ib_cost < best_cost - 1e-9 * max(1.0, abs(best_cost)):
            best, best_cost, stall = ib_tour.copy(), ib_cost, 0
            rho = p.rho
        else:
            stall += 1
            if p.adaptive_rho:
                rho = max(p.rho_min, rho * 0.95)
        tau *= 1.0 - rho
        if p.minmax:
            # iteration-best deposit, with the best-so-far every third iteration (MAX-MIN practice)
            dep_tour, dep_cost = (best, best_cost) if it % 3 == 0 else (ib_tour, ib_cost)
            amount = 1.0 / dep_cost
            if p.best_worst:
                amount += _spread(p, lengths, dep_cost)
            _deposit(tau, dep_tour, amount, problem.symmetric)
        else:
            for k in range(m):
                _deposit(tau, tours[k], 1.0 / lengths[k], problem.symmetric)
            if p.best_worst:
                _deposit(tau, ib_tour, _spread(p, lengths, ib_cost), problem.symmetric)
        if p.best_worst:
            _deposit(tau, tours[iw], -_spread(p, lengths, ib_cost), problem.symmetric, skip=ib_tour)
        if p.minmax:
            tau_max = 1.0 / (rho * best_cost)
            cap = max(tau_max, cap * (1.0 - rho))
            pdec = p.p_best ** (1.0 / n)
            tau_min = min(cap, tau_max * (1.0 - pdec) / ((n / 2.0 - 1.0) * pdec + 1e-12))
            np.clip(tau, tau_min, cap, out=tau)
            if p.restart_after and stall and stall % p.restart_after == 0:
                tau.fill(tau_max)
        else:
            np.maximum(tau, 1e-12 * tau0, out=tau)
    if alarm is not None:
        _ALARM.disarm(alarm)
    return ColonyResult(best, best_cost, tau, it, time.perf_counter() - t_start)


def _cost(problem: _Static | _Moving, tour: np.ndarray) -> float:
    if isinstance(problem, _Static):
        return tour_length(problem.d, tour)
    pr = problem.prob
    return float(mission_time_nb(tour[1:] - 1, pr.drone, pr.speed, pr.knots, pr.first))


def _spread(p: ACOParams, lengths: np.ndarray, best_cost: float) -> float:
    """eq. 9 reward epsilon (L_worst - L_best), in units of the deposit 1 / L_best."""
    return p.epsilon * (float(lengths.max()) - best_cost) / (best_cost * best_cost)


def _deposit(
    tau: np.ndarray,
    tour: np.ndarray,
    amount: float,
    symmetric: bool,
    skip: np.ndarray | None = None,
) -> None:
    """Add `amount` on the tour's edges (both directions if symmetric), except edges of `skip`."""
    a, b = tour, np.roll(tour, -1)
    if skip is not None:
        n = len(tour)
        succ = np.empty(n, dtype=np.int64)
        succ[skip] = np.roll(skip, -1)
        keep = (succ[a] != b) & (succ[b] != a)
        a, b = a[keep], b[keep]
    np.add.at(tau, (a, b), amount)
    if symmetric:
        np.add.at(tau, (b, a), amount)


def solve_tsp(
    dist_matrix: np.ndarray,
    seed: int = 0,
    time_limit: float | None = None,
    iterations: int | None = None,
    params: ACOParams | None = None,
    target_length: float | None = None,
) -> Tour:
    """A short closed tour on a symmetric distance matrix, listed from node 0.

    Stops after `iterations`, after `time_limit` seconds, or on reaching `target_length`,
    whichever comes first (200 iterations when neither limit is given).
    """
    d = check_matrix(dist_matrix)
    n = d.shape[0]
    if time_limit is not None and not (time_limit > 0 and math.isfinite(time_limit)):
        raise ConfigError(f"time limit must be positive seconds, got {time_limit}")
    if iterations is not None and iterations < 0:
        raise ConfigError(f"iterations must be >= 0, got {iterations}")
    if n <= 3:
        order = tuple(range(n))
        return Tour(order, tour_length(d, np.arange(n)))
    if not np.allclose(d, d.T):
        raise ConfigError("solve_tsp needs a symmetric matrix (the intercept cost has its own)")
    res = _run(
        _Static(d, params or ACOParams()),
        params or ACOParams(),
        seed,
        time_limit,
        iterations,
        target_length,
        None,
        None,
        None,
    )
    return Tour(rotate_to_zero(res.tour), res.cost, res.iterations, res.elapsed_s)


def solve_moving(
    problem: MovingTargets,
    seed: int = 0,
    params: ACOParams | None = None,
    time_limit: float | None = None,
    iterations: int | None = None,
    stall_limit: int | None = None,
    init_order: np.ndarray | None = None,
    init_tau: np.ndarray | None = None,
) -> ColonyResult:
    """Least mission-time order over moving targets; tours are node sequences (0 = the start).

    `init_order` (target indices) and `init_tau` ((n+1, n+1), node 0 the start) warm-start it.
    """
    p = params or ACOParams()
    init = None
    if init_order is not None:
        init = np.concatenate(([0], np.asarray(init_order, dtype=np.int64) + 1))
    return _run(
        _Moving(problem, p), p, seed, time_limit, iterations, None, stall_limit, init, init_tau
    )
