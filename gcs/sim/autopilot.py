"""The simulated autopilot's flight logic: modes, arming, setpoints and failsafes, without I/O.

It behaves like a PX4 multicopter as seen from a ground station: it takes off to the requested
altitude and then holds, flies offboard velocity or position setpoints while they keep coming,
falls back to Hold when they stop (PX4's offboard-loss failsafe), flies DO_REPOSITION goals in
Hold, returns home and lands on RTL, lands and disarms on LAND, and returns home when the battery
is critical. The motion itself is `pipeline.vehicle.KinematicVehicle` (bounded speed, acceleration
and climb rate), driven with the same `Command`s the engine uses.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from gcs.link.setpoints import Setpoint
from pipeline.types import Command, CommandKind
from pipeline.vehicle import KinematicLimits, KinematicVehicle, stopping_point


class Mode(enum.Enum):
    """The flight modes the simulator reports (named as MAVSDK's FlightMode members)."""

    READY = "READY"
    TAKEOFF = "TAKEOFF"
    HOLD = "HOLD"
    OFFBOARD = "OFFBOARD"
    RETURN_TO_LAUNCH = "RETURN_TO_LAUNCH"
    LAND = "LAND"


@dataclass(frozen=True)
class AutopilotConfig:
    """Vehicle limits and failsafe timings (defaults close to a PX4 quadrotor)."""

    limits: KinematicLimits = field(default_factory=KinematicLimits)  # the paper's drone
    endurance_s: float = 1200.0  # flight time on a full battery at hover
    battery_start: float = 1.0  # remaining share at power-up
    battery_critical: float = 0.15  # below this the vehicle returns home (PX4 BAT_CRIT_THR)
    offboard_loss_s: float = 1.0  # no setpoint for this long -> Hold (PX4 COM_OF_LOSS_T)
    setpoint_fresh_s: float = 0.5  # offboard is only entered with setpoints this recent
    land_disarm_s: float = 2.0  # disarm this long after touchdown (PX4 COM_DISARM_LAND)
    takeoff_alt: float = 2.5  # metres, until the ground station sets MIS_TAKEOFF_ALT
    swap_battery: bool = False  # a full battery after every landing (long soak runs)


@dataclass(frozen=True, slots=True)
class State:
    """A snapshot of the simulated vehicle for telemetry."""

    time: float
    position: tuple[float, float]  # east, north metres from home
    velocity: tuple[float, float]  # east, north m/s
    altitude: float  # metres above home
    climb_rate: float  # m/s, up positive
    heading_deg: float
    battery: float
    mode: Mode
    armed: bool
    in_air: bool
    landing: bool
    taking_off: bool

    @property
    def ground_speed(self) -> float:
        return math.hypot(*self.velocity)


class Autopilot:
    """The flight logic of one simulated multicopter; all times are the simulator's clock (s).

    Every public method returns the reason as a string when it refuses (None when it accepts),
    so the MAVLink side can reject the command with it instead of silently ignoring it.
    """

    def __init__(
        self,
        config: AutopilotConfig | None = None,
        position: tuple[float, float] = (0.0, 0.0),
        t0: float = 0.0,
    ) -> None:
        self.config = config or AutopilotConfig()
        self._body = KinematicVehicle(self.config.limits, position=position)
        self._body.command(Command(CommandKind.HOLD, altitude=0.0))
        self._t = t0
        self.mode = Mode.READY
        self.armed = False
        self.battery = self.config.battery_start
        self.takeoff_alt = self.config.takeoff_alt
        self.messages: list[str] = []  # status texts for the ground station, drained by the server
        self._setpoint: Setpoint | None = None
        self._setpoint_t = -math.inf
        self._alt_target = 0.0
        self._prev_alt = 0.0
        self._climb = 0.0
        self._touchdown_t: float | None = None
        self._last = self._body.advance(t0)
        self._rtl_for_battery = False
        self._heading = 0.0

    # ---- commands from the ground station -------------------------------------------------

    def arm_refusal(self) -> str | None:
        """Why the vehicle would not arm now (None: it would)."""
        if not self.armed and self.battery <= self.config.battery_critical:
            return "battery critical"
        return None

    def arm(self) -> str | None:
        why = self.arm_refusal()
        if why is None:
            self.armed = True
        return why

    def disarm(self) -> str | None:
        if self._last.in_air:
            return "in air"
        self.armed = False
        self.mode = Mode.READY
        return None

    def takeoff(self) -> str | None:
        if not self.armed:
            return "not armed"
        if self.mode is Mode.TAKEOFF:  # a retransmitted command: the ack was lost
            return None
        if self._last.in_air:
            return "already flying"
        self._alt_target = self.takeoff_alt
        self._touchdown_t = None
        self._drive(Command(CommandKind.HOLD, altitude=self.takeoff_alt))
        self.mode = Mode.TAKEOFF
        return None

    def request_mode(self, mode: Mode) -> str | None:
        """A mode change asked for by the ground station (DO_SET_MODE)."""
        if mode is Mode.OFFBOARD:
            if self._t - self._setpoint_t > self.config.setpoint_fresh_s:
                return "no offboard setpoint stream"
            if not self._last.in_air:
                return "not flying"
            self.mode = Mode.OFFBOARD
            self._follow_setpoint()
            return None
        if mode is Mode.RETURN_TO_LAUNCH:
            return self.return_to_launch()
        if mode is Mode.LAND:
            return self.land()
        if mode is Mode.HOLD:
            return self.hold()
        if mode is Mode.TAKEOFF:
            return self.takeoff()
        return f"mode {mode.value} not supported"

    def hold(self) -> str | None:
        if not self._last.in_air:
            return "not flying"
        self.mode = Mode.HOLD
        s = self._last
        stop = stopping_point(s.position, s.velocity, self.config.limits.max_accel)
        self._drive(Command(CommandKind.GOTO, position=stop, altitude=self._alt()))
        return None

    def reposition(
        self, position: tuple[float, float], altitude: float | None, speed: float | None
    ) -> str | None:
        """DO_REPOSITION: fly to the point in Hold mode, as PX4 does."""
        if not (self.armed and self._last.in_air):
            return "not flying"
        self.mode = Mode.HOLD
        alt = self._alt() if altitude is None else max(altitude, 1.0)
        self._drive(Command(CommandKind.GOTO, position=position, speed=speed, altitude=alt))
        return None

    def return_to_launch(self) -> str | None:
        if not self._last.in_air:
            return "not flying"
        self.mode = Mode.RETURN_TO_LAUNCH
        self._drive(Command(CommandKind.GOTO, position=(0.0, 0.0), altitude=self._alt()))
        return None

    def land(self) -> str | None:
        if not self._last.in_air:
            return "not flying"
        self.mode = Mode.LAND
        self._drive(Command(CommandKind.LAND))
        return None

    def offboard_setpoint(self, sp: Setpoint) -> None:
        """A setpoint arrived; it steers the vehicle only while in OFFBOARD."""
        self._setpoint, self._setpoint_t = sp, self._t
        if self.mode is Mode.OFFBOARD:
            self._follow_setpoint()

    # ---- time -----------------------------------------------------------------------------

    def step(self, t: float) -> State:
        """Advance the vehicle to time `t` and apply the failsafes."""
        dt = max(0.0, t - self._t)
        self._t = t
        if self.mode is Mode.OFFBOARD:
            if t - self._setpoint_t > self.config.offboard_loss_s:
                self.messages.append("offboard setpoints lost: holding position")
                self.hold()
            else:
                self._integrate_climb(dt)
        self._last = self._body.advance(t)
        if self._last.ground_speed > 0.3:  # below that a multicopter keeps its heading
            self._heading = self._last.heading_deg
        self._climb = (self._last.altitude - self._prev_alt) / dt if dt > 0 else 0.0
        self._prev_alt = self._last.altitude
        self._drain_battery(dt)
        self._transitions()
        return self.state()

    def state(self) -> State:
        s = self._last
        return State(
            time=self._t,
            position=s.position,
            velocity=s.velocity,
            altitude=s.altitude,
            climb_rate=self._climb,
            heading_deg=self._heading,
            battery=self.battery,
            mode=self.mode,
            armed=self.armed,
            in_air=s.in_air,
            landing=self.mode is Mode.LAND and s.in_air,
            taking_off=self.mode is Mode.TAKEOFF,
        )

    @property
    def distance_flown(self) -> float:
        return self._body.distance_flown

    # ---- internals ------------------------------------------------------------------------

    def _alt(self) -> float:
        return max(self._last.altitude, 1.0)

    def _drive(self, cmd: Command) -> None:
        if cmd.altitude is not None:
            self._alt_target = cmd.altitude
        self._body.command(cmd)

    def _follow_setpoint(self) -> None:
        sp = self._setpoint
        if sp is None:
            return
        if sp.velocity is not None:
            ve, vn, _ = sp.velocity
            self._drive(Command(CommandKind.VELOCITY, velocity=(ve, vn), altitude=self._alt_target))
        elif sp.position is not None:
            e, n, up = sp.position
            self._drive(Command(CommandKind.GOTO, position=(e, n), altitude=max(up, 0.5)))

    def _integrate_climb(self, dt: float) -> None:
        """A vertical velocity setpoint moves the altitude target at that rate (then clamped)."""
        sp = self._setpoint
        if sp is None or sp.velocity is None or sp.position is not None:
            return
        rate = self.config.limits.climb_rate
        climb = max(-rate, min(rate, sp.velocity[2]))
        self._alt_target = max(0.5, self._alt_target + climb * dt)
        self._follow_setpoint()

    def _drain_battery(self, dt: float) -> None:
        if not (self.armed and self._last.in_air):
            return
        # Hover costs 1/endurance per second; flying fast costs up to 30 % more.
        load = 1.0 + 0.3 * self._last.ground_speed / self.config.limits.max_speed
        self.battery = max(0.0, self.battery - load * dt / self.config.endurance_s)
        if self.battery <= self.config.battery_critical and not self._rtl_for_battery:
            self._rtl_for_battery = True
            self.messages.append(f"battery critical ({self.battery:.0%}): returning to launch")
            if self.mode not in (Mode.LAND, Mode.RETURN_TO_LAUNCH):
                self.return_to_launch()

    def _transitions(self) -> None:
        s = self._last
        if self.mode is Mode.TAKEOFF and s.altitude >= self.takeoff_alt - 0.05:
            self.hold()
        elif self.mode is Mode.RETURN_TO_LAUNCH and s.ground_speed < 0.2:
            if math.hypot(*s.position) < 0.5:
                self.land()
        elif self.mode is Mode.LAND and not s.in_air:
            if self._touchdown_t is None:
                self._touchdown_t = self._t
            elif self._t - self._touchdown_t >= self.config.land_disarm_s:
                self.armed = False
                self.mode = Mode.READY
                self.messages.append("landed: disarmed")
                if self.config.swap_battery:
                    self.battery, self._rtl_for_battery = 1.0, False
                    self.messages.append("battery swapped")
