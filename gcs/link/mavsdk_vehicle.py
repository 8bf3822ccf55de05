"""The engine's `Vehicle` over MAVLink: MAVSDK's asyncio client in a background thread.

The engine is synchronous and steps once per frame; MAVSDK is asyncio. `MavsdkVehicle` runs an
event loop in its own thread, keeps the latest telemetry under a lock, and streams offboard
setpoints from the latest `Command` at `setpoint_hz` (PX4 needs > 2 Hz before and while in
offboard). When the vehicle refuses offboard it flies the same commands with goto_location
(DO_REPOSITION). It watches the link (no heartbeat or position for `link_timeout_s` -> link_ok
False), re-enters offboard when the link comes back (waiting for it up to `link_lost_abort_s`,
then an error saying when it went), and after an autopilot restart arms and takes off again. A
restart is what the autopilot's boot time says (SYSTEM_TIME going backwards), never "disarmed on
the ground": a vehicle that returned or landed by itself (a failsafe) ends the mission with why,
and gets no new take-off and no setpoints. `safe_stop` leaves the vehicle safe when a run stops.
Every refusal carries MAVSDK's result name, as a `VehicleError` or an event.

It is the wiring of named parts: the thread/asyncio bridge (`gcs.link.bridge`), the telemetry
cache with the one NED <-> ENU conversion (`gcs.link.telemetry`), the control mode and override
with their transitions under the link's one lock (`gcs.link.control`), and the recovery decisions
(`gcs.link.recovery`).
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import math
import threading
import time
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from functools import partial
from typing import Any, TypeVar

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.exceptions import MavsdkError
from mavsdk.plugins.offboard import PositionNedYaw, VelocityNedYaw

from gcs.link.bridge import LoopThread
from gcs.link.control import Control, ControlMode, Override
from gcs.link.mavsdk_log import repeats, route_mavsdk_log
from gcs.link.recovery import LinkChange, LinkWatch, Remedy, Verdict, check_vehicle, remedy
from gcs.link.setpoints import Setpoint, SetpointLimits, setpoint_for
from gcs.link.telemetry import RawTelemetry, TelemetryCache, enu_to_ned
from gcs.vehicle_spec import URL_FORMS
from pipeline.errors import VehicleError
from pipeline.types import Command, CommandKind, HomePoint, Telemetry

_STOPS = (CommandKind.HOLD, CommandKind.LAND)  # commands the stream flies as a hold in place
_AUTOPILOT_OVERRIDES = (Override.RETURN, Override.LAND, Override.ABORT)
_SENDS_IN_FLIGHT = 3  # setpoint sends waiting on the MAVSDK server at once, at most
T = TypeVar("T")


@dataclass(frozen=True)
class LinkConfig:
    """Where the vehicle is and how the link behaves; times are wall-clock seconds."""

    url: str = "udpin://0.0.0.0:14540"  # PX4 SITL's offboard port
    connect_timeout_s: float = 10.0
    ready_timeout_s: float = 20.0  # health checks, arming and take-off, each
    link_timeout_s: float = 1.5  # no heartbeat or position this long: the link is lost
    # ... and lost this long, the mission gives up on it (an error saying when and what). Waits
    # for the vehicle (take-off, offboard) pause while the link is down, up to this.
    link_lost_abort_s: float = 30.0
    setpoint_hz: float = 20.0
    limits: SetpointLimits = field(default_factory=SetpointLimits)
    recover_after_restart: bool = True  # re-arm and take off when the autopilot rebooted
    goto_refresh_s: float = 1.0  # goto fallback: resend the target at most this often


class MavsdkVehicle:
    """A MAVSDK-connected vehicle obeying engine `Command`s (see pipeline.vehicle.Vehicle).

    Operator actions (`hold`, `resume`, `return_to_launch`, `land`, `abort`) override the
    engine: while one is in force, `command()` only records the engine's wish for `resume()`.
    """

    def __init__(self, config: LinkConfig | None = None, home: HomePoint | None = None) -> None:
        self.config = config or LinkConfig()
        # The link's one lock (re-entrant: wait_for reads telemetry while holding it); the
        # telemetry cache and the control state are guarded by it too.
        self._lock = threading.RLock()
        self._telemetry = TelemetryCache(self._lock, home, self._event)
        self._state = Control(self._lock)
        self._watch = LinkWatch(self.config.link_timeout_s)
        self._cmd = Command(CommandKind.HOLD)
        self._hold_at = (0.0, 0.0)
        self._mission_alt = 10.0
        self._error: VehicleError | None = None
        self.ended_by_vehicle: str | None = None  # why, when the vehicle ended the mission itself
        self._mission_t = 0.0  # the mission time of the last advance()
        self._events: list[str] = []
        self._sent: list[float] = []  # monotonic times of streamed setpoints (last 30 s)
        self._last_goto: tuple[float, tuple[float, float, float]] | None = None
        self._recovering = False
        self._recovery: asyncio.Future | None = None
        self._entering: asyncio.Lock | None = None
        self._bridge = LoopThread("mavsdk-link")
        self._mavsdk: Mavsdk | None = None
        self._tasks: list[asyncio.Future] = []
        self._sends: set[asyncio.Future] = set()  # the stream's setpoint sends in flight
        self._wake: asyncio.Event | None = None
        self._unroute_log = route_mavsdk_log(self._event)  # MAVSDK's warnings, once each

    # ---- the Vehicle protocol --------------------------------------------------------------

    def connect(self) -> None:
        """Find the autopilot at the URL or raise a `VehicleError` saying none answered."""
        if self._mavsdk is None:
            self._run(self._connect(), self.config.connect_timeout_s + 5.0)

    def start(self, altitude: float) -> None:
        if not (math.isfinite(altitude) and 1.0 <= altitude <= 500.0):
            raise VehicleError(f"take-off altitude must be 1..500 m, got {altitude:g}")
        self.connect()
        self._mission_alt = altitude
        self._run(self._take_off(altitude), self._take_off_budget())

    def _take_off_budget(self) -> float:
        """Health checks, arming and the climb each get `ready_timeout_s`, plus a link outage."""
        return 3 * self.config.ready_timeout_s + self.config.link_lost_abort_s

    def command(self, cmd: Command) -> None:
        with self._lock:
            previous, self._cmd = self._cmd.kind, cmd
            # Until the autopilot's LAND is acked (MAVSDK may resend it), the stream must brake
            # here, not steer to where some earlier hold was.
            if cmd.kind in _STOPS and previous not in _STOPS:
                self._hold_at = self._stopping_point()
        if (
            cmd.kind is CommandKind.LAND
            and previous is not CommandKind.LAND
            and self._state.override is None
        ):
            # The autopilot flies from the moment LAND is sent: the vehicle in LAND is ours, not
            # a failsafe of its own, even before the ack comes back.
            self._state.to_autopilot()
            self._land_or_landed()
        elif self._wake is not None:
            self._bridge.call_soon(self._wake.set)

    def advance(self, t: float) -> Telemetry:
        """The latest telemetry, stamped with mission time `t` (the caller paces the clock)."""
        self._mission_t = t
        dead = self._dead_link()
        if dead is not None:
            self._fail(dead)
        with self._lock:
            err, self._error = self._error, None
        if err is not None:
            raise err
        return self.telemetry(t)

    def _dead_link(self) -> str | None:
        """The error of a link lost for longer than `link_lost_abort_s` (None while within it)."""
        if self._watch.ok or not self._watch.linked:
            return None
        with self._lock:
            silent = time.monotonic() - self._telemetry.raw.heard
            tel = self.telemetry()
        if silent < self.config.link_lost_abort_s:
            return None
        since = time.strftime("%H:%M:%S UTC", time.gmtime(time.time() - silent))
        e, n = tel.position
        return (
            f"link lost: nothing heard from the vehicle for {silent:.0f} s, since {since} "
            f"(mission time {self._mission_t:.1f} s); last seen at ({e:.1f}, {n:.1f}) m, "
            f"{tel.altitude:.1f} m up, in {tel.flight_mode}"
        )

    def close(self) -> None:
        if not self._bridge.closed:
            self._unroute_log()
            for text, n in repeats().items():
                self._event(f"MAVSDK said {text!r} {n} more times")
        self._bridge.close(self._shutdown())

    def __enter__(self) -> MavsdkVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- operator actions ------------------------------------------------------------------

    def hold(self) -> None:
        """Stop and hover where the vehicle is, whatever the engine asks, until `resume()`."""
        self._check_not_aborted("hold")
        with self._lock:
            self._hold_at = self._stopping_point()
        self._state.set_override(Override.HOLD)
        self._event("operator: hold")
        if self._state.mode is ControlMode.AUTOPILOT and self._telemetry.raw.in_air:
            self._take_back()

    def resume(self) -> None:
        """Give control back to the engine: offboard again, or a new take-off if it landed."""
        self._check_not_aborted("resume")
        self._state.set_override(None)
        self._event("operator: resume")
        if self._state.mode is ControlMode.AUTOPILOT:
            self._take_back()

    def return_to_launch(self) -> None:
        """The autopilot's RTL: fly home and land there (`resume()` takes off again)."""
        self._check_not_aborted("return")
        # Landing at home is wanted, not a restart to recover from.
        self._state.to_autopilot(Override.RETURN)
        self._event("operator: return to launch")
        self._run(self._action("return to launch", lambda a: a.return_to_launch()), 10.0)

    def land(self) -> None:
        self._check_not_aborted("land")
        self._state.to_autopilot(Override.LAND)
        self._event("operator: land")
        self._land_or_landed(on_ground_ok=False)

    def abort(self) -> None:
        """End the mission now: land where the vehicle is; nothing but this link's close after."""
        self._state.to_autopilot(Override.ABORT)
        self._event("operator: abort, landing in place")
        self._land_or_landed()

    def _land_or_landed(self, on_ground_ok: bool = True) -> None:
        """Command LAND; a refusal from a vehicle already landing or on the ground is success.

        On a lossy link the first LAND can be obeyed but its ack lost: MAVSDK resends it and the
        vehicle, by then landing or down (a sped-up simulator lands within the resends), refuses
        the copy. The engine's LAND at home, the operator's and an abort's all go through here;
        only the operator's, on a vehicle that was already down, is told the vehicle's refusal."""
        was_flying = self.telemetry().in_air
        try:
            self._run(self._land(), self.config.ready_timeout_s + self.config.link_lost_abort_s)
        except VehicleError:
            now = self.telemetry()
            obeyed = not now.in_air or now.flight_mode.upper() in ("LAND", "LANDING")
            if not obeyed or not (was_flying or on_ground_ok):
                raise
            where = "landing" if now.in_air else "on the ground"
            self._event(f"land refused but the vehicle is already {where}")

    async def _land(self) -> None:
        """Send LAND until the vehicle acks it or is seen landing. A TIMEOUT in an outage is the
        outage's: wait for the link (up to `link_lost_abort_s`, as a take-off does) and send it
        again. Three TIMEOUTs with the link up are a refusal."""
        if self._mavsdk is None:
            raise VehicleError("land: not connected to a vehicle")
        timeouts = 0
        while True:
            sent = time.monotonic()
            try:
                await self._action_p.land()
                return
            except MavsdkError as exc:
                if _reason(exc) != "TIMEOUT":
                    raise VehicleError(f"land refused by the vehicle: {_reason(exc)}") from None
            with self._lock:
                heard = time.monotonic() - self._telemetry.raw.heard < 0.5
            if heard and self._watch.ok:
                timeouts += 1
                if timeouts >= 3:
                    raise VehicleError("land refused by the vehicle: TIMEOUT")
            await self._until(partial(_heard_after, sent + 0.5), "answer after the outage")
            with self._lock:
                r = self._telemetry.raw
                if r.mode in ("LAND", "LANDING") or not r.in_air:
                    return  # obeyed, its ack lost

    def _take_back(self) -> None:
        """From an autopilot action back to link control: offboard if flying, else take off."""
        if self._telemetry.raw.in_air:
            self._state.took_off()
            self._run(self._enter_control(), self.config.ready_timeout_s)
        else:
            self._run(self._take_off(self._mission_alt), self._take_off_budget())

    def safe_stop(self, how: str = "return", budget_s: float = 3.0) -> str:
        """Leave the vehicle safe when the run stops: what the link was doing (a take-off, a
        recovery) is cancelled; a flying vehicle goes home by the autopilot's RTL (`how`
        "return") or down where it is ("land"), the command sent again until the vehicle acks
        it, the link is declared lost (the vehicle's own failsafe has it then) or `budget_s`
        passes; one armed on the ground is disarmed. What happened is returned for the summary."""
        if self._mavsdk is None:
            return "not connected to a vehicle"
        self._bridge.cancel_running()
        recovery = self._recovery
        if recovery is not None:
            self._bridge.call_soon(recovery.cancel)
        self._state.to_autopilot(Override.RETURN if how == "return" else Override.LAND)
        deadline = time.monotonic() + budget_s
        tel = self.telemetry()
        if not (tel.armed or tel.in_air):
            return "on the ground, disarmed: nothing to command"
        # Telemetry lags the vehicle: one climbing off the ground may still read "landed".
        if not tel.in_air and tel.altitude < 0.3 and tel.flight_mode != "TAKEOFF":
            try:
                self._run(self._action("disarm", lambda a: a.disarm()), budget_s / 2)
                return "armed on the ground: disarmed"
            except VehicleError:
                pass  # it is taking off after all (disarming is refused in the air)
        what = "return to launch" if how == "return" else "land"
        self._event(f"stopping: {what}")
        tries = 0
        while True:
            if not self._watch.ok:
                return f"{what} not acknowledged: the link is lost, the vehicle's failsafe has it"
            left = deadline - time.monotonic()
            if left <= 0:
                return f"{what} not acknowledged within {budget_s:g} s ({tries} tries)"
            tries += 1
            try:
                call = (lambda a: a.return_to_launch()) if how == "return" else (lambda a: a.land())
                self._run(self._action(what, call), left)
                return f"{what} acknowledged" + (f" (try {tries})" if tries > 1 else "")
            except VehicleError as exc:
                tel = self.telemetry()
                if tel.flight_mode in ("RETURN_TO_LAUNCH", "LAND"):
                    return f"{what}: the vehicle is already in {tel.flight_mode}"
                if "TIMEOUT" not in str(exc) and "did not answer" not in str(exc):
                    return f"{what} failed: {exc}"
                time.sleep(0.1)

    # ---- state for callers -----------------------------------------------------------------

    @property
    def link_ok(self) -> bool:
        return self._watch.ok

    @property
    def control(self) -> ControlMode:
        """How the vehicle is being flown: offboard, goto, autopilot or idle."""
        return self._state.mode

    @property
    def distance_flown(self) -> float:
        """Metres flown in the air since the link connected (from position reports)."""
        return self._telemetry.distance_flown

    def events(self) -> list[str]:
        """Messages for the operator since the last call (link, mode and vehicle texts)."""
        with self._lock:
            out, self._events = self._events, []
        return out

    def setpoint_intervals(self, since: float = -math.inf) -> list[float]:
        """Gaps (s) between setpoints streamed after monotonic time `since` (last 30 s kept)."""
        with self._lock:
            ts = [t for t in self._sent if t >= since]
        return [b - a for a, b in itertools.pairwise(ts)]

    def telemetry(self, t: float = 0.0) -> Telemetry:
        return self._telemetry.telemetry(t, self._watch.ok)

    def wait_for(self, predicate: Callable[[Telemetry], bool], timeout: float) -> Telemetry | None:
        """Block until a telemetry update satisfies `predicate`; None after `timeout` s."""
        deadline = time.monotonic() + timeout
        with self._telemetry.updated:
            while True:
                tel = self.telemetry()
                if predicate(tel):
                    return tel
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._telemetry.updated.wait(min(left, 0.1))

    # ---- internals: the loop thread ---------------------------------------------------------

    def _run(self, coro: Coroutine[Any, Any, T], timeout: float) -> T:
        return self._bridge.run(coro, timeout)

    async def _connect(self) -> None:
        cfg = self.config
        mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            await mavsdk.add_any_connection(cfg.url)
        except MavsdkError as exc:
            mavsdk.destroy()
            raise VehicleError(f"cannot open {cfg.url}: {exc}; {URL_FORMS}") from None
        system = await mavsdk.first_autopilot(timeout_s=cfg.connect_timeout_s)
        if system is None:
            mavsdk.destroy()
            raise VehicleError(
                f"no autopilot answered on {cfg.url} within {cfg.connect_timeout_s:g} s "
                "(is the simulator or PX4 running and sending to this address?)"
            )
        self._mavsdk = mavsdk
        self._action_p = ActionAsync(system)
        self._offboard = OffboardAsync(system)
        telemetry = TelemetryAsync(system)
        direct = MavlinkDirectAsync(system)
        self._wake = asyncio.Event()
        cache = self._telemetry
        cache.heard()
        streams: list[tuple[Any, Callable[[Any], None]]] = [
            (telemetry.subscribe_position(), cache.on_position),
            (telemetry.subscribe_position_velocity_ned(), cache.on_local),
            (telemetry.subscribe_heading(), cache.on_heading),
            (telemetry.subscribe_battery(), cache.on_battery),
            (telemetry.subscribe_flight_mode(), cache.on_mode),
            (telemetry.subscribe_armed(), cache.on_armed),
            (telemetry.subscribe_in_air(), cache.on_in_air),
            (telemetry.subscribe_home(), cache.on_home),
            (telemetry.subscribe_health(), cache.on_health),
            (telemetry.subscribe_status_text(), cache.on_status_text),
            (direct.subscribe_message("HEARTBEAT"), lambda _m: cache.heard()),
            (direct.subscribe_message("SYSTEM_TIME"), cache.on_system_time),
        ]
        self._tasks = [asyncio.ensure_future(self._pump(gen, fn)) for gen, fn in streams]
        self._tasks.append(asyncio.ensure_future(self._control_loop()))
        self._event(f"connected to the autopilot on {cfg.url}")

    async def _shutdown(self) -> None:
        if self._recovery is not None:
            self._tasks.append(self._recovery)
        self._tasks += self._sends
        for task in self._tasks:
            task.cancel()
        # A task inside a MAVSDK call may not see the cancel at once; give them a second, not more,
        # so quitting mid-flight stays quick.
        if self._tasks:
            await asyncio.wait(self._tasks, timeout=1.0)
        self._tasks = []
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None

    @staticmethod
    async def _pump(gen: Any, fn: Callable[[Any], None]) -> None:
        async for item in gen:
            fn(item)

    async def _take_off(self, altitude: float) -> None:
        await self._wait_ready()
        with self._lock:
            self._telemetry.raw.rebooted = False
        await self._call("arm", self._action_p.arm())
        await self._call("set take-off altitude", self._action_p.set_takeoff_altitude(altitude))
        await self._call("take-off", self._action_p.takeoff())
        await self._until(
            lambda r: r.rel_alt >= 0.9 * altitude - 0.3, "reach the take-off altitude"
        )
        with self._lock:
            self._hold_at = self._telemetry.local_position()
            self._telemetry.last_pos = self._hold_at
            # A first take-off hovers; after a restart the mission goes on.
            if not self._state.flying:
                self._cmd = Command(CommandKind.HOLD, altitude=altitude)
        self._state.took_off()
        await self._enter_control()

    async def _wait_ready(self) -> None:
        """PX4's pre-flight checks as MAVSDK sees them: position estimate, home, armable."""
        deadline = time.monotonic() + self.config.ready_timeout_s
        while True:
            with self._lock:
                r = self._telemetry.raw
                missing = [
                    name
                    for name, ok in (
                        ("global position estimate", r.global_ok),
                        ("home position", r.home_ok and (r.home or self._telemetry.fixed_home)),
                        ("armable (pre-arm checks)", r.armable),
                    )
                    if not ok
                ]
            if not missing:
                return
            if time.monotonic() > deadline:
                raise VehicleError("vehicle not ready to fly: no " + ", no ".join(missing))
            await asyncio.sleep(0.1)

    async def _until(self, pred: Callable[[RawTelemetry], bool], what: str) -> None:
        """Wait for the vehicle; time with the link down does not count (the vehicle may be doing
        it unseen), until the link is given up on."""
        deadline = time.monotonic() + self.config.ready_timeout_s
        while True:
            with self._lock:
                if pred(self._telemetry.raw):
                    return
            if not self._watch.ok:
                dead = self._dead_link()
                if dead is not None:
                    raise VehicleError(f"waiting to {what}: {dead}")
                deadline += 0.05
            if time.monotonic() > deadline:
                limit = self.config.ready_timeout_s
                raise VehicleError(f"vehicle did not {what} within {limit:g} s")
            await asyncio.sleep(0.05)

    async def _enter_control(self) -> None:
        """Offboard after setpoints are flowing, as PX4 requires; goto if offboard is refused.

        One entry at a time: a recovery can start while the take-off is still entering."""
        if self._entering is None:
            self._entering = asyncio.Lock()  # made on the link's loop, where it is awaited
        async with self._entering:
            with self._lock:
                offboard = self._state.mode is ControlMode.OFFBOARD
                if offboard and self._telemetry.raw.mode == "OFFBOARD":
                    return
            for _ in range(int(0.5 * self.config.setpoint_hz)):  # >= 0.5 s of setpoints first
                await self._send_setpoint()
                await asyncio.sleep(1.0 / self.config.setpoint_hz)
            refused = await self._start_offboard()
            if refused:
                self._go_goto(f"offboard refused ({refused})")
                return
            try:
                await self._until(lambda r: r.mode == "OFFBOARD", "enter offboard")
            except VehicleError:
                mode = self._telemetry.raw.mode
                self._go_goto(f"offboard not entered (vehicle stayed in {mode})")
                return
            self._state.enter(ControlMode.OFFBOARD)
            self._event("flying offboard setpoints")

    async def _start_offboard(self) -> str | None:
        """Ask for offboard; the refusal's reason, or None once it is granted.

        A TIMEOUT on a lossy link is often an ack lost after the vehicle obeyed: ask again (the
        vehicle acks a repeat) and take a vehicle already in OFFBOARD as a yes."""
        reason = ""
        for _ in range(3):
            try:
                await self._offboard.start()
                return None
            except MavsdkError as exc:
                reason = _reason(exc)
                with self._lock:
                    if self._telemetry.raw.mode == "OFFBOARD":
                        return None
                if reason != "TIMEOUT":
                    return reason
        return reason

    def _go_goto(self, why: str) -> None:
        self._state.enter(ControlMode.GOTO)
        self._last_goto = None
        self._event(f"{why}: flying with goto_location instead")

    async def _control_loop(self) -> None:
        """The setpoint stream at `setpoint_hz`, on its own timer. Each setpoint goes out in a
        task of its own: a send waiting on a slow MAVSDK server (0.2-0.3 s measured on a loaded
        machine) does not hold back the next tick's; at most `_SENDS_IN_FLIGHT` wait at once."""
        period = 1.0 / self.config.setpoint_hz
        assert self._wake is not None
        due = time.monotonic()
        while True:
            self._watch_link()
            mode = self._state.mode
            raw = self._telemetry.raw
            if not (raw.armed and raw.in_air):
                pass  # nothing to steer: never stream to a landed or disarmed vehicle
            elif mode is ControlMode.OFFBOARD or (mode is ControlMode.IDLE and self._state.flying):
                if len(self._sends) < _SENDS_IN_FLIGHT:
                    send = asyncio.ensure_future(self._stream(self._send_setpoint()))
                    self._sends.add(send)
                    send.add_done_callback(self._sends.discard)
            elif mode is ControlMode.GOTO:
                await self._stream(self._send_goto())  # a command with its ack: one at a time
            self._wake.clear()
            # A fixed rate (not period after each send), catching up at most one tick.
            due = max(due + period, time.monotonic())
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), due - time.monotonic())

    async def _stream(self, send: Coroutine[Any, Any, None]) -> None:
        try:
            await send
        except MavsdkError as exc:
            # A send lost in an outage is the link's, not a refusal: the next tick sends again.
            if self._watch.ok or _reason(exc) != "TIMEOUT":
                self._fail(f"setpoint refused by the vehicle: {_reason(exc)}")

    def _current_setpoint(self) -> Setpoint:
        with self._lock:
            r = self._telemetry.raw
            held = self._state.override is Override.HOLD
            cmd = Command(CommandKind.HOLD) if held else self._cmd
            return setpoint_for(
                cmd,
                self._telemetry.local_position(),
                r.rel_alt,
                r.heading,
                self._hold_at,
                self._mission_alt,
                self.config.limits,
            )

    async def _send_setpoint(self) -> None:
        sp = self._current_setpoint()
        if sp.velocity is not None:
            vn, ve, vd = enu_to_ned(sp.velocity)
            await self._offboard.set_velocity_ned(VelocityNedYaw(vn, ve, vd, sp.yaw_deg))
        elif sp.position is not None:
            n, e, d = self._telemetry.to_vehicle_ned(sp.position)
            await self._offboard.set_position_ned(PositionNedYaw(n, e, d, sp.yaw_deg))
        now = time.monotonic()
        with self._lock:
            self._sent.append(now)
            if now - self._sent[0] > 30.0:
                self._sent = [t for t in self._sent if now - t <= 30.0]

    async def _send_goto(self) -> None:
        """Fallback without offboard: the setpoint's target point as a DO_REPOSITION."""
        frame, override = self._telemetry.frame, self._state.override
        if frame is None or override in _AUTOPILOT_OVERRIDES:
            return
        sp = self._current_setpoint()
        with self._lock:
            here = self._telemetry.local_position()
            cmd = self._cmd
        if sp.position is not None:
            e, n, up = sp.position
        else:
            ve, vn, _ = sp.velocity or (0.0, 0.0, 0.0)
            if cmd.kind is CommandKind.GOTO and override is None:
                e, n = cmd.position if cmd.position else (0.0, 0.0)
            else:  # a velocity: aim where it leads in 3 s
                e, n = here[0] + 3.0 * ve, here[1] + 3.0 * vn
            up = cmd.altitude if cmd.altitude is not None else self._mission_alt
        target = (e, n, up)
        now = time.monotonic()
        last = self._last_goto
        if last is not None and now - last[0] < self.config.goto_refresh_s:
            moved = math.dist(last[1][:2], target[:2])
            if moved < 1.0:
                return
        lat, lon, amsl = frame.to_geodetic(e, n, up)
        await self._action_p.goto_location(lat, lon, amsl, sp.yaw_deg)
        self._last_goto = (now, target)

    # ---- recovery (the loop thread) -----------------------------------------------------------

    def _watch_link(self) -> None:
        with self._lock:
            r = self._telemetry.raw
            heard, armed, in_air, mode = r.heard, r.armed, r.in_air, r.mode
        change = self._watch.update(time.monotonic(), heard)
        if change is LinkChange.NONE:
            if self._watch.ok and self._state.flying and not self._recovering:
                self._check_vehicle(armed, in_air, mode)
        elif change is LinkChange.LOST:
            self._event(f"link lost: nothing heard for {self.config.link_timeout_s:g} s")
        elif change is LinkChange.RESTORED:
            self._event("link restored")
            if self._state.flying and not self._recovering:
                self._spawn_recovery()

    def _check_vehicle(self, armed: bool, in_air: bool, mode: str) -> None:
        """While flying: notice an autopilot that rebooted, or left offboard by itself."""
        verdict = check_vehicle(self._state.mode, self._state.override, armed, in_air, mode)
        if verdict is Verdict.FAILSAFE:
            self._vehicle_ended(f"the vehicle switched to {mode} by itself")
        elif verdict is Verdict.RECOVER:
            self._spawn_recovery()

    def _vehicle_ended(self, what: str) -> None:
        """The vehicle ended the mission itself: say why, and leave it to its autopilot."""
        self._state.to_autopilot()
        said = "; ".join(self._telemetry.raw.texts)
        why = f"{what} (the vehicle said: {said})" if said else what
        self.ended_by_vehicle = why
        self._fail(f"mission ended by the vehicle: {why}; not overriding it")

    async def _restarted(self, since: float) -> bool:
        """Whether the autopilot rebooted: its boot time went backwards. Waits up to 3 s for a
        SYSTEM_TIME sent after `since` (monotonic s), as PX4 sends one a second."""
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            with self._lock:
                r = self._telemetry.raw
                if r.rebooted or r.boot_seen > since:
                    return r.rebooted
            await asyncio.sleep(0.1)
        return self._telemetry.raw.rebooted

    def _spawn_recovery(self) -> None:
        self._recovering = True
        self._recovery = asyncio.ensure_future(self._recover())

    async def _recover(self) -> None:
        """Back in control after a link loss, a failsafe hold, or an autopilot restart."""
        try:
            since = time.monotonic()
            await asyncio.sleep(0.5)  # let fresh telemetry arrive
            with self._lock:
                r = self._telemetry.raw
                down = not r.armed and not r.in_air
            restarted = down and await self._restarted(since)
            with self._lock:
                r = self._telemetry.raw
                todo = remedy(self._state.mode, r.armed, r.in_air, r.mode, restarted)
                mode = r.mode
            if todo is Remedy.ENDED:
                self._vehicle_ended(f"the vehicle landed and disarmed by itself (in {mode})")
            elif todo is Remedy.TAKE_OFF:
                if not self.config.recover_after_restart:
                    self._fail("the autopilot restarted and is disarmed on the ground")
                    self._state.landed_by_restart()
                    return
                self._event("the autopilot restarted (disarmed on the ground): taking off again")
                self._state.enter(ControlMode.IDLE)
                await self._take_off(self._mission_alt)
            elif todo is Remedy.REENTER:
                self._event(f"vehicle is in {mode}: re-entering offboard")
                await self._enter_control()
        except (VehicleError, MavsdkError) as exc:
            self._fail(f"could not recover control: {exc}")
        finally:
            self._recovering = False

    # ---- small helpers ------------------------------------------------------------------------

    async def _call(self, what: str, aw: Coroutine[Any, Any, Any]) -> Any:
        try:
            return await aw
        except MavsdkError as exc:
            raise VehicleError(f"{what} refused by the vehicle: {_reason(exc)}") from None

    async def _action(self, what: str, fn: Callable[[ActionAsync], Coroutine]) -> None:
        if self._mavsdk is None:
            raise VehicleError(f"{what}: not connected to a vehicle")
        await self._call(what, fn(self._action_p))

    def _check_not_aborted(self, what: str) -> None:
        if self._state.override is Override.ABORT:
            raise VehicleError(f"{what}: the mission was aborted")

    def _stopping_point(self) -> tuple[float, float]:
        """Where the vehicle can stop from its current velocity."""
        return self._telemetry.stopping_point(self.config.limits.brake_accel)

    def _fail(self, message: str) -> None:
        with self._lock:
            if self._error is None:
                self._error = VehicleError(message)
        self._event(message)

    def _event(self, text: str) -> None:
        with self._lock:
            self._events.append(text)


def _heard_after(t: float, r: RawTelemetry) -> bool:
    return r.heard > t


def _reason(exc: BaseException) -> str:
    """MAVSDK's result name (COMMAND_DENIED, TIMEOUT, ...) rather than the whole repr."""
    result = getattr(exc, "result", None)
    return getattr(result, "name", None) or str(exc)
