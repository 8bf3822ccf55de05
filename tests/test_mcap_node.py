"""Files the project writes, read by an independent implementation: Foxglove's TypeScript
@mcap/core (with @mcap/support's codecs and protobufjs) under Node, via tests/node/check.mjs.

The npm packages are pinned by tests/node/package-lock.json and installed once with `npm ci` into
a cache folder keyed by the hash of the lockfile and the checker (never into the repo); the tests
skip, saying why, when node or npm is missing or the install fails (no registry access).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_recordings import full_mission, small_scene

from gcs.replay_run import run_replay
from pipeline.engine_config import EngineConfig
from replay.mcap_source import McapFrameSource
from replay.mcap_writer import MissionRecorder, record_frames

NODE_DIR = Path(__file__).parent / "node"
NODE_FILES = ("package.json", "package-lock.json", "check.mjs")  # the cache key, and its content
SAMPLE = Path(__file__).resolve().parents[1] / "data" / "sample.mcap"


@pytest.fixture(scope="module")
def checker() -> Path:
    """The folder holding check.mjs next to an installed node_modules."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node and npm are needed for the independent MCAP reader check")
    key = hashlib.sha256()
    for name in NODE_FILES:
        key.update((NODE_DIR / name).read_bytes())
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "uavgcs"
    folder = cache / f"mcap-node-{key.hexdigest()[:16]}"
    if (folder / "node_modules" / "@mcap" / "core").is_dir():
        return folder
    # Installed aside and renamed into place: a folder in use is never half-installed, even
    # when two test runs (two checkouts) share the cache.
    cache.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f"{folder.name}.", dir=cache))
    try:
        for name in NODE_FILES:
            shutil.copy(NODE_DIR / name, staging / name)
        try:
            done = subprocess.run(
                [npm, "ci", "--ignore-scripts", "--no-audit", "--no-fund"],
                cwd=staging,
                capture_output=True,
                text=True,
                timeout=300,
            )
        except subprocess.TimeoutExpired:
            pytest.skip("npm ci of @mcap/core timed out")
        if done.returncode != 0:
            pytest.skip(f"npm ci of @mcap/core failed: {done.stderr.strip()[-300:]}")
        with contextlib.suppress(OSError):  # another run may have put its copy in place first
            staging.rename(folder)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def _node_check(checker: Path, path: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["node", str(checker / "check.mjs"), str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )


def _python_counts(path: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with path.open("rb") as f:
        for _, channel, _ in make_reader(f, validate_crcs=True).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("node") / "mission.mcap"
    full_mission(path)
    return path


def test_mission_recording_reads_and_decodes_in_foxglove_typescript(checker, mission) -> None:
    done = _node_check(checker, mission)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    counts = _python_counts(mission)
    assert report["stream"] == counts
    assert report["indexed"] == counts
    assert report["decoded"] == sum(counts.values())
    assert report["ordered"] is True
    assert report["footer"] is True
    samples = report["samples"]
    assert samples["/camera/image"]["format"] == "jpeg"
    assert samples["/camera/image"]["frame_id"] == "camera"
    assert samples["/camera/image"]["bytes"] > 1000
    assert samples["/camera/annotations"]["texts"] == 6  # paper-multi: six targets, one id each
    assert samples["/scene"]["entities"][0] == "drone"
    assert samples["/scene"]["entities"][-1] == "plan"
    assert samples["/uavgcs/telemetry"]["keys"][:3] == ["altitude", "armed", "battery"]
    assert report["metadata"]["uavgcs"]["seed"] == "3"
    assert ["foxglove.SceneUpdate", "protobuf"] in report["schemas"]


def test_the_independent_reader_rejects_a_corrupted_chunk(checker, mission, tmp_path) -> None:
    data = bytearray(mission.read_bytes())
    with mission.open("rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[0]
    # a byte inside the first chunk's payload: framing intact, content (and CRC) not
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    done = _node_check(checker, bad)
    assert done.returncode != 0
    assert "crc" in done.stderr.lower() or "decompress" in done.stderr.lower()


@pytest.mark.skipif(not SAMPLE.is_file(), reason="data/sample.mcap is not in this checkout")
def test_shipped_sample_reads_in_foxglove_typescript(checker) -> None:
    done = _node_check(checker, SAMPLE)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["indexed"] == _python_counts(SAMPLE)
    assert report["decoded"] == sum(report["indexed"].values())


def test_replay_result_reads_in_foxglove_typescript(checker, tmp_path) -> None:
    source, result = tmp_path / "scene.mcap", tmp_path / "result.mcap"
    record_frames(small_scene(frames=8), source, {"seed": 3})
    run_replay(McapFrameSource(source), EngineConfig(), observer="truth", out=result)
    done = _node_check(checker, result)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["indexed"] == _python_counts(result)
    assert report["indexed"]["/uavgcs/mission"] == 8
    assert report["decoded"] == sum(report["indexed"].values())


STREAM_ONLY = """
import { readFile } from "node:fs/promises";
import { McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
const bytes = new Uint8Array(await readFile(process.argv[2]));
const stream = new McapStreamReader({ decompressHandlers: await loadDecompressHandlers(),
                                      validateCrcs: true });
stream.append(bytes);
let messages = 0, footer = false;
for (let record; (record = stream.nextRecord()) !== undefined; ) {
  if (record.type === "Message") messages += 1;
  if (record.type === "Footer") footer = true;
}
console.log(JSON.stringify({ messages, footer, done: stream.done() }));
"""


def test_a_recording_cut_off_mid_run_reads_front_to_back_in_typescript(checker, tmp_path) -> None:
    """What a killed `replay --out` leaves (the partial file, copied while the recorder is still
    writing): @mcap/core's stream reader reads it to its footer, every chunk CRC-checked, with
    the messages mcap's Python make_reader finds."""
    recorder = MissionRecorder(tmp_path / "run.mcap", flush_s=0.1)
    for frame in small_scene(frames=12):
        recorder.write_frame(frame)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(recorder.partial.read_bytes())  # mid-run: as a SIGKILL would leave it
    recorder.close()
    script = checker / "stream_only.mjs"  # beside node_modules, so its imports resolve
    script.write_text(STREAM_ONLY)
    done = subprocess.run(
        ["node", str(script), str(cut)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report == {"messages": sum(_python_counts(cut).values()), "footer": True, "done": True}
    assert report["messages"] > 0
