"""The simulated vehicle on the network: MAVSDK server plugins around the autopilot logic.

`SimVehicle` presents itself as a PX4 quadrotor (autopilot component 1 of system 1): heartbeats
of MAV_TYPE_QUADROTOR and MAV_AUTOPILOT_PX4 with PX4 custom modes (see `heartbeat`), home, global
and local position, velocity, attitude, battery, GPS, landed state, SYS_STATUS with the pre-arm
check bit and SYSTEM_TIME (time since this boot), so a MAVSDK ground station finds it healthy and
armable and any other reads its modes. Arming, takeoff and PX4 mode changes go through
ActionServer; DO_REPOSITION, LAND, RETURN_TO_LAUNCH and DO_CHANGE_SPEED are taken from
MavlinkDirectServer and acked here. The command protocol holds for every command: a refused one is
acked DENIED with a status text saying why, one nobody here handles UNSUPPORTED. Offboard
setpoints arrive as SET_POSITION_TARGET_LOCAL_NED / GLOBAL_INT messages.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mavlink_direct_server import MavlinkDirectServer, MavlinkMessage
from mavsdk.plugins.param_server import ParamServer, ParamServerError
from mavsdk.plugins.telemetry_server import (
    AngularVelocityBody,
    Battery,
    EulerAngle,
    FixType,
    GpsInfo,
    Heading,
    LandedState,
    Position,
    PositionNed,
    PositionVelocityNed,
    RawGps,
    StatusText,
    StatusTextType,
    TelemetryServer,
    VelocityNed,
    VtolState,
)

from gcs.sim.autopilot import Autopilot, AutopilotConfig, Mode, State
from gcs.sim.faults import FaultPlan
from gcs.sim.heartbeat import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_STATE_ACTIVE,
    MAV_STATE_CRITICAL,
    MAV_STATE_STANDBY,
    Identity,
    rewrite_heartbeats,
)
from gcs.sim.mavlink_messages import (
    COMMAND_NAMES,
    HANDLED_COMMANDS,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_REPOSITION,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    SIM_COMMANDS,
    BadMessageError,
    command_ack,
    decode_mode,
    decode_reposition,
    decode_setpoint,
    number,
    px4_custom_mode,
    sys_status,
    system_time,
    unsupported_ack,
)
from gcs.sim.relay import FaultyRelay, UdpEndpoint
from pipeline.errors import ConfigError
from pipeline.geodesy import LocalFrame
from pipeline.types import HomePoint

_G = 9.80665
# MAVSDK resends a command whose ack it missed, for about 1.5 s (3 retries of 0.5 s), with
# `confirmation` left at 0: on a lossy link a copy can arrive after the take-off, landing or return
# it repeats is done, and the vehicle would refuse it. A copy this soon after one obeyed is acked
# as accepted (wall s).
RESEND_S = 3.0
_ONCE_COMMANDS = (MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH)


@dataclass(frozen=True)
class SimConfig:
    """How the simulator runs: where it connects, how fast its clock goes, what goes wrong."""

    connect: str = "udpout://127.0.0.1:14540"
    time_scale: float = 1.0  # vehicle seconds per wall-clock second
    home: HomePoint = field(default_factory=HomePoint)
    telemetry_hz: float = 25.0  # position, velocity and attitude; the rest at 2 Hz
    allow_offboard: bool = True  # False: Offboard.start() is refused, only goto works
    faults: FaultPlan = field(default_factory=FaultPlan)
    autopilot: AutopilotConfig = field(default_factory=AutopilotConfig)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_scale) and 0.1 <= self.time_scale <= 20.0):
            raise ConfigError(f"--time-scale must be 0.1..20, got {self.time_scale:g}")
        if not 1.0 <= self.telemetry_hz <= 100.0:
            raise ConfigError(f"telemetry rate must be 1..100 Hz, got {self.telemetry_hz:g}")


@dataclass
class SimStatus:
    """What `--status` prints once a second."""

    elapsed: float
    state: State
    setpoint_hz: float
    forwarded: int
    dropped: int
    restarts: int
    # The longest time from a setpoint received in OFFBOARD to the next, no outage between them
    # (what PX4's offboard-loss failsafe watches), ms; 0 until there were two.
    setpoint_gap_ms: float = 0.0

    def line(self) -> str:
        s = self.state
        e, n = s.position
        return (
            f"t={self.elapsed:6.1f}s sim={s.time:6.1f}s {s.mode.value:<16} "
            f"{'armed' if s.armed else 'disarmed':<8} alt={s.altitude:5.1f}m "
            f"pos=({e:7.1f},{n:7.1f}) v={math.hypot(*s.velocity):4.1f}m/s "
            f"batt={s.battery:4.0%} sp={self.setpoint_hz:4.1f}Hz "
            f"pkts={self.forwarded} lost={self.dropped} restarts={self.restarts} "
            f"gap={self.setpoint_gap_ms:.0f}ms"
        )


class _MavlinkSide:
    """One boot of the autopilot's MAVSDK instance and its server plugins.

    No ActionServer: it acks arming, take-off and mode changes by rules of its own (it rejects
    Hold, RTL and Land by DO_SET_MODE outright), so every command is taken here and acked with
    what the autopilot decided."""

    def __init__(self, url: str, sim: SimVehicle) -> None:
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
        component = self.mavsdk.server_component()
        self.params = ParamServer(component)
        self.telemetry = TelemetryServer(component)
        self.direct = MavlinkDirectServer(component)
        for name in ("CAL_ACC0_ID", "CAL_GYRO0_ID", "CAL_MAG0_ID"):
            self.params.provide_param_int(name, 1)
        self.params.provide_param_int("SYS_HITL", 0)
        self.params.provide_param_float("MIS_TAKEOFF_ALT", sim.autopilot.takeoff_alt)
        self.params.provide_param_float("MPC_XY_VEL_MAX", sim.config.autopilot.limits.max_speed)
        for cmd in SIM_COMMANDS:
            self.direct.subscribe_command(cmd, sim.on_command)
        self.direct.subscribe_message("COMMAND_LONG", sim.on_any_command)
        self.direct.subscribe_message("COMMAND_INT", sim.on_any_command)
        self.direct.subscribe_message("SET_POSITION_TARGET_LOCAL_NED", sim.on_setpoint)
        self.direct.subscribe_message("SET_POSITION_TARGET_GLOBAL_INT", sim.on_setpoint)
        self.mavsdk.add_any_connection(url)

    def destroy(self) -> None:
        self.mavsdk.destroy()


class SimVehicle:
    """The simulator process's core: autopilot logic, its MAVLink face and the fault plan."""

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        self.frame = LocalFrame(config.home)
        self._lock = threading.RLock()
        self.autopilot = Autopilot(self._autopilot_config(config.autopilot.battery_start))
        self.restarts = 0
        self._setpoint_times: list[float] = []
        self._offboard_setpoint_at: float | None = None  # fault-plan time of the last, in OFFBOARD
        self.setpoint_gap_s = 0.0  # see SimStatus.setpoint_gap_ms
        self._reposition_speed: float | None = None
        self._obeyed_at: dict[tuple, float] = {}  # a command's fields -> monotonic time obeyed
        self._t0 = time.monotonic()
        self._armed_at: float | None = None  # the fault plan's clock starts at the first arming
        self._booted_at = 0.0  # sim time of the last boot
        self._identity = Identity()
        # Every datagram goes through the relay: it injects the faults and writes the heartbeat.
        relay = FaultyRelay(UdpEndpoint.parse(config.connect), config.faults)
        relay.outgoing = lambda data: rewrite_heartbeats(data, self._identity)
        relay.start()
        self._relay: FaultyRelay | None = relay
        self._url = relay.inner_url
        self._side: _MavlinkSide | None = _MavlinkSide(self._url, self)
        self._prev_vel = (0.0, 0.0)
        self._slow_due = 0.0

    def _autopilot_config(self, battery: float) -> AutopilotConfig:
        """Link timeouts are wall-clock seconds, so they shrink on the sped-up vehicle clock."""
        base, k = self.config.autopilot, self.config.time_scale
        if self.config.faults.low_battery:
            battery = min(battery, base.battery_critical + 0.05)
        return replace(
            base,
            battery_start=battery,
            offboard_loss_s=base.offboard_loss_s * k,
            setpoint_fresh_s=base.setpoint_fresh_s * k,
        )

    # ---- the main loop ---------------------------------------------------------------------

    def elapsed(self) -> float:
        return time.monotonic() - self._t0

    def fault_time(self) -> float:
        """Wall-clock seconds since the first arming (-inf before it): the fault plan's clock."""
        if self._armed_at is None:
            return -math.inf
        return time.monotonic() - self._armed_at

    def sim_time(self) -> float:
        return self.elapsed() * self.config.time_scale

    def run(
        self,
        stop: threading.Event | None = None,
        duration: float | None = None,
        status: Callable[[SimStatus], None] | None = None,
    ) -> None:
        """Step and publish at the telemetry rate until `stop` is set or `duration` passes."""
        stop = stop or threading.Event()
        period = 1.0 / self.config.telemetry_hz
        next_tick, next_status = time.monotonic(), time.monotonic() + 1.0
        restart_at = self.config.faults.restart_at
        while not stop.is_set() and (duration is None or self.elapsed() < duration):
            if restart_at is not None and self.restarts == 0 and self.fault_time() >= restart_at:
                self._reboot(stop)
            self.tick()
            now = time.monotonic()
            if status is not None and now >= next_status:
                next_status += 1.0
                status(self.status())
            next_tick += period
            stop.wait(max(0.0, next_tick - time.monotonic()))

    def tick(self) -> State:
        with self._lock:
            state = self.autopilot.step(self.sim_time())
            messages, self.autopilot.messages = self.autopilot.messages, []
        self._identity = self._heartbeat(state)
        if state.armed and self._armed_at is None:
            self._armed_at = time.monotonic()
            if self._relay is not None:
                self._relay.fault_origin = self._armed_at
        side = self._side
        if side is not None:
            self._publish(side, state, messages)
        return state

    def _heartbeat(self, s: State) -> Identity:
        """What the heartbeat says: PX4's mode encoding, armed flag and MAV_STATE (standby on
        the ground, active armed, critical while a critical battery flies it home)."""
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if s.armed else 0)
        status = MAV_STATE_STANDBY
        if s.armed:
            critical = s.in_air and s.battery <= self.autopilot.config.battery_critical
            status = MAV_STATE_CRITICAL if critical else MAV_STATE_ACTIVE
        return Identity(base_mode=base, custom_mode=px4_custom_mode(s.mode), system_status=status)

    def status(self) -> SimStatus:
        now = self.elapsed()
        with self._lock:
            self._setpoint_times = [t for t in self._setpoint_times if now - t <= 1.0]
            rate = float(len(self._setpoint_times))
            state = self.autopilot.state()
        stats = self._relay.stats if self._relay else None
        return SimStatus(
            now,
            state,
            rate,
            stats.forwarded if stats else 0,
            stats.dropped if stats else 0,
            self.restarts,
            1000.0 * self.setpoint_gap_s,
        )

    def close(self) -> None:
        if self._side is not None:
            self._side.destroy()
            self._side = None
        if self._relay is not None:
            self._relay.close()
            self._relay = None

    def _reboot(self, stop: threading.Event) -> None:
        """Crash and restart: the MAVSDK instance goes away, the vehicle is found on the ground."""
        self.restarts += 1
        down = self.config.faults.restart_down_s
        if self._side is not None:
            self._side.destroy()
            self._side = None
        if self._relay is not None:
            self._relay.silent_until = time.monotonic() + down
        with self._lock:
            where = self.autopilot.state().position
            battery = self.autopilot.battery
            self._booted_at = self.sim_time()
            self.autopilot = Autopilot(
                self._autopilot_config(battery), position=where, t0=self._booted_at
            )
        stop.wait(down)
        self._side = _MavlinkSide(self._url, self)
        self._side.telemetry.publish_status_text(
            StatusText(StatusTextType.CRITICAL, "autopilot restarted")
        )

    # ---- telemetry out ---------------------------------------------------------------------

    def _publish(self, side: _MavlinkSide, s: State, messages: list[str]) -> None:
        e, n = s.position
        lat, lon, amsl = self.frame.to_geodetic(e, n, s.altitude)
        ve, vn = s.velocity
        vel = VelocityNed(vn, ve, -s.climb_rate)
        with contextlib.suppress(Exception):  # a publish can fail while the link is down
            side.telemetry.publish_position(
                Position(lat, lon, amsl, s.altitude), vel, Heading(s.heading_deg)
            )
            side.telemetry.publish_position_velocity_ned(
                PositionVelocityNed(PositionNed(n, e, -s.altitude), vel)
            )
            side.telemetry.publish_attitude(self._attitude(s), AngularVelocityBody(0, 0, 0))
            for text in messages:
                side.telemetry.publish_status_text(StatusText(StatusTextType.WARNING, text))
            now = time.monotonic()
            if now >= self._slow_due:
                self._slow_due = now + 0.5
                self._publish_slow(side, s, lat, lon, amsl)

    def _attitude(self, s: State) -> EulerAngle:
        """Tilt from the horizontal acceleration (a multicopter leans into it): atan(a / g)."""
        dt = 1.0 / self.config.telemetry_hz
        ae = (s.velocity[0] - self._prev_vel[0]) / dt
        an = (s.velocity[1] - self._prev_vel[1]) / dt
        self._prev_vel = s.velocity
        yaw = math.radians(s.heading_deg)
        fwd = an * math.cos(yaw) + ae * math.sin(yaw)
        right = -an * math.sin(yaw) + ae * math.cos(yaw)
        pitch = -math.degrees(math.atan2(fwd, _G))
        roll = math.degrees(math.atan2(right, _G))
        return EulerAngle(roll, pitch, s.heading_deg, int((s.time - self._booted_at) * 1e6))

    def _publish_slow(
        self, side: _MavlinkSide, s: State, lat: float, lon: float, amsl: float
    ) -> None:
        h = self.config.home
        side.telemetry.publish_home(Position(h.lat_deg, h.lon_deg, h.alt_m, 0.0))
        speed = math.hypot(*s.velocity)
        side.telemetry.publish_raw_gps(
            RawGps(int(s.time * 1e6), lat, lon, amsl, 0.8, 1.2, speed, s.heading_deg),
            GpsInfo(12, FixType.FIX_3D),
        )
        volts = 14.0 + 2.8 * s.battery  # a 4S pack, 14.0 V empty to 16.8 V full
        side.telemetry.publish_battery(Battery(volts, s.battery))  # MAVSDK scales it to %
        landed = (
            LandedState.TAKING_OFF
            if s.taking_off
            else LandedState.LANDING
            if s.landing
            else LandedState.IN_AIR
            if s.in_air
            else LandedState.ON_GROUND
        )
        side.telemetry.publish_extended_sys_state(VtolState.MC, landed)
        self._send("SYS_STATUS", None, sys_status(s.battery, volts))
        self._send("SYSTEM_TIME", None, system_time(time.time(), s.time - self._booted_at))

    # ---- MAVLink in (MAVSDK callback threads) -----------------------------------------------

    def on_any_command(self, msg: MavlinkMessage, _user: object = None) -> None:
        """A command nobody here handles is acked UNSUPPORTED, so its sender need not retry."""
        cmd = int(json.loads(msg.fields_json)["command"])
        if cmd not in HANDLED_COMMANDS:
            self._send("COMMAND_ACK", msg, unsupported_ack(cmd, msg.system_id, msg.component_id))

    def on_command(self, msg: MavlinkMessage, _user: object = None) -> None:
        f = json.loads(msg.fields_json)
        cmd = int(f["command"])
        with self._lock:
            try:
                why = self._once(f, lambda: self._run_command(cmd, msg.message_name, f))
            except BadMessageError as exc:
                why = str(exc)
        self._send("COMMAND_ACK", msg, command_ack(cmd, msg.system_id, msg.component_id, bool(why)))
        if why:
            self._refused(COMMAND_NAMES.get(cmd, f"command {cmd}"), why)

    def _once(self, f: dict, run: Callable[[], str | None]) -> str | None:
        """Run a command; a take-off, landing or return refused only because its first copy was
        obeyed moments ago (the ack was lost) is accepted again."""
        why = run()
        cmd = int(f["command"])
        if cmd not in _ONCE_COMMANDS:
            return why
        key = (cmd, *sorted((k, v) for k, v in f.items() if k.startswith("param")))
        now = time.monotonic()
        if why is None:
            self._obeyed_at[key] = now
        elif now - self._obeyed_at.get(key, -math.inf) < RESEND_S:
            return None
        return why

    def _run_command(self, cmd: int, message_name: str, f: dict) -> str | None:
        if cmd == MAV_CMD_COMPONENT_ARM_DISARM:  # param1 1 arms, 0 disarms
            return self.autopilot.arm() if number(f.get("param1")) == 1 else self.autopilot.disarm()
        if cmd == MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(number(f.get("param7")))
        if cmd == MAV_CMD_DO_SET_MODE:
            mode = decode_mode(f)
            if mode is None:
                return "mode not supported"
            if mode is Mode.OFFBOARD and not self.config.allow_offboard:
                return "offboard disabled on this vehicle"
            return self.autopilot.request_mode(mode)
        if cmd == MAV_CMD_DO_REPOSITION:
            where, alt, speed = decode_reposition(message_name, f, self.frame)
            return self.autopilot.reposition(where, alt, speed or self._reposition_speed)
        if cmd == MAV_CMD_NAV_LAND:
            return self.autopilot.land()
        if cmd == MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.autopilot.return_to_launch()
        speed = number(f.get("param2"))  # DO_CHANGE_SPEED: param2 in m/s, -1 leaves it
        self._reposition_speed = speed if speed and speed > 0 else None
        return None

    def _takeoff(self, alt: float | None) -> str | None:
        """Take off to param7: PX4 reads it AMSL, older MAVSDK sends metres above home (take
        both); without one (NaN), to MIS_TAKEOFF_ALT, which a ground station sets first."""
        if self.autopilot.armed:
            home_amsl = self.config.home.alt_m
            rel = alt - home_amsl if alt is not None and alt > home_amsl else alt
            side = self._side
            if rel is None and side is not None:
                with contextlib.suppress(ParamServerError):
                    rel = side.params.retrieve_param_float("MIS_TAKEOFF_ALT")
            if rel is not None and rel > 0:
                self.autopilot.takeoff_alt = rel
        return self.autopilot.takeoff()

    def on_setpoint(self, msg: MavlinkMessage, _user: object = None) -> None:
        try:
            sp = decode_setpoint(msg.message_name, json.loads(msg.fields_json), self.frame)
        except BadMessageError as exc:
            self._refused("setpoint", str(exc))
            return
        with self._lock:
            self._setpoint_times.append(self.elapsed())
            self._measure_gap(self.fault_time())
            if len(self._setpoint_times) > 200:
                del self._setpoint_times[:100]
            self.autopilot.offboard_setpoint(sp)

    def _measure_gap(self, now: float) -> None:
        """The setpoint gap the vehicle sees: from a setpoint received in OFFBOARD to the next
        one, unless an outage fell between them (an outage's gap is the fault's, not the link's)."""
        last = self._offboard_setpoint_at
        offboard = self.autopilot.mode is Mode.OFFBOARD
        # in whatever mode this one came: a gap long enough for the offboard-loss failsafe ends
        # in HOLD, and is the one that most needs counting
        if last is not None and not self.config.faults.outage_between(last, now):
            self.setpoint_gap_s = max(self.setpoint_gap_s, now - last)
        self._offboard_setpoint_at = now if offboard else None

    def _send(self, name: str, to: MavlinkMessage | None, fields_json: str) -> None:
        """Send through MavlinkDirectServer (to the sender of `to`, or broadcast)."""
        side = self._side
        if side is None:
            return
        out = MavlinkMessage(name, 0, 0, to.system_id if to else 0, to.component_id if to else 0)
        out.fields_json = fields_json
        with contextlib.suppress(Exception):  # the link may be going down
            side.direct.send_message(out)

    def _refused(self, what: str, why: str) -> None:
        with self._lock:
            self.autopilot.messages.append(f"{what} refused: {why}")
