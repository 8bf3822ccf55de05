"""Why an operator action cannot be done right now: the console's refusal policy.

The app asks before it acts (`MissionSession.refusal`), so an impossible key press gets a notice
saying why instead of reaching the engine. The answer is a `NotNow` whose `reason` is an enum:
the app decides on the reason (wait for a busy vehicle, say, rather than give up) and shows the
message; nothing parses the message.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from pipeline.snapshot import MissionState, Snapshot
from pipeline.target_book import GONE


class Unavailable(enum.Enum):
    """Why an action is not available now (the engine's own are `pipeline.actions.Refusal`)."""

    BUSY = "busy"  # a vehicle operation is in flight: wait for it
    NO_TARGETS = "no-targets"
    NOT_IDLE = "not-idle"  # the mission has already started
    NO_LINK = "no-link"
    NOT_FLYING = "not-flying"  # the mission (or the drone) is not in the air
    NOT_HELD = "not-held"
    ALREADY_FLYING = "already-flying"
    ON_THE_GROUND = "on-the-ground"
    NO_CONNECTION_NEEDED = "no-connection-needed"  # the in-process drone
    ALREADY_CONNECTED = "already-connected"
    FIXED_SPEED = "fixed-speed"  # a live vehicle's clock sets the replay speed
    VIDEO_ENDED = "video-ended"  # nothing moves on the last picture: no target to track


@dataclass(frozen=True)
class NotNow:
    """An action the console will not do now: why, and the operator's one-line message."""

    reason: Unavailable
    message: str


@dataclass(frozen=True)
class ConsoleState:
    """What the refusal policy looks at: the last step's snapshot and the link."""

    snapshot: Snapshot | None
    linked: bool  # connected, or the in-process drone
    connected: bool  # a live link that is up
    busy: str | None  # the vehicle operation in flight ("take-off", "connect", ...)
    live: bool  # a live vehicle (not the in-process drone)
    fixed_speed: float | None  # the replay speed a live vehicle imposes
    ended: bool = False  # the video has ended: its last picture is held


def active_targets(snap: Snapshot) -> int:
    """Targets still to visit (not visited, not lost for good)."""
    return sum(t.state not in GONE for t in snap.targets)


BUSY_CHECKS = ("take_off", "land", "connect", "start")  # what waits for a vehicle operation


def refusal(what: str, state: ConsoleState) -> NotNow | None:
    """Why `what` (an operator action's check name, `gcs.console.actions`) cannot be done now,
    or None if it can."""
    snap = state.snapshot
    mission = snap.mission if snap else MissionState.IDLE
    in_air = bool(snap and snap.telemetry.in_air)
    if state.busy and what in BUSY_CHECKS:
        return NotNow(Unavailable.BUSY, f"wait: {state.busy} in progress")
    no_link = NotNow(Unavailable.NO_LINK, "no vehicle link: connect first (c)")
    if what == "start":
        if not snap or active_targets(snap) == 0:
            message = "mark a target first: drag a box on the video, or press m"
            return NotNow(Unavailable.NO_TARGETS, message)
        if mission is not MissionState.IDLE:
            return NotNow(Unavailable.NOT_IDLE, f"the mission is already {mission.value}")
        return no_link if not state.linked and not in_air else None
    if what == "hold" and mission is not MissionState.ACTIVE:
        return NotNow(Unavailable.NOT_FLYING, "the mission is not flying")
    if what == "resume" and mission is not MissionState.HELD:
        return NotNow(Unavailable.NOT_HELD, "the mission is not held")
    if what == "return" and not (mission in (MissionState.ACTIVE, MissionState.HELD) or in_air):
        return NotNow(Unavailable.NOT_FLYING, "the drone is not flying")
    if what == "replan" and not (snap and active_targets(snap)):
        return NotNow(Unavailable.NO_TARGETS, "no targets to plan for")
    if what == "take_off":
        if not state.linked:
            return no_link
        return NotNow(Unavailable.ALREADY_FLYING, "already flying") if in_air else None
    if what == "land" and not in_air:
        return NotNow(Unavailable.ON_THE_GROUND, "the drone is on the ground")
    if what == "connect":
        if not state.live:
            message = "the in-process drone needs no connection"
            return NotNow(Unavailable.NO_CONNECTION_NEEDED, message)
        if state.connected:
            return NotNow(Unavailable.ALREADY_CONNECTED, "already connected")
        return None
    if what == "speed" and state.fixed_speed is not None:
        message = f"the replay runs at x{state.fixed_speed:g} with a live vehicle"
        return NotNow(Unavailable.FIXED_SPEED, message)
    if what == "mark" and state.ended:
        message = "the video has ended: seek back ([) to mark a target on a moving picture"
        return NotNow(Unavailable.VIDEO_ENDED, message)
    if what == "delete" and not (snap and snap.targets):
        return NotNow(Unavailable.NO_TARGETS, "no target to delete")
    return None
