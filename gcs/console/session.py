"""The console's mission loop: source, engine and vehicle stepped off the UI thread.

It runs the same step as `pipeline.mission.run_mission` (`step_mission`: the vehicle to the
frame's time, the engine with the operator's queued actions, the command out) paced by the same
`MissionClock`, made interactive: a worker thread calls `run()`, the UI queues operator requests
with the methods below (each runs in the loop thread between two steps, so the engine is only
ever touched by one thread) and polls `latest()` and `drain()` on its own timer. Nothing here
blocks the UI: a slow planner or a vehicle call slows this thread only. What the operator may do
now is `gcs.console.refusals`; connecting, taking off and landing are `gcs.console.vehicle_ops`.

The mission clock never runs backwards: a seek moves the video, and time goes on from where it
was by one frame interval, so the engine and the vehicle see an ordinary (if surprising) next
frame. When the video ends during a mission the drone is sent home on the last frame.
"""

from __future__ import annotations

import math
import queue
import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from gcs.console import refusals
from gcs.console.feed import FrameFeed
from gcs.console.vehicle_ops import Severity, VehicleOps
from gcs.console.vehicles import VehicleLink
from pipeline.clock import MissionClock
from pipeline.engine import (
    Action,
    AddTarget,
    HoldMission,
    MissionEngine,
    MissionState,
    RemoveTarget,
    ReturnHome,
    Snapshot,
    StartMission,
)
from pipeline.mission import step_mission, truth_boxes
from pipeline.types import Frame

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
TRAIL_POINTS = 400
TRAIL_SPACING_S = 0.2
CATCH_UP_S = 0.5  # a live vehicle's loop this far behind the wall clock skips video to catch up
# Skipping is normal for a moment (the first frames, a cold plan); the operator is warned only when
# it is sustained: this much video skipped within the last SKIP_WINDOW_S of mission time.
SKIP_WARN_S = 2.0
SKIP_WINDOW_S = 10.0
FLYING_STATES = (MissionState.ACTIVE, MissionState.HELD, MissionState.RETURNING)
WARNING_EVENTS = ("link-lost", "action-refused")  # engine events the operator is warned of


@dataclass(frozen=True)
class LogLine:
    """One line of the event log: engine events and the session's own messages alike."""

    time: float
    kind: str
    text: str
    severity: Severity = "information"  # a warning or an error is also a toast


@dataclass(frozen=True)
class SessionView:
    """Everything the screen shows, published after each step (immutable, safe across threads)."""

    seq: int
    frame: Frame
    snapshot: Snapshot
    trail: tuple[tuple[float, float], ...]
    playing: bool
    speed: float
    video_s: float  # position in the source
    duration_s: float | None
    source: str
    link: str
    link_name: str
    busy: str | None  # a vehicle operation in flight ("take-off", "connect", ...)
    ended: bool  # the source has no more frames
    landing: bool = False  # the operator's land is in force (the engine's commands wait)
    end_reason: str | None = None  # why the drone was sent home, once it was


