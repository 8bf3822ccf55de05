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

It is the wiring of named parts: the shared state and helpers (`gcs.link.core`), the setpoint
stream (`gcs.link.stream`), take-off and offboard entry (`gcs.link.takeoff`), landing
(`gcs.link.landing`), the safe stop (`gcs.link.safe_stop`), the thread/asyncio bridge
(`gcs.link.bridge`), the telemetry cache with the one NED <-> ENU conversion
(`gcs.link.telemetry`), the control mode and override with their transitions under the link's
one lock (`gcs.link.control`), and the recovery decisions (`gcs.link.recovery`); what stays here
is the `Vehicle` protocol, the operator's actions, connecting, and recovering on the loop.
"""

from __future__ import annotations

import asyncio
import ctypes
import math
import time
from collections.abc import Callable
from typing import Any, TypeVar

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.exceptions import MavsdkError

from gcs.link.control import ControlMode, Override
from gcs.link.landing import Landing
from gcs.link.mavsdk_log import repeats
from gcs.link.recovery import LinkChange, Remedy, Verdict, check_vehicle, remedy
from gcs.link.safe_stop import SafeStop
from gcs.link.takeoff import TakeOff
from gcs.vehicle_spec import URL_FORMS
from pipeline.errors import VehicleError
from pipeline.types import Command, CommandKind, Telemetry

_STOPS = (CommandKind.HOLD, CommandKind.LAND)  # commands the stream flies as a hold in place
_AUTOPILOT_OVERRIDES = (Override.RETURN, Override.LAND, Override.ABORT)
_SENDS_IN_FLIGHT = 3  # setpoint sends waiting on the MAVSDK server at once, at most
T = TypeVar("T")


class MavsdkVehicle(TakeOff, Landing, SafeStop):
    """A MAVSDK-connected vehicle obeying engine `Command`s (see pipeline.vehicle.Vehicle).

    Operator actions (`hold`, `resume`, `return_to_launch`, `land`, `abort`) override the
    engine: while one is in force, `command()` only records the engine's wish for `resume()`.
    """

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

    def close(self) -> None:
        if not self._bridge.closed:
            self._unroute_log()
            for text, n in repeats().items():
                self._event(f"MAVSDK said {text!r} {n} more times")
        self._bridge.close(self._shutdown())
        _give_back_freed_memory()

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
            self._lost_at = time.monotonic()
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
        handovers = self._state.handovers  # a LAND handed over from here on wins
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
                await self._enter_control(handovers)
        except (VehicleError, MavsdkError) as exc:
            self._fail(f"could not recover control: {exc}")
        finally:
            self._recovering = False


def _give_back_freed_memory() -> None:
    """Return the pages a closed link's threads freed to the system (glibc's malloc_trim).

    Each link runs its own threads (its event loop, the loop's executor, MAVSDK's io threads);
    glibc gives each thread a malloc arena and keeps an arena's freed pages resident. When a new
    link's threads are handed other arenas than the old ones used, the old pages stay held: the
    soak's reconnects each kept about 30 MB (240 -> 347 MB over 8 forced reconnects, 270 ->
    288 MB and flat after with this). No-op where the C library has no malloc_trim."""
    trim = getattr(ctypes.CDLL(None), "malloc_trim", None)
    if trim is not None:
        trim(0)
