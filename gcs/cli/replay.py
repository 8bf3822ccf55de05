"""`uavgcs replay FILE.mcap`: run the whole mission engine over a recording, headless.

Frames stream from the recording (bounded memory) through the same mission loop as `fly` and the
console, with the kinematic drone, as fast as possible unless `--pace` asks for a multiple of real
time. Targets are marked on the first frame from its ground truth, or from `--targets FILE`.
`--out` records the run to MCAP, `--report` writes a Markdown report with PNG plots, `--json` the
summary (the `fly` keys plus frames, skipped frames and, with ground truth, tracking scores).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import tomllib
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TextColumn,
    TimeRemainingColumn,
)
from rich.text import Text

from gcs.bench.report import write_json
from gcs.bench.tracking import accuracy
from gcs.cli.record_sequence import add_georef_options, home_from_args
from pipeline.engine import MissionEngine, Snapshot, TargetState
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from pipeline.mission import MissionResult, run_mission
from pipeline.observe import TrackerObserver, TruthObserver, match_truth
from pipeline.types import Box, Frame
from pipeline.vehicle import KinematicLimits, KinematicVehicle
from replay.mcap_source import McapFrameSource
from replay.mcap_steps import StepRecorder
from replay.mcap_writer import MissionRecorder


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("replay", help="run the mission engine over an MCAP recording")
    parser.add_argument("file", type=Path, help="the .mcap recording")
    parser.add_argument("--topic", help="image topic (default: the recording's only one)")
    parser.add_argument("--start", type=float, default=0.0, metavar="S", help="seek to S seconds")
    parser.add_argument("--max-frames", type=int, metavar="N", help="stop after N frames")
    parser.add_argument(
        "--pace", type=float, metavar="X", help="X times real time (default: as fast as possible)"
    )
    parser.add_argument("--config", type=Path, help="mission settings (TOML, [mission] table)")
    parser.add_argument(
        "--targets", type=Path, help="JSON or TOML boxes to mark on the first frame"
    )
    parser.add_argument(
        "--truth-observer",
        action="store_true",
        help="observe the recording's ground truth instead of running the tracker",
    )
    add_georef_options(parser)
    parser.add_argument("--out", type=Path, metavar="RESULT.mcap", help="record the run to MCAP")
    parser.add_argument("--report", type=Path, metavar="DIR", help="write report.md and PNG plots")
    parser.add_argument("--json", type=Path, metavar="FILE", help="write the summary as JSON")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.pace is not None and not (math.isfinite(args.pace) and args.pace > 0):
        raise ConfigError(f"--pace must be a positive multiple of real time, got {args.pace}")
    if args.max_frames is not None and args.max_frames <= 0:
        raise ConfigError(f"--max-frames must be positive, got {args.max_frames}")
    source = McapFrameSource(
        args.file,
        topic=args.topic,
        metres_per_pixel=args.metres_per_pixel,
        home=home_from_args(args),
        start=args.start,
    )
    config = EngineConfig.from_toml(args.config) if args.config else EngineConfig()
    targets = load_targets(args.targets) if args.targets else None
    console = Console(stderr=True, highlight=False)
    outcome = run_replay(
        source,
        config,
        targets=targets,
        truth_observer=args.truth_observer,
        out=args.out,
        pace=args.pace,
        max_frames=args.max_frames,
        progress=None if args.no_progress else console,
    )
    if args.report:
        from gcs.replay_report import write_report  # matplotlib only when a report is asked for

        write_report(args.report, outcome)
    write_json(args.json, outcome.summary)
    _print_summary(outcome, console)
    return 2 if outcome.damaged else 0


def load_targets(path: Path) -> list[Box]:
    """Boxes from `[[x, y, w, h], ...]`, `{"targets": [...]}` or TOML `[[targets]] box = [...]`."""
    try:
        text = path.read_text(encoding="utf-8")
        raw: Any = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
    except OSError as exc:
        raise ConfigError(f"cannot read targets {path}: {exc.strerror}") from exc
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"targets file {path} does not parse: {exc}") from exc
    items = raw.get("targets", []) if isinstance(raw, dict) else raw
    boxes = []
    for k, item in enumerate(items if isinstance(items, list) else []):
        values = item.get("box") if isinstance(item, dict) else item
        try:
            box = Box(*(float(v) for v in values))
        except (TypeError, ValueError):
            raise ConfigError(f"{path}: target {k} is not a box [x, y, w, h]: {item!r}") from None
        if not box.is_valid():
            raise ConfigError(f"{path}: target {k} box {box.as_tuple()} has no area")
        boxes.append(box)
    if not boxes:
        raise ConfigError(f"{path} holds no target boxes")
    return boxes


@dataclass
class ReplayOutcome:
    """Everything a replay measured: the mission, the source's report, tracking against truth."""

    source: McapFrameSource
    result: MissionResult
    first_frame: Frame | None
    target_tracks: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)
    tracking_errors: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    precision20: float | None = None
    success_auc: float | None = None

    @property
    def damaged(self) -> bool:
        report = self.source.report
        return report.damage is not None or bool(report.corrupt_chunks)

    @property
    def summary(self) -> dict[str, Any]:
        body = self.result.as_dict()
        report = self.source.report
        body.update(
            frames_skipped=report.frames_skipped,
            messages_dropped=report.out_of_order,
            recording=str(self.source.path),
            topic=self.source.topic,
            georeference=self.source.georef_source,
            damage=report.damage,
            corrupt_chunks=[c.describe(self.source.origin_ns) for c in report.corrupt_chunks],
            notes=list(report.notes),
        )
        if self.precision20 is not None:
            body.update(precision20=self.precision20, success_auc=self.success_auc)
        return body


