"""`uavgcs info`: the profile of the project's recordings and of files other tools wrote."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap_recordings import foxglove_recording, small_scene
from shared_data import shared_files, shared_path

from gcs.cli import main
from replay.mcap_info import inspect_mcap
from replay.mcap_writer import record_frames, software_version


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("info") / "synth.mcap"
    record_frames(small_scene(frames=6), path, {"scenario": "paper-multi", "seed": 3})
    return path


def test_profile_of_a_synthetic_recording(recording: Path) -> None:
    info = inspect_mcap(recording)
    assert info.indexed
    assert info.library == f"uavgcs/{software_version()}"
    assert info.compression == ("zstd",)
    assert info.duration_s == pytest.approx(5 / 30)
    counts = {c.topic: (c.schema_name, c.message_count, c.video) for c in info.channels}
    assert counts == {
        "/uavgcs/georeference": ("uavgcs.Georeference", 1, False),
        "/uavgcs/truth": ("uavgcs.Truth", 6, False),
        "/camera/image": ("foxglove.CompressedImage", 6, True),
    }
    assert info.message_count == 13
    assert info.video_topics == ["/camera/image"]
    assert info.metadata["uavgcs"]["seed"] == "3"
    assert not info.damaged
    # a full validating scan agrees with the summary
    scanned = inspect_mcap(recording, validate=True)
    assert scanned.channels == info.channels
    assert (scanned.start_ns, scanned.end_ns) == (info.start_ns, info.end_ns)
    assert scanned.metadata == info.metadata


def test_unindexed_file_is_profiled_by_a_scan(tmp_path: Path) -> None:
    path = tmp_path / "stream.mcap"
    foxglove_recording(path, frames=7, indexed=False)
    info = inspect_mcap(path)
    assert not info.indexed
    assert [(c.topic, c.message_count, c.video) for c in info.channels] == [("/cam", 7, True)]
    assert info.duration_s == pytest.approx(0.6)


def test_cli_prints_the_table_and_writes_json(recording: Path, tmp_path: Path, capsys) -> None:
    out_json = tmp_path / "info.json"
    assert main(["info", str(recording), "--json", str(out_json)]) == 0
    out = capsys.readouterr().out
    assert "foxglove.CompressedImage (protobuf)" in out
    assert "/camera/image" in out
    assert "duration: 0.167 s" in out
    body = json.loads(out_json.read_text())
    assert body["video_topics"] == ["/camera/image"]
    assert body["message_count"] == 13
    assert body["channels"][2]["video"] is True


@pytest.mark.parametrize("path", shared_files("mcap", "**/*.mcap"), ids=lambda p: p.name)
def test_files_from_other_tools_are_read_without_error(path: Path, capsys) -> None:
    assert main(["info", str(path)]) == 0, capsys.readouterr().err
    assert main(["info", "--validate", str(path)]) == 0, capsys.readouterr().err
    info = inspect_mcap(path)
    assert not info.damaged
    assert sum(c.message_count for c in info.channels) == info.message_count


def test_shared_files_profiles() -> None:
    by_name = {p.name: inspect_mcap(p) for p in shared_path("mcap").rglob("*.mcap")}
    tutorial = by_name["rosconesp24_tutorial.mcap"]
    assert {c.topic: c.message_count for c in tutorial.channels} == {
        "battery": 51,
        "speed": 51,
        "location": 51,
    }
    assert by_name["empty.mcap"].message_count == 0
    no_index = by_name["ros2_compressed_image_1x1_no_index.mcap"]
    assert not no_index.indexed
    assert no_index.video_topics == ["/camera/image"]
    assert by_name["lichtblick_channel_id0.mcap"].channels[0].id == 0
    wrong = by_name["rosbag2_tests__resources__mcap__wrong_rmw_test__wrong_rmw_test_0.mcap"]
    assert {c.message_encoding for c in wrong.channels} == {"wrong_format"}
    assert all(p.profile == "ros2" for n, p in by_name.items() if n.startswith("rosbag2"))
