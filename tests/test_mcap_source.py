"""The MCAP frame source: image schemas and encodings, topic choice, seek, georeference."""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np
import pytest
from mcap_recordings import (
    EPOCH_NS,
    foxglove_recording,
    mcap_writer,
    pattern_image,
    png,
    ros2_recording,
    small_scene,
)

from pipeline.errors import ConfigError, SourceError
from pipeline.types import HomePoint
from replay.mcap_source import McapFrameSource
from replay.mcap_writer import record_frames


@pytest.fixture(scope="module")
def drifting(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    """A synthetic recording whose camera drifts, so every frame has its own georeference."""
    path = tmp_path_factory.mktemp("mcap") / "drift.mcap"
    scene = small_scene(frames=15, drift=(30.0, -12.0))
    record_frames(scene, path, {"scenario": "paper-multi", "seed": 3})
    return path, list(scene)


def test_synthetic_recording_round_trips_time_truth_and_georeference(drifting) -> None:
    path, truth_frames = drifting
    source = McapFrameSource(path)
    frames = list(source)
    assert source.topic == "/camera/image"
    assert source.georef_source == "recording"
    assert len(frames) == len(truth_frames) == source.frame_count == 15
    for got, want in zip(frames, truth_frames, strict=True):
        assert got.index == want.index
        assert got.timestamp == pytest.approx(want.timestamp, abs=1e-9)
        assert got.truth == want.truth
        np.testing.assert_array_equal(got.georef.pixel_to_ground, want.georef.pixel_to_ground)
        assert got.georef.home == want.georef.home
        assert got.image.shape == want.image.shape
        assert got.image.dtype == np.uint8
        # JPEG at the recorder's quality 80: close to the rendered frame, not equal
        assert np.abs(got.image.astype(int) - want.image).mean() < 6.0
    assert source.report.frames == 15
    assert not source.report.notes


@pytest.mark.parametrize("encoding", ["protobuf", "json"])
@pytest.mark.parametrize(
    ("kind", "raw_encoding"),
    [("compressed", "bgr8"), ("raw", "bgr8"), ("raw", "rgb8"), ("raw", "mono8")],
)
def test_foxglove_images_decode_to_the_pixels_written(
    tmp_path: Path, kind: str, encoding: str, raw_encoding: str
) -> None:
    path = tmp_path / "fox.mcap"
    images = foxglove_recording(path, kind=kind, encoding=encoding, raw_encoding=raw_encoding)
    frames = list(McapFrameSource(path))
    assert len(frames) == len(images)
    for frame, img in zip(frames, images, strict=True):
        want = np.repeat(img[:, :, :1], 3, axis=2) if raw_encoding == "mono8" else img
        np.testing.assert_array_equal(frame.image, want)
    assert [f.timestamp for f in frames] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])


@pytest.mark.parametrize("kind", ["compressed", "raw"])
@pytest.mark.parametrize("schema_text", [True, False])
def test_ros2_images_decode_even_with_an_empty_schema(
    tmp_path: Path, kind: str, schema_text: bool
) -> None:
    path = tmp_path / "ros.mcap"
    images = ros2_recording(path, kind=kind, schema_text=schema_text)
    frames = list(McapFrameSource(path))
    assert len(frames) == len(images)
    for frame, img in zip(frames, images, strict=True):
        np.testing.assert_array_equal(frame.image, img)
    assert frames[1].timestamp == pytest.approx(0.05)


def test_unindexed_file_reads_the_same_frames(tmp_path: Path) -> None:
    indexed, stream = tmp_path / "i.mcap", tmp_path / "s.mcap"
    foxglove_recording(indexed, frames=8)
    foxglove_recording(stream, frames=8, indexed=False)
    a, b = list(McapFrameSource(indexed)), list(McapFrameSource(stream))
    assert [f.timestamp for f in a] == [f.timestamp for f in b]
    for fa, fb in zip(a, b, strict=True):
        np.testing.assert_array_equal(fa.image, fb.image)
    assert McapFrameSource(stream).info.indexed is False


def test_the_only_image_topic_is_chosen_else_the_choice_is_asked(tmp_path: Path) -> None:
    path = tmp_path / "two.mcap"
    writer = mcap_writer(path)
    schema = writer.register_schema("foxglove.CompressedImage", "jsonschema", b"{}")
    for topic in ("/left", "/right"):
        writer.register_channel(topic, "json", schema)
    writer.finish()
    with pytest.raises(SourceError, match=r"several image topics \(/left, /right\).*--topic"):
        McapFrameSource(path)
    assert McapFrameSource(path, topic="/right").topic == "/right"
    with pytest.raises(SourceError, match=r"no topic /front; its topics: /left .*, /right"):
        McapFrameSource(path, topic="/front")


