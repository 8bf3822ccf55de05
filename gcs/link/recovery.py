"""Recovery: noticing that the link or the vehicle slipped out of our hands, and what to do.

Pure decisions, called by the link's control loop (`MavsdkVehicle`), which acts on them: the link
is lost when nothing (heartbeat or position) was heard for `timeout_s`, and restored when it is
heard again; while we fly, a vehicle that is disarmed on the ground restarted, one that left
offboard for HOLD is taken back, and one that switched to RTL or LAND by itself is a failsafe we
leave alone.
"""

from __future__ import annotations

import enum

from gcs.link.control import ControlMode, Override


class LinkChange(enum.Enum):
    NONE = "none"  # as it was
    LOST = "lost"  # nothing heard for the timeout
    UP = "up"  # heard for the first time
    RESTORED = "restored"  # heard again after a loss


class LinkWatch:
    """Whether the link is up, from when the vehicle was last heard."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.ok = False
        self._linked = False  # the link has been up once (later ups are restorations)

    def update(self, now: float, heard: float) -> LinkChange:
        ok = now - heard < self.timeout_s
        if ok == self.ok:
            return LinkChange.NONE
        first, self.ok, self._linked = not self._linked, ok, True
        if not ok:
            return LinkChange.LOST
        return LinkChange.UP if first else LinkChange.RESTORED


class Verdict(enum.Enum):
    FINE = "fine"
    RECOVER = "recover"  # take control back (re-enter offboard, or take off after a restart)
    FAILSAFE = "failsafe"  # the autopilot is flying its own RTL or LAND: leave it be


def check_vehicle(
    control: ControlMode, override: Override | None, armed: bool, in_air: bool, mode: str
) -> Verdict:
    """While we fly: has the vehicle restarted, or left offboard by itself?"""
    if not armed and not in_air:
        return Verdict.RECOVER  # the autopilot restarted: disarmed on the ground
    if control is ControlMode.OFFBOARD and mode not in ("OFFBOARD", "UNKNOWN"):
        if mode in ("RETURN_TO_LAUNCH", "LAND") and override is None:
            return Verdict.FAILSAFE
        if mode == "HOLD":
            return Verdict.RECOVER
    return Verdict.FINE


class Remedy(enum.Enum):
    NOTHING = "nothing"
    TAKE_OFF = "take-off"  # the autopilot restarted: arm and take off again
    REENTER = "re-enter"  # flying, but not in offboard: enter it again


def remedy(control: ControlMode, armed: bool, in_air: bool, mode: str) -> Remedy:
    """What recovering means now, from fresh telemetry."""
    if not armed and not in_air:
        return Remedy.TAKE_OFF
    if control in (ControlMode.OFFBOARD, ControlMode.IDLE) and mode != "OFFBOARD":
        return Remedy.REENTER
    return Remedy.NOTHING
