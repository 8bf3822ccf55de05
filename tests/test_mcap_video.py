"""foxglove.CompressedVideo in MCAP: write, read back frame-exactly, seek, bad channels, info."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
from mcap.writer import Writer
from mcap_protobuf.schema import register_schema

from gcs.cli import main
from replay.mcap_info import inspect_mcap
from replay.mcap_source import McapFrameSource
from replay.mcap_video import is_keyframe
from replay.mcap_writer import record_frames
from replay.video_encode import AccessUnitEncoder, iter_units
from tests.video_fixtures import scene


@pytest.mark.parametrize("codec", ["h264", "h265"])
def test_compressed_video_round_trips_frame_exactly(tmp_path, codec):
    s = scene(2.0)
    path = tmp_path / f"{codec}.mcap"
    record_frames(s, path, {"scenario": s.spec.name}, video=codec)
    jpeg = tmp_path / "jpeg.mcap"
    record_frames(s, jpeg, {"scenario": s.spec.name})
    assert path.stat().st_size * 5 < jpeg.stat().st_size  # the point of recording video
    source = McapFrameSource(path)
    frames = list(source)
    assert len(frames) == len(s)
    assert [f.timestamp for f in frames] == pytest.approx(list(s.times), abs=1e-9)
    assert [f.index for f in frames] == list(range(len(s)))
    for got, k in ((frames[k], k) for k in (0, 29, 59)):
        want = s.frame(k)
        assert np.abs(got.image.astype(np.int16) - want.image).mean() < 6.0
        assert got.truth == want.truth  # the truth logged with the frame stays with it
        assert np.allclose(got.georef.pixel_to_ground, want.georef.pixel_to_ground)
    assert source.report.frames_skipped == 0
    assert source.report.notes == []


def test_seek_in_video_decodes_from_the_keyframe_before(tmp_path):
    s = scene(2.0)
    path = tmp_path / "v.mcap"
    record_frames(s, path, {}, video="h264")  # a keyframe every 30 frames: 0 and 1 s
    source = McapFrameSource(path, start=1.5)
    frames = list(source)
    assert frames[0].timestamp == pytest.approx(1.5)
    assert len(frames) == len(s) - 45
    assert np.abs(frames[0].image.astype(np.int16) - s.frame(45).image).mean() < 6.0


def _write_units(path, units, fmt="h264", topic="/camera/video"):
    """A CompressedVideo channel written by hand, as another tool would."""
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start()
        schema = register_schema(writer, CompressedVideo)
        channel = writer.register_channel(topic, "protobuf", schema)
        for k, unit in enumerate(units):
            ns = round(unit.timestamp * 1e9)
            msg = CompressedVideo(frame_id="cam", data=unit.data, format=fmt)
            msg.timestamp.FromNanoseconds(ns)
            writer.add_message(channel, log_time=ns, publish_time=ns, data=msg.SerializeToString(),
                               sequence=k)  # fmt: skip
        writer.finish()


def test_a_channel_whose_first_frames_are_not_keyframes_starts_at_the_first(tmp_path):
    units = list(iter_units(AccessUnitEncoder("h264", keyframe_interval=20), scene(2.0)))
    assert [is_keyframe(u.data, "h264") for u in units] == [u.keyframe for u in units]
    path = tmp_path / "cut.mcap"
    _write_units(path, units[5:])  # a recording that began mid-GOP
    source = McapFrameSource(path, metres_per_pixel=0.25)
    frames = list(source)
    assert len(frames) == len(units) - 20  # from the keyframe at frame 20 on
    assert frames[0].timestamp == pytest.approx(units[20].timestamp - units[5].timestamp)
    assert source.report.frames_before_keyframe == 15
    notes = source.report.notes
    assert any("15 frame(s) before the first keyframe were skipped" in n for n in notes)


def test_an_unknown_codec_and_no_keyframe_at_all_are_said(tmp_path):
    units = list(iter_units(AccessUnitEncoder("h264"), scene(0.5)))
    vp9 = tmp_path / "vp9.mcap"
    _write_units(vp9, units, fmt="vp9")
    source = McapFrameSource(vp9, metres_per_pixel=0.25)
    assert list(source) == []
    assert any("in video format 'vp9' were skipped (supported: h264, h265)" in n
               for n in source.report.notes)  # fmt: skip
    nokey = tmp_path / "nokey.mcap"
    _write_units(nokey, units[1:])
    source = McapFrameSource(nokey, metres_per_pixel=0.25)
    assert list(source) == []
    assert any("no keyframe, so nothing could be decoded" in n for n in source.report.notes)


def test_info_says_the_channel_is_video_and_its_codec(tmp_path, capsys):
    path = tmp_path / "v.mcap"
    record_frames(scene(0.5), path, {}, video="h265")
    (channel,) = [c for c in inspect_mcap(path).channels if c.video]
    assert (channel.schema_name, channel.codec) == ("foxglove.CompressedVideo", "h265")
    assert inspect_mcap(path, validate=True).channels[-1].codec == "h265"  # the scan path too
    assert main(["info", str(path)]) == 0
    assert "yes (h265)" in capsys.readouterr().out


def test_record_sequence_and_replay_write_video(tmp_path):
    seq = tmp_path / "seq"
    (seq / "img").mkdir(parents=True)
    s = scene(1.0)
    lines = []
    for k in range(20):
        frame = s.frame(k)
        cv2.imwrite(str(seq / "img" / f"{k + 1:06d}.jpg"), frame.image)
        lines.append(",".join(f"{v:.1f}" for v in frame.truth[0].box.as_tuple()))
    (seq / "groundtruth_rect.txt").write_text("\n".join(lines) + "\n")
    rec = tmp_path / "seq.mcap"
    argv = ["record-sequence", str(seq), "--out", str(rec), "--video", "h264", "--fps", "10"]
    assert main([*argv, "--metres-per-pixel", "0.25"]) == 0
    frames = list(McapFrameSource(rec))
    assert len(frames) == 20
    assert frames[-1].timestamp == pytest.approx(1.9)
    out, summary = tmp_path / "run.mcap", tmp_path / "run.json"
    argv = ["replay", str(rec), "--out", str(out), "--video", "h264", "--json", str(summary)]
    assert main([*argv, "--no-progress"]) == 1  # two seconds of video: not complete
    assert json.loads(summary.read_text())["frames"] == 20
    (video,) = [c for c in inspect_mcap(out).channels if c.video]
    assert (video.codec, video.message_count) == ("h264", 20)


def test_json_encoded_compressed_video_replays(tmp_path):
    """CompressedVideo in JSON (data as base64), as Foxglove's JSON schemas write it."""
    import base64

    units = list(iter_units(AccessUnitEncoder("h264", keyframe_interval=10), scene(0.5)))
    path = tmp_path / "json.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema("foxglove.CompressedVideo", "jsonschema", b"{}")
        channel = writer.register_channel("/cam", "json", schema)
        for unit in units:
            ns = round(unit.timestamp * 1e9)
            body = {"frame_id": "cam", "format": "h264",
                    "data": base64.b64encode(unit.data).decode()}  # fmt: skip
            writer.add_message(channel, log_time=ns, publish_time=ns,
                               data=json.dumps(body).encode())  # fmt: skip
        writer.finish()
    frames = list(McapFrameSource(path, metres_per_pixel=0.25))
    assert len(frames) == len(units) == 15
    assert inspect_mcap(path).channels[0].codec == "h264"
