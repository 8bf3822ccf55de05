"""The moving-target planner: optimal on small scenes, warm re-plans, unreachable targets."""

import math

import numpy as np
import pytest

from pipeline.aco import _cost, _Moving, solve_moving
from pipeline.aco_problem import MovingTargets
from pipeline.errors import ConfigError
from pipeline.heldkarp import held_karp_moving
from pipeline.planner import PLANNER_PARAMS, MovingTargetPlanner


def _scene(n: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-400, 400, (n, 2))
    heading = rng.uniform(0, 2 * np.pi, n)
    vel = np.c_[np.cos(heading), np.sin(heading)] * rng.uniform(0, 4, n)[:, None]
    return [(10 + k, pos[k], vel[k]) for k in range(n)]


def _optimum(targets: list, speed: float = 10.0) -> float:
    pos = np.array([t[1] for t in targets])
    vel = np.array([t[2] for t in targets])
    return held_karp_moving(MovingTargets.build(np.zeros(2), speed, pos, vel)).length


@pytest.mark.parametrize("n", [6, 10, 12])
def test_colony_matches_held_karp(n: int) -> None:
    planner = MovingTargetPlanner(exact_max=0)  # force the ant colony
    for seed in range(3):
        targets = _scene(n, 50 * n + seed)
        plan = planner.plan((0, 0), 100.0, 10.0, targets, warm=False)
        assert plan.solver == "aco"
        assert sorted(plan.order) == sorted(t[0] for t in targets)
        assert plan.duration == pytest.approx(_optimum(targets))


def test_plan_is_consistent_in_absolute_time() -> None:
    targets = _scene(7, 1)
    plan = MovingTargetPlanner().plan((0, 0), 50.0, 10.0, targets)
    by_id = {t[0]: t for t in targets}
    assert plan.solver == "exact"
    assert plan.start_time == 50.0
    assert list(plan.intercept_times) == sorted(plan.intercept_times)
    for tid, t, p in zip(plan.order, plan.intercept_times, plan.intercept_points, strict=True):
        _, pos, vel = by_id[tid]
        np.testing.assert_allclose(p, pos + vel * (t - 50.0))
    back = np.linalg.norm(plan.intercept_points[-1]) / 10.0
    assert plan.home_time == pytest.approx(plan.intercept_times[-1] + back)
    again = MovingTargetPlanner().evaluate((0, 0), 50.0, 10.0, targets, plan.order)
    assert again.home_time == pytest.approx(plan.home_time)


def test_evaluate_costs_a_worse_order_higher() -> None:
    targets = _scene(8, 2)
    planner = MovingTargetPlanner()
    best = planner.plan((0, 0), 0.0, 10.0, targets)
    worse = planner.evaluate((0, 0), 0.0, 10.0, targets, tuple(reversed(best.order[1:])))
    assert sorted(worse.order) == sorted(best.order)
    assert worse.home_time >= best.home_time


def test_warm_replan_follows_added_removed_and_moved_targets() -> None:
    planner = MovingTargetPlanner(exact_max=0)
    targets = _scene(16, 3)
    first = planner.plan((0, 0), 0.0, 10.0, targets)
    changed = targets[2:]  # two visited or lost
    tid, p, v = changed[0]
    changed[0] = (tid, p + 30.0, v)  # one moved
    changed.append((99, np.array([120.0, -80.0]), np.array([1.0, 0.5])))  # one new
    second = planner.plan((0, 0), 5.0, 10.0, changed)
    assert sorted(second.order) == sorted(t[0] for t in changed)
    assert second.iterations <= first.iterations
    cold = MovingTargetPlanner(exact_max=0).plan((0, 0), 5.0, 10.0, changed, warm=False)
    assert second.home_time <= cold.home_time * 1.05


def test_targets_with_no_intercept_are_left_out_with_a_reason() -> None:
    # 50 m ahead, fleeing at 12 m/s from a 10 m/s drone: never met
    targets = [*_scene(4, 4), (77, np.array([50.0, 0.0]), np.array([12.0, 0.0]))]
    plan = MovingTargetPlanner().plan((0, 0), 0.0, 10.0, targets)
    assert plan.unreachable == (77,)
    assert "no intercept" in plan.reasons[77]
    assert "10.00 m/s" in plan.reasons[77]
    assert 77 not in plan.order
    assert len(plan.order) == 4


@pytest.mark.parametrize("n", [0, 1, 2])
def test_few_targets(n: int) -> None:
    targets = _scene(n, 5)
    plan = MovingTargetPlanner().plan((1, 2), 3.0, 10.0, targets)
    assert len(plan.order) == n
    if n == 0:
        assert plan.home_time == 3.0
        assert plan.tour_length_m == 0.0
    else:
        assert math.isfinite(plan.home_time)


def test_duplicate_positions_are_fine() -> None:
    p, v = np.array([30.0, 40.0]), np.zeros(2)
    plan = MovingTargetPlanner().plan((0, 0), 0.0, 5.0, [(1, p, v), (2, p, v), (3, -p, v)])
    assert sorted(plan.order) == [1, 2, 3]
    assert plan.duration == pytest.approx(200 / 5)


