"""MultiTargetTracker: ids, crossing targets, lost and left-frame states, operator edits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.tracking import MultiTargetTracker, Track, TrackState
from pipeline.types import Box
from replay.scenario import ScenarioSpec, TargetGroup, load_scenario
from replay.synthetic import SyntheticScene


def _error(a: Box, b: Box) -> float:
    return math.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1])


def test_two_crossing_targets_keep_their_ids() -> None:
    scene = SyntheticScene(load_scenario("crossing"), seed=0)
    first = scene.frame(0)
    mtt = MultiTargetTracker()
    ids = [mtt.add(first.image, t.box) for t in first.truth]
    assert ids == [1, 2]
    gap = []  # distance between the two targets: they must really cross
    for f in list(scene)[1:]:
        tracks = {t.track_id: t for t in mtt.update(f.image)}
        a, b = f.truth
        gap.append(_error(a.box, b.box))
    assert min(gap) < 30.0  # the boxes overlapped on the way
    for track_id, truth in zip(ids, f.truth, strict=True):
        track = tracks[track_id]
        assert track.state is TrackState.TRACKING
        assert _error(track.box, truth.box) < 5.0


def test_ids_are_stable_never_reused_and_removal_is_checked() -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (200, 300, 3), dtype=np.uint8)
    mtt = MultiTargetTracker()
    assert mtt.update(image) == ()
    a = mtt.add(image, (20, 30, 24, 24))
    b = mtt.add(image, Box(150, 100, 30, 20))
    mtt.remove(a)
    c = mtt.add(image, (60, 120, 20, 30))
    assert (a, b, c) == (1, 2, 3)
    tracks = mtt.update(image)
    assert [t.track_id for t in tracks] == [2, 3]
    assert len(mtt) == 2
    for t in tracks:
        assert isinstance(t, Track)
        assert t.state is TrackState.TRACKING
        assert 0.0 <= t.confidence <= 1.0
        assert t.frames_lost == 0
        assert t.age == 1
    with pytest.raises(ConfigError, match="no track with id 1"):
        mtt.remove(a)
    with pytest.raises(ConfigError):
        mtt.add(image, (400, 10, 20, 20))
    assert len(mtt) == 2


def test_a_vanished_target_is_lost_and_keeps_its_last_box() -> None:
    rng = np.random.default_rng(1)
    image = rng.integers(0, 255, (200, 300, 3), dtype=np.uint8)
    blank = np.full_like(image, 120)
    mtt = MultiTargetTracker()
    tid = mtt.add(image, (100, 80, 30, 30))
    mtt.update(image)
    for n in range(1, 4):
        (track,) = mtt.update(blank)
        assert track.track_id == tid
        assert track.state is TrackState.LOST
        assert track.frames_lost == n
        assert _error(track.box, Box(100, 80, 30, 30)) < 1.0
    (track,) = mtt.update(image)  # the scene comes back: re-detected
    assert track.state is TrackState.TRACKING
    assert track.frames_lost == 0


def test_a_target_driving_out_of_the_frame_is_reported_left_frame() -> None:
    group = TargetGroup(
        motion="constant-velocity",
        speed_m_s=(15.0, 15.0),  # 2 px per frame
        size_px=(26.0, 26.0),
        look="blob",
        start_px=(240.0, 120.0),
        heading_deg=90.0,  # east, out through the right edge
    )
    spec = ScenarioSpec(
        name="exit", width=320, height=240, duration_s=3.0, keep_in_frame=False, targets=(group,)
    )
    scene = SyntheticScene(spec, seed=0)
    first = scene.frame(0)
    mtt = MultiTargetTracker()
    mtt.add(first.image, first.truth[0].box)
    states = [mtt.update(f.image)[0].state for f in list(scene)[1:]]
    assert states[0] is TrackState.TRACKING
    assert states[-1] is TrackState.LEFT_FRAME
    assert TrackState.TRACKING not in states[states.index(TrackState.LEFT_FRAME) :]


def test_bad_frames_in_update_are_config_errors() -> None:
    mtt = MultiTargetTracker()
    mtt.add(np.zeros((60, 60, 3), np.uint8), (10, 10, 20, 20))
    with pytest.raises(ConfigError, match="uint8"):
        mtt.update(np.zeros((60, 60, 3), np.float64))
