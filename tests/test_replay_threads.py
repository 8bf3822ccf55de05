"""A replay decides the same whatever its threads: the tracker's (`tracker_workers`) and the
recording's writer (`replay.step_writer`).

The tracker on one thread or two gives the same tracks, drone path and mission over a real H.264
file, and the recording written on the writer's thread holds every step, in order, with the same
messages. A writer that meets an error raises it on the engine's thread.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest
from mcap.reader import make_reader
from video_fixtures import scene

from gcs.replay_run import ReplayOutcome, run_replay
from pipeline.camera import FixedScale
from pipeline.engine import MissionEngine
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from pipeline.observe import TrackerObserver, tracker_threads
from pipeline.types import Telemetry
from replay.mcap_steps import StepRecorder
from replay.mcap_writer import MissionRecorder
from replay.step_writer import StepWriter
from replay.video_encode import write_video_file
from replay.video_source import VideoFrameSource


@pytest.fixture(scope="module")
def video(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list, FixedScale]:
    """3 s of a 320x240 scene with 5 targets as H.264 MP4, its first frame's boxes, its scale."""
    s = scene(3.0)
    spec = s.spec.replace(width=320, height=240, home_px=(160.0, 220.0)).with_target_count(5)
    s = type(s)(spec, seed=1)
    path = tmp_path_factory.mktemp("threads") / "scene.mp4"
    write_video_file(path, s, spec.fps)
    boxes = [t.box for t in s.frame(0).truth or () if t.in_frame]
    return path, boxes, FixedScale(spec.metres_per_pixel)


def _replay(video, workers: int, out: Path | None = None) -> ReplayOutcome:
    path, boxes, geo = video
    config = EngineConfig(tracker_workers=workers)
    return run_replay(VideoFrameSource(path, georeference=geo), config, targets=boxes, out=out)


def _messages(path: Path) -> list[tuple[str, int, bytes]]:
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        return [(ch.topic, m.log_time, m.data) for _, ch, m in reader.iter_messages()]


def test_one_or_two_tracker_threads_replay_the_same_mission(video, tmp_path: Path) -> None:
    one = _replay(video, 1, tmp_path / "one.mcap")
    two = _replay(video, 2, tmp_path / "two.mcap")
    assert one.result.frames == two.result.frames == 90
    assert one.target_tracks == two.target_tracks  # every target's position on every frame
    assert len(one.target_tracks) == 5
    assert one.result.path == two.result.path
    assert one.result.as_dict() == two.result.as_dict()
    # the recordings, each written on the writer's thread: the same messages in the same order
    assert _messages(tmp_path / "one.mcap") == _messages(tmp_path / "two.mcap")


def test_the_writer_thread_records_every_step_in_order(video, tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    outcome = _replay(video, 2, out)
    messages = _messages(out)
    images = [t for topic, t, _ in messages if topic == "/camera/image"]
    assert len(images) == outcome.result.frames  # not one frame lost
    assert images == sorted(set(images))  # one per frame, in frame order
    assert [t for _, t, _ in messages] == sorted(t for _, t, _ in messages)
    frame_ns = [round(t * 1e9) for t, *_ in outcome.result.path]
    assert images == frame_ns  # each at its frame's container time


def test_a_writer_error_is_raised_on_the_engine_thread(video, tmp_path: Path) -> None:
    """A step stamped before the recording's start is an error of the step, not of the file:
    it comes back at the next record (or at close) as itself, once."""
    path, _, geo = video
    frame = next(iter(VideoFrameSource(path, georeference=geo)))
    engine = MissionEngine(EngineConfig(), observer=TrackerObserver())
    _, snap = engine.step(frame, Telemetry(time=frame.timestamp, position=(0.0, 0.0)))
    early = dataclasses.replace(frame, timestamp=-1.0)
    with MissionRecorder(tmp_path / "run.mcap") as recorder:
        writer = StepWriter(StepRecorder(recorder))
        writer.record(early, snap)

        def ten_more() -> None:  # the queue holds 8: by the 10th the writer took the 2nd
            for _ in range(10):
                writer.record(frame, snap)

        with pytest.raises(ConfigError, match="before the recording's start"):
            ten_more()
        writer.close()  # raised once: closing now only stops the thread
    assert writer.failure is None  # the file itself never failed


def test_tracker_threads_follow_the_setting_and_the_cores() -> None:
    """A setting is kept; 0 chooses from the cores this thread may run on (its affinity): a
    second tracker thread only beside the engine's and the decoder's, on a third core."""
    assert [tracker_threads(n) for n in (1, 2, 3)] == [1, 2, 3]
    cores = sorted(os.sched_getaffinity(0))
    try:
        for n in range(1, min(len(cores), 3) + 1):
            os.sched_setaffinity(0, cores[:n])  # this thread only (Linux: 0 is the caller)
            assert tracker_threads(0) == (2 if n >= 3 else 1), n
    finally:
        os.sched_setaffinity(0, cores)
