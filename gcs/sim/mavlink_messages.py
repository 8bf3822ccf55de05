"""MAVLink messages the simulator reads and writes, as MAVSDK's MavlinkDirect JSON fields.

Pure functions, so the decoding of setpoints and DO_REPOSITION (frames, type masks, NaN that
arrives as null) is tested without a network.
"""

from __future__ import annotations

import json
import math
from typing import Any

from gcs.geodesy import LocalFrame
from gcs.link.setpoints import Setpoint

MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_REPOSITION = 192
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_GLOBAL_INT = 5  # altitude above mean sea level
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6  # altitude above home
_IGNORE_POSITION = 0b000000111  # POSITION_TARGET_TYPEMASK: x, y, z ignored
_IGNORE_VELOCITY = 0b000111000  # vx, vy, vz ignored
# SYS_STATUS sensor bits: gyro, accel, mag, baro, GPS, and the PX4 pre-arm check flag.
SENSORS_OK = 0x01 | 0x02 | 0x04 | 0x08 | 0x20 | 0x10000000


class BadMessageError(ValueError):
    """A message whose fields make no sense; the simulator refuses it and says why."""


def number(value: object) -> float | None:
    """A MAVLink JSON number; NaN arrives as null."""
    if value is None:
        return None
    v = float(value)  # type: ignore[arg-type]
    return v if math.isfinite(v) else None


def _required(fields: dict[str, Any], *names: str) -> tuple[float, ...]:
    values = tuple(number(fields.get(n)) for n in names)
    missing = [n for n, v in zip(names, values, strict=True) if v is None]
    if missing:
        raise BadMessageError(f"missing {', '.join(missing)}")
    return values  # type: ignore[return-value]


def decode_setpoint(message_name: str, fields: dict[str, Any], frame: LocalFrame) -> Setpoint:
    """SET_POSITION_TARGET_LOCAL_NED / GLOBAL_INT -> a local (east, north, up) setpoint.

    The simulator's local NED origin is home, so NED (x north, y east, z down) maps directly.
    """
    mask = int(fields.get("type_mask", 0))
    pos = vel = None
    if mask & _IGNORE_POSITION != _IGNORE_POSITION:
        if message_name == "SET_POSITION_TARGET_GLOBAL_INT":
            lat_i, lon_i, alt = _required(fields, "lat_int", "lon_int", "alt")
            home_alt = frame.home.alt_m
            kind = int(fields.get("coordinate_frame", MAV_FRAME_GLOBAL_RELATIVE_ALT_INT))
            amsl = alt if kind == MAV_FRAME_GLOBAL_INT else alt + home_alt
            e, n, _ = frame.to_local(lat_i / 1e7, lon_i / 1e7, amsl)
            pos = (e, n, amsl - home_alt)
        else:
            x, y, z = _required(fields, "x", "y", "z")
            pos = (y, x, -z)
    if mask & _IGNORE_VELOCITY != _IGNORE_VELOCITY:
        vx, vy, vz = _required(fields, "vx", "vy", "vz")
        vel = (vy, vx, -vz)
    if pos is None and vel is None:
        raise BadMessageError("neither position nor velocity in the setpoint")
    return Setpoint(pos, vel)


def decode_reposition(
    message_name: str, fields: dict[str, Any], frame: LocalFrame
) -> tuple[tuple[float, float], float | None, float | None]:
    """DO_REPOSITION (COMMAND_INT x/y in degE7, or COMMAND_LONG param5/6 in degrees, altitude
    AMSL) -> (local east/north, altitude above home or None, ground speed or None)."""
    if message_name == "COMMAND_LONG":
        lat, lon, alt = (number(fields.get(k)) for k in ("param5", "param6", "param7"))
    else:
        x, y, alt = (number(fields.get(k)) for k in ("x", "y", "z"))
        lat = None if x is None else x / 1e7
        lon = None if y is None else y / 1e7
    if lat is None or lon is None or not (abs(lat) <= 90 and abs(lon) <= 180):
        raise BadMessageError("no valid latitude/longitude")
    e, n, _ = frame.to_local(lat, lon, frame.home.alt_m)
    speed = number(fields.get("param1"))
    return (
        (e, n),
        (None if alt is None else alt - frame.home.alt_m),
        (speed if speed and speed > 0 else None),
    )


def command_ack(command: int, target_system: int, target_component: int, refused: bool) -> str:
    """COMMAND_ACK fields: ACCEPTED, or DENIED (MAVSDK then reports COMMAND_DENIED)."""
    return json.dumps(
        {
            "command": command,
            "result": MAV_RESULT_DENIED if refused else MAV_RESULT_ACCEPTED,
            "progress": 0,
            "result_param2": 0,
            "target_system": target_system,
            "target_component": target_component,
        }
    )


def sys_status(battery: float, volts: float) -> str:
    """SYS_STATUS fields with every sensor healthy and the pre-arm check passed."""
    return json.dumps(
        {
            "onboard_control_sensors_present": SENSORS_OK,
            "onboard_control_sensors_enabled": SENSORS_OK,
            "onboard_control_sensors_health": SENSORS_OK,
            "load": 200,
            "voltage_battery": int(volts * 1000),
            "current_battery": -1,
            "battery_remaining": int(100 * battery),
            "drop_rate_comm": 0,
            "errors_comm": 0,
            "errors_count1": 0,
            "errors_count2": 0,
            "errors_count3": 0,
            "errors_count4": 0,
        }
    )
