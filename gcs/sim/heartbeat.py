"""The simulator's HEARTBEAT as PX4's, written on the wire.

MAVSDK's server (v4.1) sends MAV_TYPE_GENERIC, MAV_AUTOPILOT_GENERIC and MAV_STATE_UNINIT in the
heartbeat of any autopilot component and has no setting for the autopilot field, so a ground
station that is not MAVSDK (QGroundControl, pymavlink) would not read PX4's custom modes in it.
Every datagram the simulator's MAVSDK sends passes the fault relay, which writes the heartbeat's
fields there from the simulated autopilot's state (`Identity`) and signs the frame's checksum
again.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
MAV_STATE_STANDBY = 3  # on the ground, ready
MAV_STATE_ACTIVE = 4  # armed
MAV_STATE_CRITICAL = 5  # a failsafe is flying the vehicle (critical battery)
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

_HEARTBEAT_ID = 0
_HEARTBEAT_CRC_EXTRA = 50  # MAVLink's per-message seed of the checksum
_HEARTBEAT_LEN = 9  # custom_mode u32, type, autopilot, base_mode, system_status, mavlink_version
_V1, _V2 = 0xFE, 0xFD
_V2_SIGNED = 0x01  # incompat flag: a 13-byte signature follows the checksum


@dataclass(frozen=True)
class Identity:
    """What the heartbeat says the vehicle is, and its state."""

    mav_type: int = MAV_TYPE_QUADROTOR
    autopilot: int = MAV_AUTOPILOT_PX4
    base_mode: int = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    custom_mode: int = 0x01040000  # PX4 AUTO.READY
    system_status: int = MAV_STATE_STANDBY


def x25_crc(data: bytes, crc: int = 0xFFFF) -> int:
    """MAVLink's checksum: CRC-16/MCRF4XX (X.25), over the frame after its start byte."""
    for byte in data:
        tmp = byte ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def rewrite_heartbeats(datagram: bytes, identity: Identity) -> bytes:
    """The datagram with every unsigned HEARTBEAT frame carrying `identity`; the rest as is.

    A datagram holds one or more whole MAVLink 1 or 2 frames. Anything that does not parse as a
    frame stops the rewrite there and is passed on unchanged (the receiver judges it)."""
    out = bytearray()
    i = 0
    while i < len(datagram):
        frame = _frame_at(datagram, i)
        if frame is None:
            out += datagram[i:]
            break
        start, end, header, payload, msgid, signed = frame
        if msgid == _HEARTBEAT_ID and not signed:
            out += _heartbeat_frame(datagram[start], header, payload, identity)
        else:
            out += datagram[start:end]
        i = end
    return bytes(out)


def _frame_at(data: bytes, i: int) -> tuple[int, int, bytes, bytes, int, bool] | None:
    """(start, end, header after the start byte, payload, message id, signed) of the frame at i."""
    if i + 2 > len(data) or data[i] not in (_V1, _V2):
        return None
    length = data[i + 1]
    if data[i] == _V2:
        if i + 10 > len(data):
            return None
        signed = bool(data[i + 2] & _V2_SIGNED)
        msgid = int.from_bytes(data[i + 7 : i + 10], "little")
        header_end = i + 10
        end = header_end + length + 2 + (13 if signed else 0)
    else:
        signed = False
        msgid = data[i + 5] if i + 6 <= len(data) else -1
        header_end = i + 6
        end = header_end + length + 2
    if end > len(data):
        return None
    return i, end, data[i + 1 : header_end], data[header_end : header_end + length], msgid, signed


def _heartbeat_frame(stx: int, header: bytes, payload: bytes, identity: Identity) -> bytes:
    # MAVLink 2 drops a payload's trailing zero bytes; restore them before setting fields.
    body = bytearray(payload.ljust(_HEARTBEAT_LEN, b"\0")[:_HEARTBEAT_LEN])
    i = identity
    struct.pack_into("<IBBBB", body, 0, i.custom_mode, i.mav_type, i.autopilot, i.base_mode,
                     i.system_status)  # fmt: skip
    head = bytearray(header)
    head[0] = _HEARTBEAT_LEN
    crc = x25_crc(bytes(head) + body + bytes([_HEARTBEAT_CRC_EXTRA]))
    return bytes([stx]) + bytes(head) + bytes(body) + struct.pack("<H", crc)
