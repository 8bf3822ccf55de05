"""`uavgcs replay`: the whole engine over a recording, its outputs, and bad input."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from mcap_recordings import foxglove_recording, small_scene

from gcs.cli import main
from gcs.replay_run import load_targets
from pipeline.errors import ConfigError
from pipeline.mission import MissionResult
from pipeline.snapshot import MissionSummary
from replay.mcap_info import inspect_mcap
from replay.mcap_source import McapFrameSource
from replay.mcap_writer import MissionRecorder, record_frames

FLY_KEYS = {"targets_total", "targets_visited", "mission_time_s", "distance_m", "replans"}


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "scene.mcap"
    record_frames(small_scene(frames=30), path, {"scenario": "paper-multi", "seed": 3})
    return path


@pytest.fixture(scope="module")
def replayed(recording: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One tracker replay with every output, shared by the tests that read them."""
    out = tmp_path_factory.mktemp("replayed")
    paths = {"out": out / "result.mcap", "report": out / "report", "json": out / "summary.json"}
    args = ["replay", str(recording), "--no-progress"]
    for name, path in paths.items():
        args += [f"--{name}", str(path)]
    assert main(args) == 1  # one second of video: the mission cannot complete, and says so
    return paths


def test_summary_has_the_fly_keys_frames_and_tracking_scores(replayed) -> None:
    summary = json.loads(replayed["json"].read_text())
    assert summary.keys() >= FLY_KEYS
    assert summary["frames"] == 30
    assert summary["frames_skipped"] == 0
    assert summary["targets_total"] == 6  # every ground-truth target of the first frame
    assert 0.0 <= summary["precision20"] <= 1.0
    assert 0.0 <= summary["success_auc"] <= 1.0
    # KCF on clean synthetic targets, one second in: it has not lost them
    assert summary["precision20"] > 0.8
    assert summary["georeference"] == "recording"
    assert summary["damage"] is None


def test_result_recording_shows_the_run_and_replays_itself(replayed, recording) -> None:
    info = inspect_mcap(replayed["out"])
    counts = {c.topic: c.message_count for c in info.channels}
    for topic in ("/camera/image", "/camera/annotations", "/scene", "/uavgcs/mission"):
        assert counts[topic] == 30
    assert counts["/uavgcs/telemetry"] == 30
    assert counts["/map/drone"] == 30
    assert counts["/tf"] == 30
    assert any(t.startswith("/map/target-") for t in counts)
    assert info.metadata["uavgcs"]["replay_of"] == str(recording)
    assert info.metadata["uavgcs"]["seed"] == "3"
    assert json.loads(info.metadata["uavgcs"]["config"])["drone_speed"] == 15.0
    assert info.start_ns == inspect_mcap(recording).start_ns  # the source's clock is kept
    again = list(McapFrameSource(replayed["out"]))
    original = list(McapFrameSource(recording))
    assert [f.timestamp for f in again] == [f.timestamp for f in original]
    assert [f.truth for f in again] == [f.truth for f in original]


