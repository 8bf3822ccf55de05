"""Headless replay of a recording through the mission engine: the library behind `uavgcs replay`.

One mission over the recording's frames with the kinematic drone, scored against the recording's
ground truth when it has some, optionally recorded to MCAP, with a rich progress bar.
"""

from __future__ import annotations

import itertools
import json
import math
import tomllib
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager, nullcontext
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

from gcs.bench.tracking import accuracy
from pipeline.engine import MissionEngine, Snapshot, TargetState
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from pipeline.mission import MissionResult, run_mission
from pipeline.observe import TruthObserver, match_truth
from pipeline.planner import MAX_TARGETS
from pipeline.stop_request import StopRequest
from pipeline.types import Box, Frame
from pipeline.vehicle import KinematicLimits, KinematicVehicle
from replay.mcap_channels import ChannelSink
from replay.mcap_steps import StepRecorder
from replay.mcap_writer import MissionRecorder
from replay.open_source import FrameSource, georeference_of
from replay.output_files import check_outputs
from replay.step_writer import StepWriter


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
        values = (item.get("box") if isinstance(item, dict) else item) or ()  # () is no box
        try:
            box = Box(*(float(v) for v in values))
        except (TypeError, ValueError):
            raise ConfigError(f"{path}: target {k} is not a box [x, y, w, h]: {item!r}") from None
        if not box.is_valid():
            raise ConfigError(f"{path}: target {k} box {box.as_tuple()} has no area")
        boxes.append(box)
    if not boxes:
        raise ConfigError(f"{path} holds no target boxes")
    if len(boxes) > MAX_TARGETS:  # the engine would refuse the rest one by one
        raise ConfigError(
            f"{path} holds {len(boxes)} target boxes; one mission plans for at most {MAX_TARGETS}"
        )
    return boxes


@dataclass
class ReplayOutcome:
    """Everything a replay measured: the mission, the source's report, tracking against truth."""

    source: FrameSource
    result: MissionResult
    first_frame: Frame | None
    target_tracks: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)
    tracking_errors: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    precision20: float | None = None
    success_auc: float | None = None
    out: Path | None = None  # where the recording went (its partial name if the run did not end)
    recording_error: str | None = None  # why the recording stopped before the run did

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
            out=None if self.out is None else str(self.out),
            recording_error=self.recording_error,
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
    source: FrameSource,
    config: EngineConfig,
    *,
    targets: Sequence[Box] | None = None,
    observer: str = "tracker",
    out: Path | None = None,
    video: str | None = None,
    live: ChannelSink | None = None,
    time_scale: float | None = None,
    max_frames: int | None = None,
    progress: Console | None = None,
    stop: StopRequest | None = None,
) -> ReplayOutcome:
    """One headless mission over the recording; the building block of `replay` and its bench.
    `observer` is --observer's "tracker" or "truth"; `out` records it to MCAP, `live` streams
    the same channels to a Foxglove live view. A `stop` ends the mission before its next frame
    ("interrupted"); the recording is then finished whole but keeps its partial name, like a run
    that failed: what was recorded is kept, and an earlier `out` is not replaced by a run that
    did not end."""
    if targets is None and not source.has_truth:
        raise ConfigError(
            f"{source.path} carries no ground truth to mark targets from: give --targets FILE"
        )
    if observer == "truth" and not source.has_truth:
        raise ConfigError(f"{source.path} carries no ground truth to observe")
    # the tracker's threads change its speed only, never a box (`tracker_threads`)
    watch = TruthObserver() if observer == "truth" else None  # None: the engine's tracker
    engine = MissionEngine(config, observer=watch)
    vehicle = KinematicVehicle(KinematicLimits(max_speed=config.drone_speed))
    scorer = _TruthScorer()
    tracks: dict[int, list[tuple[float, float, float]]] = {}
    first: list[Frame] = []
    frames: Iterable[Frame] = source
    if max_frames is not None:
        frames = itertools.islice(frames, max_frames)
    recorder = _open_recorder(out, source, config, video, live)
    # encoding and writing on a thread of their own, in order (`replay.step_writer`)
    writer = StepWriter(StepRecorder(recorder)) if recorder is not None else None

    def on_step(frame: Frame, snap: Snapshot) -> None:
        if not first:
            first.append(frame)
        scorer.add(frame, snap)
        for s in snap.targets:
            tracks.setdefault(s.target_id, []).append((frame.timestamp, *s.position))
        if writer is not None:
            writer.record(frame, snap)

    # a run that raised keeps its recording under the partial name (MissionRecorder), with
    # every step the writer was handed
    with recorder or nullcontext(), writer or nullcontext():
        with _progress(progress, source, max_frames) as advance:
            result = run_mission(
                advance(frames),
                engine,
                vehicle,
                targets=targets,
                time_scale=time_scale,
                on_step=on_step,
                georeference=georeference_of(source),
                read_ahead=not getattr(source, "live", False),
                stop=stop,
            )
        if writer is not None and recorder is not None:
            writer.close()  # every step written: a full disk's `failure` is known now
            whole = result.ended_by != "interrupted" and writer.failure is None
            recorder.close(complete=whole)
    outcome = ReplayOutcome(source, result, first[0] if first else None, tracks, scorer.errors)
    outcome.recording_error = writer.failure if writer is not None else None
    if recorder is not None and recorder.path is not None:
        whole = result.ended_by != "interrupted" and outcome.recording_error is None
        outcome.out = recorder.path if whole else recorder.partial
    if scorer.boxes:
        outcome.precision20, outcome.success_auc, _ = accuracy(scorer.boxes, scorer.truth)
    return outcome


def _open_recorder(
    out: Path | None,
    source: FrameSource,
    config: EngineConfig,
    video: str | None = None,
    live: ChannelSink | None = None,
) -> MissionRecorder | None:
    if out is None and live is None:
        return None
    if out is not None:
        check_outputs({"out": out}, [source.path])
    meta = {"replay_of": str(source.path), "topic": source.topic, "config": config.as_dict()}
    meta.update({k: v for k, v in source.metadata.items() if k in _KEPT})
    # the original clock, so the result lines up with the source recording in Foxglove
    return MissionRecorder(out, meta, start_ns=source.origin_ns, video=video, live=live)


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
    console: Console | None, source: FrameSource, max_frames: int | None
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
