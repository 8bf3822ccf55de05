"""MAVLink messages the simulator reads and writes, as MAVSDK's MavlinkDirect JSON fields.

Pure functions, so the decoding of setpoints and DO_REPOSITION (frames, type masks, NaN that
arrives as null) is tested without a network.
"""

from __future__ import annotations

import json
import math
from typing import Any

from gcs.link.setpoints import Setpoint
from gcs.sim.autopilot import Mode
from pipeline.geodesy import LocalFrame

MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_REPOSITION = 192
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
# The commands the simulator obeys (or refuses) and acks itself.
SIM_COMMANDS = (
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_DO_REPOSITION,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_DO_CHANGE_SPEED,
)
# How the status text of a refusal names them.
COMMAND_NAMES = {
    MAV_CMD_COMPONENT_ARM_DISARM: "arm",
    MAV_CMD_NAV_TAKEOFF: "takeoff",
    MAV_CMD_DO_SET_MODE: "mode change",
    MAV_CMD_DO_REPOSITION: "reposition",
    MAV_CMD_NAV_LAND: "land",
    MAV_CMD_NAV_RETURN_TO_LAUNCH: "return to launch",
    MAV_CMD_DO_CHANGE_SPEED: "change speed",
}
# Those and what MAVSDK's server component answers by itself (intervals, message requests):
# anything else is acked UNSUPPORTED.
HANDLED_COMMANDS = frozenset(
    (
        *SIM_COMMANDS,
        MAV_CMD_SET_MESSAGE_INTERVAL,
        MAV_CMD_REQUEST_MESSAGE,
        MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    )
)
# PX4's custom modes (px4_custom_mode.h): main mode in bits 16-23, sub mode in bits 24-31.
_PX4_AUTO, _PX4_OFFBOARD = 4, 6
_PX4_MODES = {
    Mode.READY: (_PX4_AUTO, 1),
    Mode.TAKEOFF: (_PX4_AUTO, 2),
    Mode.HOLD: (_PX4_AUTO, 3),  # AUTO.LOITER
    Mode.RETURN_TO_LAUNCH: (_PX4_AUTO, 5),
    Mode.LAND: (_PX4_AUTO, 6),
    Mode.OFFBOARD: (_PX4_OFFBOARD, 0),
}
_FROM_PX4 = {v: k for k, v in _PX4_MODES.items()}
_CUSTOM_MODE_ENABLED = 1
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_GLOBAL_INT = 5  # altitude above mean sea level
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6  # altitude above home
_IGNORE_POSITION = 0b000000111  # POSITION_TARGET_TYPEMASK: x, y, z ignored
_IGNORE_VELOCITY = 0b000111000  # vx, vy, vz ignored
# SYS_STATUS sensor bits: gyro, accel, mag, baro, GPS, and the PX4 pre-arm check flag.
SENSORS_OK = 0x01 | 0x02 | 0x04 | 0x08 | 0x20 | 0x10000000


class BadMessageError(ValueError):
    """A message whose fields make no sense; the simulator refuses it and says why."""


def number(value: Any) -> float | None:
    """A MAVLink JSON number (a JSON value: anything float() takes); NaN arrives as null."""
    if value is None:
        return None
    v = float(value)
    return v if math.isfinite(v) else None


def _required(fields: dict[str, Any], *names: str) -> tuple[float, ...]:
    values = tuple(number(fields.get(n)) for n in names)
    missing = [n for n, v in zip(names, values, strict=True) if v is None]
    if missing:
        raise BadMessageError(f"missing {', '.join(missing)}")
    return tuple(v for v in values if v is not None)  # all of them, checked above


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
    result = MAV_RESULT_DENIED if refused else MAV_RESULT_ACCEPTED
    return _ack(command, result, target_system, target_component)


def unsupported_ack(command: int, target_system: int, target_component: int) -> str:
    """COMMAND_ACK UNSUPPORTED: the command protocol's answer to a command nobody handles."""
    return _ack(command, MAV_RESULT_UNSUPPORTED, target_system, target_component)


def _ack(command: int, result: int, target_system: int, target_component: int) -> str:
    return json.dumps(
        {
            "command": command,
            "result": result,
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


def system_time(unix_s: float, since_boot_s: float) -> str:
    """SYSTEM_TIME fields: wall time, and the time since this boot (it restarts at a reboot)."""
    return json.dumps(
        {"time_unix_usec": int(unix_s * 1e6), "time_boot_ms": int(since_boot_s * 1000) & 0xFFFFFFFF}
    )


def px4_custom_mode(mode: Mode) -> int:
    """The heartbeat's custom_mode for `mode`, as PX4 encodes it."""
    main, sub = _PX4_MODES[mode]
    return (sub << 24) | (main << 16)


def decode_mode(fields: dict[str, Any]) -> Mode | None:
    """DO_SET_MODE (param1 base mode with the custom flag, param2 main, param3 sub mode) ->
    the mode asked for; None for one the simulator does not fly (or not a PX4 custom mode)."""
    base, main, sub = (number(fields.get(k)) or 0.0 for k in ("param1", "param2", "param3"))
    if not int(base) & _CUSTOM_MODE_ENABLED:
        return None
    return _FROM_PX4.get((int(main), int(sub) if int(main) == _PX4_AUTO else 0))
