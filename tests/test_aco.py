"""The improved ant colony: optimal on small instances, deterministic, robust to bad input."""

import numpy as np
import pytest
from shared_data import shared_path

from pipeline.aco import FEATURES, ACOParams, solve_tsp
from pipeline.aco_problem import tour_length
from pipeline.errors import ConfigError
from pipeline.heldkarp import held_karp
from pipeline.localsearch import local_search, neighbour_lists


def _matrix(n: int, seed: int) -> np.ndarray:
    pts = np.random.default_rng(seed).uniform(0, 1000, (n, 2))
    return np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))


def _valid(tour, n: int) -> None:
    assert sorted(tour.order) == list(range(n))
    assert tour.order[0] == 0


@pytest.mark.parametrize("n", [5, 8, 10, 12])
def test_reaches_the_held_karp_optimum(n: int) -> None:
    for seed in range(4):
        d = _matrix(n, 100 * n + seed)
        tour = solve_tsp(d, seed=seed, iterations=30)
        _valid(tour, n)
        assert tour.length == pytest.approx(held_karp(d).length)
        assert tour.length == pytest.approx(tour_length(d, np.array(tour.order)))


def test_deterministic_for_a_seed() -> None:
    d = _matrix(60, 1)
    a = solve_tsp(d, seed=3, iterations=5)
    b = solve_tsp(d, seed=3, iterations=5)
    assert a.order == b.order
    assert a.length == b.length


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_tiny_instances(n: int) -> None:
    d = _matrix(n, 0) if n else np.zeros((0, 0))
    tour = solve_tsp(d)
    assert tour.order == tuple(range(n))
    assert tour.length == pytest.approx(tour_length(d, np.arange(n)) if n > 1 else 0.0)


def test_duplicate_points_give_a_valid_optimal_tour() -> None:
    pts = np.array([[0, 0], [0, 0], [10, 0], [10, 0], [10, 10], [0, 10], [0, 10]], dtype=float)
    d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
    tour = solve_tsp(d, iterations=10)
    _valid(tour, len(pts))
    assert tour.length == pytest.approx(40.0)


@pytest.mark.parametrize(
    "bad",
    [np.zeros((3, 4)), np.array([[0, np.nan, 1], [1, 0, 1], [1, 1, 0]]),
     np.array([[0, np.inf, 1], [1, 0, 1], [1, 1, 0]]), -np.ones((4, 4)),
     np.array([[0, 1, 2, 3], [9, 0, 1, 1], [2, 1, 0, 1], [3, 1, 1, 0]])],
)  # fmt: skip
def test_bad_matrices_are_config_errors(bad: np.ndarray) -> None:
    with pytest.raises(ConfigError):
        solve_tsp(bad)


def test_bad_limits_and_params() -> None:
    with pytest.raises(ConfigError):
        solve_tsp(_matrix(6, 0), time_limit=0)
    with pytest.raises(ConfigError):
        ACOParams(rho=1.5)
    with pytest.raises(ConfigError):
        ACOParams().without("magic")


def test_every_variant_builds_valid_tours() -> None:
    d = _matrix(40, 2)
    variants = [ACOParams(), ACOParams.ant_system(), ACOParams.max_min()]
    variants += [ACOParams().without(f) for f in FEATURES]
    for params in variants:
        tour = solve_tsp(d, seed=1, iterations=3, params=params)
        _valid(tour, 40)
        assert tour.length == pytest.approx(tour_length(d, np.array(tour.order)))


def test_local_search_and_improvements_pay_off() -> None:
    d = _matrix(80, 5)
    plain = solve_tsp(d, seed=0, iterations=20, params=ACOParams.ant_system())
    improved = solve_tsp(d, seed=0, iterations=20)
    assert improved.length < plain.length


def test_local_search_never_worsens_and_leaves_no_improving_2opt_move() -> None:
    d = _matrix(50, 7)
    tour = np.random.default_rng(0).permutation(50).astype(np.int64)
    before = tour_length(d, tour)
    gain = local_search(tour, d, neighbour_lists(d, 49), True, np.ones(50, dtype=bool))
    after = tour_length(d, tour)
    assert sorted(tour) == list(range(50))
    assert after == pytest.approx(before - gain)
    n = len(tour)
    for i in range(n):
        for j in range(i + 2, n - (i == 0)):
            a, b, c, e = tour[i], tour[i + 1], tour[j], tour[(j + 1) % n]
            assert d[a, c] + d[b, e] >= d[a, b] + d[c, e] - 1e-7


def test_stops_at_a_target_length() -> None:
    d = _matrix(30, 9)
    opt = solve_tsp(d, seed=0, iterations=50).length
    tour = solve_tsp(d, seed=0, iterations=1000, target_length=opt * 1.05)
    assert tour.length <= opt * 1.05
    assert tour.iterations < 1000


def test_tsplib_eil51_reaches_its_optimum() -> None:
    from replay.tsplib import read_tsp

    d = read_tsp(shared_path("tsplib", "eil51.tsp")).distance_matrix()
    tour = solve_tsp(d, seed=0, time_limit=10, target_length=426)
    assert tour.length == 426
