"""The setpoint stream: the engine's latest command flown as offboard setpoints (or goto).

PX4 needs setpoints at more than 2 Hz before and while in offboard. The stream runs on the link's
loop at `setpoint_hz` on its own timer, whatever the engine's step rate; each tick also watches
the link. It never streams to a vehicle that is landed or disarmed, holds in place for HOLD and
LAND (until the autopilot's LAND is acked), and where offboard was refused flies the same
setpoints' points as goto_location (DO_REPOSITION).
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import math
import time
from collections.abc import Coroutine
from typing import Any

from mavsdk.exceptions import MavsdkError
from mavsdk.plugins.offboard import PositionNedYaw, VelocityNedYaw

from gcs.link.control import ControlMode, Override
from gcs.link.core import LinkCore, _reason
from gcs.link.setpoints import Setpoint, setpoint_for
from gcs.link.telemetry import enu_to_ned
from pipeline.types import Command, CommandKind

_AUTOPILOT_OVERRIDES = (Override.RETURN, Override.LAND, Override.ABORT)
_GOTO = ControlMode.GOTO
_SENDS_IN_FLIGHT = 3  # setpoint sends waiting on the MAVSDK server at once, at most


class SetpointStream(LinkCore):
    """The stream's part of the link."""

    def setpoint_intervals(self, since: float = -math.inf) -> list[float]:
        """Gaps (s) between setpoints streamed after monotonic time `since` (last 30 s kept)."""
        with self._lock:
            ts = [t for t in self._sent if t >= since]
        return [b - a for a, b in itertools.pairwise(ts)]

    async def _control_loop(self) -> None:
        """The setpoint stream at `setpoint_hz`, on its own timer. Each setpoint goes out in a
        task of its own: a send waiting on a slow MAVSDK server (0.2-0.3 s measured on a loaded
        machine) does not hold back the next tick's; at most `_SENDS_IN_FLIGHT` wait at once."""
        period = 1.0 / self.config.setpoint_hz
        assert self._wake is not None
        due = time.monotonic()
        while True:
            self._watch_link()
            mode, since = self._state.mode, self._state.handovers
            raw = self._telemetry.raw
            if not (raw.armed and raw.in_air):
                pass  # nothing to steer: never stream to a landed or disarmed vehicle
            elif mode is ControlMode.OFFBOARD or (mode is ControlMode.IDLE and self._state.flying):
                if len(self._sends) < _SENDS_IN_FLIGHT:
                    send = asyncio.ensure_future(self._stream(self._send_setpoint(), since))
                    self._sends.add(send)
                    send.add_done_callback(self._sends.discard)
            elif mode is ControlMode.GOTO:
                # a command with its ack: one at a time
                await self._stream(self._send_goto(), since)
            self._wake.clear()
            # A fixed rate (not period after each send), catching up at most one tick.
            due = max(due + period, time.monotonic())
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), due - time.monotonic())

    async def _stream(self, send: Coroutine[Any, Any, None], since: int) -> None:
        """Await one send; `since` is the control's `handovers` when it was decided on."""
        try:
            await send
        except MavsdkError as exc:
            if self._state.handovers != since:
                # Answered after the autopilot took over (a goto in flight when LAND came, then
                # refused by the landed vehicle): it no longer says anything about the mission.
                self._event(
                    f"a setpoint from before the autopilot took over refused: {_reason(exc)}"
                )
            # A send lost in an outage is the link's, not a refusal: the next tick sends again.
            elif self._watch.ok or _reason(exc) != "TIMEOUT":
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
        if frame is None or override in _AUTOPILOT_OVERRIDES or self._state.mode is not _GOTO:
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
