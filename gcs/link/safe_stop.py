"""The safe stop: when a run stops (a signal, the operator's quit), leave the vehicle safe.

Whatever the link was doing (a take-off, a recovery) is cancelled first, as it would take the
vehicle back; then the autopilot's RTL (or LAND, per the mission's `safe_stop`) is sent until
acked, the link is declared lost (the vehicle's own failsafe has it then) or the budget ends. A
vehicle armed on the ground is disarmed.
"""

from __future__ import annotations

import time

from gcs.link.control import Override
from gcs.link.core import LinkCore
from pipeline.errors import VehicleError


class SafeStop(LinkCore):
    """The safe stop's part of the link."""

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
