"""The tracker's motion model at work: fast steady targets, hidden ones coming back, small ones.

Hand-made frames: a smooth, blurred ground (as seen from a drone) with a sharply textured target
pasted on it at known positions, so every assertion is against exact truth.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
import pytest

from pipeline.kcf import KCFTracker
from pipeline.track_motion import MotionModel
from pipeline.track_quality import ResponseQuality


def _ground(width: int, height: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
    return cv2.GaussianBlur(noise, (0, 0), 5)


def _texture(w: int, h: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)


def _paste(image: np.ndarray, patch: np.ndarray, x: int, y: int) -> None:
    h, w = patch.shape[:2]
    image[y : y + h, x : x + w] = patch


def _error(box: tuple[float, ...], x: float, y: float, w: float, h: float) -> float:
    return math.hypot(box[0] + box[2] / 2 - (x + w / 2), box[1] + box[3] / 2 - (y + h / 2))


def _follow(
    frames: int, picture: Callable[[int], tuple[np.ndarray, int, int]], size: int
) -> list[tuple[int, bool, tuple[float, ...], int, int]]:
    """A tracker started on frame 0's target (a `size` px square at the x, y `picture` gives),
    then updated on every frame: (frame, ok, box, true x, true y) per update."""
    tracker = KCFTracker()
    image, x, y = picture(0)
    tracker.init(image, (x, y, size, size))
    out = []
    for i in range(1, frames):
        image, x, y = picture(i)
        ok, box = tracker.update(image)
        out.append((i, ok, box, x, y))
    return out


def test_a_target_jumping_40_px_a_frame_with_steady_motion_stays_tracked() -> None:
    ground = _ground(1400, 400, seed=1)
    target = _texture(32, 32, seed=2)
    tracker = KCFTracker()
    errors = []
    for i in range(30):  # 40 px a frame, 36 across and 17 down: a car at 10 fps
        x, y = 40 + 36 * i, 60 + round(8.7 * i)
        image = ground.copy()
        _paste(image, target, x, y)
        if i == 0:
            tracker.init(image, (x, y, 32, 32))
            continue
        ok, box = tracker.update(image)
        assert ok, f"lost at frame {i}"
        errors.append(_error(box, x, y, 32, 32))
    assert max(errors) < 4.0


def test_a_hidden_target_is_reacquired_along_its_path_and_a_distractor_is_not_taken() -> None:
    ground = _ground(640, 480, seed=3)
    target = _texture(28, 28, seed=4)
    distractor = np.clip(
        target.astype(int) + np.random.default_rng(5).integers(-20, 20, target.shape), 0, 255
    ).astype(np.uint8)
    dx, dy = 3, 0  # 3 px a frame to the right: hidden 20 frames, it comes back 60 px on
    hidden = range(30, 50)
    dist_xy = (250, 330)  # a look-alike far off the path, in view all along

    def picture(i: int) -> tuple[np.ndarray, int, int]:
        x, y = 60 + dx * i, 150 + dy * i
        image = ground.copy()
        _paste(image, distractor, *dist_xy)
        if i not in hidden:
            _paste(image, target, x, y)
        return image, x, y

    states = [
        (i, ok, _error(box, x, y, 28, 28), _error(box, *dist_xy, 28, 28))
        for i, ok, box, x, y in _follow(80, picture, 28)
    ]
    assert all(ok and err < 2.0 for i, ok, err, _ in states if i < hidden.start)
    assert not any(ok for i, ok, _, _ in states if hidden.start + 2 <= i < hidden.stop)
    assert all(d > 50.0 for _, _, _, d in states)  # never near the distractor
    back = next(i for i, ok, _, _ in states if ok and i >= hidden.stop)
    assert back <= hidden.stop + 2
    assert all(ok and err < 2.0 for i, ok, err, _ in states if i >= back)


def test_a_lost_target_between_its_search_windows_is_reacquired() -> None:
    # The camera follows the target (it stays put in the image over a scrolling ground); hidden
    # for 20 frames, it comes back 22 px to the side: about a quarter of a search window from
    # the centres of the lost track's grid, where the off-centre response is too weak to take it
    # back. The paper-multi scenes lost cars this way beside their lost tracks for hundreds of
    # frames after two cars crossed. A second look centred on the best candidate must find it.
    ground = _ground(800, 360, seed=6)
    target = _texture(28, 28, seed=7)
    hidden = range(30, 50)

    def picture(i: int) -> tuple[np.ndarray, int, int]:
        x, y = (200 if i < hidden.start + 10 else 222), 150
        image = np.ascontiguousarray(ground[:, 3 * i : 3 * i + 400])
        if i not in hidden:
            _paste(image, target, x, y)
        return image, x, y

    states = [(i, ok, _error(box, x, y, 28, 28)) for i, ok, box, x, y in _follow(80, picture, 28)]
    assert all(ok and err < 2.0 for i, ok, err in states if i < hidden.start)
    assert not any(ok for i, ok, _ in states if hidden.start + 2 <= i < hidden.stop)
    back = next((i for i, ok, _ in states if ok and i >= hidden.stop), None)
    assert back is not None, "never re-acquired"
    assert back <= hidden.stop + 2
    # and held from there: the jump to it is no velocity (`MotionModel.restart`)
    assert all(ok and err < 2.0 for i, ok, err in states if i >= back)


def test_a_small_textured_target_is_held_within_3_px_over_200_frames() -> None:
    ground = _ground(640, 480, seed=6)
    target = _texture(10, 8, seed=7)
    tracker = KCFTracker()
    errors = []
    for i in range(201):  # 3 px a frame, diagonally
        x, y = 20 + round(2.4 * i), 20 + round(1.8 * i)
        image = ground.copy()
        _paste(image, target, x, y)
        if i == 0:
            tracker.init(image, (x, y, 10, 8))
            continue
        ok, box = tracker.update(image)
        assert ok, f"lost at frame {i}"
        errors.append(_error(box, x, y, 10, 8))
        assert min(box[2], box[3]) >= 4.0  # the scale never shrinks it to nothing
    assert max(errors) <= 3.0


def test_the_motion_model_predicts_constant_velocity_and_its_covariance_grows_when_coasting() -> (
    None
):
    m = MotionModel((100.0, 50.0), speed_std=10.0, accel_std=1.0, max_std=30.0)
    for k in range(1, 15):
        m.predict()
        m.update((100.0 + 4.0 * k, 50.0 - 2.0 * k), meas_std=0.5)
    assert m.velocity[0] == pytest.approx(4.0, abs=0.1)
    assert m.velocity[1] == pytest.approx(-2.0, abs=0.1)
    sure = m.position_std[0]
    m.predict()
    assert m.center[0] == pytest.approx(100.0 + 4.0 * 15, abs=0.3)
    assert m.mahalanobis2((160.0, 20.0), 0.5) < 1.0 < m.mahalanobis2((175.0, 20.0), 0.5)
    for _ in range(50):
        m.predict()
    assert sure < m.position_std[0] <= 30.0 + 1e-9  # widened, up to the cap


def test_loss_is_judged_against_the_track_s_own_history() -> None:
    steady, weak = ResponseQuality(0.1), ResponseQuality(0.1)
    for k in range(30):
        steady.add(0.8 + 0.01 * (k % 3), 20.0 + (k % 3))  # a crisp textured car
        weak.add(0.3 + 0.02 * (k % 3), 6.0 + 0.5 * (k % 3))  # a person walking at 10 fps
    # The same response is a collapse for one track and an ordinary frame for the other.
    assert steady.collapsed(0.3, 6.0, share=0.5, sigmas=3.0)
    assert not weak.collapsed(0.3, 6.0, share=0.5, sigmas=3.0)
    assert not steady.collapsed(0.3, 15.0, share=0.5, sigmas=3.0)  # both must collapse
    assert weak.clears(0.29, 6.0, share=0.7)
    assert not weak.clears(0.15, 6.0, share=0.7)  # too weak to re-acquire on
    assert steady.confidence(0.4) == pytest.approx(0.4 / 0.81, rel=0.01)
    assert steady.confidence(2.0) == 1.0
