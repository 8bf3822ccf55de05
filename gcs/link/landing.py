"""Landing by the autopilot's LAND: sent until acked, through lost acks and outages.

LAND brakes and descends where the vehicle is (the engine orders it over home, slow). On a lossy
link the first LAND can be obeyed and its ack lost: MAVSDK resends it, and a vehicle already
landing or down refuses the copy, which is success. In an outage the command or its ack is lost:
the link is waited for (up to the link-lost policy) and LAND sent again.
"""

from __future__ import annotations

from gcs.link.core import LinkCore
from gcs.link.telemetry import RawTelemetry
from pipeline.errors import VehicleError


class Landing(LinkCore):
    """The landing's part of the link."""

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
        """Send LAND until the vehicle acks it or is seen landing, through outages
        (`LinkCore._command`)."""
        if self._mavsdk is None:
            raise VehicleError("land: not connected to a vehicle")
        await self._command("land", self._action_p.land, _landing_or_down)


def _landing_or_down(r: RawTelemetry) -> bool:
    return r.mode in ("LAND", "LANDING") or not r.in_air
