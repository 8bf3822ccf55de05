"""The link's shared state and helpers, under the parts that fly the vehicle.

`LinkCore` holds what every part of `gcs.link.mavsdk_vehicle.MavsdkVehicle` reads and writes:
the configuration, the link's one lock with the telemetry cache and the control state under it,
the thread/asyncio bridge, the events for the operator and the error for the engine; and the
helpers they share: run a coroutine on the link's loop, call MAVSDK with its refusal named, wait
for the vehicle while the link may be down (`_until`), the link given up on (`_dead_link`). The
parts are mixins on it, one concern each: the setpoint stream (`gcs.link.stream`), take-off and
entering offboard (`gcs.link.takeoff`), landing (`gcs.link.landing`) and the safe stop
(`gcs.link.safe_stop`).
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from functools import partial
from typing import Any, TypeVar

from mavsdk.asyncio import Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.exceptions import MavsdkError

from gcs.link.bridge import LoopThread
from gcs.link.control import Control, Override
from gcs.link.mavsdk_log import route_mavsdk_log
from gcs.link.recovery import LinkWatch
from gcs.link.setpoints import SetpointLimits
from gcs.link.telemetry import RawTelemetry, TelemetryCache
from pipeline.errors import VehicleError
from pipeline.types import Command, CommandKind, HomePoint, Telemetry

T = TypeVar("T")


@dataclass(frozen=True)
class LinkConfig:
    """Where the vehicle is and how the link behaves; times are wall-clock seconds."""

    url: str = "udpin://0.0.0.0:14540"  # PX4 SITL's offboard port
    connect_timeout_s: float = 10.0
    ready_timeout_s: float = 20.0  # health checks, arming and take-off, each
    link_timeout_s: float = 1.5  # no heartbeat or position this long: the link is lost
    # ... and lost this long, the mission gives up on it (an error saying when and what). Waits
    # for the vehicle (take-off, offboard, landing) pause while the link is down, up to this.
    link_lost_abort_s: float = 30.0
    setpoint_hz: float = 20.0
    limits: SetpointLimits = field(default_factory=SetpointLimits)
    recover_after_restart: bool = True  # re-arm and take off when the autopilot rebooted
    goto_refresh_s: float = 1.0  # goto fallback: resend the target at most this often


class LinkCore:
    """The link's state and shared helpers (see the module docstring)."""

    _action_p: ActionAsync  # MAVSDK's plugins, once connected
    _offboard: OffboardAsync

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
        self._lost_at = -math.inf  # monotonic time the link was last found lost
        self._recovery: asyncio.Future | None = None
        self._entering: asyncio.Lock | None = None
        self._bridge = LoopThread("mavsdk-link")
        self._mavsdk: Mavsdk | None = None
        self._tasks: list[asyncio.Future] = []
        self._sends: set[asyncio.Future] = set()  # the stream's setpoint sends in flight
        self._wake: asyncio.Event | None = None
        self._unroute_log = route_mavsdk_log(self._event)  # MAVSDK's warnings, once each

    def _run(self, coro: Coroutine[Any, Any, T], timeout: float) -> T:
        return self._bridge.run(coro, timeout)

    def telemetry(self, t: float = 0.0) -> Telemetry:
        return self._telemetry.telemetry(t, self._watch.ok)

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

    async def _call(self, what: str, aw: Coroutine[Any, Any, Any]) -> Any:
        try:
            return await aw
        except MavsdkError as exc:
            raise VehicleError(f"{what} refused by the vehicle: {_reason(exc)}") from None

    async def _command(
        self,
        what: str,
        send: Callable[[], Coroutine[Any, Any, Any]],
        obeyed: Callable[[RawTelemetry], bool],
    ) -> None:
        """Send an acked command until the vehicle acks it. A failure in an outage is the
        outage's, not a refusal: wait for the link (up to `link_lost_abort_s`, as every wait
        here does) and send it again, unless the vehicle is seen to have `obeyed` it (the ack was
        lost). Three TIMEOUTs with the link up are a refusal. (A take-off's arm sent in the
        soak's periodic outage, right after a reconnect, failed the mission with TIMEOUT.)"""
        timeouts = 0
        while True:
            sent = time.monotonic()
            try:
                await send()
                return
            except MavsdkError as exc:
                reason = _reason(exc)
            with self._lock:
                heard = time.monotonic() - self._telemetry.raw.heard < 0.5
            if heard and self._watch.ok and self._lost_at < sent:
                # The link up all along: a refusal, unless a TIMEOUT (an ack lost to packet
                # loss). With the link lost meanwhile any failure is the outage's: MAVSDK says
                # PARAMETER_ERROR for a parameter set whose retries all went unanswered (the
                # soak's one abort at 96daf0b, set take-off altitude in a 4 s outage).
                if reason != "TIMEOUT":
                    raise VehicleError(f"{what} refused by the vehicle: {reason}")
                timeouts += 1
                if timeouts >= 3:
                    raise VehicleError(f"{what} refused by the vehicle: TIMEOUT")
            await self._until(partial(_heard_after, sent + 0.5), "answer after the outage")
            with self._lock:
                if obeyed(self._telemetry.raw):
                    return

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

    def _watch_link(self) -> None:
        """Each stream tick: notice the link lost or restored (`MavsdkVehicle`'s recovery)."""
        raise NotImplementedError


def _heard_after(t: float, r: RawTelemetry) -> bool:
    return r.heard > t


def _reason(exc: BaseException) -> str:
    """MAVSDK's result name (COMMAND_DENIED, TIMEOUT, ...) rather than the whole repr."""
    result = getattr(exc, "result", None)
    return getattr(result, "name", None) or str(exc)
