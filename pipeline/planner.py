"""The moving-target planner the mission engine calls: which target next, and where to meet it.

It plans the tour start -> every catchable target once -> home (the start unless told) on
predicted intercept points, minimising the mission time; given the drone's heading and acceleration
limit (`Flight`), every turn is paid for. Small problems (up to `exact_max` targets) are solved
exactly by Held-Karp, larger ones by the improved ant colony. Between calls it remembers the last
order and pheromone by target id, so a re-plan after a target moved, appeared, was visited or was
lost starts from what it knew (warm) and usually settles in a few iterations.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from pipeline.aco import ACOParams, solve_moving
from pipeline.aco_problem import MovingTargets
from pipeline.errors import ConfigError
from pipeline.heldkarp import MAX_NODES, held_karp_moving
from pipeline.intercept import (
    chain_knots,
    check_speed,
    drone_state,
    greedy_order_nb,
    mission_time_nb,
)
from pipeline.motion import Motion, pack

# A target as the planner sees it (not the operator's TargetRecord): its id and forecast motion,
# or its id, position (east, north) and a constant velocity.
TargetForecast = tuple[int, Motion] | tuple[int, np.ndarray, np.ndarray]
# The most targets one mission tracks and plans at once. A re-plan's budget holds for the colony
# (it is stopped inside an iteration), but building the problem and the greedy tour it starts
# from are O(n^2) and run whatever the budget: 7.6 ms of CPU at 100 targets, 12.9 at 150, 21 at
# 200, 32.8 at 300 (`uavgcs bench planning --skip-tsplib --sizes 50,100,150,200,300 --time-limit
# 0.0001`, see the README). At 100 that floor is a sixth of the default 50 ms budget, so the
# colony has the rest; the engine refuses the next target, in one line, rather than plan late.
MAX_TARGETS = 100
# Fewer ants and shorter neighbour lists than on TSPLIB: every intercept-cost move is flown out,
# and live re-planning needs milliseconds, not seconds.
PLANNER_PARAMS = ACOParams(ants=10, neighbours=6)


@dataclass(frozen=True)
class Plan:
    """A planned (or costed) tour; times are absolute, on the same clock as `start_time`."""

    order: tuple[int, ...]  # target ids in visiting order
    intercept_times: tuple[float, ...]
    intercept_points: tuple[np.ndarray, ...]
    unreachable: tuple[int, ...]  # ids left out of the tour; `reasons` says why
    home_time: float  # absolute time back home
    tour_length_m: float
    start_time: float
    reasons: Mapping[int, str] = field(default_factory=dict)
    solver: str = "none"  # "exact", "aco" or "evaluate"
    iterations: int = 0
    plan_time_s: float = 0.0

    @property
    def duration(self) -> float:
        """Seconds from the start time until back home."""
        return self.home_time - self.start_time


@dataclass(frozen=True)
class Flight:
    """The drone as the tour costs it, beyond where it is: its velocity now (east, north, m/s:
    the way it is heading and how fast), where the tour ends (default: where it starts), its
    acceleration limit, which makes every turn cost time (`pipeline.intercept.turn_s`; inf: turns
    are free), and the capture radius a visit needs (0: the target's very point), which the
    mission counts a visit at: each leg ends that much sooner (`pipeline.intercept.leg`)."""

    velocity: tuple[float, float] = (0.0, 0.0)
    home: tuple[float, float] | None = None
    accel: float = math.inf
    radius: float = 0.0


class MovingTargetPlanner:
    """Plans and re-plans the moving-target tour; keeps warm-start state keyed by target id."""

    def __init__(
        self,
        params: ACOParams | None = None,
        seed: int = 0,
        exact_max: int = 9,
        cold_stall: int = 25,
        warm_stall: int = 1,
        warm_ants: int = 4,
    ) -> None:
        if not 0 <= exact_max <= MAX_NODES:
            raise ConfigError(f"exact_max must be in 0..{MAX_NODES}, got {exact_max}")
        if cold_stall < 1 or warm_stall < 1 or warm_ants < 1:
            raise ConfigError("cold_stall, warm_stall and warm_ants must be at least 1")
        self.params = params or PLANNER_PARAMS
        self.seed = seed
        self.exact_max = exact_max
        self.cold_stall = cold_stall
        self.warm_stall = warm_stall
        self.warm_ants = warm_ants
        self._order: tuple[int, ...] = ()
        self._tau: np.ndarray | None = None
        self._tau_ids: tuple[int, ...] = ()  # ids of pheromone nodes 1..n (node 0: the start)
        self._calls = 0
        compile_kernels()

    def plan(
        self,
        start_pos: np.ndarray | Sequence[float],
        start_time: float,
        speed: float,
        targets: Sequence[TargetForecast],
        time_limit: float = 0.5,
        warm: bool = True,
        flight: Flight | None = None,
        iterations: int | None = None,
    ) -> Plan:
        """The least mission-time tour over the targets that the drone can catch.

        `targets` are (id, position, velocity) at `start_time`. Targets the drone cannot meet
        from where it is before their forecast ends are left out (`unreachable`, with the
        reason). `time_limit` is the whole call's wall-clock budget: the
        colony gets what building the problem left of it, and is stopped inside an iteration
        when it runs out (`pipeline.aco`), so with many targets the plan degrades towards the
        greedy tour it starts from instead of running over; the greedy tour (O(n^2) intercepts,
        about 1 ms for 150 targets) and the problem itself are the floor. `iterations`, when
        given, caps the colony's iterations instead of the clock, so that the plan does not
        depend on how busy the machine is (batch experiments compare runs across processes).
        """
        t0 = time.perf_counter()
        if not (time_limit > 0 and math.isfinite(time_limit)):
            raise ConfigError(f"time limit must be positive seconds, got {time_limit}")
        if iterations is not None and iterations < 1:
            raise ConfigError(f"iterations must be at least 1, got {iterations}")
        s, ids, prob, reasons = self._problem(start_pos, start_time, speed, targets, flight)
        n = len(ids)
        ran = 0  # colony iterations run
        if n == 0:
            order_idx: list[int] = []
            solver = "exact"
        elif n <= self.exact_max:
            order_idx = list(held_karp_moving(prob).order)
            solver = "exact"
        else:
            init_order, init_tau = (None, None)
            if warm:
                init_order, init_tau = self._warm_start(ids, prob)
            params = self.params
            if warm and init_order is not None:
                params = replace(params, ants=min(params.ants, self.warm_ants), ls_best=1)
            left = max(time_limit - (time.perf_counter() - t0), 1e-6)  # what building it left
            res = solve_moving(
                prob,
                seed=self.seed + self._calls,
                params=params,
                time_limit=None if iterations else left,
                iterations=iterations,
                stall_limit=self.warm_stall if init_order is not None else self.cold_stall,
                init_order=init_order,
                init_tau=init_tau,
            )
            order_idx = [int(v) - 1 for v in res.tour[1:]]
            ran = res.iterations
            self._tau, self._tau_ids = res.tau, ids
            solver = "aco"
        self._calls += 1
        self._order = tuple(ids[k] for k in order_idx)
        plan = self._flyable(start_time, s, ids, prob, order_idx, reasons, solver)
        return replace(plan, iterations=ran, plan_time_s=time.perf_counter() - t0)

    def evaluate(
        self,
        start_pos: np.ndarray | Sequence[float],
        start_time: float,
        speed: float,
        targets: Sequence[TargetForecast],
        order: Sequence[int],
        flight: Flight | None = None,
    ) -> Plan:
        """Cost a given visiting order (target ids) now, e.g. the current one for hysteresis.

        Ids that are not among the catchable targets are dropped from the order; catchable targets
        the order does not name are appended in the order given.
        """
        s, ids, prob, reasons = self._problem(start_pos, start_time, speed, targets, flight)
        index = {tid: k for k, tid in enumerate(ids)}
        seq = [index[t] for t in dict.fromkeys(order) if t in index]
        seq += [k for k in range(len(ids)) if k not in set(seq)]
        return self._costed(start_time, s, ids, prob, seq, reasons, "evaluate")

    def greedy(
        self,
        start_pos: np.ndarray | Sequence[float],
        start_time: float,
        speed: float,
        targets: Sequence[TargetForecast],
        flight: Flight | None = None,
    ) -> Plan:
        """The nearest-intercept tour (a baseline): always the soonest-caught target next."""
        s, ids, prob, reasons = self._problem(start_pos, start_time, speed, targets, flight)
        order = greedy_order_nb(prob.drone, prob.speed, prob.knots, prob.first)
        return self._flyable(start_time, s, ids, prob, list(order), reasons, "greedy")

    def _problem(
        self,
        start_pos: np.ndarray | Sequence[float],
        start_time: float,
        speed: float,
        targets: Sequence[TargetForecast],
        flight: Flight | None,
    ) -> tuple[float, tuple[int, ...], MovingTargets, dict[int, str]]:
        """Validate inputs; split catchable targets from those that outrun the drone."""
        f = flight or Flight()
        drone = drone_state(start_pos, f.velocity, f.home, f.accel, f.radius)
        s = check_speed(speed)
        if not math.isfinite(start_time):
            raise ConfigError(f"start time must be finite, got {start_time}")
        ids: list[int] = []
        motions: list[Motion] = []
        reasons: dict[int, str] = {}
        for entry in targets:
            tid, motion = int(entry[0]), _motion(entry, start_time)
            if tid in reasons or tid in ids:
                raise ConfigError(f"target id {tid} is listed twice")
            # Unreachable means no intercept before the forecast ends, not a fast segment: a
            # jittery recorded track is briefly faster than a drone that catches it easily.
            dt = motion.first_meet(start_time, drone[:2], s, f.radius)
            if start_time + dt > motion.horizon + 1e-9 or math.isinf(dt):
                reasons[tid] = (
                    f"no intercept within the forecast's {motion.horizon - start_time:.0f} s at the"
                    f" drone's {s:.2f} m/s: it outruns the drone"
                    if math.isfinite(motion.horizon)
                    else f"no intercept at the drone's {s:.2f} m/s: it outruns the drone"
                )
                continue
            ids.append(tid)
            motions.append(motion)
        prob = MovingTargets(drone, s, *pack(motions, start_time))
        return s, tuple(ids), prob, reasons

    def _warm_start(
        self, ids: tuple[int, ...], prob: MovingTargets
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Previous order and pheromone carried over to the current ids (None when nothing to use).

        Targets that are gone drop out; new ones go where they lengthen the mission least;
        pheromone rows and columns of new ids start at the old matrix's mean.
        """
        index = {tid: k for k, tid in enumerate(ids)}
        kept = [index[t] for t in self._order if t in index]
        if not kept:
            return None, None
        order = list(kept)
        for k in range(len(ids)):
            if k in set(order):
                continue
            costs = [
                mission_time_nb(np.array([*order[:q], k, *order[q:]], dtype=np.int64),
                                prob.drone, prob.speed, prob.knots, prob.first)
                for q in range(len(order) + 1)
            ]  # fmt: skip
            q = int(np.argmin(costs))
            order.insert(q, k)
        tau = None
        if self._tau is not None:
            n = len(ids)
            tau = np.full((n + 1, n + 1), float(self._tau.mean()))
            old = {tid: k + 1 for k, tid in enumerate(self._tau_ids)}
            nodes = [0] + [old.get(t, -1) for t in ids]
            src = np.array(nodes)
            ok = src >= 0
            rows = np.flatnonzero(ok)
            tau[np.ix_(rows, rows)] = self._tau[np.ix_(src[ok], src[ok])]
        return np.array(order, dtype=np.int64), tau

    def _flyable(
        self,
        start_time: float,
        speed: float,
        ids: tuple[int, ...],
        prob: MovingTargets,
        order_idx: Sequence[int],
        reasons: dict[int, str],
        solver: str,
    ) -> Plan:
        """A solver's tour, costed, that can be flown to the end: where its chain breaks (every
        target can be met from the start, but on a recorded track whose forecast is briefly
        faster than the drone not every one after the others, and no order found meets them
        all), the target it breaks at is left out as unreachable, until the chain gets home."""
        seq, why = list(order_idx), dict(reasons)
        while True:
            plan = self._costed(start_time, speed, ids, prob, seq, why, solver)
            k = len(plan.intercept_times)
            if k == len(seq):
                return plan
            why[ids[seq[k]]] = (
                f"no intercept after the targets before it at the drone's {speed:.2f} m/s: "
                "it outruns the drone"
            )
            del seq[k]

    @staticmethod
    def _costed(
        start_time: float,
        speed: float,
        ids: tuple[int, ...],
        prob: MovingTargets,
        order_idx: Sequence[int],
        reasons: dict[int, str],
        solver: str,
    ) -> Plan:
        chain = chain_knots(prob.drone, start_time, speed, prob.knots, prob.first, list(order_idx))
        return Plan(
            order=tuple(ids[k] for k in order_idx),
            intercept_times=chain.times,
            intercept_points=chain.points,
            unreachable=tuple(reasons),
            home_time=chain.home_time,
            tour_length_m=chain.length_m,
            start_time=float(start_time),
            reasons=dict(reasons),
            solver=solver,
        )


@functools.cache
def compile_kernels() -> None:
    """Compile (or load from numba's cache) the kernels once, before any plan is timed."""
    rng = np.random.default_rng(0)
    prob = MovingTargets.build(np.zeros(2), 10.0, rng.uniform(-9, 9, (5, 2)), np.zeros((5, 2)))
    held_karp_moving(prob)
    solve_moving(prob, iterations=1, init_order=np.arange(5))
    # The engine's own intercept calls on a forecast, or the first mission compiles them (each
    # compile holds the GIL, and with it the vehicle link's setpoint stream)
    chain_knots(prob.drone, 0.0, 10.0, prob.knots, prob.first, list(range(5)))
    motion = Motion.constant_velocity(0.0, (5.0, 0.0), (1.0, 0.0))
    motion.at(1.0)
    motion.velocity_at(1.0)
    motion.first_meet(0.0, np.zeros(2), 10.0)
    motion.meet(0.0, np.zeros(2), 10.0)


def _motion(entry: TargetForecast, start_time: float) -> Motion:
    """A target's motion: given, or its position and velocity at `start_time` held for ever."""
    if len(entry) == 2:
        return entry[1]
    return Motion.constant_velocity(start_time, entry[1], entry[2])
