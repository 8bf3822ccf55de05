"""Local metres <-> WGS84 around home."""

from __future__ import annotations

import math

import pytest

from pipeline.geodesy import LocalFrame, bearing_deg
from pipeline.types import HomePoint


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (120.0, -80.0, 30.0), (-950.0, 1400.0, 5.0)])
def test_round_trip_is_exact_to_the_millimetre(offset: tuple[float, float, float]) -> None:
    frame = LocalFrame(HomePoint())
    back = frame.to_local(*frame.to_geodetic(*offset))
    assert back == pytest.approx(offset, abs=1e-3)


def test_east_of_the_equator_is_the_ellipsoid_radius_times_the_angle() -> None:
    frame = LocalFrame(HomePoint(0.0, 0.0, 0.0))
    e, n, _ = frame.to_local(0.0, 0.001, 0.0)
    assert e == pytest.approx(6378137.0 * math.radians(0.001), rel=1e-6)  # WGS84 a
    assert n == pytest.approx(0.0, abs=1e-6)


def test_north_grows_with_latitude_and_altitude_is_above_home() -> None:
    home = HomePoint()
    lat, lon, alt = LocalFrame(home).to_geodetic(0.0, 100.0, 10.0)
    assert lat > home.lat_deg
    assert lon == pytest.approx(home.lon_deg, abs=1e-9)
    assert alt == pytest.approx(home.alt_m + 10.0, abs=0.01)
    assert (lat - home.lat_deg) * 111_000 == pytest.approx(100.0, rel=0.01)


def test_no_fix_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="no position fix"):
        LocalFrame(HomePoint()).to_local(math.nan, 8.5, 500.0)


@pytest.mark.parametrize(
    ("east", "north", "expected"), [(0, 1, 0.0), (1, 0, 90.0), (0, -1, 180.0), (-1, 0, 270.0)]
)
def test_bearing_is_clockwise_from_north(east: float, north: float, expected: float) -> None:
    assert bearing_deg(east, north) == pytest.approx(expected)


def test_a_map_position_is_enu_around_home() -> None:
    lat, lon, _ = LocalFrame(HomePoint(47.0, 8.0, 400.0)).to_geodetic(0.0, 111.2)
    assert lat == pytest.approx(47.001, abs=1e-5)
    assert lon == pytest.approx(8.0, abs=1e-9)