def test_report_has_metrics_and_plots(replayed) -> None:
    report = replayed["report"]
    text = (report / "report.md").read_text()
    assert "| targets visited |" in text
    assert "| tracking precision @ 20 px |" in text
    assert "- **tracking precision @ 20 px**: share of frames whose box centre" in text
    assert "- **mission time**: from the start of the mission" in text
    for png in ("trajectories.png", "tracking_error.png"):
        assert (report / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({png})" in text


def test_targets_from_a_file_and_the_truth_observer(recording, tmp_path) -> None:
    first = McapFrameSource(recording)
    truth = next(iter(first)).truth
    boxes = tmp_path / "boxes.json"
    boxes.write_text(json.dumps([list(truth[0].box.as_tuple()), list(truth[2].box.as_tuple())]))
    summary = tmp_path / "s.json"
    args = ["replay", str(recording), "--no-progress", "--targets", str(boxes)]
    assert main([*args, "--observer", "truth", "--max-frames", "10", "--json", str(summary)]) == 1
    body = json.loads(summary.read_text())
    assert body["targets_total"] == 2
    assert body["frames"] == 10
    assert body["precision20"] == 1.0  # the truth observer reports the truth itself


def test_target_files_json_and_toml(tmp_path: Path) -> None:
    toml = tmp_path / "t.toml"
    toml.write_text("[[targets]]\nbox = [1, 2, 3, 4]\n[[targets]]\nbox = [5, 6, 7, 8]\n")
    assert [b.as_tuple() for b in load_targets(toml)] == [(1, 2, 3, 4), (5, 6, 7, 8)]
    js = tmp_path / "t.json"
    js.write_text('{"targets": [{"box": [1, 1, 2, 2]}]}')
    assert [b.as_tuple() for b in load_targets(js)] == [(1, 1, 2, 2)]
    for text, message in (
        ("[[1, 2, 0, 4]]", "has no area"),
        ('[["a"]]', "is not a box"),
        ("[]", "holds no target boxes"),
        ("{not json", "does not parse"),
    ):
        js.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_targets(js)


def test_a_recording_without_truth_needs_targets(tmp_path: Path, capsys) -> None:
    path = tmp_path / "plain.mcap"
    foxglove_recording(path, frames=3)
    assert main(["replay", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "give --targets FILE" in err
    assert "Traceback" not in err


def test_pace_follows_the_recordings_clock(recording: Path) -> None:
    t0 = time.monotonic()
    args = ["replay", str(recording), "--no-progress", "--observer", "truth", "--max-frames", "9"]
    assert main([*args, "--time-scale", "2"]) == 1  # nine frames: not complete
    assert time.monotonic() - t0 >= 8 / 30 / 2  # eight frame intervals at twice real time


def test_truncated_recording_replays_then_fails(tmp_path: Path, capsys) -> None:
    path = tmp_path / "chunked.mcap"
    with MissionRecorder(path, chunk_size=16384) as recorder:
        for frame in small_scene(frames=30):
            recorder.write_frame(frame)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size * 2 // 3])
    summary = tmp_path / "s.json"
    args = ["replay", str(cut), "--no-progress", "--observer", "truth", "--json", str(summary)]
    assert main(args) == 2
    body = json.loads(summary.read_text())
    assert 0 < body["frames"] < 30
    assert "truncated" in body["damage"]
    assert "damaged recording" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--time-scale", "0"], "--time-scale must be a positive number"),
        (["--max-frames", "0"], "--max-frames must be positive"),
        (["--start", "99"], "past the end of the recording"),
        (["--topic", "/nope"], "has no topic /nope"),
    ],
)
def test_bad_options_are_one_line_errors(recording, capsys, extra, message) -> None:
    assert main(["replay", str(recording), "--no-progress", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_out_may_not_overwrite_the_input(recording: Path, capsys) -> None:
    assert main(["replay", str(recording), "--no-progress", "--out", str(recording)]) == 2
    assert "is the input" in capsys.readouterr().err
    assert inspect_mcap(recording).message_count > 0


def test_a_target_never_visited_is_not_complete(tmp_path: Path, capsys) -> None:
    """A 1-px box in a corner: its track runs off faster than the drone, the drone is home and
    lands at once. That is "home", not "complete", and the exit code says it did not complete."""
    path = tmp_path / "two-s.mcap"
    record_frames(small_scene(frames=60), path, {"scenario": "paper-multi", "seed": 3})
    boxes = tmp_path / "pixel.json"
    boxes.write_text("[[2, 2, 1, 1]]")
    summary = tmp_path / "s.json"
    argv = ["replay", str(path), "--targets", str(boxes), "--json", str(summary), "--no-progress"]
    assert main(argv) == 1
    body = json.loads(summary.read_text())
    assert (body["targets_total"], body["targets_visited"]) == (1, 0)
    assert body["completed"] is False
    assert body["ended_by"] != "complete"
    captured = capsys.readouterr()
    assert "ended: complete" not in captured.out
    assert "mission NOT COMPLETE: target 1 not visited" in captured.err


def test_a_mission_without_targets_is_not_complete() -> None:
    summary = MissionSummary(0, 0, (), {}, 0.0, True, 0)
    assert not summary.completed
    assert not MissionResult(summary, 0.0, True, 10, "home").completed
    done = MissionSummary(1, 1, ((1, 3.0),), {}, 9.0, True, 2)
    assert MissionResult(done, 50.0, True, 90, "complete").as_dict()["completed"]
    assert not MissionResult(done, 50.0, False, 90, "home").as_dict()["completed"]  # not landed