class _TruthScorer:
    """Pairs each engine target with the truth target under its first box, then collects the
    tracker's box against that truth on every later frame where the truth is in view."""

    def __init__(self) -> None:
        self.bound: dict[int, int] = {}
        self.boxes: list[Box] = []
        self.truth: list[Box] = []
        self.errors: dict[int, list[tuple[float, float]]] = {}

    def add(self, frame: Frame, snap: Snapshot) -> None:
        if not frame.truth:
            return
        if not self.bound and frame.index == 0:
            for s in snap.targets:
                match = match_truth(frame, s.box)
                if match is not None:
                    self.bound[s.target_id] = match.target_id
            return
        truth = {t.target_id: t for t in frame.truth}
        for s in snap.targets:
            t = truth.get(self.bound.get(s.target_id, -1))
            if t is None or not t.in_frame or s.state is TargetState.VISITED:
                continue
            self.boxes.append(s.box)
            self.truth.append(t.box)
            err = math.dist(s.box.center, t.box.center)
            self.errors.setdefault(s.target_id, []).append((frame.timestamp, err))


def run_replay(
    source: McapFrameSource,
    config: EngineConfig,
    *,
    targets: Sequence[Box] | None = None,
    truth_observer: bool = False,
    out: Path | None = None,
    pace: float | None = None,
    max_frames: int | None = None,
    progress: Console | None = None,
) -> ReplayOutcome:
    """One headless mission over the recording; the building block of `replay` and its bench."""
    if targets is None and not source.has_truth:
        raise ConfigError(
            f"{source.path} carries no ground truth to mark targets from: give --targets FILE"
        )
    if truth_observer and not source.has_truth:
        raise ConfigError(f"{source.path} carries no ground truth to observe")
    observer = TruthObserver() if truth_observer else TrackerObserver()
    engine = MissionEngine(config, observer=observer)
    vehicle = KinematicVehicle(KinematicLimits(max_speed=config.drone_speed))
    scorer = _TruthScorer()
    tracks: dict[int, list[tuple[float, float, float]]] = {}
    first: list[Frame] = []
    frames: Iterable[Frame] = source
    if max_frames is not None:
        frames = itertools.islice(frames, max_frames)
    recorder = _open_recorder(out, source, config)
    steps = StepRecorder(recorder) if recorder is not None else None

    def on_step(frame: Frame, snap: Snapshot) -> None:
        if not first:
            first.append(frame)
        scorer.add(frame, snap)
        for s in snap.targets:
            tracks.setdefault(s.target_id, []).append((frame.timestamp, *s.position))
        if steps is not None:
            steps.record(frame, snap)

    try:
        with _progress(progress, source, max_frames) as advance:
            result = run_mission(
                advance(frames), engine, vehicle, targets=targets, pace=pace, on_step=on_step
            )
    finally:
        if recorder is not None:
            recorder.close()
    outcome = ReplayOutcome(source, result, first[0] if first else None, tracks, scorer.errors)
    if scorer.boxes:
        outcome.precision20, outcome.success_auc, _ = accuracy(scorer.boxes, scorer.truth)
    return outcome


