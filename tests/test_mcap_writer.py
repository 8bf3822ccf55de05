"""The mission recorder: Foxglove schemas, JSON channels, metadata, CRCs, determinism."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory
from mcap_recordings import full_mission, small_scene

from pipeline.errors import ConfigError, GcsError
from pipeline.types import Telemetry
from replay.mcap_channels import JSON_SCHEMAS
from replay.mcap_writer import MissionRecorder, record_frames, software_version


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "mission.mcap"
    full_mission(path)
    return path


def _decoded(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    protobuf = DecoderFactory()
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f, validate_crcs=True).iter_messages():
            if channel.message_encoding == "json":
                value = json.loads(message.data)
            else:
                value = protobuf.decoder_for("protobuf", schema)(message.data)
            out.setdefault(channel.topic, []).append((schema.name, message.log_time, value))
    return out


def test_channels_use_foxglove_schemas_and_json_schemas(mission: Path) -> None:
    with mission.open("rb") as f:
        summary = make_reader(f).get_summary()
    kinds = {
        ch.topic: (summary.schemas[ch.schema_id].name, summary.schemas[ch.schema_id].encoding)
        for ch in summary.channels.values()
    }
    assert kinds["/camera/image"] == ("foxglove.CompressedImage", "protobuf")
    assert kinds["/camera/annotations"] == ("foxglove.ImageAnnotations", "protobuf")
    assert kinds["/scene"] == ("foxglove.SceneUpdate", "protobuf")
    assert kinds["/tf"] == ("foxglove.FrameTransform", "protobuf")
    assert kinds["/map/target-1"] == ("foxglove.LocationFix", "protobuf")
    assert kinds["/map/drone"] == ("foxglove.LocationFix", "protobuf")
    for topic in ("plan", "events", "telemetry", "truth", "georeference"):
        assert kinds[f"/uavgcs/{topic}"] == (
            JSON_SCHEMAS[f"/uavgcs/{topic}"]["title"],
            "jsonschema",
        )
    # each JSON schema is stored as the JSON document itself
    schema = next(s for s in summary.schemas.values() if s.name == "uavgcs.Telemetry")
    assert json.loads(schema.data)["properties"]["lat_deg"] == {"type": ["number", "null"]}


def test_messages_decode_to_what_was_written(mission: Path) -> None:
    got = _decoded(mission)
    scene = list(small_scene(frames=4))
    assert len(got["/camera/image"]) == 4
    _, log_time, image = got["/camera/image"][1]
    assert log_time == round(scene[1].timestamp * 1e9)
    assert image.format == "jpeg"
    assert image.data[:2] == b"\xff\xd8"
    assert image.timestamp.ToNanoseconds() == log_time

    _, _, ann = got["/camera/annotations"][0]
    boxes = [tt.box for tt in scene[0].truth]
    assert len(ann.points) == len(boxes) + 1  # a loop per box, then the polyline
    first = ann.points[0]
    assert [(p.x, p.y) for p in first.points] == pytest.approx(
        [
            (boxes[0].x, boxes[0].y),
            (boxes[0].x + boxes[0].w, boxes[0].y),
            (boxes[0].x + boxes[0].w, boxes[0].y + boxes[0].h),
            (boxes[0].x, boxes[0].y + boxes[0].h),
        ]
    )
    assert [t.text for t in ann.texts] == [str(tt.target_id) for tt in scene[0].truth]
    assert (ann.circles[0].position.x, ann.circles[0].position.y) == (5.0, 6.0)

    _, _, scene_update = got["/scene"][0]
    ids = [e.id for e in scene_update.entities]
    assert ids[0] == "drone"
    assert ids[-1] == "plan"
    assert len(ids) == 2 + len(scene[0].truth)
    assert scene_update.deletions[0].type == 1  # ALL: each update replaces the scene
    _, _, tf = got["/tf"][0]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("local", "drone")
    assert (tf.translation.x, tf.translation.y, tf.translation.z) == (1.0, 2.0, 30.0)

    _, _, fix = got["/map/target-1"][0]
    home = scene[0].georef.home
    assert fix.latitude > home.lat_deg  # 50 m north
    assert fix.longitude > home.lon_deg  # 100 m east

    _, _, telemetry = got["/uavgcs/telemetry"][0]
    assert telemetry["position"] == [1.0, 2.0]
    assert telemetry["armed"] is False
    assert got["/uavgcs/plan"][0][2] == {"order": [0, 2, 1, 0], "length_m": 12.5}
    assert len(got["/uavgcs/georeference"]) == 1  # a still camera: written once


def test_metadata_records_version_scenario_seed_and_config(mission: Path) -> None:
    with mission.open("rb") as f:
        (record,) = list(make_reader(f).iter_metadata())
    assert record.name == "uavgcs"
    assert record.metadata["version"] == software_version()
    assert record.metadata["scenario"] == "paper-multi"
    assert record.metadata["seed"] == "3"
    assert json.loads(record.metadata["config"]) == {"ants": 20}


def test_file_passes_the_crc_validating_stream_reader(mission: Path) -> None:
    with mission.open("rb") as f:
        records = list(NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False))
    assert len(records) == sum(1 for topic in _decoded(mission).values() for _ in topic)


def test_same_input_gives_byte_identical_files(tmp_path: Path, mission: Path) -> None:
    again = tmp_path / "again.mcap"
    full_mission(again)
    assert again.read_bytes() == mission.read_bytes()


def test_file_is_finished_when_the_body_raises(tmp_path: Path) -> None:
    """...under its partial name: an earlier complete recording at the path stays as it was."""
    path = tmp_path / "crash.mcap"
    path.write_bytes(b"an earlier recording")
    frames = list(small_scene(frames=3))

    def crash() -> MissionRecorder:
        with MissionRecorder(path) as recorder:
            recorder.write_frame(frames[0])
            recorder.write_frame(frames[1])
            raise RuntimeError("engine failed")

    with pytest.raises(RuntimeError, match="engine failed"):
        crash()
    assert path.read_bytes() == b"an earlier recording"
    with (tmp_path / "crash.partial.mcap").open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        topics = [ch.topic for _, ch, _ in reader.iter_messages()]
    assert topics.count("/camera/image") == 2
    recorder = MissionRecorder(tmp_path / "closed.mcap")
    recorder.close()
    with pytest.raises(GcsError, match="already closed"):
        recorder.write_json("events", 0.0, {"kind": "late"})


def test_bad_calls_are_clear_errors(tmp_path: Path) -> None:
    with MissionRecorder(tmp_path / "x.mcap", start_ns=1_000_000_000) as r:
        r.write_json("events", -0.5, {"kind": "fine: after the start"})
        with pytest.raises(ConfigError, match="before the recording's start"):
            r.write_json("events", -2.0, {"kind": "too early"})
        with pytest.raises(ConfigError, match="before the recording's start"):
            r.write_json("events", math.nan, {"kind": "nan"})
        r.write_location(0.0, "drone", 47.0, 8.0)
        with pytest.raises(ConfigError, match=r"carries foxglove\.LocationFix, not uavgcs"):
            r.write_json("/map/drone", 0.0, {})
        with pytest.raises(ConfigError, match="not finite"):
            r.write_location(0.0, "drone", math.nan, 8.0)
    with pytest.raises(GcsError, match="cannot write"):
        MissionRecorder(tmp_path / "no" / "such" / "dir.mcap")
    with pytest.raises(ConfigError, match="JPEG quality"):
        MissionRecorder(tmp_path / "q.mcap", jpeg_quality=0)


def test_telemetry_without_gps_is_json_only_with_nulls(tmp_path: Path) -> None:
    path = tmp_path / "tel.mcap"
    with MissionRecorder(path) as r:
        r.write_telemetry(Telemetry(time=1.0, position=(3.0, 4.0)))  # lat/lon are NaN
    got = _decoded(path)
    assert "/map/drone" not in got
    assert got["/uavgcs/telemetry"][0][2]["lat_deg"] is None


def test_record_frames_counts_and_keeps_truth(tmp_path: Path) -> None:
    path = tmp_path / "frames.mcap"
    assert record_frames(small_scene(frames=5), path, {"seed": 3}) == 5
    truth = _decoded(path)["/uavgcs/truth"]
    assert len(truth) == 5
    first = small_scene(frames=5).frame(0).truth[0]
    assert truth[0][2]["targets"][0]["box"] == pytest.approx(list(first.box.as_tuple()))