@pytest.mark.parametrize(
    "targets",
    [[(1, np.array([np.nan, 0.0]), np.zeros(2))], [(1, np.zeros(2), np.array([np.inf, 0.0]))],
     [(1, np.zeros(2), np.zeros(2)), (1, np.ones(2), np.zeros(2))]],
)  # fmt: skip
def test_bad_targets_are_config_errors(targets: list) -> None:
    with pytest.raises(ConfigError):
        MovingTargetPlanner().plan((0, 0), 0.0, 5.0, targets)


def test_bad_drone_and_planner_settings() -> None:
    with pytest.raises(ConfigError):
        MovingTargetPlanner().plan((0, 0), 0.0, 0.0, [])
    with pytest.raises(ConfigError):
        MovingTargetPlanner().plan((0, 0), math.nan, 5.0, [])
    with pytest.raises(ConfigError):
        MovingTargetPlanner(exact_max=99)


def _crowd(n: int, seed: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """n slow targets spread over 400 m: more than one colony iteration can do within a re-plan's
    budget (at 300 targets one took well over a minute before the budget held inside it)."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-200.0, 200.0, (n, 2))
    vel = rng.uniform(-2.0, 2.0, (n, 2))
    return [(k, pos[k], vel[k]) for k in range(n)]


@pytest.mark.timeout(120)  # a hang detector, not a speed test: the budget below is 10 ms
def test_many_targets_degrade_to_the_greedy_tour_instead_of_running_over() -> None:
    targets = _crowd(300, 4)
    planner = MovingTargetPlanner(seed=0)
    plan = planner.plan(np.zeros(2), 0.0, 15.0, targets, time_limit=0.01, warm=False)
    assert sorted(plan.order) == list(range(300))  # every target, once: a valid tour
    greedy = planner.greedy(np.zeros(2), 0.0, 15.0, targets)
    assert plan.home_time <= greedy.home_time + 1e-6  # the colony starts from greedy
    assert plan.iterations <= 1
    # and the next (warm) re-plan is bounded the same way
    again = planner.plan(np.zeros(2), 1.0, 15.0, targets, time_limit=0.01, warm=True)
    assert sorted(again.order) == list(range(300))


def test_a_stopped_colony_still_returns_valid_costed_tours() -> None:
    """The kernels' stop flag, set before they start: every ant takes the unvisited targets in
    index order and local search stops at once, so the tours are whole and correctly costed."""
    pos = np.array([t[1] for t in _crowd(40, 1)])
    vel = np.array([t[2] for t in _crowd(40, 1)])
    problem = _Moving(MovingTargets.build(np.zeros(2), 15.0, pos, vel), PLANNER_PARAMS)
    problem.stop[0] = True
    tours = np.empty((4, 41), dtype=np.int64)
    lengths = np.empty(4)
    tau = np.ones((41, 41))
    problem.ants(tau, PLANNER_PARAMS, 1, tours, lengths)
    for k in range(4):
        assert tours[k].tolist() == list(range(41))
        assert lengths[k] == pytest.approx(_cost(problem, tours[k]))
    tour = tours[0][::-1].copy()
    tour = np.roll(tour, 1)  # start first, targets reversed: a poor order to improve
    before = _cost(problem, tour)
    assert problem.improve(tour, np.ones(41, dtype=bool)) == pytest.approx(before)


def test_an_unhit_budget_leaves_the_colony_as_it_was() -> None:
    """No stop: a colony that settles (stall limit) before its time limit gives the same tour
    as an iteration budget of as many iterations, so time only matters when it runs out."""
    targets = _scene(14, 3)
    timed = MovingTargetPlanner(seed=5).plan(np.zeros(2), 0.0, 10.0, targets, time_limit=60.0)
    pos = np.array([t[1] for t in targets])
    vel = np.array([t[2] for t in targets])
    problem = MovingTargets.build(np.zeros(2), 10.0, pos, vel)
    counted = solve_moving(problem, seed=5, params=PLANNER_PARAMS, iterations=timed.iterations)
    assert timed.order == tuple(targets[int(v) - 1][0] for v in counted.tour[1:])


def test_an_iteration_budget_does_not_depend_on_the_clock() -> None:
    """Batch experiments plan with `iterations`: a wall budget however short does not cut it."""
    targets = _scene(12, 7)
    runs = [
        MovingTargetPlanner(exact_max=0, cold_stall=50).plan(
            (0, 0), 0.0, 10.0, targets, time_limit=limit, warm=False, iterations=6
        )
        for limit in (1e-9, 10.0)
    ]
    assert runs[0].iterations == runs[1].iterations == 6
    assert runs[0].order == runs[1].order
    with pytest.raises(ConfigError, match="iterations must be at least 1"):
        MovingTargetPlanner().plan((0, 0), 0.0, 10.0, targets, iterations=0)
