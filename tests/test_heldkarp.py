"""Held-Karp against brute force, static and moving."""

import itertools

import numpy as np
import pytest

from pipeline.aco_problem import MovingTargets, tour_length
from pipeline.errors import ConfigError
from pipeline.heldkarp import MAX_NODES, held_karp, held_karp_moving
from pipeline.intercept import chain_knots, cv_knots, drone_state
from pipeline.motion import Motion, pack


def _matrix(n: int, seed: int) -> np.ndarray:
    pts = np.random.default_rng(seed).uniform(0, 100, (n, 2))
    return np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))


def _brute_static(d: np.ndarray) -> float:
    n = len(d)
    return min(tour_length(d, np.array((0, *p))) for p in itertools.permutations(range(1, n)))


@pytest.mark.parametrize("n", [2, 3, 4, 6, 8])
def test_static_matches_brute_force(n: int) -> None:
    for seed in range(3):
        d = _matrix(n, seed)
        tour = held_karp(d)
        assert sorted(tour.order) == list(range(n))
        assert tour.order[0] == 0
        assert tour.length == pytest.approx(_brute_static(d))
        assert tour.length == pytest.approx(tour_length(d, np.array(tour.order)))


def test_asymmetric_matrix_is_solved_in_its_direction() -> None:
    d = np.array([[0, 1, 9, 9], [9, 0, 1, 9], [9, 9, 0, 1], [1, 9, 9, 0]], dtype=float)
    tour = held_karp(d)
    assert tour.order == (0, 1, 2, 3)
    assert tour.length == 4


def _scene(n: int, seed: int, speed: float = 10.0) -> MovingTargets:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-200, 200, (n, 2))
    vel = rng.uniform(-4, 4, (n, 2))
    return MovingTargets.build(np.zeros(2), speed, pos, vel)


@pytest.mark.parametrize("n", [1, 2, 4, 6])
def test_moving_matches_brute_force(n: int) -> None:
    for seed in range(3):
        prob = _scene(n, seed)
        best = min(
            chain_knots(prob.drone, 0.0, prob.speed, prob.knots, prob.first, list(p)).home_time
            for p in itertools.permutations(range(n))
        )
        tour = held_karp_moving(prob)
        assert sorted(tour.order) == list(range(n))
        assert tour.length == pytest.approx(best)


@pytest.mark.parametrize("n", [2, 4, 6])
def test_moving_on_polylines_matches_brute_force(n: int) -> None:
    """Exact on any trajectories slower than the drone, not only constant velocities."""
    rng = np.random.default_rng(n)
    motions = []
    for _ in range(n):
        times = np.linspace(-1.0, 120.0, 40)
        heading = np.cumsum(rng.normal(0.0, 1.0, 40))
        steps = np.c_[np.cos(heading), np.sin(heading)] * 6.0
        steps *= np.diff(times, prepend=-1.0)[:, None]
        motions.append(Motion.through(times, rng.uniform(-200, 200, 2) + np.cumsum(steps, 0)))
    knots, first = pack(motions, 0.0)
    prob = MovingTargets(drone_state(np.zeros(2)), 10.0, knots, first)
    best = min(
        chain_knots(prob.drone, 0.0, prob.speed, knots, first, list(p)).home_time
        for p in itertools.permutations(range(n))
    )
    tour = held_karp_moving(prob)
    assert sorted(tour.order) == list(range(n))
    assert tour.length == pytest.approx(best)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_moving_with_turns_paid_is_costed_like_the_chain_and_near_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    drone = drone_state(np.zeros(2), heading=rng.uniform(-10, 10, 2), accel=6.0)
    knots, first = cv_knots(rng.uniform(-200, 200, (6, 2)), rng.uniform(-4, 4, (6, 2)))
    prob = MovingTargets(drone, 10.0, knots, first)
    tour = held_karp_moving(prob)
    cost = chain_knots(drone, 0.0, 10.0, knots, first, list(tour.order)).home_time
    assert tour.length == pytest.approx(cost)
    best = min(
        chain_knots(drone, 0.0, 10.0, knots, first, list(p)).home_time
        for p in itertools.permutations(range(6))
    )
    assert best <= tour.length <= 1.02 * best  # earliest arrival per state: not always optimal
    point = held_karp_moving(MovingTargets(drone_state(np.zeros(2)), 10.0, knots, first))
    assert point.length < best  # turns cost time


def test_moving_with_a_capture_radius_is_costed_like_the_chain_and_near_brute_force() -> None:
    # a 4 m visit radius: each leg ends short of the target, so the next starts from there
    rng = np.random.default_rng(7)
    drone = drone_state(np.zeros(2), heading=(3.0, 0.0), accel=6.0, radius=4.0)
    knots, first = cv_knots(rng.uniform(-30, 30, (6, 2)), rng.uniform(-1.5, 1.5, (6, 2)))
    tour = held_karp_moving(MovingTargets(drone, 3.0, knots, first))
    cost = chain_knots(drone, 0.0, 3.0, knots, first, list(tour.order)).home_time
    assert tour.length == pytest.approx(cost)
    best = min(
        chain_knots(drone, 0.0, 3.0, knots, first, list(p)).home_time
        for p in itertools.permutations(range(6))
    )
    assert best <= tour.length <= 1.02 * best
    centres = drone_state(np.zeros(2), heading=(3.0, 0.0), accel=6.0)
    assert best < held_karp_moving(MovingTargets(centres, 3.0, knots, first)).length - 6.0


def test_no_targets_and_too_many() -> None:
    assert held_karp_moving(_scene(0, 0)).order == ()
    assert held_karp(np.zeros((0, 0))).order == ()
    with pytest.raises(ConfigError):
        held_karp(_matrix(MAX_NODES + 2, 0))
    with pytest.raises(ConfigError):
        held_karp(np.zeros((3, 4)))
    with pytest.raises(ConfigError):
        held_karp(np.array([[0, np.nan], [1, 0]]))
