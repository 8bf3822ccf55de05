"""Bad recordings: each one a clear message or a handled case, never a traceback."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from mcap_recordings import EPOCH_NS, foxglove_recording, mcap_writer, small_scene
from shared_data import shared_path

from gcs.cli import main
from pipeline.errors import SourceError
from replay.mcap_info import inspect_mcap
from replay.mcap_source import REORDER_MESSAGES, McapFrameSource
from replay.mcap_writer import MissionRecorder


@pytest.fixture(scope="module")
def chunked(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    """30 synthetic frames in chunks of ~16 KB, so damage hits some chunks and not others."""
    path = tmp_path_factory.mktemp("bad") / "chunked.mcap"
    frames = list(small_scene(frames=30))
    with MissionRecorder(path, {"seed": 3}, chunk_size=16384) as recorder:
        for frame in frames:
            recorder.write_frame(frame)
    return path, frames


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    path.write_bytes(b"")
    with pytest.raises(SourceError, match=r"is empty \(0 bytes\)"):
        McapFrameSource(path)


def test_non_mcap_file(tmp_path: Path) -> None:
    path = tmp_path / "notes.mcap"
    path.write_text("these are not the bytes you are looking for\n")
    with pytest.raises(SourceError, match=r"is not an MCAP file \(it starts with b'these ar'\)"):
        McapFrameSource(path)
    with pytest.raises(SourceError, match="no such file"):
        McapFrameSource(tmp_path / "missing.mcap")
    with pytest.raises(SourceError, match="is a directory"):
        McapFrameSource(tmp_path)


def test_valid_file_without_messages(tmp_path: Path) -> None:
    path = tmp_path / "nothing.mcap"
    mcap_writer(path).finish()
    with pytest.raises(SourceError, match="has no channels, so no image topic"):
        McapFrameSource(path)


def test_no_image_channel_lists_what_is_there(tmp_path: Path) -> None:
    path = tmp_path / "json.mcap"
    writer = mcap_writer(path)
    ch = writer.register_channel(
        "/battery", "json", writer.register_schema("foxglove.Battery", "jsonschema", b"{}")
    )
    writer.add_message(ch, log_time=EPOCH_NS, data=b'{"voltage": 12}', publish_time=0)
    writer.finish()
    with pytest.raises(SourceError, match=r"no image topic; its channels: /battery "):
        McapFrameSource(path)
    with pytest.raises(SourceError, match=r"carries foxglove\.Battery, which is not an image"):
        McapFrameSource(path, topic="/battery")


def test_image_schema_in_an_unknown_message_encoding(tmp_path: Path) -> None:
    path = tmp_path / "ros1.mcap"
    writer = mcap_writer(path)
    schema = writer.register_schema("sensor_msgs/msg/Image", "ros1msg", b"uint32 height")
    writer.register_channel("/cam", "ros1", schema)
    writer.finish()
    with pytest.raises(SourceError, match="no image topic"):
        McapFrameSource(path)
    with pytest.raises(SourceError, match=r"message encoding 'ros1' is unknown"):
        McapFrameSource(path, topic="/cam")


def test_unknown_raw_pixel_encoding(tmp_path: Path) -> None:
    path = tmp_path / "yuv.mcap"
    foxglove_recording(path, kind="raw", raw_encoding="yuv422")
    with pytest.raises(SourceError, match=r"raw image encoding 'yuv422' is not supported"):
        list(McapFrameSource(path))


def test_undecodable_images_are_skipped_and_counted(tmp_path: Path) -> None:
    path = tmp_path / "garbled.mcap"
    images = foxglove_recording(path, frames=6, payloads={1: b"\x0a\x03abc", 4: b"\xff" * 9})
    source = McapFrameSource(path)
    frames = list(source)
    assert [f.timestamp for f in frames] == pytest.approx([0.0, 0.2, 0.3, 0.5])
    np.testing.assert_array_equal(frames[1].image, images[2])
    assert source.report.undecodable == source.report.frames_skipped == 2
    assert "2 frame(s) did not decode and were skipped" in source.report.notes


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.95])
def test_truncated_file_replays_what_precedes_the_break(tmp_path: Path, chunked, keep) -> None:
    path, frames = chunked
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * keep)])
    source = McapFrameSource(cut)
    got = list(source)
    assert 0 < len(got) < len(frames)
    for g, want in zip(got, frames, strict=False):  # the frames before the break, intact
        assert g.timestamp == pytest.approx(want.timestamp)
        assert g.truth == want.truth
    damage = source.report.damage
    assert damage is not None
    assert "the file ends mid-record (truncated) at byte" in damage
    assert f"of {len(data[: int(len(data) * keep)]):,}" in damage
    assert f"after t={got[-1].timestamp:.3f} s" in damage or "after t=" in damage


def test_truncated_inside_the_first_chunk_says_so(tmp_path: Path, chunked) -> None:
    path, _ = chunked
    cut = tmp_path / "stub.mcap"
    cut.write_bytes(path.read_bytes()[:2000])
    with pytest.raises(SourceError, match=r"no channels.*damaged: the file ends mid-record"):
        McapFrameSource(cut)


def _flip(data: bytes, at: int) -> bytes:
    b = bytearray(data)
    b[at] ^= 0xFF
    return bytes(b)


@pytest.mark.parametrize("indexed", [True, False])
def test_corrupt_chunk_is_skipped_and_reported(tmp_path: Path, indexed: bool) -> None:
    clean, bad = tmp_path / "clean.mcap", tmp_path / "bad.mcap"
    foxglove_recording(clean, frames=20, compressed=False, indexed=indexed)
    bad.write_bytes(_flip(clean.read_bytes(), len(clean.read_bytes()) // 2))
    source = McapFrameSource(bad)
    got = list(source)
    (chunk,) = source.report.corrupt_chunks
    lost = {i for i in range(20) if chunk.start_ns <= EPOCH_NS + i * 100_000_000 <= chunk.end_ns}
    assert 0 < len(lost) < 20
    assert [round(f.timestamp * 10) for f in got] == [i for i in range(20) if i not in lost]
    assert any("fails its CRC check" in n and "was skipped" in n for n in source.report.notes)
    assert source.report.damage is None
    # the profiler finds it too when asked to validate
    assert inspect_mcap(bad, validate=True).corrupt_chunks[0].offset == chunk.offset


def test_out_of_order_timestamps_come_out_sorted(tmp_path: Path) -> None:
    order = [0, 2, 1, 3, 5, 4, 7, 6, 8, 9]
    times = [EPOCH_NS + k * 100_000_000 for k in order]
    for indexed in (True, False):
        path = tmp_path / f"shuffled-{indexed}.mcap"
        images = foxglove_recording(path, times_ns=times, indexed=indexed)
        source = McapFrameSource(path)
        frames = list(source)
        assert [round(f.timestamp * 10) for f in frames] == list(range(10))
        for frame, k in zip(frames, range(10), strict=True):  # each image went with its time
            np.testing.assert_array_equal(frame.image, images[order.index(k)])
        assert source.report.out_of_order == 0


def test_a_message_later_than_the_reorder_window_is_dropped_and_counted(tmp_path: Path) -> None:
    n = REORDER_MESSAGES + 10
    times = [EPOCH_NS + (k + 1) * 10_000_000 for k in range(n)] + [EPOCH_NS]  # last one is oldest
    path = tmp_path / "late.mcap"
    foxglove_recording(path, times_ns=times, indexed=False)
    source = McapFrameSource(path)
    frames = list(source)
    assert len(frames) == n
    assert all(a.timestamp < b.timestamp for a, b in itertools.pairwise(frames))
    assert source.report.out_of_order == 1
    assert any("out of log-time order and were dropped" in note for note in source.report.notes)


@pytest.mark.parametrize(
    ("content", "expect"),
    [(b"", "is empty"), (b"PK\x03\x04zipfile", "is not an MCAP file")],
)
def test_cli_reports_bad_files_in_one_line(tmp_path: Path, capsys, content, expect) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err
    assert expect in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_cli_info_on_a_truncated_file_shows_what_it_has_and_fails(tmp_path, chunked, capsys):
    path, _ = chunked
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert main(["info", str(cut)]) == 2
    out = capsys.readouterr().out
    assert "/camera/image" in out
    assert "damaged: the file ends mid-record (truncated)" in out


def test_shared_stream_only_ros2_file_skips_its_undecodable_png() -> None:
    source = McapFrameSource(
        shared_path("mcap", "other", "ros2_compressed_image_1x1_no_index.mcap")
    )
    frames = list(source)
    assert source.topic == "/camera/image"
    assert source.info.indexed is False
    # three 1x1 PNGs, one of which libpng rejects: two frames and one counted skip
    assert [f.image.shape for f in frames] == [(1, 1, 3)] * 2
    assert source.report.undecodable == 1
    assert source.report.frames == 2
