"""A target's own turn rate from its Kalman filter, and forecasts that turn with it and turn back
in at the edge of the view."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.forecast import EdgeModel, KalmanForecast
from pipeline.prediction import Prediction, PredictorConfig, TargetPredictor
from pipeline.turning import TurnRate

FPS = 30.0
# The paper scenes' 160 m x 120 m footprint, corners clockwise as `footprint` maps them.
VIEW = np.array([[-80.0, 110.0], [80.0, 110.0], [80.0, -10.0], [-80.0, -10.0]])


def _circle(rate_deg_s: float, seconds: float, speed: float = 7.0, noise: float = 0.3):
    """Fixes (t, position) of a target circling at `rate_deg_s` (counter-clockwise > 0), with
    measurement noise, as the tracker would give them."""
    rng = np.random.default_rng(5)
    w = math.radians(rate_deg_s)
    t = np.arange(0.0, seconds, 1.0 / FPS)
    if w == 0.0:
        p = np.c_[speed * t, np.zeros_like(t)]
    else:
        r = speed / w
        p = np.c_[r * np.sin(w * t), r * (1.0 - np.cos(w * t))]
    return t, p + rng.normal(0.0, noise, p.shape)


def _estimate(rate_deg_s: float, seconds: float = 6.0) -> float:
    """The turn rate (deg/s) estimated through a real Kalman filter fed those fixes."""
    t, p = _circle(rate_deg_s, seconds)
    kf = TargetPredictor(PredictorConfig(), t[0], p[0])
    turning = TurnRate(window_s=2.0, max_rate_deg_s=15.0)
    for ti, pi in zip(t[1:], p[1:], strict=True):
        kf.update(ti, pi)
        turning.observe(ti, kf.estimate[1])
    return math.degrees(turning.rate)


@pytest.mark.parametrize("rate", [-12.0, -6.0, 0.0, 8.0, 12.0])
def test_the_turn_rate_of_a_circling_target_is_found_through_its_filter(rate: float) -> None:
    assert _estimate(rate) == pytest.approx(rate, abs=1.0)


def test_a_turn_sharper_than_the_cap_is_held_at_the_cap() -> None:
    assert _estimate(40.0) == pytest.approx(15.0)
    assert _estimate(-40.0) == pytest.approx(-15.0)


def test_no_rate_until_enough_headings_and_none_kept_across_an_edge_turn() -> None:
    turning = TurnRate(window_s=2.0, max_rate_deg_s=15.0)
    heading = lambda t: math.radians(10.0) * t  # noqa: E731 - a 10 deg/s turn
    for t in np.arange(0.0, 0.5, 0.1):  # five headings over 0.4 s: too short a span
        turning.observe(t, 7.0 * np.array([math.cos(heading(t)), math.sin(heading(t))]))
    assert turning.rate == 0.0
    for t in np.arange(0.5, 3.0, 0.1):
        turning.observe(t, 7.0 * np.array([math.cos(heading(t)), math.sin(heading(t))]))
    assert math.degrees(turning.rate) == pytest.approx(10.0)
    turning.observe(3.0, np.array([7.0, 0.0]), steady=False)  # turning back at the edge
    assert turning.rate == 0.0
    turning.observe(3.1, np.array([0.1, 0.0]))  # too slow to have a heading: not a sample
    assert turning.rate == 0.0
    with pytest.raises(ConfigError):
        TurnRate(window_s=0.0, max_rate_deg_s=15.0)


def _pred(position, velocity, turn_rate: float = 0.0) -> Prediction:
    return Prediction(np.array(position), np.array(velocity), np.eye(4), 0.0, False, turn_rate)


def test_a_turning_forecast_far_from_any_edge_is_the_circle() -> None:
    w = math.radians(12.0)
    motion = KalmanForecast().motion(0.0, _pred([0.0, 0.0], [7.0, 0.0], w), None, None)
    r = 7.0 / w  # 33 m: a quarter turn takes 7.5 s and ends r east and r north
    assert motion.at(0.5 * math.pi / w) == pytest.approx([r, r], abs=0.3)
    assert motion.at(2.0 * math.pi / w) == pytest.approx([0.0, 0.0], abs=1.0)


def test_a_target_bound_for_the_edge_turns_back_in_before_it() -> None:
    edge = EdgeModel(margin_m=4.5, look_ahead_s=1.0, turn_rate_deg_s=90.0)
    motion = KalmanForecast(edge=edge).motion(0.0, _pred([40.0, 50.0], [6.0, 0.0]), None, VIEW)
    samples = np.array([motion.at(u) for u in np.arange(0.0, 30.0, 0.25)])
    # it steers off the east edge before the margin (about a quarter turn, until its look-ahead
    # is clear), runs north inside it, turns again before the top and comes back west
    assert samples[:, 0].max() <= 80.0 - 4.5 + 1e-9
    assert samples[:, 1].max() <= 110.0 - 4.5 + 1e-9
    assert motion.at(8.0)[1] - motion.at(7.0)[1] == pytest.approx(6.0)
    assert motion.at(19.0)[0] - motion.at(20.0)[0] == pytest.approx(6.0)
    # speed is kept through the turn
    speeds = np.hypot(*np.diff(samples, axis=0).T) / 0.25
    assert np.all(speeds <= 6.0 + 1e-9)
    assert np.median(speeds) == pytest.approx(6.0)
    # the edge zone: bound for it within 2 s from 70 m east at 6 m/s, not from the middle
    assert edge.heads_in(np.array([70.0, 50.0]), np.array([6.0, 0.0]), VIEW, 2.0)
    assert not edge.heads_in(np.array([0.0, 50.0]), np.array([6.0, 0.0]), VIEW, 2.0)
    with pytest.raises(ConfigError):
        EdgeModel(margin_m=-1.0)
