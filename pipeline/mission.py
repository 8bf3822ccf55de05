"""The mission loop: a frame source, the engine and a vehicle, stepped on the source's clock.

Every face of the product runs this same loop: headless experiments and replay with the kinematic
drone as fast as the CPU allows, `uavgcs fly` and the console paced to the wall clock against a
MAVLink vehicle. Pacing changes only when a step happens, never what it computes. The source is
read ahead in a thread (decoding the next frames on the second core while this one is tracked).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Generator, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from pipeline.camera import Georeferencer, georeferenced
from pipeline.clock import MissionClock
from pipeline.engine import (
    Action,
    AddTarget,
    MissionEngine,
    MissionState,
    MissionSummary,
    Snapshot,
)
from pipeline.prefetch import prefetched
from pipeline.stop_request import StopRequest
from pipeline.types import Box, Command, CommandKind, Frame, Telemetry
from pipeline.vehicle import Vehicle

StepHook = Callable[[Frame, Snapshot], Sequence[Action] | None]


@dataclass
class MissionResult:
    """What a run produced: the engine's summary plus what only the loop sees."""

    summary: MissionSummary
    distance_m: float
    landed: bool
    frames: int
    # "complete" (every target visited, home and landed: `completed`), "home" (home again with a
    # target not visited or not landed), "source ended", "interrupted" (a `StopRequest`)
    ended_by: str
    path: list[tuple[float, float, float]] = field(default_factory=list)  # (t, east, north)
    order_changes: list[tuple[int, tuple[int, ...]]] = field(default_factory=list)
    # Where each target was caught: target id -> (time, east, north) of the drone at the visit
    catches: dict[int, tuple[float, float, float]] = field(default_factory=dict)
    # The first plan's intercept points (target id -> east, north): where the drone aimed
    first_intercepts: dict[int, tuple[float, float]] = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        """What every summary calls complete: all targets visited, home and on the ground."""
        return self.summary.completed and self.landed

    def as_dict(self) -> dict[str, Any]:
        """The summary keys `uavgcs fly` and `replay` write with --json."""
        s = self.summary
        return {
            "targets_total": s.targets_total,
            "targets_visited": s.targets_visited,
            "mission_time_s": s.mission_time_s,
            "distance_m": self.distance_m,
            "replans": s.replans,
            "returned_home": s.returned_home,
            "landed": self.landed,
            "completed": self.completed,
            "frames": self.frames,
            "ended_by": self.ended_by,
            "visits": [{"target_id": i, "time_s": t} for i, t in s.visits],
            "not_visited": {str(k): v for k, v in s.not_visited.items()},
        }


@dataclass(frozen=True)
class Step:
    """One frame of a mission: the telemetry it started from, the command and the snapshot,
    and the frame as the engine saw it (with a live georeference, its map from the telemetry)."""

    telemetry: Telemetry
    command: Command
    snapshot: Snapshot
    frame: Frame


def step_mission(
    frame: Frame,
    engine: MissionEngine,
    vehicle: Vehicle,
    actions: Iterable[Action] = (),
    *,
    send: Callable[[Command, Snapshot], None] | None = None,
    link_assumed: bool = False,
    georeference: Georeferencer | None = None,
) -> Step:
    """The mission step every loop runs: the vehicle to the frame's time, the engine (actions
    first, then the frame observed once), the command out.

    `send` replaces `vehicle.command` where a loop decides what reaches the vehicle (the console
    while the vehicle is busy taking off); `link_assumed` reports the link up to the engine before
    a live vehicle was ever connected (not connected yet is not a lost link). A live
    `georeference` (a camera on the vehicle) maps the frame from the telemetry at its time.
    """
    telemetry = vehicle.advance(frame.timestamp)
    frame = georeferenced(frame, georeference, telemetry)
    if link_assumed:
        telemetry = replace(telemetry, link_ok=True)
    command, snapshot = engine.step(frame, telemetry, actions)
    if send is None:
        vehicle.command(command)
    else:
        send(command, snapshot)
    return Step(telemetry, command, snapshot, frame)


def truth_boxes(frame: Frame) -> list[Box]:
    """The operator's selection for headless runs: every ground-truth target in the first frame."""
    return [t.box for t in frame.truth or () if t.in_frame]


