"""Guidance on straight-line motions: a goto far off, then the final approach's velocity."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.guidance import Guidance, GuidanceConfig, exit_time
from pipeline.motion import Motion
from pipeline.types import CommandKind

VIEW = np.array([[-80.0, 60.0], [80.0, 60.0], [80.0, -60.0], [-80.0, -60.0]])  # 160 m x 120 m


def line(p: tuple[float, float], v: tuple[float, float]) -> Motion:
    return Motion.constant_velocity(0.0, p, v)


def test_far_from_the_target_the_drone_flies_to_where_they_meet() -> None:
    guidance = Guidance(GuidanceConfig(drone_speed=15.0, final_approach=30.0))
    command = guidance.pursue(0.0, np.zeros(2), line((50.0, 0.0), (0.0, 5.0)), VIEW)
    assert command.kind is CommandKind.GOTO
    east, north = command.position
    # They meet where |(50, 5 t)| = 15 t: t = 50 / sqrt(200), north = 5 t.
    assert east == pytest.approx(50.0)
    assert north == pytest.approx(5.0 * 50.0 / np.sqrt(200.0), rel=1e-3)


def test_on_the_final_approach_it_matches_the_target_or_flies_flat_out() -> None:
    target = line((10.0, 0.0), (0.0, 5.0))
    matched = Guidance(GuidanceConfig(drone_speed=15.0, approach_time=1.0))
    command = matched.pursue(0.0, np.zeros(2), target, VIEW)
    assert command.kind is CommandKind.VELOCITY
    assert command.velocity == pytest.approx((10.0, 5.0))  # v_target + r / T
    flat_out = Guidance(GuidanceConfig(drone_speed=15.0, match_velocity=False))
    speed = np.hypot(*flat_out.pursue(0.0, np.zeros(2), target, VIEW).velocity)
    assert speed == pytest.approx(15.0)


def test_the_aim_never_leaves_the_ground_the_camera_sees() -> None:
    guidance = Guidance(GuidanceConfig(drone_speed=15.0))
    command = guidance.pursue(0.0, np.zeros(2), line((70.0, 0.0), (10.0, 0.0)), VIEW)
    assert command.position[0] == pytest.approx(80.0)
    assert exit_time(np.zeros(2), np.array([0.0, 1.0]), VIEW) == pytest.approx(60.0)


def test_the_drone_passes_a_target_on_the_side_of_the_next_leg() -> None:
    then = np.array([50.0, 40.0])  # where the tour goes next, 30 m north of the still target
    target = line((50.0, 10.0), (0.0, 0.0))
    guidance = Guidance(GuidanceConfig(drone_speed=15.0, final_approach=30.0, pass_offset=2.0))
    assert guidance.pursue(0.0, np.zeros(2), target, VIEW, then).position == pytest.approx(
        (50.0, 12.0)
    )
    centre = Guidance(GuidanceConfig(drone_speed=15.0, final_approach=30.0))
    assert centre.pursue(0.0, np.zeros(2), target, VIEW, then).position == pytest.approx(
        (50.0, 10.0)
    )
    # on the final approach the gap is closed to the shifted point: (50, 12) - (45, 12) in 1 s
    close = guidance.pursue(0.0, np.array([45.0, 12.0]), target, VIEW, then)
    assert close.velocity == pytest.approx((5.0, 0.0))
    # nearer than the offset: the aim goes no further than the next point itself
    near = guidance.pursue(0.0, np.zeros(2), target, VIEW, np.array([50.0, 11.0]))
    assert near.position == pytest.approx((50.0, 11.0))
