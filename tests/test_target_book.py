"""The target book on ground truth: marking, refusing a box, losing, going stale, visiting."""

from __future__ import annotations

import pytest

from pipeline.engine import footprint
from pipeline.errors import ConfigError
from pipeline.forecast import EdgeModel
from pipeline.observe import TruthObserver
from pipeline.prediction import PredictorConfig
from pipeline.target_book import BookConfig, TargetBook, TargetState
from pipeline.types import Box
from replay.scenario import ScenarioSpec, TargetGroup, load_scenario
from replay.synthetic import SyntheticScene


def book(stale_after_s: float = 3.0) -> TargetBook:
    config = BookConfig(predictor=PredictorConfig(stale_after_s=stale_after_s))
    return TargetBook(config, TruthObserver(), EdgeModel(4.5, 1.0, 90.0))


def test_a_box_the_observer_refuses_leaves_no_target_behind() -> None:
    frame = SyntheticScene(load_scenario("crossing"), seed=0).frame(0)
    targets = book()
    targets.begin(frame.timestamp, footprint(frame))
    with pytest.raises(ConfigError, match="positive size"):
        targets.mark(frame, Box(10, 10, 0, 5))
    with pytest.raises(ConfigError, match="no ground-truth target"):
        targets.mark(frame, Box(-50, -50, 5, 5))  # off the picture: no truth under it
    assert not targets.targets
    target_id, change = targets.mark(frame, frame.truth[0].box)
    assert (change.kind, change.replan) == ("target-added", f"target {target_id} added")
    assert targets.observe(frame, skip=[target_id]) == []  # marked on this frame: observed
    assert targets.prediction(target_id).time == frame.timestamp


def test_a_target_that_leaves_the_frame_is_coasted_then_goes_stale() -> None:
    # Leaves the frame through the west edge within a second.
    group = TargetGroup(speed_m_s=(12.0, 12.0), start_px=(40, 100), heading_deg=270.0)
    spec = ScenarioSpec(name="leaving", duration_s=5.0, targets=(group,), keep_in_frame=False)
    scene = SyntheticScene(spec, seed=3)
    targets = book(stale_after_s=0.5)
    first = scene.frame(0)
    targets.begin(first.timestamp, footprint(first))
    target_id, _ = targets.mark(first, first.truth[0].box)
    kinds: list[str] = []
    for k in range(1, len(scene)):
        frame = scene.frame(k)
        targets.begin(frame.timestamp, footprint(frame))
        kinds += [c.kind for c in targets.observe(frame) + targets.age()]
        if targets.targets[target_id].state is TargetState.STALE:
            break
    assert kinds == ["target-left-frame", "target-stale"]
    assert not targets.active()
