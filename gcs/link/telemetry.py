"""The link's telemetry: MAVSDK's latest reports kept under the link's lock, read as `Telemetry`.

MAVSDK delivers each stream on the link's loop thread (`on_*`); the engine's thread reads the
latest of all of them at once (`telemetry`). Positions arrive geodetic and are mapped to the
mission's local east/north metres through a `LocalFrame` fixed at home; velocities arrive in the
vehicle's north-east-down frame and are turned into east-north-up once, on arrival, by
`ned_to_enu` (`enu_to_ned` is the way back, for setpoints).
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pipeline.geodesy import LocalFrame
from pipeline.types import HomePoint, Telemetry
from pipeline.vehicle import stopping_point

Vector = tuple[float, float, float]


def ned_to_enu(v: Vector) -> Vector:
    """(north, east, down) -> (east, north, up): the axes swap and the vertical flips."""
    north, east, down = v
    return (east, north, -down)


def enu_to_ned(v: Vector) -> Vector:
    """(east, north, up) -> (north, east, down); `ned_to_enu` undone (the same swap)."""
    east, north, up = v
    return (north, east, -up)


@dataclass
class RawTelemetry:
    """The latest telemetry as MAVSDK delivered it (written by the loop thread only)."""

    lat: float = math.nan
    lon: float = math.nan
    amsl: float = math.nan
    rel_alt: float = 0.0
    ned: Vector = (0.0, 0.0, 0.0)  # position in the vehicle's own north-east-down frame
    vel_enu: Vector = (0.0, 0.0, 0.0)  # velocity, east-north-up
    heading: float = 0.0
    battery: float = math.nan
    mode: str = "UNKNOWN"
    armed: bool = False
    in_air: bool = False
    home: HomePoint | None = None
    global_ok: bool = False
    home_ok: bool = False
    armable: bool = False
    heard: float = -math.inf  # monotonic time of the last heartbeat or position
    boot_ms: int | None = None  # the autopilot's time since boot (SYSTEM_TIME)
    boot_seen: float = -math.inf  # monotonic time it came
    rebooted: bool = False  # the boot time went backwards since this was last cleared
    texts: tuple[str, ...] = ()  # the vehicle's last few status texts


class TelemetryCache:
    """The latest telemetry; every read and write holds `lock` (the link's one lock)."""

    def __init__(
        self,
        lock: threading.RLock,
        home: HomePoint | None,
        on_event: Callable[[str], None],
    ) -> None:
        self.lock = lock
        self.updated = threading.Condition(lock)
        self.raw = RawTelemetry()
        self.fixed_home = home
        self.frame: LocalFrame | None = LocalFrame(home) if home else None
        self.distance_flown = 0.0
        self.last_pos: tuple[float, float] | None = None
        # Home in the vehicle's own NED frame (its origin need not be home), learnt while still
        self.home_ned: Vector | None = None
        self._on_event = on_event

    # -- reads (any thread) ---------------------------------------------------------------------

    def telemetry(self, t: float, link_ok: bool) -> Telemetry:
        with self.lock:
            r = self.raw
            ve, vn, _ = r.vel_enu
            return Telemetry(
                time=t,
                position=self.local_position(),
                velocity=(ve, vn),
                altitude=r.rel_alt,
                heading_deg=r.heading,
                lat_deg=r.lat,
                lon_deg=r.lon,
                battery=r.battery if math.isfinite(r.battery) else 1.0,
                flight_mode=r.mode,
                armed=r.armed,
                in_air=r.in_air,
                link_ok=link_ok,
            )

    def local_position(self) -> tuple[float, float]:
        """East, north metres from home (0, 0 before the first fix)."""
        with self.lock:
            r = self.raw
            if self.frame is None or not (math.isfinite(r.lat) and math.isfinite(r.lon)):
                return (0.0, 0.0)
            amsl = r.amsl if math.isfinite(r.amsl) else 0.0
            e, n, _ = self.frame.to_local(r.lat, r.lon, amsl)
            return (e, n)

    def stopping_point(self, brake_accel: float) -> tuple[float, float]:
        """Where the vehicle can stop from its current velocity, braking at `brake_accel`."""
        with self.lock:
            ve, vn, _ = self.raw.vel_enu
            return stopping_point(self.local_position(), (ve, vn), brake_accel)

    def to_vehicle_ned(self, point: Vector) -> Vector:
        """A point (east, north, up metres around home) in the vehicle's NED frame, for a
        position setpoint."""
        with self.lock:
            origin = self.home_ned or self._home_ned_now()
            dn, de, dd = enu_to_ned(point)
            return (origin[0] + dn, origin[1] + de, origin[2] + dd)

    def _home_ned_now(self) -> Vector:
        """Home in the vehicle's NED frame from the latest position and local position."""
        r = self.raw
        e, n = self.local_position()
        n0, e0, d0 = r.ned
        return (n0 - n, e0 - e, d0 + r.rel_alt)

    def _learn_home_ned(self) -> None:
        """Take home's NED coordinates from a vehicle nearly at rest: position and local
        position come in separate messages, so while it moves their difference is off by the
        distance flown between the two (metres at speed, on a late link)."""
        r = self.raw
        fixed = self.frame is not None and math.isfinite(r.lat) and math.isfinite(r.lon)
        if fixed and math.hypot(r.vel_enu[0], r.vel_enu[1]) < 0.2:
            self.home_ned = self._home_ned_now()

    # -- MAVSDK's streams (the loop thread) ---------------------------------------------------

    def heard(self) -> None:
        with self.lock:
            self.raw.heard = time.monotonic()

    def on_position(self, p: Any) -> None:
        with self.updated:
            r = self.raw
            r.lat, r.lon, r.amsl, r.rel_alt = (
                p.latitude_deg,
                p.longitude_deg,
                p.absolute_altitude_m,
                p.relative_altitude_m,
            )
            r.heard = time.monotonic()
            here = self.local_position()
            if self.last_pos is not None and r.in_air:
                self.distance_flown += math.dist(here, self.last_pos)
            self.last_pos = here
            self._learn_home_ned()
            self.updated.notify_all()

    def on_local(self, pv: Any) -> None:
        with self.updated:
            p, v = pv.position, pv.velocity
            self.raw.ned = (p.north_m, p.east_m, p.down_m)
            self.raw.vel_enu = ned_to_enu((v.north_m_s, v.east_m_s, v.down_m_s))
            self._learn_home_ned()
            self.updated.notify_all()

    def on_heading(self, h: Any) -> None:
        with self.lock:
            self.raw.heading = h.heading_deg

    def on_battery(self, b: Any) -> None:
        with self.lock:
            self.raw.battery = b.remaining_percent / 100.0

    def on_mode(self, mode: Any) -> None:
        name = getattr(mode, "name", str(mode))
        with self.updated:
            changed = name != self.raw.mode
            self.raw.mode = name
            self.updated.notify_all()
        if changed:
            self._on_event(f"flight mode {name}")

    def on_armed(self, armed: bool) -> None:
        with self.updated:
            self.raw.armed = bool(armed)
            self.updated.notify_all()

    def on_in_air(self, in_air: bool) -> None:
        with self.updated:
            self.raw.in_air = bool(in_air)
            self.updated.notify_all()

    def on_home(self, h: Any) -> None:
        lat, lon, alt = h.latitude_deg, h.longitude_deg, h.absolute_altitude_m
        if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(alt)):
            return
        with self.lock:
            self.raw.home = HomePoint(lat, lon, alt)
            if self.frame is None:  # the mission frame is fixed at the first home report
                self.frame = LocalFrame(self.raw.home)

    def on_health(self, h: Any) -> None:
        with self.lock:
            self.raw.global_ok = bool(h.is_global_position_ok)
            self.raw.home_ok = bool(h.is_home_position_ok)
            self.raw.armable = bool(h.is_armable)

    def on_status_text(self, s: Any) -> None:
        with self.lock:
            self.raw.texts = (*self.raw.texts[-2:], s.text)
        self._on_event(f"vehicle: {s.text}")

    def on_system_time(self, msg: Any) -> None:
        """SYSTEM_TIME (MAVLink direct): the autopilot's boot time, which a reboot restarts."""
        try:
            boot_ms = int(json.loads(msg.fields_json)["time_boot_ms"])
        except (ValueError, KeyError, TypeError):
            return
        with self.lock:
            r = self.raw
            if r.boot_ms is not None and rebooted(r.boot_ms, boot_ms):
                r.rebooted = True
                self._on_event("the autopilot's boot time went back: it restarted")
            r.boot_ms, r.boot_seen = boot_ms, time.monotonic()


def rebooted(before_ms: int, now_ms: int) -> bool:
    """A boot time more than a second behind the last one: the autopilot started again (reports
    can arrive out of order by a little; a real restart starts again from zero)."""
    return now_ms < before_ms - 1000
