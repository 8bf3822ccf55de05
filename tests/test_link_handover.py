"""Hand-overs between the link and the autopilot that the soak found racing, over real MAVLink/UDP
against `uavgcs sim-vehicle`: a take-off straight after a landing, before the autopilot's own
disarm (seed 26), and the engine's LAND while a recovery re-enters offboard (seed 37)."""

from __future__ import annotations

from pathlib import Path

import pytest
from vehicle_fixtures import link_to, running_sim, wait_until

from gcs.link.control import ControlMode
from pipeline.types import Command, CommandKind

pytestmark = pytest.mark.timeout(90)


def test_a_take_off_right_after_a_landing_waits_for_the_autopilot_to_disarm(
    tmp_path: Path,
) -> None:
    """The next mission starts the moment the last one's vehicle is on the ground. The autopilot
    disarms it 2 s after touchdown by itself (PX4's COM_DISARM_LAND): armed and sent TAKEOFF in
    that window, the disarm can fall between the two and the take-off is refused. The take-off
    must wait for that disarm (the vehicle says "landed: disarmed") and then climb."""
    with running_sim(tmp_path, time_scale=1.0) as sim, link_to(sim) as v:
        v.start(3.0)
        v.command(Command(CommandKind.LAND))
        down = v.wait_for(lambda t: not t.in_air, 20)
        assert down is not None
        assert down.armed, down  # on the ground, not disarmed yet
        v.events()
        v.start(3.0)  # at once, inside the autopilot's 2 s
        events = v.events()
        said = [i for i, e in enumerate(events) if e == "vehicle: landed: disarmed"]
        flying = [i for i, e in enumerate(events) if e == "flying offboard setpoints"]
        assert said, events
        assert flying, events
        assert said[0] < flying[0], events
        assert v.telemetry().in_air
        assert v.control is ControlMode.OFFBOARD


def test_a_landing_ordered_while_offboard_is_re_entered_is_not_taken_back(tmp_path: Path) -> None:
    """The vehicle drops out of offboard into HOLD (as after an outage) and the link's recovery
    starts re-entering offboard; the engine's LAND comes before the recovery is done. The
    landing wins: no offboard (or goto) is sent over it, the vehicle lands, and no late refusal
    fails the mission."""
    with running_sim(tmp_path, time_scale=1.0) as sim, link_to(sim) as v:
        v.start(5.0)
        v.events()
        v._run(v._action("hold", lambda a: a.hold()), 10.0)  # out of offboard, not by the link
        seen: list[str] = []

        def re_entering() -> bool:
            seen.extend(v.events())
            return any("re-entering offboard" in e for e in seen)

        assert wait_until(re_entering, 10, step=0.01), seen
        v.command(Command(CommandKind.LAND))  # the recovery's 0.5 s of setpoints are under way
        down = v.wait_for(lambda t: not t.in_air, 20)
        seen.extend(v.events())
        assert down is not None, (v.telemetry(), seen)
        assert v.control is ControlMode.AUTOPILOT
        assert not [e for e in seen if "flying offboard" in e or "goto_location" in e], seen
        v.advance(0.0)  # raises the link's error, if a refusal was taken for the mission's
