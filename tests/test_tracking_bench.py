"""`uavgcs bench tracking`: the OTB scores and a short end-to-end run."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from gcs.bench.tracking import OURS, Run, Stopwatch, score, score_run
from gcs.cli import main
from pipeline.types import Box


def test_scores_follow_the_otb_definitions() -> None:
    truth = [Box(0, 0, 10, 10), None, Box(100, 100, 10, 10), Box(50, 50, 20, 20)]
    boxes = [Box(0, 0, 10, 10), Box(9, 9, 9, 9), Box(130, 100, 10, 10), Box(55, 50, 20, 20)]
    watch = Stopwatch()
    watch.wall, watch.cpu = 2.0, 1.0
    s = score(boxes, truth, watch)
    assert s.frames == 3  # the frame without truth is not scored
    assert s.precision == pytest.approx(2 / 3)  # errors 0, 30, 5 px
    # IoUs 1, 0, 0.6: over thresholds 0, 0.05, ..., 1 (IoU > t), 21 points.
    expected = np.mean([int(t < 1) + int(t < 0.6) for t in np.linspace(0, 1, 21)]) / 3
    assert s.success_auc == pytest.approx(expected)
    assert s.updates_per_s == pytest.approx(2.0)
    assert s.cpu_ms_per_update == pytest.approx(250.0)


def test_loss_figures_and_confidence_auc() -> None:
    start = Box(0, 0, 10, 10)
    truth = [start, Box(0, 0, 10, 10), Box(2, 0, 10, 10), None, Box(40, 0, 10, 10)]
    truth += [Box(80, 0, 10, 10), Box(4, 0, 40, 40)]
    run = Run(
        boxes=[*[Box(0, 0, 10, 10)] * 4, Box(200, 0, 10, 10), Box(200, 0, 10, 10)],
        found=[True, False, False, True, True, False],
        confidence=[0.9, 0.2, 0.1, 0.3, 0.4, 0.05],
        wall_s=1.0,
    )
    s = score_run(run, truth, frame_size=(100, 100))
    # Visible frames 1, 2, 4, 5 (frame 6 is four times the last good box's size): lost on 2.
    assert s.false_loss_rate == pytest.approx(1 / 4)
    assert s.hidden_lost_rate == 1.0  # the hidden frame 3 was reported lost
    # Re-acquired on frame 4, 40 px from the target: wrong.
    assert (s.reacquisitions, s.wrong_reacquisitions) == (1, 1)
    # IoU > 0.3 on frames 1 and 2 (conf 0.9, 0.2) against frames 4, 5, 6 (0.3, 0.4, 0.05):
    # of the 6 pairs, 0.9 ranks above all three and 0.2 above one.
    assert s.confidence_auc == pytest.approx(4 / 6)
    assert s.updates == 6
    assert s.frames == 5


def _sequence(root: Path, n: int = 12) -> None:
    (root / "img").mkdir(parents=True)
    rng = np.random.default_rng(0)
    # Smooth ground under a sharply textured target, as seen from a drone.
    background = cv2.GaussianBlur(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8), (0, 0), 6)
    target = rng.integers(0, 255, (20, 20, 3), dtype=np.uint8)
    lines = []
    for i in range(n):
        image = background.copy()
        x, y = 40 + 2 * i, 50
        image[y : y + 20, x : x + 20] = target
        cv2.imwrite(str(root / "img" / f"{i + 1:06d}.png"), image)
        lines.append(f"{x},{y},20,20")
    (root / "groundtruth_rect.txt").write_text("\n".join(lines))


def test_bench_runs_end_to_end_and_writes_json(tmp_path: Path, capsys) -> None:
    _sequence(tmp_path / "seqs" / "slide")
    out = tmp_path / "b.json"
    args = ["bench", "tracking", "--data", str(tmp_path / "seqs"), "--scenario", "crossing"]
    args += ["--frames", "8", "--targets", "3", "--multi-frames", "4", "--json", str(out)]
    assert main(args) == 0
    figures = json.loads(out.read_text())
    slide = figures["sequences"]["slide"][OURS]
    assert slide["frames"] == 11
    assert slide["precision"] == 1.0
    assert slide["false_loss_rate"] == 0.0
    assert figures["means"]["mean (real video)"][OURS]["precision"] == 1.0
    assert set(figures["sequences"]) == {"slide", "crossing#0", "crossing#1"}
    assert any(k.startswith(OURS) for k in figures["multi_target"])
    printed = capsys.readouterr().out
    assert "P@20" in printed
    assert "ms/frame" in printed
    assert "false loss" in printed


def test_half_resolution_halves_frames_and_boxes(tmp_path: Path) -> None:
    _sequence(tmp_path / "seqs" / "slide")
    out = tmp_path / "b.json"
    args = ["bench", "tracking", "--data", str(tmp_path / "seqs"), "--half-res"]
    args += ["--scenario", "none", "--multi-frames", "0", "--json", str(out)]
    assert main(args) == 0
    figures = json.loads(out.read_text())
    assert figures["frame_size"]["slide"] == [80, 60]
    assert figures["sequences"]["slide"][OURS]["precision"] == 1.0


def test_bench_says_when_a_given_sequence_folder_is_missing(tmp_path: Path, capsys) -> None:
    assert main(["bench", "tracking", "--sequences", str(tmp_path / "none")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_two_tracker_workers_give_the_same_figures_and_zero_is_refused(
    tmp_path: Path, capsys
) -> None:
    _sequence(tmp_path / "seqs" / "slide")
    runs = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}.json"
        args = ["bench", "tracking", "--data", str(tmp_path / "seqs"), "--scenario", "none"]
        args += ["--multi-frames", "0", "--workers", workers, "--json", str(out)]
        assert main(args) == 0
        figures = json.loads(out.read_text())
        assert figures["workers"] == int(workers)
        runs.append(figures["sequences"]["slide"][OURS])
    timing = {"updates_per_s", "cpu_ms_per_update"}
    assert {k: v for k, v in runs[0].items() if k not in timing} == {
        k: v for k, v in runs[1].items() if k not in timing
    }
    capsys.readouterr()
    assert main(["bench", "tracking", "--data", str(tmp_path / "seqs"), "--workers", "0"]) == 2
    assert "workers" in capsys.readouterr().err
