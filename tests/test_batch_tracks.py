"""`experiment tracks` through the batch runner: a real `LocalCluster` against the serial run of
the same windows, the journal and --resume, and the window's figures' round trip through JSON.

The track file is small (six walkers, three windows of two) so each run takes seconds on an
idle machine.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_tracks import _sdd, _walker

from gcs.cli import main
from gcs.experiments import TrackSource, WindowResult, WindowSpec, fly_window, tracks_stats
from pipeline.engine_config import EngineConfig
from replay.tracks import find_windows

# A hang detector, not a speed test (a local cluster starts in minutes on a loaded machine)
pytestmark = pytest.mark.timeout(900)

WINDOWS = ["--targets", "2", "--window", "10", "--step", "5", "--min-speed", "0.1",
           "--drone-speed-ratio", "6"]  # fmt: skip
# Six walkers (start pixel, pixels a frame), 4-7 m from home and in view for 30 s
WALKERS = [(100, 60, 0.1, 0), (300, 240, -0.1, 0), (100, 240, 0.1, 0), (300, 60, -0.1, 0),
           (60, 100, 0, 0.1), (340, 200, 0, -0.1)]  # fmt: skip


@pytest.fixture(scope="module")
def walkers(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Windows of two at 0, 5 and 10 s (each agent is flown once)."""
    rows = []
    for k, (x, y, vx, vy) in enumerate(WALKERS):
        rows += _walker(k, 0, 900, x, y, vx, vy)
    return _sdd(tmp_path_factory.mktemp("walkers"), rows)


def tracks(walkers: Path, out: Path, *extra: str) -> tuple[int, dict]:
    code = main(["experiment", "tracks", str(walkers), *WINDOWS, "--no-progress",
                 "--json", str(out), *extra])  # fmt: skip
    return code, json.loads(out.read_text()) if out.exists() else {}


@pytest.fixture(scope="module")
def serial(walkers: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    code, figures = tracks(walkers, tmp_path_factory.mktemp("serial") / "serial.json")
    assert code == 0
    assert len(figures["scenes"]) == 3
    return figures


def test_a_local_cluster_flies_the_windows_of_the_serial_run(
    walkers: Path, serial: dict, tmp_path: Path
) -> None:
    code, figures = tracks(walkers, tmp_path / "local.json", "--workers", "2")
    assert code == 0
    assert figures["scenes"] == serial["scenes"]  # every drone's mission time, to the bit
    for method in ("predictive", "current_position", "greedy", "oracle"):
        assert figures[method] == serial[method]
    assert figures["units"] == figures["units_done"] == 3


def test_resume_flies_only_the_windows_not_journalled(
    walkers: Path, serial: dict, tmp_path: Path
) -> None:
    code, _ = tracks(walkers, tmp_path / "full.json")
    journal = (tmp_path / "full.jsonl").read_text().splitlines()
    assert code == 0
    assert len(journal) == 1 + 3  # the header, a unit a window
    partial = tmp_path / "partial.jsonl"
    partial.write_text("\n".join(journal[:2]) + "\n" + journal[2][:40])  # killed mid-write
    code, resumed = tracks(walkers, tmp_path / "resumed.json", "--resume", str(partial))
    assert code == 0
    assert resumed["units_resumed"] == 1
    assert resumed["scenes"] == serial["scenes"]
    keys = [json.loads(line)["key"] for line in partial.read_text().splitlines()[1:]]
    assert sorted(keys) == sorted(json.loads(line)["key"] for line in journal[1:])  # each once
    # other windows are another run: its journal is refused, not mixed in
    assert main(["experiment", "tracks", str(walkers), *WINDOWS, "--step", "10",
                 "--resume", str(partial)]) == 2  # fmt: skip


def test_a_window_reads_back_from_its_json_with_the_same_figures(walkers: Path) -> None:
    source = TrackSource(str(walkers))
    found = find_windows(source.read(), 2, 10.0, step_s=5.0, min_speed=0.1)
    settings = EngineConfig.shipped("recorded")
    results = [fly_window(WindowSpec(source, w, settings, drone_speed_ratio=6)) for w in found]
    back = [WindowResult.of(json.loads(json.dumps(r.as_dict()))) for r in results]
    assert [b.as_dict() for b in back] == [r.as_dict() for r in results]
    assert tracks_stats(back) == tracks_stats(results)  # stability figures included
    assert [b.runs["predictive"].stability for b in back] == [
        r.runs["predictive"].stability for r in results
    ]
