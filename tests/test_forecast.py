"""Forecast motions: the piecewise-linear intercept against brute force, the clairvoyant forecast
against the scene's truth, and the oracle against the predictive drone."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.experiments import fly_method, paper_config
from pipeline.errors import ConfigError
from pipeline.forecast import ClairvoyantForecast, EdgeModel, KalmanForecast
from pipeline.motion import Motion
from pipeline.prediction import Prediction
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene

STEP = 1e-3  # brute-force time step, s


def _brute_meet(motion: Motion, drone: np.ndarray, speed: float) -> float:
    """First multiple of STEP at which the drone's reach s t covers the target: a reference that
    knows nothing of the closed form (it overshoots the true root by less than one step)."""
    t = np.arange(0.0, 200.0, STEP)
    pos = np.array([motion.at(u) for u in t[::50]])  # coarse pass, then refine in the bracket
    reach = np.hypot(*(pos - drone).T) <= speed * t[::50]
    k = int(np.argmax(reach))
    assert reach[k], "target never met in the brute-force window"
    fine = t[max(0, 50 * (k - 1)) : 50 * k + 1]
    pts = np.array([motion.at(u) for u in fine])
    return float(fine[np.argmax(np.hypot(*(pts - drone).T) <= speed * fine)])


def test_polyline_intercept_matches_time_stepping() -> None:
    rng = np.random.default_rng(3)
    for _ in range(30):
        times = np.cumsum(rng.uniform(0.2, 3.0, 25)) - 1.0
        heading = np.cumsum(rng.normal(0.0, 0.8, 25))
        steps = np.c_[np.cos(heading), np.sin(heading)] * rng.uniform(0, 8, (25, 1))
        moves = steps * np.diff(times, prepend=0)[:, None]
        points = rng.uniform(-100, 100, 2) + np.cumsum(moves, 0)
        motion = Motion.through(times, points)
        drone = rng.uniform(-60, 60, 2)
        assert motion.meet(0.0, drone, 12.0) == pytest.approx(
            _brute_meet(motion, drone, 12.0), abs=STEP
        )


def test_kalman_forecast_holds_the_velocity_or_stands_still() -> None:
    pred = Prediction(np.zeros(2), np.array([10.0, 0.0]), np.eye(4), 2.0, False)
    assert KalmanForecast().motion(2.0, pred, None, None).at(100.0) == pytest.approx([980.0, 0.0])
    still = KalmanForecast(use_velocity=False).motion(2.0, pred, None, None)
    assert still.at(100.0) == pytest.approx([0.0, 0.0])
    assert still.knots.shape == (1, 5)  # where it is now, even with a view to keep it in
    held = KalmanForecast(use_velocity=False).motion(2.0, pred, None, VIEW)
    assert held.at(100.0) == pytest.approx([0.0, 0.0])


# A 160 m x 120 m footprint (the paper scenes' frame), corners listed clockwise as `footprint`
# maps them from the image.
VIEW = np.array([[-80.0, 110.0], [80.0, 110.0], [80.0, -10.0], [-80.0, -10.0]])
WALL = EdgeModel(margin_m=0.0, look_ahead_s=0.0, turn_rate_deg_s=0.0)  # slides, never turns back


def test_in_view_forecast_is_the_held_velocity_until_the_edge_then_slides_along_it() -> None:
    pred = Prediction(np.array([60.0, 50.0]), np.array([4.0, 3.0]), np.eye(4), 1.0, False)
    motion = KalmanForecast(edge=WALL).motion(1.0, pred, None, VIEW)
    assert motion.at(1.0) == pytest.approx([60.0, 50.0])
    assert motion.at(4.0) == pytest.approx([72.0, 59.0])  # p + v (u - t) well inside
    # it reaches x = 80 at u = 6 (y = 65), then runs north along the edge at its full 5 m/s
    assert motion.at(6.0)[0] == pytest.approx(80.0, abs=0.2)
    assert motion.at(10.0) == pytest.approx([80.0, 65.0 + 5.0 * 4.0], abs=1.0)
    # ... to the corner (80, 110) at about u = 15, then west along the top edge (a corner costs
    # up to one step of 0.25 s: it is cut where that step ends outside)
    assert motion.at(20.0) == pytest.approx([80.0 - 5.0 * 5.0, 110.0], abs=1.5)
    samples = np.array([motion.at(u) for u in np.arange(1.0, 90.0, 0.5)])
    assert np.all(np.abs(samples[:, 0]) <= 80.0 + 1e-9)
    assert np.all(np.abs(samples[:, 1] - 50.0) <= 60.0 + 1e-9)
    speeds = np.hypot(*np.diff(samples, axis=0).T) / 0.5
    # the speed is kept along the way, but for chords across the edge and the corners
    assert np.all(speeds <= 5.0 + 1e-9)
    assert np.mean(np.abs(speeds[:120] - 5.0) < 1e-6) > 0.95


def test_a_target_heading_straight_at_a_wall_slides_towards_the_centre() -> None:
    pred = Prediction(np.array([60.0, 100.0]), np.array([0.0, 6.0]), np.eye(4), 0.0, False)
    motion = KalmanForecast(edge=WALL).motion(0.0, pred, None, VIEW)
    assert motion.at(10.0)[1] == pytest.approx(110.0)
    assert motion.at(10.0)[0] < 60.0 - 30.0  # west, the side the centre (0, 50) is on


def test_clairvoyant_forecast_is_the_scenes_truth_at_future_frames() -> None:
    scene = SyntheticScene(load_scenario("paper-multi"), seed=4)
    forecast = ClairvoyantForecast(scene.times, scene.trajectories())
    now = 10 * 30  # asked at frame 300, about frames still to come
    pred = Prediction(np.zeros(2), np.zeros(2), np.eye(4), scene.times[now], False)
    for i in (now, now + 1, now + 47, now + 900, len(scene) - 1):
        for truth in scene.truth(i):
            motion = forecast.motion(scene.times[now], pred, truth.target_id, None)
            assert motion.at(scene.times[i]) == pytest.approx(truth.position_m, abs=1e-9)
    # between frames it moves on the straight line joining them
    k, t = 2, 0.5 * (scene.times[now] + scene.times[now + 1])
    mid = forecast.motion(t, pred, k + 1, None).at(t)  # truth ids start at 1
    ends = scene.trajectories()[now : now + 2, k]
    assert mid == pytest.approx(ends.mean(axis=0))
    with pytest.raises(ConfigError):
        forecast.motion(0.0, pred, None, None)


def test_truth_frames_carry_the_rendered_frames_truth() -> None:
    scene = SyntheticScene(load_scenario("crossing"), seed=1)
    for i, frame in enumerate(scene.truth_frames()):
        if i in (0, 77, len(scene) - 1):
            rendered = scene.frame(i)
            assert frame.truth == rendered.truth
            assert frame.georef == rendered.georef
            assert frame.image.shape == rendered.image.shape


def test_the_oracle_beats_the_predictive_drone_on_fixed_seeds() -> None:
    """Knowing the future removes forecast error, not the flight's: the planner still costs turns
    by an equivalent delay and meets targets exactly where the drone captures them 4 m early, so
    on a single scene a forecast's lucky error can beat it. Over a few scenes it must win."""
    spec = load_scenario("paper-multi").replace(duration_s=90.0)
    base = paper_config(spec)
    times = {
        m: np.array(
            [
                fly_method(SyntheticScene(spec, seed), m, base, truth=True).summary.mission_time_s
                for seed in range(6)
            ]
        )
        for m in ("oracle", "predictive")
    }
    assert np.all(np.isfinite(times["oracle"]))
    assert np.all(np.isfinite(times["predictive"]))
    assert times["oracle"].mean() < times["predictive"].mean(), times
    # the in-view forecast brings predictive close enough to tie the oracle scene for scene
    assert np.sum(times["oracle"] <= times["predictive"]) >= 3, times


def test_malformed_motions_are_clear_errors() -> None:
    with pytest.raises(ConfigError, match="must increase"):
        Motion.through(np.array([0.0, 1.0, 1.0]), np.zeros((3, 2)))  # a repeated time
    with pytest.raises(ConfigError, match="finite"):
        Motion.through(np.array([0.0, 1.0]), np.array([[0.0, 0.0], [np.nan, 1.0]]))
    with pytest.raises(ConfigError, match=r"\(K, 5\)"):
        Motion(np.zeros((0, 5)))
    ints = Motion(np.array([[0, 1, 2, 3, 4]]))  # whole numbers are taken as floats
    assert ints.at(2.0) == pytest.approx([7.0, 10.0])
