"""Offboard setpoints from engine commands."""

from __future__ import annotations

import math

import pytest

from gcs.link.setpoints import SetpointLimits, setpoint_for
from pipeline.types import Command, CommandKind

LIM = SetpointLimits(max_speed=15.0, brake_accel=3.0, arrive_radius=0.3, max_climb=2.0)


def sp(cmd: Command, pos=(0.0, 0.0), alt=10.0, hold_at=(0.0, 0.0)):
    return setpoint_for(cmd, pos, alt, 45.0, hold_at, 10.0, LIM)


def test_far_goto_flies_at_the_commanded_speed_towards_the_point() -> None:
    s = sp(Command(CommandKind.GOTO, position=(300.0, 400.0), speed=8.0))
    assert s.position is None
    assert s.velocity is not None
    ve, vn, vu = s.velocity
    assert math.hypot(ve, vn) == pytest.approx(8.0)
    assert (ve / vn) == pytest.approx(300 / 400)
    assert vu == 0.0
    assert s.yaw_deg == pytest.approx(math.degrees(math.atan2(300, 400)))


def test_within_its_braking_distance_a_goto_is_the_point_itself() -> None:
    """From v_max^2 / (2 a) out (37.5 m at 15 m/s and 3 m/s^2) the autopilot brakes onto the
    point from its own state: a braking velocity from late telemetry would overshoot."""
    for d in (6.0, 37.4):
        s = sp(Command(CommandKind.GOTO, position=(d, 0.0), speed=15.0, altitude=20.0))
        assert s.velocity is None
        assert s.position == (d, 0.0, 20.0)
        assert s.yaw_deg == pytest.approx(90.0)  # facing the point (east)
    s = sp(Command(CommandKind.GOTO, position=(37.6, 0.0), speed=15.0))
    assert s.position is None
    assert s.velocity is not None
    assert math.hypot(*s.velocity[:2]) == pytest.approx(15.0)
    s = sp(Command(CommandKind.GOTO, position=(11.0, 0.0), speed=8.0))  # 10.7 m at 8 m/s
    assert s.velocity is not None
    assert math.hypot(*s.velocity[:2]) == pytest.approx(8.0)


def test_inside_the_arrival_radius_the_point_is_held() -> None:
    s = sp(Command(CommandKind.GOTO, position=(5.1, 5.0), altitude=20.0), pos=(5.0, 5.0))
    assert s.velocity is None
    assert s.position == (5.1, 5.0, 20.0)


def test_speed_is_capped_and_altitude_error_becomes_a_bounded_climb() -> None:
    s = sp(Command(CommandKind.VELOCITY, velocity=(30.0, 40.0), altitude=30.0), alt=10.0)
    assert s.velocity is not None
    assert math.hypot(*s.velocity[:2]) == pytest.approx(15.0)
    assert s.velocity[2] == pytest.approx(2.0)  # 20 m low -> climb at the limit
    s = sp(Command(CommandKind.VELOCITY, velocity=(1.0, 0.0)), alt=10.5)
    assert s.velocity is not None
    assert s.velocity[2] == pytest.approx(-0.5)


def test_hold_keeps_the_hold_point_and_a_goto_home_flies_there() -> None:
    s = sp(Command(CommandKind.HOLD), pos=(9.0, 9.0), hold_at=(7.0, 8.0))
    assert s.position == (7.0, 8.0, 10.0)
    s = sp(Command(CommandKind.GOTO, position=(0.0, 0.0), speed=5.0), pos=(0.0, 100.0))
    assert s.velocity is not None
    assert s.velocity[0] == pytest.approx(0.0)
    assert s.velocity[1] == pytest.approx(-5.0)


def test_goto_without_a_position_is_rejected() -> None:
    with pytest.raises(ValueError, match="position"):
        sp(Command(CommandKind.GOTO))