class MissionSession:
    """Owns the feed, the engine and the vehicle link; one thread steps them."""

    def __init__(
        self,
        feed: FrameFeed,
        engine: MissionEngine,
        link: VehicleLink,
        speed: float = 1.0,
        playing: bool = True,
        mark_truth: bool = False,
    ) -> None:
        self.feed, self.engine, self.link = feed, engine, link
        self.clock = MissionClock(speed)
        self.playing = playing
        self.mark_truth = mark_truth  # mark every ground-truth target of the first frame
        # called with every step's frame and snapshot in the loop thread (the live view records)
        self.on_step: Callable[[Frame, Snapshot], object] | None = None
        self._queue: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._pending: list[Action] = []
        self._log: deque[LogLine] = deque(maxlen=2000)
        self._log_lock = threading.Lock()
        self._latest: SessionView | None = None
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_POINTS)
        self._trail_t = -math.inf
        self._seq = 0
        self._frame: Frame | None = None
        self._last_t: float | None = None
        self._offset = 0.0
        self._seeked = False
        self._ended = False
        self._step_once = not playing  # a paused session still shows its first frame
        self.ops = VehicleOps(link, self._say)
        self._skipped_s = 0.0  # video skipped to keep pace with a live vehicle
        self._skips: deque[tuple[float, float]] = deque()  # (mission time, seconds skipped)
        self._warned_skip_at = -math.inf
        self._end_reason: str | None = None

    # -- requests from the UI (any thread) -------------------------------------------------------

    def submit(self, fn: Callable[[], None]) -> None:
        self._queue.put(fn)
        self._wake.set()

    def act(self, action: Action) -> None:
        """Queue an engine action for the next step (start, hold, mark, remove, ...)."""
        self.submit(lambda: self._engine_action(action))

    def play(self) -> None:
        self.submit(lambda: self._set_playing(True))

    def pause(self) -> None:
        self.submit(lambda: self._set_playing(False))

    def step(self) -> None:
        """One frame while paused."""
        self.submit(lambda: setattr(self, "_step_once", True))

    def seek(self, delta_s: float) -> None:
        self.submit(lambda: self._seek(delta_s))

    def set_speed(self, speed: float) -> None:
        self.submit(lambda: self._set_speed(speed))

    def connect(self) -> None:
        self.submit(lambda: self._vehicle_request(self.ops.connect))

    def take_off(self) -> None:
        self.submit(lambda: self._vehicle_request(self._take_off))

    def land(self) -> None:
        self.submit(self._land)

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()

    def safe_stop(self) -> str:
        """Stop the loop and leave the vehicle safe, home or down as the mission's `safe_stop`
        says; what happened, for the operator."""
        self.stop()
        return self.link.safe_stop(self.engine.config.safe_stop)

    def lag_s(self) -> float:
        """How far the loop is behind the wall clock now (0 paused, unpaced or ahead): the
        screen redraws less while it is late (`gcs.console.pacing`)."""
        t = self._last_t
        if not self.playing or t is None:
            return 0.0
        return max(0.0, self.clock.behind(t))

    @property
    def skipped_s(self) -> float:
        """Video skipped so far to keep pace with a live vehicle."""
        return self._skipped_s

    @property
    def speed(self) -> float:
        """The replay speed: mission time per wall-clock second."""
        return self.clock.rate or math.inf

    @speed.setter
    def speed(self, speed: float) -> None:
        self.clock.rate = speed

    # -- what the UI reads (any thread) ----------------------------------------------------------

    def latest(self) -> SessionView | None:
        return self._latest

    def drain(self) -> list[LogLine]:
        """Log lines since the last call."""
        with self._log_lock:
            out = list(self._log)
            self._log.clear()
        return out

    def refusal(self, what: str) -> refusals.NotNow | None:
        """Why `what` (an operator action's check name) cannot be done now, or None if it can."""
        view = self._latest
        state = refusals.ConsoleState(
            snapshot=view.snapshot if view else None,
            ended=view is not None and view.ended,
            linked=view is not None and view.link in ("connected", "in-process"),
            connected=view is not None and view.link == "connected",
            busy=view.busy if view else None,
            live=self.link.live,
            fixed_speed=self.link.fixed_speed,
        )
        return refusals.refusal(what, state)

    # -- the loop (the worker thread) ------------------------------------------------------------

    def run(self) -> None:
        """Step until `stop()`; paced to the wall clock at `speed`."""
        try:
            if self.link.live:
                self._vehicle_request(self.ops.connect)
            while not self._stop.is_set():
                self._wait_until_due()
                if self._stop.is_set():
                    break
                self.tick()
        except Exception as exc:  # a bug must reach the operator, not die silently in a thread
            self._say("error", f"mission loop stopped: {type(exc).__name__}: {exc}", "error")
            raise
        finally:
            self.close()

    def close(self) -> None:
        self.ops.close()

    def tick(self) -> bool:
        """Run queued requests, then step a frame if playing (or asked to); True if it did."""
        while True:
            try:
                self._queue.get_nowait()()
            except queue.Empty:
                break
        if self.ops.poll():
            self._republish()
        self._pending += self.ops.released()
        if not (self.playing or self._step_once) or self._stop.is_set():
            return False
        if not self._step_once:
            self._catch_up()
        self._step_once = False
        frame = self._next_frame()
        if frame is None:
            return False
        self._step(frame)
        return True

    def _wait_until_due(self) -> None:
        """Sleep until the next frame is due or a request arrives."""
        if not (self.playing or self._step_once) or self._frame is None:
            if not self.playing and not self._step_once:
                self._wake.wait(0.1)
                self._wake.clear()
            return
        if self._last_t is None:
            return
        self.clock.anchor(self._last_t)  # a (re)start paces from the frame on the screen
        if not self._step_once:
            self.clock.wait(self._last_t + self._frame_interval(), self._wake)

    def _catch_up(self) -> None:
        """A live vehicle flies on the wall clock whatever the loop does: when tracking cannot keep
        up, skip video (and mission time with it) rather than fall ever further behind."""
        if not self.link.live or self._last_t is None or self._ended:
            return
        behind = self.clock.behind(self._last_t)
        if behind < CATCH_UP_S or self._frame is None:
            return
        self.feed.seek(self._frame.timestamp + behind)  # not a seek: the clock jumps with it
        self._skipped_s += behind
        now = self._last_t
        self._skips.append((now, behind))
        while self._skips and self._skips[0][0] < now - SKIP_WINDOW_S:
            self._skips.popleft()
        recent = sum(s for _, s in self._skips)
        if recent >= SKIP_WARN_S and now - self._warned_skip_at >= 60.0:
            self._warned_skip_at = now
            self._say(
                "source",
                f"tracking is slower than real time: {recent:.1f} s of video skipped in the "
                f"last {SKIP_WINDOW_S:g} s to keep up with the drone (targets can be lost on "
                "skipped frames; fewer targets or a faster machine help)",
                "warning",
            )

    def _frame_interval(self) -> float:
        fps = getattr(self.feed, "fps", None)
        return 1.0 / fps if fps else 1.0 / 30.0

    def _next_frame(self) -> Frame | None:
        frame = None if self._ended else self.feed.next_frame()
        if frame is None and self._frame is None:
            self.playing = False
            self._say("source", "the source has no frames", "error")
            return None
        if frame is None:  # the video ended: hold its last picture, let the clock run on
            if not self._ended:
                self._ended = True
                self._on_source_end()
            snap = self._latest.snapshot if self._latest else None
            if snap is None or snap.mission not in (*FLYING_STATES, MissionState.LANDING):
                self.playing = False
                self._republish()  # the screen (and the refusals) learn that the video ended
                return None
            frame = self._frame
        assert frame is not None
        t = frame.timestamp + self._offset
        if self._last_t is not None and (self._seeked or self._ended or t <= self._last_t):
            t = self._last_t + self._frame_interval()
            self._offset = t - frame.timestamp
        self._seeked = False
        self._frame = frame
        return replace(frame, timestamp=t) if t != frame.timestamp else frame

    def _on_source_end(self) -> None:
        snap = self._latest.snapshot if self._latest else None
        if snap is not None and snap.mission in (MissionState.ACTIVE, MissionState.HELD):
            self._pending.append(ReturnHome())
            self._say("source", "the video ended: returning home", "warning")
        else:
            self._say("source", "end of the video", "information")

    def _step(self, frame: Frame) -> None:
        if self._latest is None and self.mark_truth:
            boxes = truth_boxes(frame)
            self._pending[:0] = [AddTarget(b) for b in boxes]
            if not boxes:
                self._say(
                    "source", "the source has no ground truth to mark targets from", "warning"
                )
        actions, self._pending = self._pending, []
        step = step_mission(
            frame,
            self.engine,
            self.link.vehicle,
            actions,
            send=self.ops.send,
            link_assumed=not self.ops.connected_once,
            georeference=self.feed.georeference,
        )
        snap, tel, frame = step.snapshot, step.telemetry, step.frame
        for event in snap.events:
            severity: Severity = "warning" if event.kind in WARNING_EVENTS else "information"
            self._say(event.kind, event.message, severity, event.time)
            if event.kind in ("returning", "mission-ended-early") and self._end_reason is None:
                self._end_reason = str(event.data.get("reason", event.message))
        for text in self.link.messages():
            self._say("vehicle", text)
        if frame.timestamp - self._trail_t >= TRAIL_SPACING_S:
            self._trail.append(tel.position)
            self._trail_t = frame.timestamp
        self._last_t = frame.timestamp
        self._publish(frame, snap)
        if self.on_step is not None:
            self.on_step(frame, snap)

    def _publish(self, frame: Frame, snap: Snapshot) -> None:
        self._seq += 1
        duration = self.feed.duration_s
        busy = self.ops.busy
        self._latest = SessionView(
            seq=self._seq,
            frame=self._frame or frame,
            snapshot=snap,
            trail=tuple(self._trail),
            playing=self.playing,
            speed=self.speed,
            video_s=(self._frame or frame).timestamp,
            duration_s=duration,
            source=self.feed.label,
            link=self.link.status(),
            link_name=self.link.name,
            busy=busy,
            ended=self._ended,
            landing=self.ops.landing,
            end_reason=self._end_reason,
        )

    def _republish(self) -> None:
        """Refresh the view after a request that changed no frame (pause, speed, link)."""
        if self._latest is not None and self._frame is not None:
            self._publish(self._frame, self._latest.snapshot)

    def say(self, kind: str, text: str) -> None:
        """A line of the event log from outside the loop (the log's lines under --debug)."""
        self._say(kind, text)

    def _say(
        self, kind: str, text: str, severity: Severity = "information", t: float | None = None
    ) -> None:
        when = t if t is not None else (self._last_t or 0.0)
        with self._log_lock:
            self._log.append(LogLine(when, kind, text, severity))

    # -- requests, run in the loop thread ---------------------------------------------------------

    def _engine_action(self, action: Action) -> None:
        if not self.playing:
            self._step_once = True  # on a paused video, step a frame so the action takes effect
        if isinstance(action, StartMission):
            tel = self._latest.snapshot.telemetry if self._latest else None
            if tel is None or not tel.in_air:
                self._vehicle_request(lambda: self._take_off(then=[action]))
                return
        if isinstance(action, RemoveTarget | ReturnHome):
            self.ops.lift_landing()
        self._pending.append(action)

    def _set_playing(self, playing: bool) -> None:
        if playing and self._ended and not self._flying():
            self._say("source", "the video has ended; seek back to replay it", "warning")
            return
        self.playing = playing
        self.clock.restart()
        if not playing and self.link.live and self._flying():
            self._say("source", "video paused: the drone holds where it is", "warning")
            self.ops.hold()
        self._republish()

    def _flying(self) -> bool:
        snap = self._latest.snapshot if self._latest else None
        return bool(snap and (snap.mission in FLYING_STATES or snap.telemetry.in_air))

    def _seek(self, delta_s: float) -> None:
        if self._frame is None:
            return
        duration = self.feed.duration_s or math.inf
        target = min(max(0.0, self._frame.timestamp + delta_s), duration)
        self.feed.seek(target)
        self._ended, self._seeked = False, True
        self.clock.restart()
        if not self.playing:
            self._step_once = True  # show the new picture
        self._say("source", f"seek to {target:.1f} s")

    def _set_speed(self, speed: float) -> None:
        if self.link.fixed_speed is not None:
            return
        self.speed = speed
        self._republish()

    def _vehicle_request(self, start: Callable[[], None]) -> None:
        """Start a vehicle operation; show it at once if it runs on (a live link's side thread)."""
        start()
        if self.ops.busy is not None:
            self._republish()

    def _take_off(self, then: Sequence[Action] = ()) -> None:
        self.ops.take_off(self.engine.config.altitude, then)

    def _land(self) -> None:
        snap = self._latest.snapshot if self._latest else None
        if snap is not None and snap.mission is MissionState.ACTIVE:
            self._pending.append(HoldMission())
        self._vehicle_request(self.ops.land)
