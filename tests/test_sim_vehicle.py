"""The simulated autopilot's logic, its fault-injecting relay and the sim-vehicle command line."""

from __future__ import annotations

import math
import socket
import time

import pytest
from waits import wait_until

from gcs.cli import main
from gcs.link.setpoints import Setpoint
from gcs.sim.autopilot import Autopilot, AutopilotConfig, Mode
from gcs.sim.faults import FaultPlan, parse_outage
from gcs.sim.relay import FaultyRelay, UdpEndpoint
from pipeline.errors import ConfigError
from pipeline.vehicle import KinematicLimits


def flying(alt: float = 10.0, **config: object) -> tuple[Autopilot, float]:
    ap = Autopilot(AutopilotConfig(takeoff_alt=alt, **config))  # type: ignore[arg-type]
    assert ap.arm() is None
    assert ap.takeoff() is None
    t = 0.0
    while ap.mode is not Mode.HOLD:
        t += 0.05
        ap.step(t)
        assert t < 30, "take-off never finished"
    return ap, t


def run(ap: Autopilot, t: float, seconds: float, setpoint: Setpoint | None = None) -> float:
    end = t + seconds
    while t < end:
        t += 0.05
        if setpoint is not None:
            ap.offboard_setpoint(setpoint)
        ap.step(t)
    return t


def test_takeoff_climbs_at_the_climb_rate_then_holds() -> None:
    ap, t = flying(10.0)
    s = ap.state()
    assert s.altitude == pytest.approx(10.0, abs=0.06)
    assert t == pytest.approx(10.0 / KinematicLimits().climb_rate, abs=0.2)
    assert s.in_air
    assert s.armed
    assert s.mode is Mode.HOLD


def test_takeoff_needs_arming_and_arming_needs_battery() -> None:
    ap = Autopilot()
    assert ap.takeoff() == "not armed"
    low = Autopilot(AutopilotConfig(battery_start=0.1))
    assert low.arm() == "battery critical"


def test_offboard_needs_a_live_setpoint_stream_and_follows_velocity() -> None:
    ap, t = flying()
    assert ap.request_mode(Mode.OFFBOARD) == "no offboard setpoint stream"
    sp = Setpoint(velocity=(3.0, 4.0, 0.0))
    ap.offboard_setpoint(sp)
    assert ap.request_mode(Mode.OFFBOARD) is None
    t = run(ap, t, 4.0, sp)
    s = ap.state()
    assert s.velocity == pytest.approx((3.0, 4.0), abs=0.05)
    assert s.heading_deg == pytest.approx(math.degrees(math.atan2(3, 4)), abs=1.0)


def test_offboard_loss_falls_back_to_hold_and_says_so() -> None:
    ap, t = flying()
    sp = Setpoint(velocity=(5.0, 0.0, 0.0))
    ap.offboard_setpoint(sp)
    ap.request_mode(Mode.OFFBOARD)
    t = run(ap, t, 2.0, sp)
    t = run(ap, t, ap.config.offboard_loss_s + 0.2)  # the stream stops
    assert ap.mode is Mode.HOLD
    assert any("offboard setpoints lost" in m for m in ap.messages)
    t = run(ap, t, 3.0)
    assert ap.state().ground_speed < 0.1


def test_vertical_velocity_setpoint_changes_altitude_at_that_rate() -> None:
    ap, t = flying(10.0)
    sp = Setpoint(velocity=(0.0, 0.0, 1.0))
    ap.offboard_setpoint(sp)
    ap.request_mode(Mode.OFFBOARD)
    t = run(ap, t, 5.0, sp)
    assert ap.state().altitude == pytest.approx(15.0, abs=0.5)


def test_reposition_respects_the_speed_and_stops_on_the_point() -> None:
    ap, t = flying()
    assert ap.reposition((60.0, 0.0), 10.0, 5.0) is None
    top = 0.0
    for _ in range(400):
        t = run(ap, t, 0.05)
        top = max(top, ap.state().ground_speed)
    s = ap.state()
    assert top == pytest.approx(5.0, abs=0.05)
    assert s.position == pytest.approx((60.0, 0.0), abs=0.05)
    assert ap.mode is Mode.HOLD


def test_rtl_flies_home_lands_and_disarms() -> None:
    ap, t = flying()
    ap.reposition((40.0, 30.0), None, None)
    t = run(ap, t, 10.0)
    assert ap.return_to_launch() is None
    t = run(ap, t, 30.0)
    s = ap.state()
    assert not s.armed
    assert not s.in_air
    assert s.mode is Mode.READY
    assert s.position == pytest.approx((0.0, 0.0), abs=0.5)
    assert "landed: disarmed" in ap.messages
    assert ap.land() == "not flying"


def test_critical_battery_returns_home() -> None:
    ap, t = flying(10.0, battery_start=0.18, endurance_s=200.0)
    ap.reposition((100.0, 0.0), None, None)
    t = run(ap, t, 10.0)
    assert ap.mode in (Mode.RETURN_TO_LAUNCH, Mode.LAND)
    assert any("battery critical" in m for m in ap.messages)


