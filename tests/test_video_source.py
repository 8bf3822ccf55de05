"""Video files through PyAV: frame count, container timestamps, seeking, damage, georeference."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gcs.cli import main
from gcs.console.feed import open_feed
from pipeline.camera import FixedScale, GeorefOptions
from pipeline.errors import ConfigError, SourceError
from replay.open_source import open_source
from replay.video_source import VideoFrameSource
from tests.video_fixtures import scene_video

MPP = FixedScale(0.25)


def test_mp4_replays_with_the_same_frames_and_timestamps(tmp_path):
    path = tmp_path / "scene.mp4"
    scene = scene_video(path, seconds=2.0)
    source = VideoFrameSource(path, georeference=MPP)
    frames = list(source)
    assert len(frames) == len(scene) == source.frame_count
    assert [f.timestamp for f in frames] == pytest.approx(list(scene.times), abs=1e-6)
    assert [f.index for f in frames] == list(range(len(scene)))
    assert source.codec == "h264"
    assert source.fps == pytest.approx(scene.spec.fps)
    # lossy, but the same picture: mean absolute error of a few grey levels
    for k in (0, len(frames) // 2, len(frames) - 1):
        err = np.abs(frames[k].image.astype(np.int16) - scene.frame(k).image).mean()
        assert err < 6.0
    assert source.report.damage is None
    assert source.report.frames == len(scene)


def test_seek_starts_at_the_first_frame_at_or_after_the_time(tmp_path):
    path = tmp_path / "scene.mkv"
    scene = scene_video(path, seconds=2.0, keyframe_interval=20)
    source = VideoFrameSource(path, georeference=MPP, start=1.0)
    frames = list(source)
    assert frames[0].timestamp == pytest.approx(1.0, abs=1e-6)  # not the keyframe before it
    assert len(frames) == len(scene) - round(1.0 * scene.spec.fps)
    with pytest.raises(ConfigError, match="past the end"):
        source.seek(9.0)


def test_a_truncated_mp4_replays_what_precedes_the_cut(tmp_path):
    path = tmp_path / "scene.mp4"
    scene = scene_video(path, seconds=2.0, faststart=True)  # the index first: a cut file plays
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    source = VideoFrameSource(path, georeference=MPP)
    frames = list(source)
    assert 0 < len(frames) < len(scene)
    assert "truncated" in source.report.damage


def test_an_mp4_cut_before_its_index_is_a_clear_error(tmp_path):
    path = tmp_path / "scene.mp4"
    scene_video(path, seconds=1.0)  # index (moov) at the end, as cameras write it
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(SourceError, match="not a readable video"):
        VideoFrameSource(path, georeference=MPP)


def test_not_a_video_and_no_video_stream_are_clear_errors(tmp_path):
    text = tmp_path / "notes.mp4"
    text.write_text("not a video\n")
    with pytest.raises(SourceError, match="not a readable video"):
        VideoFrameSource(text, georeference=MPP)
    with pytest.raises(SourceError, match="no such video file"):
        VideoFrameSource(tmp_path / "missing.mp4", georeference=MPP)


def test_a_video_file_in_an_unknown_codec_is_a_clear_error(tmp_path, capsys):
    """An MP4 whose sample entry names a codec no FFmpeg knows ('zzzz' in place of 'avc1')."""
    path = tmp_path / "odd.mp4"
    scene_video(path, seconds=0.5)
    data = bytearray(path.read_bytes())
    entry = data.index(b"avc1", data.index(b"stsd"))  # the track's one sample description
    data[entry : entry + 4] = b"zzzz"
    path.write_bytes(bytes(data))
    with pytest.raises(SourceError, match="its video codec is unknown to this FFmpeg build"):
        VideoFrameSource(path, georeference=MPP)
    assert main(["replay", str(path), "--metres-per-pixel", "0.25", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        f"uavgcs replay: error: {path}: its video codec is unknown to this FFmpeg build"
    ]


def test_a_video_without_a_scale_refuses_to_plan(tmp_path):
    path = tmp_path / "scene.mp4"
    scene_video(path, seconds=0.5)
    with pytest.raises(ConfigError, match="no georeference, so no plan can be made"):
        open_source(str(path))
    fixed = open_source(str(path), georef=GeorefOptions(metres_per_pixel=0.25))
    frame = next(iter(fixed))
    assert frame.georef.metres_per_pixel == pytest.approx(0.25)
    assert fixed.georef_source.startswith("fixed scale 0.25")


def test_console_feed_opens_and_seeks_a_video(tmp_path):
    path = tmp_path / "scene.mp4"
    scene_video(path, seconds=2.0)
    feed = open_feed(str(path), georef=GeorefOptions(metres_per_pixel=0.25))
    assert feed.next_frame().timestamp == 0.0
    feed.seek(1.5)
    assert feed.next_frame().timestamp == pytest.approx(1.5, abs=1e-6)


def test_replay_cli_runs_the_engine_over_a_video(tmp_path, capsys):
    path = tmp_path / "scene.mp4"
    scene = scene_video(path, seconds=2.0)
    first = scene.frame(0)
    boxes = [list(t.box.as_tuple()) for t in first.truth if t.in_frame][:3]
    targets = tmp_path / "targets.json"
    targets.write_text(json.dumps(boxes))
    summary = tmp_path / "run.json"
    argv = ["replay", str(path), "--targets", str(targets), "--metres-per-pixel", "0.25"]
    assert main([*argv, "--json", str(summary), "--no-progress"]) == 1  # 2 s: not complete
    body = json.loads(summary.read_text())
    assert body["frames"] == len(scene)
    assert body["targets_total"] == 3
    assert body["georeference"].startswith("fixed scale")
    assert main(["replay", str(path), "--targets", str(targets)]) == 2
    assert "no georeference" in capsys.readouterr().err