def run_mission(
    frames: Iterable[Frame],
    engine: MissionEngine,
    vehicle: Vehicle,
    targets: Sequence[Box] | None = None,
    time_scale: float | None = None,
    on_step: StepHook | None = None,
    landing_timeout_s: float = 120.0,
    georeference: Georeferencer | None = None,
    read_ahead: bool = True,
    stop: StopRequest | None = None,
) -> MissionResult:
    """Fly one mission. `targets` are marked on the first frame (default: its ground truth);
    a live `georeference` maps each frame from the vehicle's telemetry (`step_mission`).
    `read_ahead=False` for a live source: it keeps only its newest frames itself, and frames
    queued here would be old by the time the engine got them. Once `stop` is requested the
    loop ends before its next step, `ended_by` "interrupted" (no landing is waited for); with a
    `stop`, a KeyboardInterrupt after the request (the asker ran out of patience) ends it so too.
    """
    clock = MissionClock(time_scale)
    engine.auto_start = True  # no operator here: start once the marked targets are observed
    vehicle.start(engine.config.altitude)
    pending: list[Action] = []
    path: list[tuple[float, float, float]] = []
    order_changes: list[tuple[int, tuple[int, ...]]] = []
    distance, count, ended_by = 0.0, 0, "source ended"
    telemetry: Telemetry | None = None
    last_order: tuple[int, ...] | None = None
    catches: dict[int, tuple[float, float, float]] = {}
    first_intercepts: dict[int, tuple[float, float]] = {}
    # the next frames are read while the engine works on this one
    ahead = prefetched(frames) if read_ahead else _unbuffered(frames)
    stepping = stop.step if stop is not None else contextlib.nullcontext
    if stop is not None:
        stop.listen()
    try:
        for frame in ahead:
            if stop is not None and stop.requested:
                ended_by = "interrupted"
                break
            if count == 0:
                boxes = truth_boxes(frame) if targets is None else targets
                pending += [AddTarget(b) for b in boxes]
            clock.wait(frame.timestamp, None if stop is None else stop.wakeup)
            if stop is not None and stop.requested:
                ended_by = "interrupted"
                break
            with stepping():  # a stop signal is never let in here (a recording's write)
                step = step_mission(frame, engine, vehicle, pending, georeference=georeference)
                telemetry, snap, frame, pending = step.telemetry, step.snapshot, step.frame, []
                if path:
                    distance += math.dist(path[-1][1:], telemetry.position)
                path.append((frame.timestamp, *telemetry.position))
                count += 1
                if snap.mission is MissionState.ACTIVE and snap.order != last_order:  # flying
                    order_changes.append((frame.index, snap.order))
                    last_order = snap.order
                    if not first_intercepts:
                        first_intercepts = {
                            s.target_id: s.intercept_point
                            for s in snap.targets
                            if s.intercept_point
                        }
                for s in snap.targets:
                    if s.visited_at is not None and s.target_id not in catches:
                        catches[s.target_id] = (frame.timestamp, *telemetry.position)
                if on_step is not None:
                    pending = list(on_step(frame, snap) or ())
            if snap.mission in (MissionState.LANDING, MissionState.COMPLETE):
                ended_by = "home"
                break
    except KeyboardInterrupt:
        if stop is None or not stop.requested:
            raise
        ended_by = "interrupted"  # stopped between steps where no frame came (a stalled stream)
    finally:
        ahead.close()  # the source has stopped (its report, its file) once this returns
        if stop is not None:
            stop.acknowledge()  # what is left (the landing, closing files) is not to be cut
    landed = False
    if telemetry is not None and engine.state in (MissionState.LANDING, MissionState.COMPLETE):
        landed = _land(vehicle, telemetry, landing_timeout_s, clock, stop)
        ended_by = "complete" if landed and engine.summary().completed else "home"
    if stop is not None and stop.requested and not landed:  # once landed, the stop changed nothing
        ended_by = "interrupted"
    return MissionResult(
        engine.summary(),
        distance,
        landed,
        count,
        ended_by,
        path,
        order_changes,
        catches,
        first_intercepts,
    )


def _unbuffered(frames: Iterable[Frame]) -> Generator[Frame, None, None]:
    """The frames as they come; closing this closes the source's generator too (yield from)."""
    yield from frames


def _land(
    vehicle: Vehicle,
    telemetry: Telemetry,
    timeout_s: float,
    clock: MissionClock,
    stop: StopRequest | None,
) -> bool:
    """Command LAND and let the vehicle come down; True once it reports on the ground (False
    as soon as a `stop` is requested: the landing is then not waited for)."""
    vehicle.command(Command(CommandKind.LAND))
    t = telemetry.time
    deadline = t + timeout_s
    while t < deadline and not (stop is not None and stop.requested):
        t += 0.1
        clock.wait(t)
        telemetry = vehicle.advance(t)
        if not telemetry.in_air:
            return True
    return False
