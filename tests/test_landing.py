"""Landing at home: the engine orders LAND only where it comes down inside the home radius, and
the link's setpoints bring the vehicle to rest over home even when its telemetry is late.

An autopilot's LAND brakes and descends where it is (the simulator at 6 m/s^2: 19 m from
15 m/s), so where LAND is ordered is where the vehicle comes down."""

from __future__ import annotations

import collections
import dataclasses
import math

import pytest

from gcs.experiments import paper_config
from gcs.link.setpoints import SetpointLimits, setpoint_for
from gcs.sim.autopilot import Autopilot, Mode, State
from pipeline.actions import AddTarget, ReturnHome, StartMission
from pipeline.engine import MissionEngine, MissionState
from pipeline.engine_config import EngineConfig
from pipeline.mission import run_mission, truth_boxes
from pipeline.observe import TruthObserver
from pipeline.types import Command, CommandKind, Telemetry
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene


class LateLink:
    """The simulator's autopilot flown as the MAVSDK link flies it (`setpoint_for` every
    `tick` s), with every telemetry report `lag` s old when the link and the engine read it:
    a loaded ground station at a sped-up clock (0.25 s late at 4x is 1 s of vehicle time)."""

    def __init__(self, lag: float, tick: float = 0.2) -> None:
        self.autopilot = Autopilot()
        self.lag, self.tick = lag, tick
        self._cmd = Command(CommandKind.HOLD)
        self._t = 0.0  # the autopilot's clock: take-off, then the mission's time from `_t0`
        self._t0 = 0.0
        self._seen: collections.deque[State] = collections.deque()
        self._alt = 0.0

    def start(self, altitude: float) -> None:
        self._alt = altitude
        self.autopilot.arm()
        self.autopilot.takeoff_alt = altitude
        self.autopilot.takeoff()
        while self.autopilot.mode is Mode.TAKEOFF:
            self._step(self._t + self.tick)
        self.autopilot.offboard_setpoint(self._setpoint())
        assert self.autopilot.request_mode(Mode.OFFBOARD) is None
        self._t0 = self._t

    def command(self, cmd: Command) -> None:
        if cmd.kind is CommandKind.LAND and self._cmd.kind is not CommandKind.LAND:
            assert self.autopilot.land() is None
        self._cmd = cmd

    def advance(self, t: float) -> Telemetry:
        while self._t < self._t0 + t - 1e-9:
            if self.autopilot.mode is Mode.OFFBOARD:
                self.autopilot.offboard_setpoint(self._setpoint())
            self._step(min(self._t0 + t, self._t + self.tick))
        s = self._late()
        return Telemetry(
            time=t,
            position=s.position,
            velocity=s.velocity,
            altitude=s.altitude,
            heading_deg=s.heading_deg,
            flight_mode=s.mode.value,
            armed=s.armed,
            in_air=s.in_air,
        )

    def close(self) -> None:
        pass

    def _step(self, t: float) -> None:
        self._t = t
        self._seen.append(self.autopilot.step(t))

    def _late(self) -> State:
        """The newest report at least `lag` s old (the oldest while none is yet)."""
        while len(self._seen) > 1 and self._seen[1].time <= self._t - self.lag:
            self._seen.popleft()
        return self._seen[0]

    def _setpoint(self):
        s = self._late()
        return setpoint_for(
            self._cmd,
            s.position,
            s.altitude,
            s.heading_deg,
            s.position,
            self._alt,
            SetpointLimits(),
        )


@pytest.mark.parametrize("lag", [0.0, 1.0, 2.0])
def test_the_vehicle_lands_within_the_home_radius_whatever_the_telemetry_lag(lag: float) -> None:
    spec = load_scenario("paper-single")
    engine = MissionEngine(paper_config(spec), observer=TruthObserver())
    link = LateLink(lag)
    result = run_mission(SyntheticScene(spec, seed=0), engine, link)
    assert result.ended_by == "complete"
    s = link.autopilot.state()
    assert not s.in_air
    assert math.hypot(*s.position) <= engine.config.home_radius + 0.5


def test_a_drone_that_overshot_home_is_not_landed_where_it_turns_round() -> None:
    """Home reached at 15 m/s: the drone runs on 19 m, stops there and comes back. Stopped out
    there it is slow, but LAND would put it down 19 m from home; it lands once LAND's braking
    stops it over home."""
    scene = iter(SyntheticScene(load_scenario("paper-single"), seed=0))
    engine = MissionEngine(EngineConfig(), observer=TruthObserver())
    frame = next(scene)
    start = Telemetry(time=0.0, position=(40.0, 0.0), in_air=True, armed=True)
    actions = [AddTarget(b) for b in truth_boxes(frame)] + [StartMission(), ReturnHome()]
    engine.step(frame, start, actions)
    # passing home, then braking at 6 m/s^2 to a stop at -18.75 m, then flying back at 5 m/s
    path = [(-0.5 - 15.0 * i / 30 + 3.0 * (i / 30) ** 2, -15.0 + 6.0 * i / 30) for i in range(76)]
    path += [(-18.75 + 5.0 * i / 30, 5.0) for i in range(1, 109)] + [(-0.9, 0.0)] * 30
    kinds, states = [], []
    for i, (x, vx) in enumerate(path, start=1):
        tel = dataclasses.replace(start, time=i / 30, position=(x, 0.0), velocity=(vx, 0.0))
        command, snap = engine.step(next(scene), tel)
        kinds.append(command.kind)
        states.append(snap.mission)
        if command.kind is CommandKind.LAND:  # where braking from here stops: x + v |v| / 2a
            assert abs(x + vx * abs(vx) / 12.0) <= engine.config.home_radius, (x, vx)
            break
    assert "home-reached" in [e.kind for e in engine.events]
    assert kinds[-1] is CommandKind.LAND
    assert MissionState.RETURNING in states
    assert len(kinds) > 76  # on the way back, not where it stopped
