"""Kalman prediction: constant velocity within noise, coasting, gating, confidence, staleness."""

import itertools

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.prediction import PredictorConfig, TargetPredictor, process_noise, transition

CFG = PredictorConfig(accel_std=0.2, meas_std=0.5, stale_after_s=2.0)


def _track(config: PredictorConfig = CFG, steps: int = 60, seed: int = 0) -> TargetPredictor:
    """A target at 3 m/s east, 1 m/s south, fixes at 10 Hz with jittered time steps."""
    rng = np.random.default_rng(seed)
    t = 0.0
    kf = TargetPredictor(config, t, np.array([0.0, 0.0]) + rng.normal(0, 0.5, 2))
    for _ in range(steps):
        t += rng.uniform(0.05, 0.15)
        truth = np.array([3.0, -1.0]) * t
        assert kf.update(t, truth + rng.normal(0, 0.5, 2), 0.9)
    return kf


def test_constant_velocity_is_predicted_within_noise() -> None:
    kf = _track()
    t = kf.time
    pred = kf.predict(t + 2.0)
    truth = np.array([3.0, -1.0]) * (t + 2.0)
    sigma = np.sqrt(np.diag(pred.covariance)[:2])
    assert np.all(np.abs(pred.position - truth) < 3 * sigma)
    assert np.linalg.norm(pred.position - truth) < 1.5
    np.testing.assert_allclose(pred.velocity, [3.0, -1.0], atol=0.4)
    assert not pred.stale


def test_predict_leaves_the_filter_alone() -> None:
    kf = _track()
    before = kf.predict(kf.time)
    kf.predict(kf.time + 10.0)
    after = kf.predict(kf.time)
    np.testing.assert_array_equal(before.position, after.position)
    np.testing.assert_array_equal(before.covariance, after.covariance)


def test_coasting_grows_covariance_and_turns_stale() -> None:
    kf = _track()
    t = kf.time
    spreads = []
    for k in range(1, 6):
        kf.coast(t + 0.5 * k)
        spreads.append(kf.predict(kf.time).position_std)
    assert all(b > a for a, b in itertools.pairwise(spreads))
    assert kf.stale
    assert kf.last_update_time == pytest.approx(t)
    # a fix brings it back
    assert kf.update(kf.time + 0.1, np.array([3.0, -1.0]) * (kf.time + 0.1))
    assert not kf.stale


def test_outliers_are_gated_and_a_persistent_jump_restarts_the_filter() -> None:
    kf = _track()
    t = kf.time
    far = np.array([3.0, -1.0]) * t + np.array([80.0, 0.0])
    assert not kf.update(t + 0.1, far)
    assert not kf.update(t + 0.2, far)
    # the third in a row (max_rejects = 3): the target really is there now
    assert kf.update(t + 0.3, far)
    np.testing.assert_allclose(kf.predict(kf.time).position, far)


def test_a_filter_has_a_velocity_once_its_fixes_outweigh_the_prior() -> None:
    # 3 m/s east, 30 fixes a second, no noise: two fixes give 1 % of the speed, eight 54 %
    kf = TargetPredictor(PredictorConfig(), 0.0, np.array([0.0, 0.0]))
    assert not kf.predict(0.0).has_velocity
    known = []
    for k in range(1, 16):
        assert kf.update(k / 30, np.array([0.1 * k, 0.0]))
        known.append(kf.predict(k / 30).has_velocity)
    assert known.index(True) == 6  # from the eighth fix (the first and 7 updates) on
    assert all(known[6:])
    moved = _track()
    assert moved.predict(moved.time).has_velocity
    t = moved.time
    far = np.array([3.0, -1.0]) * t + np.array([80.0, 0.0])
    for k in range(3):  # gated twice, then a restart on the third: no velocity again
        moved.update(t + 0.1 * (k + 1), far)
    assert not moved.predict(moved.time).has_velocity


def test_low_confidence_fixes_count_for_less() -> None:
    pulls = []
    for conf in (1.0, 0.2):
        kf = _track()
        before = kf.predict(kf.time + 0.1).position
        kf.update(kf.time + 0.1, before + np.array([1.0, 0.0]), conf)
        pulls.append(kf.predict(kf.time).position[0] - before[0])
    assert pulls[0] > pulls[1] > 0


def test_imm_predicts_a_constant_velocity_target_too() -> None:
    kf = _track(PredictorConfig(meas_std=0.5, imm_accel_stds=(0.1, 2.0)))
    pred = kf.predict(kf.time + 1.0)
    truth = np.array([3.0, -1.0]) * (kf.time + 1.0)
    assert np.linalg.norm(pred.position - truth) < 1.5
    assert pred.covariance.shape == (4, 4)


def test_eq6_process_noise_is_b_q_bt() -> None:
    dt, q = 0.5, 2.0
    Q = process_noise(dt, q)
    assert Q[0, 0] == pytest.approx(q**2 * dt**4 / 4)
    assert Q[0, 2] == pytest.approx(q**2 * dt**3 / 2)
    assert Q[2, 2] == pytest.approx(q**2 * dt**2)
    assert Q[0, 1] == 0.0
    np.testing.assert_allclose(transition(dt) @ [1, 2, 3, 4], [2.5, 4, 3, 4])


def test_bad_input() -> None:
    kf = _track(steps=3)
    with pytest.raises(ConfigError):
        kf.update(kf.time - 1.0, np.zeros(2))
    with pytest.raises(ConfigError):
        kf.update(kf.time + 1.0, np.array([np.nan, 0.0]))
    with pytest.raises(ConfigError):
        kf.predict(kf.time - 1.0)
    with pytest.raises(ConfigError):
        kf.update(kf.time + 1.0, np.zeros(2), float("nan"))
    with pytest.raises(ConfigError):
        PredictorConfig(accel_std=0)
    with pytest.raises(ConfigError):
        PredictorConfig(imm_accel_stds=(1.0,))
    with pytest.raises(ConfigError):
        TargetPredictor(CFG, 0.0, np.array([1.0, 2.0, 3.0]))
