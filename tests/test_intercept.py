"""Intercept maths against analytic cases, and chained intercepts along an order."""

import math

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.intercept import (
    chain_intercepts,
    chain_knots,
    check_point,
    check_speed,
    cv_knots,
    drone_state,
    greedy_intercept_order,
    turn_s,
)
from pipeline.motion import Motion


def intercept_time(drone, speed, position, velocity) -> float | None:
    """Seconds until the drone first meets a constant-velocity target, by the solvers' kernel
    (through `Motion.meet`); None where it never does."""
    motion = Motion.constant_velocity(0.0, position, velocity)  # checks the target's numbers
    t = motion.meet(0.0, check_point(drone, "drone position"), check_speed(speed))
    return None if math.isinf(t) else t


def test_head_on_target_closes_at_the_sum_of_speeds() -> None:
    # target 100 m east coming west at 5 m/s, drone 15 m/s: meet after 100 / 20 s
    assert intercept_time((0, 0), 15.0, (100, 0), (-5, 0)) == pytest.approx(5.0)


def test_receding_target_closes_at_the_difference() -> None:
    assert intercept_time((0, 0), 15.0, (100, 0), (5, 0)) == pytest.approx(10.0)


def test_perpendicular_target_meets_on_the_pythagorean_triangle() -> None:
    # target at (0, 30) moving east at 4 m/s, drone 5 m/s: (4t)^2 + 30^2 = (5t)^2 -> t = 10
    t = intercept_time((0, 0), 5.0, (0, 30), (4, 0))
    assert t == pytest.approx(10.0)


def test_faster_target_running_away_is_unreachable() -> None:
    assert intercept_time((0, 0), 5.0, (100, 0), (6, 0)) is None
    # equal speed, running away: never; equal speed coming closer: at half the gap
    assert intercept_time((0, 0), 5.0, (100, 0), (5, 0)) is None
    assert intercept_time((0, 0), 5.0, (100, 0), (-5, 0)) == pytest.approx(10.0)


def test_faster_target_coming_closer_can_still_be_met() -> None:
    t = intercept_time((0, 0), 5.0, (100, 0), (-10, 0))
    assert t == pytest.approx(100 / 15)


def test_target_at_the_drone_is_met_now() -> None:
    assert intercept_time((3, 4), 5.0, (3, 4), (1, 1)) == 0.0


@pytest.mark.parametrize(
    ("drone", "speed", "target", "vel"),
    [((0, 0), 0.0, (1, 1), (0, 0)), ((0, 0), -1.0, (1, 1), (0, 0)),
     ((math.nan, 0), 5.0, (1, 1), (0, 0)), ((0, 0), 5.0, (math.inf, 1), (0, 0)),
     ((0, 0), 5.0, (1, 1), (0,))],
)  # fmt: skip
def test_bad_input_is_a_config_error(drone, speed, target, vel) -> None:
    with pytest.raises(ConfigError):
        intercept_time(drone, speed, target, vel)


def test_chain_meets_each_target_where_it_is_and_returns_home() -> None:
    pos = np.array([[100.0, 0.0], [100.0, 100.0]])
    vel = np.array([[0.0, 2.0], [-3.0, 0.0]])
    chain = chain_intercepts((0, 0), 10.0, 10.0, pos, vel, [0, 1])
    assert chain.unreachable_at is None
    for k, j in enumerate([0, 1]):
        # the meeting point is where the target is at the meeting time
        expected = pos[j] + vel[j] * (chain.times[k] - 10.0)
        np.testing.assert_allclose(chain.points[k], expected)
    # each leg is flown at full speed: distance = speed * time
    legs = np.diff([10.0, *chain.times])
    hops = np.linalg.norm(np.diff(np.vstack([[0, 0], *chain.points]), axis=0), axis=1)
    np.testing.assert_allclose(hops, 10.0 * legs)
    back = np.linalg.norm(chain.points[-1]) / 10.0
    assert chain.home_time == pytest.approx(chain.times[-1] + back)
    assert chain.length_m == pytest.approx(hops.sum() + 10.0 * back)


def test_chain_reports_the_first_target_that_escapes() -> None:
    pos = np.array([[10.0, 0.0], [50.0, 0.0]])
    vel = np.array([[0.0, 0.0], [20.0, 0.0]])
    chain = chain_intercepts((0, 0), 0.0, 10.0, pos, vel, [0, 1])
    assert chain.unreachable_at == 1
    assert math.isinf(chain.home_time)
    assert len(chain.times) == 1


def test_chain_rejects_a_bad_order_and_mismatched_arrays() -> None:
    pos = np.zeros((2, 2))
    with pytest.raises(ConfigError):
        chain_intercepts((0, 0), 0.0, 1.0, pos, np.zeros((2, 2)), [0, 2])
    with pytest.raises(ConfigError):
        chain_intercepts((0, 0), 0.0, 1.0, pos, np.zeros((3, 2)), [0, 1])