@pytest.mark.parametrize("indexed", [True, False])
def test_seek_starts_at_the_time_with_the_georeference_then_in_force(
    tmp_path: Path, drifting, indexed: bool
) -> None:
    path, truth_frames = drifting
    if not indexed:  # the same recording without its index
        path = _strip_index(path, tmp_path / "stream.mcap")
    source = McapFrameSource(path, start=0.2)
    frames = list(source)
    first = next(f for f in truth_frames if f.timestamp >= 0.2 - 1e-9)
    assert frames[0].timestamp == pytest.approx(first.timestamp)
    assert len(frames) == len(truth_frames) - first.index
    np.testing.assert_array_equal(frames[0].georef.pixel_to_ground, first.georef.pixel_to_ground)
    assert frames[0].truth == first.truth
    source.seek(0.0)
    assert len(list(source)) == len(truth_frames)
    with pytest.raises(ConfigError, match="past the end"):
        source.seek(60.0)
    with pytest.raises(ConfigError, match="0 or more"):
        source.seek(-1.0)


def _strip_index(src: Path, dst: Path) -> Path:
    from mcap.reader import make_reader

    with src.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        writer = mcap_writer(dst, indexed=False)
        ids = {}
        for ch in summary.channels.values():
            sc = summary.schemas[ch.schema_id]
            ids[ch.id] = writer.register_channel(
                ch.topic, ch.message_encoding, writer.register_schema(sc.name, sc.encoding, sc.data)
            )
        for _, ch, msg in reader.iter_messages():
            writer.add_message(ids[ch.id], log_time=msg.log_time, data=msg.data, publish_time=0)
        writer.finish()
    return dst


def test_georeference_falls_back_to_options_then_to_one_metre_per_pixel(tmp_path: Path) -> None:
    path = tmp_path / "nogeo.mcap"
    foxglove_recording(path, frames=2)
    home = HomePoint(10.0, 20.0, 5.0)
    source = McapFrameSource(path, metres_per_pixel=0.5, home=home)
    frame = next(iter(source))
    assert source.georef_source == "options"
    assert frame.georef.metres_per_pixel == pytest.approx(0.5)
    assert frame.georef.home == home
    h, w = frame.image.shape[:2]
    np.testing.assert_allclose(frame.georef.to_ground(np.array([w / 2, h / 2])), [0.0, 0.0])
    assert not source.report.notes

    default = McapFrameSource(path)
    frame = next(iter(default))
    assert frame.georef.metres_per_pixel == pytest.approx(1.0)
    assert any("assuming 1 m per pixel" in n for n in default.report.notes)
    with pytest.raises(ConfigError, match="metres per pixel"):
        McapFrameSource(path, metres_per_pixel=-1.0)


def test_recording_georeference_wins_over_options_with_a_note(drifting) -> None:
    path, truth_frames = drifting
    source = McapFrameSource(path, metres_per_pixel=3.0)
    frame = next(iter(source))
    np.testing.assert_array_equal(
        frame.georef.pixel_to_ground, truth_frames[0].georef.pixel_to_ground
    )
    assert any("metres per pixel is ignored" in n for n in source.report.notes)


def test_frames_are_stamped_from_the_first_message_of_any_channel(tmp_path: Path) -> None:
    path = tmp_path / "late.mcap"
    writer = mcap_writer(path)
    log = writer.register_channel(
        "/log", "json", writer.register_schema("Log", "jsonschema", b"{}")
    )
    cam = writer.register_channel(
        "/cam", "json", writer.register_schema("foxglove.CompressedImage", "jsonschema", b"{}")
    )
    writer.add_message(log, log_time=EPOCH_NS, data=b"{}", publish_time=0)
    for k in (5, 6):
        t = EPOCH_NS + k * 100_000_000
        data = f'{{"format":"png","data":"{base64.b64encode(png(pattern_image(k))).decode()}"}}'
        writer.add_message(cam, log_time=t, data=data.encode(), publish_time=t)
    writer.finish()
    for indexed_path in (path, _strip_index(path, tmp_path / "late-stream.mcap")):
        frames = list(McapFrameSource(indexed_path))
        assert [f.timestamp for f in frames] == pytest.approx([0.5, 0.6])
