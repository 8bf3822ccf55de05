"""The operator's actions on a mission, and why the engine may refuse one.

Actions reach the engine with a frame (`MissionEngine.step`), which checks and applies each of them
before it observes that frame: an action the mission cannot take now is refused with a `Refusal`
(reported to the caller in the step's snapshot and logged as an `action-refused` event) and the
other actions of the step are applied all the same. A refusal changes nothing, so no face of the
product ever needs to step a frame a second time.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from pipeline.types import Box


@dataclass(frozen=True)
class AddTarget:
    box: Box


@dataclass(frozen=True)
class RemoveTarget:
    target_id: int


@dataclass(frozen=True)
class StartMission:
    pass


@dataclass(frozen=True)
class HoldMission:
    pass


@dataclass(frozen=True)
class ResumeMission:
    pass


@dataclass(frozen=True)
class ReturnHome:
    pass


@dataclass(frozen=True)
class ReplanNow:
    pass


Action = (
    AddTarget | RemoveTarget | StartMission | HoldMission | ResumeMission | ReturnHome | ReplanNow
)


class Refusal(enum.Enum):
    """Why the engine did not take an action (the message says it in words)."""

    BAD_BOX = "bad-box"  # the box cannot start a track on this frame
    NO_SUCH_TARGET = "no-such-target"  # removing a target that is not (or no longer) marked
    NOTHING_TO_VISIT = "nothing-to-visit"  # starting with no target to fly for
    NOT_IDLE = "not-idle"  # starting a mission that has already started
    NOT_ACTIVE = "not-active"  # holding a mission that is not flying its tour
    NOT_HELD = "not-held"  # resuming a mission that is not held
    NOT_UNDERWAY = "not-underway"  # returning home from a mission already going home or done
    TOO_MANY_TARGETS = "too-many-targets"  # marking one more than the planner's cap


@dataclass(frozen=True)
class RefusedAction:
    """One action the engine did not take in a step, why, and the operator's one-line message."""

    action: Action
    reason: Refusal
    message: str
