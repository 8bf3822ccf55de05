"""The MAVSDK link against `uavgcs sim-vehicle` subprocesses on loopback, faults included."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from vehicle_fixtures import free_udp_port, link_to, running_sim, status_lines, wait_until

from gcs.link.control import ControlMode
from gcs.link.core import LinkConfig
from gcs.link.mavsdk_vehicle import MavsdkVehicle
from gcs.sim.server import RESEND_S
from pipeline.errors import VehicleError
from pipeline.geodesy import LocalFrame
from pipeline.types import Command, CommandKind, HomePoint, Telemetry

pytestmark = pytest.mark.timeout(90)


def at(goal: tuple[float, float], radius: float = 1.0):
    return lambda t: math.dist(t.position, goal) < radius and t.ground_speed < 0.5


def fly_to(v: MavsdkVehicle, goal: tuple[float, float], speed: float, timeout: float) -> Telemetry:
    v.command(Command(CommandKind.GOTO, position=goal, speed=speed))
    tel = v.wait_for(at(goal), timeout)
    assert tel is not None, f"never reached {goal}: {v.telemetry()} {v.events()}"
    return tel


def test_no_autopilot_is_a_clear_error_within_the_timeout() -> None:
    v = MavsdkVehicle(LinkConfig(url=f"udpin://127.0.0.1:{free_udp_port()}", connect_timeout_s=1))
    t0 = time.monotonic()
    with pytest.raises(VehicleError, match="no autopilot answered"):
        v.start(10.0)
    assert time.monotonic() - t0 < 4.0
    v.close()
    v.close()  # twice is fine


def test_a_whole_flight_offboard(tmp_path: Path) -> None:
    with running_sim(tmp_path) as sim, link_to(sim) as v:
        v.connect()
        with pytest.raises(VehicleError, match="land refused by the vehicle: COMMAND_DENIED"):
            v.land()  # on the ground: the simulator denies it and MAVSDK's reason comes through
        v.start(10.0)
        tel = v.telemetry()
        assert tel.armed
        assert tel.in_air
        assert tel.altitude == pytest.approx(10.0, abs=1.0)
        assert tel.flight_mode == "OFFBOARD"
        assert v.control is ControlMode.OFFBOARD

        tel = fly_to(v, (60.0, 40.0), speed=10.0, timeout=20)
        # lat/lon and local metres agree through the geodesy around the vehicle's home
        e, n, _ = LocalFrame(HomePoint()).to_local(tel.lat_deg, tel.lon_deg, 488.0 + tel.altitude)
        assert (e, n) == pytest.approx(tel.position, abs=0.01)
        assert v.distance_flown == pytest.approx(math.hypot(60, 40), rel=0.1)

        v.command(Command(CommandKind.VELOCITY, velocity=(0.0, -6.0)))
        fast = v.wait_for(lambda t: t.velocity[1] < -5.5, 10)
        assert fast is not None
        assert abs(fast.velocity[0]) < 0.5

        v.hold()  # operator hold overrides the engine until resume
        v.command(Command(CommandKind.GOTO, position=(0.0, 0.0)))
        stopped = v.wait_for(lambda t: t.ground_speed < 0.2, 10)
        assert stopped is not None
        # Held: watched on every telemetry update for half a second, it never drifts off.
        drifted = v.wait_for(lambda t: math.dist(t.position, stopped.position) >= 0.5, 0.5)
        assert drifted is None, drifted
        v.resume()
        fly_to(v, (10.0, 5.0), speed=12.0, timeout=20)

        v.return_to_launch()  # the autopilot's RTL: home, land, disarm
        assert v.control is ControlMode.AUTOPILOT
        v.command(Command(CommandKind.GOTO, position=(50.0, 50.0)))  # ignored while RTL runs
        landed = v.wait_for(lambda t: not t.armed and not t.in_air, 20)
        assert landed is not None
        assert landed.altitude < 0.2
        assert math.hypot(*landed.position) < 1.0
        # Landed on purpose, not mistaken for a restart: it is never re-armed meanwhile.
        assert v.wait_for(lambda t: t.armed, 1.0) is None

        v.resume()  # after an RTL, resume takes off again and hands back to the engine
        assert v.telemetry().in_air
        assert v.control is ControlMode.OFFBOARD
        v.command(Command(CommandKind.LAND))
        assert v.wait_for(lambda t: not t.armed and not t.in_air, 20) is not None

        gaps = v.setpoint_intervals()
        assert len(gaps) > 50
        assert sum(gaps) / len(gaps) < 0.1  # streamed at >= 10 Hz
        events = " | ".join(v.events())
        assert "flying offboard setpoints" in events
        assert "operator: hold" in events
        assert "landed: disarmed" in events


def test_goto_fallback_when_offboard_is_refused(tmp_path: Path) -> None:
    with running_sim(tmp_path, "--no-offboard") as sim, link_to(sim) as v:
        v.start(8.0)
        assert v.control is ControlMode.GOTO
        assert any("offboard" in e and "goto_location" in e for e in v.events())
        tel = fly_to(v, (30.0, -20.0), speed=8.0, timeout=20)
        assert tel.flight_mode == "HOLD"  # PX4 flies DO_REPOSITION in Hold
        v.abort()  # land where it is, and nothing more
        with pytest.raises(VehicleError, match="aborted"):
            v.resume()
        down = v.wait_for(lambda t: not t.in_air, 15)
        assert down is not None
        assert math.dist(down.position, (30.0, -20.0)) < 1.0


def test_restart_without_recovery_fails_with_a_clear_error(tmp_path: Path) -> None:
    with (
        running_sim(tmp_path, "--restart-at", "2") as sim,
        link_to(sim, recover_after_restart=False) as v,
    ):
        v.start(10.0)
        v.command(Command(CommandKind.GOTO, position=(300.0, 0.0), speed=8.0))

        errors: list[str] = []

        def raised() -> bool:
            try:
                v.advance(0.0)
            except VehicleError as exc:
                errors.append(str(exc))
            return bool(errors)

        assert wait_until(raised, 20)
        assert "the autopilot restarted and is disarmed on the ground" in errors[0]


def resend(v: MavsdkVehicle, what: str, call) -> None:
    """The raw action, as MAVSDK would resend it (none of the link's own handling around it)."""
    v._run(v._action(what, call), 10.0)


def resend_until_refused(v: MavsdkVehicle, what: str, call, obeyed_after: float) -> str:
    """Resend the raw action until the vehicle refuses it, and return the refusal. The first copy
    was obeyed no earlier than `obeyed_after` (monotonic, the same clock as the simulator's), so a
    refusal before that plus the simulator's resend window is a copy the window failed to accept."""
    deadline = obeyed_after + RESEND_S + 15.0
    refusal = ""
    while not refusal and time.monotonic() < deadline:
        try:
            resend(v, what, call)  # within the window: acked, whatever the vehicle is doing
        except VehicleError as exc:
            refusal = str(exc)
        else:
            time.sleep(0.2)  # paces the copies; the loop ends on the refusal, not on a sleep
    assert refusal, f"{what} was still accepted {RESEND_S + 15.0:g} s after it was obeyed"
    assert time.monotonic() >= obeyed_after + RESEND_S, f"refused within the window: {refusal}"
    return refusal


def test_a_resent_take_off_is_obeyed_once_and_a_late_one_refused(tmp_path: Path) -> None:
    """MAVSDK resends a command whose ack was lost; the copy may land after the climb is done."""

    def refusals(v: MavsdkVehicle) -> list[str]:
        return [e for e in v.events() if "takeoff refused" in e]

    with running_sim(tmp_path) as sim, link_to(sim) as v:
        before_take_off = time.monotonic()
        v.start(3.0)  # a short climb: the copy below comes well within the resend window
        resend(v, "take-off", lambda a: a.takeoff())
        late: list[str] = []

        def refused() -> bool:  # events are drained as read: keep what was seen
            late.extend(refusals(v))
            return bool(late)

        assert not wait_until(refused, 0.5), late  # the copy was acked, not refused
        assert v.telemetry().flight_mode == "OFFBOARD"  # not thrown back into a take-off
        # past the window: a take-off while flying is a real, refused one
        refusal = resend_until_refused(v, "take-off", lambda a: a.takeoff(), before_take_off)
        assert "COMMAND_DENIED" in refusal
        assert wait_until(lambda: refusals(v) == ["vehicle: takeoff refused: already flying"], 5)


def test_a_resent_landing_after_touchdown_is_acked_and_a_late_one_refused(tmp_path: Path) -> None:
    """At a sped-up clock the vehicle can land and disarm before MAVSDK's resends of a LAND whose
    ack was lost are over: the copy must not turn a finished landing into a refusal."""

    with running_sim(tmp_path, time_scale=8.0) as sim, link_to(sim) as v:
        v.start(3.0)
        before_landing = time.monotonic()
        v.command(Command(CommandKind.LAND))
        assert v.wait_for(lambda t: not t.armed and not t.in_air, 10) is not None
        resend(v, "land", lambda a: a.land())  # within the resend window of the LAND obeyed
        assert not [e for e in v.events() if "refused" in e]
        # past the window: landing a vehicle on the ground is refused
        refusal = resend_until_refused(v, "land", lambda a: a.land(), before_landing)
        assert "land refused by the vehicle" in refusal


def test_until_a_landing_is_acked_the_stream_brakes_where_the_vehicle_is(tmp_path: Path) -> None:
    """The setpoints streamed while LAND waits for its ack (or MAVSDK's resends of it) hold the
    vehicle where it was when the landing was ordered, not at an earlier hold point."""
    with running_sim(tmp_path, time_scale=4.0) as sim, link_to(sim) as v:
        v.start(3.0)
        fly_to(v, (15.0, 0.0), speed=10.0, timeout=20)
        v.command(Command(CommandKind.HOLD))  # a hold here...
        fly_to(v, (45.0, 0.0), speed=10.0, timeout=20)  # ...long before the landing there
        here = v.telemetry().position
        v._land_or_landed = lambda: None  # the LAND is on its way: no ack yet
        v.command(Command(CommandKind.LAND))
        sp = v._current_setpoint()
        assert sp.position is not None
        assert math.dist(sp.position[:2], here) < 1.0


def test_an_outage_during_the_take_off_waits_for_the_link(tmp_path: Path) -> None:
    """The link goes silent 1 s after arming, mid-climb, for longer than the take-off may take:
    the wait for the altitude pauses while the link is down and the take-off goes on after."""
    with (
        running_sim(tmp_path, "--outage", "1:6", time_scale=2.0) as sim,
        link_to(sim, ready_timeout_s=3.0) as v,
    ):
        v.start(10.0)
        events = v.events()
        assert any("link lost" in e for e in events), events
        assert v.telemetry().altitude == pytest.approx(10.0, abs=1.0)
        assert v.control is ControlMode.OFFBOARD


def test_a_landing_ordered_in_an_outage_waits_for_the_link_and_lands(tmp_path: Path) -> None:
    """The engine's LAND falls in an outage (its sends and acks are lost): it is sent again once
    the link is back, within the link-lost policy, instead of failing the mission."""
    with (
        running_sim(tmp_path, "--outage", "5:10", time_scale=2.0) as sim,
        link_to(sim, ready_timeout_s=3.0) as v,
    ):
        v.start(5.0)
        assert v.wait_for(lambda t: not t.link_ok, 15) is not None  # the outage began
        v.command(Command(CommandKind.LAND))  # returns once LAND is acked after the outage
        assert v.wait_for(lambda t: not t.in_air, 20) is not None
        assert not [e for e in v.events() if "refused" in e]


def test_a_take_off_sent_in_an_outage_waits_for_the_link_and_flies(tmp_path: Path) -> None:
    """The next mission's take-off falls in an outage (as after the soak's reconnects): its arm is
    sent again once the link is back, instead of failing with TIMEOUT."""
    with (
        running_sim(tmp_path, "--outage", "5:11", time_scale=4.0) as sim,
        link_to(sim, ready_timeout_s=5.0) as v,
    ):
        v.start(3.0)
        v.command(Command(CommandKind.LAND))
        assert v.wait_for(lambda t: not t.in_air and not t.armed, 20) is not None
        assert v.wait_for(lambda t: not t.link_ok, 15) is not None  # the outage began
        v.start(3.0)
        assert v.telemetry().in_air
        assert v.control is ControlMode.OFFBOARD


def test_a_link_lost_for_good_during_the_take_off_is_an_error_saying_when(tmp_path: Path) -> None:
    with (
        running_sim(tmp_path, "--outage", "1:60", time_scale=2.0) as sim,
        link_to(sim, ready_timeout_s=3.0, link_lost_abort_s=3.0) as v,
        pytest.raises(VehicleError, match=r"link lost: nothing heard .* for 3 s, since"),
    ):
        v.start(10.0)


def test_a_failsafe_landing_ends_the_mission_with_no_take_off_and_no_setpoints(
    tmp_path: Path,
) -> None:
    """The vehicle returns and lands on a critical battery: the link reports the mission ended by
    the vehicle (with what it said), takes off no more, and streams nothing to it on the ground."""
    with running_sim(tmp_path, "--battery", "16", time_scale=4.0) as sim, link_to(sim) as v:
        v.start(10.0)

        errors: list[str] = []

        def ended() -> bool:
            try:
                v.advance(0.0)
            except VehicleError as exc:
                errors.append(str(exc))
            return bool(errors)

        assert wait_until(ended, 60), v.events()
        assert "mission ended by the vehicle" in errors[0]
        assert v.ended_by_vehicle is not None
        assert "battery critical" in v.ended_by_vehicle
        assert wait_until(lambda: not v.telemetry().armed, 20)
        disarmed_at = len(status_lines(sim))
        # Each line's setpoint rate counts the second before it: from the second line after the
        # disarm on, every line covers only time on the ground, and none may see a setpoint.
        three_more = wait_until(lambda: len(status_lines(sim)) >= disarmed_at + 3, 10)
        assert three_more, status_lines(sim)[-6:]
        tel = v.telemetry()
        assert not tel.armed
        assert not tel.in_air
        on_ground = status_lines(sim)[disarmed_at + 1 :]
        assert all("sp= 0.0Hz" in line for line in on_ground), on_ground
        assert all("disarmed" in line for line in on_ground), on_ground