def test_fault_plans_are_checked() -> None:
    with pytest.raises(ConfigError, match="packet loss"):
        FaultPlan(packet_loss=1.5)
    with pytest.raises(ConfigError, match="T1 < T2"):
        FaultPlan(outage=(5.0, 3.0))
    with pytest.raises(ConfigError, match="A:B"):
        parse_outage("5-8")
    assert parse_outage("20:23") == (20.0, 23.0)
    assert FaultPlan(outage=(1.0, 2.0)).in_outage(1.5)
    with pytest.raises(ConfigError, match="udpin"):
        UdpEndpoint.parse("tcp://127.0.0.1:5760")


def test_a_gap_with_an_outage_inside_it_is_the_outages() -> None:
    """The simulator leaves a setpoint gap out of its count when an outage fell inside it."""
    once = FaultPlan(outage=(5.0, 8.0))
    assert once.outage_between(4.9, 5.1)
    assert once.outage_between(6.0, 6.1)
    assert not once.outage_between(4.0, 4.9)
    assert not once.outage_between(8.0, 9.0)
    every = FaultPlan(outage_every=(60.0, 4.0))  # silent 56-60, 116-120, ...
    assert every.outage_between(55.9, 56.1)
    assert every.outage_between(117.0, 117.2)
    assert not every.outage_between(60.0, 60.5)
    assert not every.outage_between(100.0, 115.9)
    assert every.outage_between(100.0, 130.0)


def _relay(plan: FaultPlan) -> tuple[FaultyRelay, socket.socket, socket.socket]:
    """A relay between a fake autopilot socket and a fake ground station listening socket."""
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.5)
    relay = FaultyRelay(UdpEndpoint("udpout", "127.0.0.1", gcs.getsockname()[1]), plan)
    relay.start()
    sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    return relay, sim, gcs


def _inner(relay: FaultyRelay) -> tuple[str, int]:
    return ("127.0.0.1", int(relay.inner_url.rsplit(":", 1)[1]))


def test_relay_drops_the_planned_share_of_datagrams_reproducibly() -> None:
    counts = []
    for _ in range(2):
        relay, sim, gcs = _relay(FaultPlan(packet_loss=0.2, seed=3))
        try:
            for i in range(500):
                sim.sendto(b"%d" % i, _inner(relay))
                if i % 50 == 0:
                    time.sleep(0.01)
            stats = relay.stats
            assert wait_until(lambda s=stats: s.forwarded + s.dropped == 500, 5)
            counts.append((relay.stats.forwarded, relay.stats.dropped))
        finally:
            relay.close()
            sim.close()
            gcs.close()
    assert counts[0] == counts[1]  # same seed, same dice
    forwarded, dropped = counts[0]
    assert forwarded + dropped == 500
    assert dropped / 500 == pytest.approx(0.2, abs=0.05)


def test_relay_adds_latency_and_goes_silent_in_an_outage() -> None:
    relay, sim, gcs = _relay(FaultPlan(latency_s=0.15, outage=(0.6, 5.0)))
    relay.fault_origin = time.monotonic()  # the first arming starts the fault clock
    try:
        sent = time.monotonic()
        sim.sendto(b"hello", _inner(relay))
        data, _ = gcs.recvfrom(100)
        assert data == b"hello"
        assert time.monotonic() - sent >= 0.15
        while time.monotonic() - relay.fault_origin < 0.7:
            time.sleep(0.02)
        sim.sendto(b"lost", _inner(relay))
        with pytest.raises(TimeoutError):
            gcs.recvfrom(100)
        assert relay.stats.dropped == 1
    finally:
        relay.close()
        sim.close()
        gcs.close()


def test_cli_runs_an_autopilot_that_sends_mavlink(capsys: pytest.CaptureFixture[str]) -> None:
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(3.0)
    url = f"udpout://127.0.0.1:{gcs.getsockname()[1]}"
    try:
        assert main(["sim-vehicle", "--connect", url, "--duration", "1.6", "--status"]) == 0
        data, _ = gcs.recvfrom(2048)
    finally:
        gcs.close()
    assert data[0] == 0xFD  # a MAVLink 2 frame
    out = capsys.readouterr().out
    assert f"autopilot on {url}" in out
    assert "READY" in out  # the one-line status
    assert "disarmed" in out


def test_cli_rejects_bad_settings_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim-vehicle", "--time-scale", "100", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert "--time-scale must be 0.1..20" in err
    assert "Traceback" not in err
    with pytest.raises(SystemExit):
        main(["sim-vehicle", "--outage", "soon"])
    assert main(["sim-vehicle", "--connect", "serial:///dev/null", "--packet-loss", "5"]) == 2
    assert "expected udpin://" in capsys.readouterr().err
