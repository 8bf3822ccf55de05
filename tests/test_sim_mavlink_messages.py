"""Decoding the MAVLink messages the simulator obeys (MAVSDK MavlinkDirect JSON fields)."""

from __future__ import annotations

import json

import pytest

from gcs.sim.mavlink_messages import (
    SENSORS_OK,
    BadMessageError,
    command_ack,
    decode_reposition,
    decode_setpoint,
    sys_status,
)
from pipeline.geodesy import LocalFrame
from pipeline.types import HomePoint

HOME = HomePoint()
FRAME = LocalFrame(HOME)
POSITION_ONLY = 0b110111111000  # what MAVSDK's set_position_ned sends (2552)
VELOCITY_ONLY = 0b110111000111  # set_velocity_ned


def test_local_ned_position_becomes_east_north_up() -> None:
    f = {"type_mask": POSITION_ONLY, "x": 1.0, "y": 2.0, "z": -10.0, "vx": 0, "vy": 0, "vz": 0}
    sp = decode_setpoint("SET_POSITION_TARGET_LOCAL_NED", f, FRAME)
    assert sp.position == (2.0, 1.0, 10.0)
    assert sp.velocity is None


def test_local_ned_velocity_becomes_east_north_up() -> None:
    f = {"type_mask": VELOCITY_ONLY, "x": 0, "y": 0, "z": 0, "vx": 3.0, "vy": -4.0, "vz": 1.0}
    sp = decode_setpoint("SET_POSITION_TARGET_LOCAL_NED", f, FRAME)
    assert sp.velocity == (-4.0, 3.0, -1.0)
    assert sp.position is None


@pytest.mark.parametrize(("kind", "alt", "up"), [(6, 15.0, 15.0), (5, HOME.alt_m + 15.0, 15.0)])
def test_global_int_position_in_both_altitude_frames(kind: int, alt: float, up: float) -> None:
    lat, lon, _ = FRAME.to_geodetic(30.0, -40.0, 0.0)
    f = {
        "type_mask": POSITION_ONLY,
        "coordinate_frame": kind,
        "lat_int": round(lat * 1e7),
        "lon_int": round(lon * 1e7),
        "alt": alt,
    }
    sp = decode_setpoint("SET_POSITION_TARGET_GLOBAL_INT", f, FRAME)
    assert sp.position == pytest.approx((30.0, -40.0, up), abs=0.02)  # degE7 is ~1 cm


def test_a_setpoint_with_nothing_usable_is_refused() -> None:
    with pytest.raises(BadMessageError, match="neither position nor velocity"):
        decode_setpoint("SET_POSITION_TARGET_LOCAL_NED", {"type_mask": 0b111111111}, FRAME)
    with pytest.raises(BadMessageError, match="missing x"):
        decode_setpoint("SET_POSITION_TARGET_LOCAL_NED", {"type_mask": POSITION_ONLY}, FRAME)


def test_reposition_from_command_int_and_command_long() -> None:
    lat, lon, amsl = FRAME.to_geodetic(50.0, 20.0, 12.0)
    f_int = {"x": round(lat * 1e7), "y": round(lon * 1e7), "z": amsl, "param1": None}
    where, alt, speed = decode_reposition("COMMAND_INT", f_int, FRAME)
    assert where == pytest.approx((50.0, 20.0), abs=0.02)
    assert alt == pytest.approx(12.0, abs=0.01)
    assert speed is None  # NaN ("keep the current speed") arrives as null
    f_long = {"param5": lat, "param6": lon, "param7": None, "param1": 6.0}
    where, alt, speed = decode_reposition("COMMAND_LONG", f_long, FRAME)
    assert where == pytest.approx((50.0, 20.0), abs=1e-3)
    assert alt is None
    assert speed == 6.0
    with pytest.raises(BadMessageError, match="latitude"):
        decode_reposition("COMMAND_INT", {"x": None, "y": 0, "z": 0}, FRAME)


def test_acks_and_sys_status() -> None:
    ack = json.loads(command_ack(192, 245, 190, refused=True))
    assert ack["result"] == 2  # MAV_RESULT_DENIED
    assert (ack["command"], ack["target_system"], ack["target_component"]) == (192, 245, 190)
    assert json.loads(command_ack(21, 1, 1, refused=False))["result"] == 0
    status = json.loads(sys_status(0.42, 15.2))
    assert status["battery_remaining"] == 42
    assert status["voltage_battery"] == 15200
    assert status["onboard_control_sensors_health"] == SENSORS_OK
    assert SENSORS_OK & 0x10000000  # PX4's pre-arm check bit: MAVSDK reports it armable
