"""The vehicle link's parts on their own: NED/ENU, control transitions, recovery decisions."""

from __future__ import annotations

import threading

import pytest

from gcs.link.control import Control, ControlMode, Override
from gcs.link.recovery import LinkChange, LinkWatch, Remedy, Verdict, check_vehicle, remedy
from gcs.link.telemetry import enu_to_ned, ned_to_enu, rebooted


def test_ned_and_enu_swap_the_horizontal_axes_and_flip_the_vertical() -> None:
    assert ned_to_enu((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)
    assert enu_to_ned(ned_to_enu((1.0, 2.0, 3.0))) == (1.0, 2.0, 3.0)


def test_control_changes_only_along_its_transitions() -> None:
    control = Control(threading.RLock())
    assert control.mode is ControlMode.IDLE
    control.enter(ControlMode.GOTO)  # offboard refused at the first entry
    with pytest.raises(RuntimeError, match="from goto to offboard"):
        control.enter(ControlMode.OFFBOARD)
    control.took_off()
    control.to_autopilot(Override.LAND)
    assert (control.mode, control.override, control.flying) == (
        ControlMode.AUTOPILOT,
        Override.LAND,
        False,  # landing was asked for: not something to recover from
    )
    control.enter(ControlMode.OFFBOARD)  # taken back from the autopilot


def test_the_link_is_lost_after_the_timeout_and_restored_when_heard_again() -> None:
    watch = LinkWatch(1.5)
    assert watch.update(10.0, 9.9) is LinkChange.UP
    assert watch.update(11.0, 9.9) is LinkChange.NONE
    assert watch.update(11.5, 9.9) is LinkChange.LOST
    assert not watch.ok
    assert watch.update(12.0, 11.9) is LinkChange.RESTORED


def test_a_restart_or_a_hold_is_recovered_from_and_a_failsafe_left_alone() -> None:
    offboard = ControlMode.OFFBOARD
    assert check_vehicle(offboard, None, True, True, "OFFBOARD") is Verdict.FINE
    assert check_vehicle(offboard, None, False, False, "HOLD") is Verdict.RECOVER  # down
    assert check_vehicle(offboard, None, True, True, "HOLD") is Verdict.RECOVER
    assert check_vehicle(offboard, None, True, True, "RETURN_TO_LAUNCH") is Verdict.FAILSAFE
    assert check_vehicle(offboard, Override.RETURN, True, True, "RETURN_TO_LAUNCH") is (
        Verdict.FINE  # the operator's own RTL
    )
    goto = ControlMode.GOTO
    assert check_vehicle(goto, None, True, True, "LAND") is Verdict.FAILSAFE
    assert check_vehicle(goto, None, True, True, "HOLD") is Verdict.FINE  # goto flies in HOLD
    # Down on the ground: a restart only when the boot time says so, else it landed by itself.
    assert remedy(offboard, False, False, "HOLD", True) is Remedy.TAKE_OFF
    assert remedy(offboard, False, False, "READY", False) is Remedy.ENDED
    assert remedy(offboard, True, True, "HOLD", False) is Remedy.REENTER
    assert remedy(goto, True, True, "HOLD", False) is Remedy.NOTHING


def test_a_restart_is_a_boot_time_that_went_back() -> None:
    assert rebooted(120_000, 800)
    assert not rebooted(120_000, 119_500)  # reports a little out of order
    assert not rebooted(120_000, 121_000)
