"""Local ground metres (east, north, up) around home <-> latitude, longitude, altitude (WGS84).

The engine plans in a flat local frame around the home point; the vehicle speaks geodetic
coordinates. pymap3d does the ENU <-> geodetic conversion on the WGS84 ellipsoid, so no Earth
radius constants live here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymap3d

from pipeline.types import HomePoint


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """The east-north-up tangent frame whose origin is `home` (altitudes in metres above home)."""

    home: HomePoint

    def to_geodetic(self, east: float, north: float, up: float = 0.0) -> tuple[float, float, float]:
        """Local metres -> (latitude deg, longitude deg, altitude m above mean sea level)."""
        h = self.home
        lat, lon, alt = pymap3d.enu2geodetic(east, north, up, h.lat_deg, h.lon_deg, h.alt_m)
        return float(lat), float(lon), float(alt)

    def to_local(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """(latitude, longitude, altitude AMSL) -> local (east, north, up) metres from home."""
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            raise ValueError(f"no position fix: latitude {lat_deg}, longitude {lon_deg}")
        h = self.home
        e, n, u = pymap3d.geodetic2enu(lat_deg, lon_deg, alt_m, h.lat_deg, h.lon_deg, h.alt_m)
        return float(e), float(n), float(u)


def bearing_deg(east: float, north: float) -> float:
    """Compass bearing of a local direction: 0 is north, 90 is east (the NED yaw convention)."""
    return math.degrees(math.atan2(east, north)) % 360.0