def _open_recorder(
    out: Path | None, source: McapFrameSource, config: EngineConfig
) -> MissionRecorder | None:
    if out is None:
        return None
    if out.resolve() == source.path.resolve():
        raise ConfigError(f"--out {out} would overwrite the recording being replayed")
    meta = {"replay_of": str(source.path), "topic": source.topic, "config": config.as_dict()}
    meta.update({k: v for k, v in source.info.metadata.get("uavgcs", {}).items() if k in _KEPT})
    # the original clock, so the result lines up with the source recording in Foxglove
    return MissionRecorder(out, meta, start_ns=source.origin_ns)


_KEPT = ("scenario", "seed", "sequence")


class _FpsColumn(ProgressColumn):
    """Frames per second, and that as a multiple of the recording's own rate."""

    def __init__(self, source_fps: float) -> None:
        super().__init__()
        self.source_fps = source_fps

    def render(self, task: Task) -> Text:
        fps = task.speed or 0.0
        ratio = f" ({fps / self.source_fps:.1f}x real time)" if self.source_fps > 0 else ""
        return Text(f"{fps:.1f} fps{ratio}")


@contextmanager
def _progress(
    console: Console | None, source: McapFrameSource, max_frames: int | None
) -> Iterator[Callable[[Iterable[Frame]], Iterable[Frame]]]:
    """A rich progress bar over the frames (frames, rate, time left), or a pass-through."""
    if console is None:
        yield lambda frames: frames
        return
    duration = source.duration_s
    remaining = 1.0 - source.start / duration if duration > 0 else 1.0
    total = round(source.frame_count * remaining)
    total = min(total, max_frames) if max_frames else total
    span = duration / max(source.frame_count - 1, 1)
    bar = Progress(
        TextColumn("replay"),
        BarColumn(),
        MofNCompleteColumn(),
        _FpsColumn(1.0 / span if span > 0 else 0.0),
        TimeRemainingColumn(),
        console=console,
    )
    task = bar.add_task("frames", total=total or None)

    def advance(frames: Iterable[Frame]) -> Iterator[Frame]:
        for frame in frames:
            yield frame
            bar.advance(task)

    with bar:
        yield advance


def _print_summary(outcome: ReplayOutcome, console: Console) -> None:
    s = outcome.summary
    mission = f"{s['mission_time_s']:.1f} s" if s["mission_time_s"] is not None else "not finished"
    line = (
        f"replay: {s['frames']} frames ({s['frames_skipped']} skipped), "
        f"{s['targets_visited']}/{s['targets_total']} targets visited, mission {mission}, "
        f"{s['distance_m']:.0f} m flown, {s['replans']} re-plans, ended: {s['ended_by']}"
    )
    if outcome.precision20 is not None:
        line += f"; tracking precision@20 {outcome.precision20:.3f}, AUC {outcome.success_auc:.3f}"
    print(line)
    for note in s["notes"]:
        console.print(f"note: {note}")
    if s["damage"]:
        console.print(f"[bold red]damaged recording:[/] {s['damage']}")