def test_greedy_chases_the_soonest_catch_first() -> None:
    pos = np.array([[100.0, 0.0], [10.0, 0.0], [0.0, 50.0]])
    vel = np.zeros((3, 2))
    assert greedy_intercept_order((0, 0), 5.0, pos, vel) == [1, 2, 0]


def test_a_turn_costs_s_one_minus_cos_over_a() -> None:
    s, a = 15.0, 6.0
    assert turn_s(s, 0.0, 5.0, 0.0, s, a) == 0.0  # straight on at cruise
    assert turn_s(s, 0.0, 0.0, 3.0, s, a) == pytest.approx(s / a)  # quarter turn
    assert turn_s(s, 0.0, -2.0, 0.0, s, a) == pytest.approx(2 * s / a)  # about turn
    assert turn_s(0.0, 0.0, -2.0, 0.0, s, a) == pytest.approx(s / (2 * a))  # from rest
    assert turn_s(s / 2, 0.0, 1.0, 0.0, s, a) == pytest.approx(s / (8 * a))  # speeding up
    assert turn_s(s, 0.0, -2.0, 0.0, s, math.inf) == 0.0  # the point model


def test_chain_pays_for_turns_and_ends_at_home() -> None:
    # heading east, a still target 30 m behind, home 60 m north of it
    s, a = 15.0, 6.0
    drone = drone_state((0.0, 0.0), heading=(15.0, 0.0), home=(-30.0, 60.0), accel=a)
    knots, first = cv_knots(np.array([[-30.0, 0.0]]), np.zeros((1, 2)))
    chain = chain_knots(drone, 5.0, s, knots, first, [0])
    assert chain.times[0] == pytest.approx(5.0 + 2 * s / a + 30.0 / s)  # about turn, then 30 m
    assert chain.home_time == pytest.approx(chain.times[0] + s / a + 60.0 / s)  # quarter turn
    point = chain_knots(drone_state((0.0, 0.0)), 5.0, s, knots, first, [0])
    assert point.home_time == pytest.approx(5.0 + 60.0 / s)  # turns free, back to the start
    # from rest the first leg pays for getting up to speed: s / (2 a)
    rest = chain_knots(drone_state((0.0, 0.0), accel=a), 5.0, s, knots, first, [0])
    assert rest.times[0] == pytest.approx(5.0 + s / (2 * a) + 30.0 / s)


def test_a_visit_needs_only_the_capture_radius() -> None:
    # head on at 100 m, closing at 20 m/s: within 4 m after 96 / 20 s, not 100 / 20
    knots, first = cv_knots(np.array([[100.0, 0.0]]), np.array([[-5.0, 0.0]]))
    drone = drone_state((0.0, 0.0), radius=4.0)
    chain = chain_knots(drone, 0.0, 15.0, knots, first, [0])
    assert chain.times[0] == pytest.approx(96.0 / 20.0)
    # the drone stops 4 m short, where the target's point is then: 4.8 s x 15 m/s flown
    assert chain.points[0] == pytest.approx((100.0 - 5.0 * 4.8, 0.0))
    assert chain.home_time == pytest.approx(4.8 + 4.8)  # back over the 72 m it flew
    # crossing at (0, 30) east at 4 m/s, drone 5 m/s: |(4 t, 30)| = 5 t + 4 has one root
    motion = Motion.constant_velocity(0.0, (0.0, 30.0), (4.0, 0.0))
    t = motion.first_meet(0.0, np.zeros(2), 5.0, 4.0)
    assert math.hypot(4.0 * t, 30.0) == pytest.approx(5.0 * t + 4.0)
    assert t < motion.first_meet(0.0, np.zeros(2), 5.0)


def test_a_target_inside_the_capture_radius_is_met_now_even_if_it_is_faster() -> None:
    inside = Motion.constant_velocity(0.0, (3.0, 0.0), (20.0, 0.0))  # 3 m off, 20 m/s away
    assert inside.first_meet(0.0, np.zeros(2), 5.0, 4.0) == 0.0
    assert math.isinf(inside.first_meet(0.0, np.zeros(2), 5.0))  # at its point: never
    # a faster target 8 m off coming closer is within reach only while it passes
    passing = Motion.constant_velocity(0.0, (8.0, 0.0), (-20.0, 0.0))
    assert passing.first_meet(0.0, np.zeros(2), 5.0, 4.0) == pytest.approx(4.0 / 25.0)
    with pytest.raises(ConfigError):
        drone_state((0.0, 0.0), radius=-1.0)
