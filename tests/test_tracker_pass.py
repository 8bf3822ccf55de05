"""One tracker pass shared by the drones of a scene gives each drone the mission it flies on a
tracker of its own, to the bit, while the tracker runs over the scene once."""

from __future__ import annotations

import pytest

from gcs.experiments import fly_method, fly_scene, paper_config
from pipeline.errors import ConfigError
from pipeline.observe import TrackerPass
from pipeline.types import Box
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene

# A hang detector, not a speed test: each case tracks the scene four times (seconds on an idle
# machine, minutes on this loaded one).
pytestmark = pytest.mark.timeout(900)

TRACKED = ("predictive", "current_position", "greedy")  # the oracle observes ground truth


def small_spec():
    """Two targets over 30 s: long enough for every drone to get home, quick to track."""
    spec = load_scenario("paper-multi").with_target_count(2)
    return spec.replace(duration_s=30.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_shared_pass_gives_each_drone_its_own_trackers_mission(seed: int) -> None:
    spec = small_spec()
    base = paper_config(spec)
    shared = fly_scene(spec, seed, (*TRACKED, "oracle"), base, truth=False)["runs"]
    alone = {m: fly_method(SyntheticScene(spec, seed), m, base, truth=False) for m in TRACKED}
    for run in shared[:3]:
        own = alone[run["method"]]
        assert run["mission_time_s"] == own.summary.mission_time_s  # to the bit
        assert run["visits"] == own.as_dict()["visits"]
        assert run["frames"] == own.frames
    assert [r["method"] for r in shared] == [*TRACKED, "oracle"]


def test_the_tracker_runs_once_over_the_longest_mission() -> None:
    spec = small_spec()
    base = paper_config(spec)
    scene = SyntheticScene(spec, 1)
    tracker = TrackerPass(scene.frame)
    frames = [fly_method(scene, m, base, False, tracker=tracker).frames for m in TRACKED]
    assert tracker.frames_tracked == max(frames) < sum(frames)


def test_a_drone_that_marks_other_targets_is_refused() -> None:
    scene = SyntheticScene(small_spec(), 0)
    first = scene.frame(0)
    tracker = TrackerPass(scene.frame)
    box = first.truth[0].box
    tracker.observer().add(first, box)
    other = tracker.observer()
    with pytest.raises(ConfigError, match="the drones did not mark the same targets"):
        other.add(first, Box(box.x + 5, box.y, box.w, box.h))
