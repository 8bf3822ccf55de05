"""Take-off and handing the vehicle to the link: pre-flight checks, arm, climb, offboard.

PX4 enters offboard only with setpoints already flowing, so the stream runs half a second first;
a refused (or never entered) offboard falls back to goto_location. Every wait pauses while the
link is down, up to the link-lost policy (`LinkCore._until`). A take-back after an autopilot
action (RTL, LAND) is offboard again if flying, else a new take-off.
"""

from __future__ import annotations

import asyncio
import time
from functools import partial

from mavsdk.exceptions import MavsdkError

from gcs.link.control import ControlMode
from gcs.link.core import _reason
from gcs.link.stream import SetpointStream
from gcs.link.telemetry import RawTelemetry
from pipeline.errors import VehicleError
from pipeline.types import Command, CommandKind


class TakeOff(SetpointStream):
    """The take-off's part of the link (it streams setpoints before offboard)."""

    def _take_off_budget(self) -> float:
        """Health checks, arming and the climb each get `ready_timeout_s`, plus a link outage."""
        return 3 * self.config.ready_timeout_s + self.config.link_lost_abort_s

    async def _take_off(self, altitude: float) -> None:
        since = self._state.handovers
        await self._wait_ready()
        await self._wait_landing_over()
        with self._lock:
            self._telemetry.raw.rebooted = False
        # Each sent again after an outage unless seen obeyed (setting the altitude twice is
        # harmless; a take-off seen climbing or up was obeyed).
        action = self._action_p
        await self._command("arm", action.arm, lambda r: r.armed)
        await self._command(
            "set take-off altitude", partial(action.set_takeoff_altitude, altitude), _never
        )
        await self._command("take-off", action.takeoff, lambda r: r.in_air or r.mode == "TAKEOFF")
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
        await self._enter_control(since)

    async def _wait_landing_over(self) -> None:
        """A vehicle armed on the ground is still finishing a landing: the autopilot disarms it
        by itself moments after touchdown (PX4's COM_DISARM_LAND, 2 s). Armed and taken off in
        that window, the disarm falls between our arm and our TAKEOFF, which is then refused
        (the soak's seed-26 abort): wait for the disarm first. One that stays armed (auto-disarm
        off) is taken off as it is after `ready_timeout_s`."""
        with self._lock:
            r = self._telemetry.raw
            finishing = r.armed and not r.in_air
        if not finishing:
            return
        self._event("armed on the ground after a landing: waiting for it to disarm first")
        try:
            await self._until(lambda r: not r.armed or r.in_air, "disarm after its landing")
        except VehicleError:
            if self._dead_link() is not None:
                raise
            self._event("it stayed armed: taking off from there")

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

    async def _enter_control(self, since: int) -> None:
        """Offboard after setpoints are flowing, as PX4 requires; goto if offboard is refused.

        One entry at a time: a recovery can start while the take-off is still entering. `since`
        is the control's `handovers` when the caller decided to take control: a LAND or RTL
        handed to the autopilot after it (the engine's LAND during a recovery) wins, and the
        vehicle is neither switched to offboard nor sent gotos (the soak's seed-37 abort)."""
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
            refused = await self._start_offboard(since)
            if refused:
                self._go_goto(f"offboard refused ({refused})", since)
                return
            try:
                await self._until(lambda r: r.mode == "OFFBOARD", "enter offboard")
            except VehicleError:
                mode = self._telemetry.raw.mode
                self._go_goto(f"offboard not entered (vehicle stayed in {mode})", since)
                return
            if self._state.enter_unless_handed_over(ControlMode.OFFBOARD, since):
                self._event("flying offboard setpoints")

    async def _start_offboard(self, since: int) -> str | None:
        """Ask for offboard; the refusal's reason, or None once it is granted (or no longer
        wanted: the autopilot was handed the vehicle since, and nothing is asked).

        A TIMEOUT on a lossy link is often an ack lost after the vehicle obeyed: ask again (the
        vehicle acks a repeat) and take a vehicle already in OFFBOARD as a yes."""
        reason = ""
        for _ in range(3):
            if self._state.handovers != since:  # checked with no await before the send
                self._event("control handed to the autopilot meanwhile: offboard not entered")
                return None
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

    def _go_goto(self, why: str, since: int) -> None:
        if self._state.enter_unless_handed_over(ControlMode.GOTO, since):
            self._last_goto = None
            self._event(f"{why}: flying with goto_location instead")

    def _take_back(self) -> None:
        """From an autopilot action back to link control: offboard if flying, else take off."""
        if self._telemetry.raw.in_air:
            since = self._state.handovers
            self._state.took_off()
            self._run(self._enter_control(since), self.config.ready_timeout_s)
        else:
            self._run(self._take_off(self._mission_alt), self._take_off_budget())


def _never(_r: RawTelemetry) -> bool:
    return False
