"""Recovery: noticing that the link or the vehicle slipped out of our hands, and what to do.

Pure decisions, called by the link's control loop (`MavsdkVehicle`), which acts on them: the link
is lost when nothing (heartbeat or position) was heard for `timeout_s`, and restored when it is
heard again; while we fly, one that left offboard for HOLD is taken back, and one that switched to
RTL or LAND by itself is a failsafe that ends the mission and that we leave alone. A vehicle found
disarmed on the ground restarted only if its boot time says so (it went backwards); otherwise it
landed by itself (a failsafe landing), which ends the mission too: never a new take-off.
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
        self.linked = False  # the link has been up once (later ups are restorations)

    def update(self, now: float, heard: float) -> LinkChange:
        ok = now - heard < self.timeout_s
        if ok == self.ok:
            return LinkChange.NONE
        first, self.ok, self.linked = not self.linked, ok, True
        if not ok:
            return LinkChange.LOST
        return LinkChange.UP if first else LinkChange.RESTORED


class Verdict(enum.Enum):
    FINE = "fine"
    RECOVER = "recover"  # take control back (re-enter offboard, or take off after a restart)
    FAILSAFE = "failsafe"  # the autopilot is flying its own RTL or LAND: leave it be, it ends


def check_vehicle(
    control: ControlMode, override: Override | None, armed: bool, in_air: bool, mode: str
) -> Verdict:
    """While we fly: is the vehicle down (a restart or a landing of its own, `remedy` tells), or
    has it left our control by itself?"""
    if not armed and not in_air:
        return Verdict.RECOVER
    if control in (ControlMode.OFFBOARD, ControlMode.GOTO) and override is None:
        if mode in ("RETURN_TO_LAUNCH", "LAND"):
            return Verdict.FAILSAFE
        if mode == "HOLD" and control is ControlMode.OFFBOARD:
            return Verdict.RECOVER
    return Verdict.FINE


class Remedy(enum.Enum):
    NOTHING = "nothing"
    TAKE_OFF = "take-off"  # the autopilot restarted: arm and take off again
    REENTER = "re-enter"  # flying, but not in offboard: enter it again
    ENDED = "ended"  # it landed and disarmed by itself: the mission is over, nothing to take


def remedy(control: ControlMode, armed: bool, in_air: bool, mode: str, restarted: bool) -> Remedy:
    """What recovering means now, from fresh telemetry; `restarted`: the boot time went back."""
    if not armed and not in_air:
        return Remedy.TAKE_OFF if restarted else Remedy.ENDED
    if control in (ControlMode.OFFBOARD, ControlMode.IDLE) and mode != "OFFBOARD":
        return Remedy.REENTER
    return Remedy.NOTHING
