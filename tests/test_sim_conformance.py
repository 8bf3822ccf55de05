"""The simulator as a MAVLink client the project did not write (pymavlink) sees it.

Heartbeats of a PX4 quadrotor whose modes read as PX4's, the command protocol (every command is
acked: ACCEPTED, DENIED with a status text saying why, UNSUPPORTED for the unknown), and a flight
through take-off, offboard, hold, return and land, over real UDP loopback.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink
from vehicle_fixtures import running_sim

from gcs.cli import main
from gcs.sim.heartbeat import Identity, rewrite_heartbeats, x25_crc
from gcs.sim.process import SimProcess

pytestmark = pytest.mark.timeout(90)

PX4_AUTO, PX4_OFFBOARD = 4, 6
PX4_AUTO_LOITER = 3


class Gcs:
    """A pymavlink ground station on the simulator's port, with an optional setpoint stream."""

    def __init__(self, sim: SimProcess) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{sim.port}", source_system=255)
        self.heartbeat = self.conn.wait_heartbeat(timeout=15)
        assert self.heartbeat is not None, sim.output()
        self.position = (0.0, 0.0, 0.0)  # LOCAL_POSITION_NED x, y, z
        self.texts: list[str] = []
        self.setpoint: tuple[float, float, float] | None = None  # local NED to stream at 20 Hz
        self._sent = 0.0
        self.streamed = 0  # setpoints sent so far

    def close(self) -> None:
        self.conn.close()

    def _pump(self, timeout: float) -> mavutil.mavlink.MAVLink_message | None:
        now = time.monotonic()
        if self.setpoint is not None and now - self._sent >= 0.05:
            self._sent = now
            self.streamed += 1
            x, y, z = self.setpoint
            self.conn.mav.set_position_target_local_ned_send(
                0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000, x, y, z, 0, 0, 0, 0, 0, 0,
                0, 0,
            )  # fmt: skip
        msg = self.conn.recv_match(blocking=True, timeout=min(timeout, 0.05))
        if msg is None:
            return None
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self.heartbeat = msg
        elif kind == "STATUSTEXT":
            self.texts.append(msg.text)
        elif kind == "LOCAL_POSITION_NED":
            self.position = (msg.x, msg.y, msg.z)
        return msg

    def command(self, cmd: int, *params: float, as_int: bool = False) -> int:
        """Send a command once and return its COMMAND_ACK result (fails with no ack in 3 s)."""
        p = [*params, *[0.0] * (7 - len(params))]
        if as_int:
            self.conn.mav.command_int_send(
                1, 1, mavlink.MAV_FRAME_GLOBAL, cmd, 0, 0, *p[:4], int(p[4]), int(p[5]), p[6]
            )
        else:
            self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            msg = self._pump(deadline - time.monotonic())
            if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == cmd:
                return int(msg.result)
        raise AssertionError(f"no COMMAND_ACK for command {cmd} within 3 s")

    def wait(self, what: str, predicate, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f"{what}: heartbeat {self.heartbeat}"
            self._pump(deadline - time.monotonic())

    def mode(self) -> str:
        return mavutil.mode_string_v10(self.heartbeat)

    def wait_mode(self, name: str, timeout: float = 20.0) -> None:
        self.wait(f"mode {name}", lambda: self.mode() == name, timeout)

    def wait_text(self, part: str, timeout: float = 3.0) -> str:
        self.wait(
            f"a status text with {part!r}", lambda: any(part in t for t in self.texts), timeout
        )
        return next(t for t in self.texts if part in t)

    @property
    def armed(self) -> bool:
        return bool(self.heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


@pytest.fixture
def gcs(tmp_path: Path):
    # Speed-up 2: at the autopilot's 1 Hz heartbeat each mode of the flight lasts beats enough.
    with running_sim(tmp_path, time_scale=2.0) as sim:
        client = Gcs(sim)
        try:
            yield client
        finally:
            client.close()


def test_heartbeat_is_a_px4_quadrotor_and_unknown_commands_are_unsupported(gcs: Gcs) -> None:
    hb = gcs.heartbeat
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert gcs.command(31000) == mavlink.MAV_RESULT_UNSUPPORTED
    assert gcs.command(31001, as_int=True) == mavlink.MAV_RESULT_UNSUPPORTED
    assert gcs.command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == (
        mavlink.MAV_RESULT_UNSUPPORTED
    )
    # Refused commands are DENIED, with a status text saying why.
    assert gcs.command(mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_DENIED
    assert "not flying" in gcs.wait_text("land refused")
    assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5) != (
        mavlink.MAV_RESULT_ACCEPTED
    )  # not armed


def test_a_flight_reads_as_px4_modes(gcs: Gcs) -> None:
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("armed", lambda: gcs.armed)
    assert gcs.heartbeat.system_status == mavlink.MAV_STATE_ACTIVE
    assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5) == (
        mavlink.MAV_RESULT_ACCEPTED
    )
    gcs.wait("climbing", lambda: gcs.position[2] < -4.5)
    gcs.wait_mode("LOITER")  # PX4's Hold, once at the take-off altitude
    gcs.setpoint = (60.0, 0.0, -5.0)  # 60 m north
    gcs.wait("setpoints streaming", lambda: gcs.streamed >= 6)  # 0.3 s of the stream
    mode_flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, mode_flag, PX4_OFFBOARD) == (
        mavlink.MAV_RESULT_ACCEPTED
    )
    gcs.wait_mode("OFFBOARD", 5.0)
    gcs.wait("60 m north", lambda: gcs.position[0] > 59.0)
    armed_flag = mode_flag | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, armed_flag, PX4_AUTO, PX4_AUTO_LOITER) == (
        mavlink.MAV_RESULT_ACCEPTED
    )
    gcs.wait_mode("LOITER", 5.0)
    gcs.setpoint = None
    assert gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait_mode("RTL", 5.0)
    gcs.wait_mode("LAND")
    gcs.wait("disarmed after landing", lambda: not gcs.armed)
    assert gcs.heartbeat.system_status == mavlink.MAV_STATE_STANDBY


def test_arming_on_a_critical_battery_is_denied_with_the_reason(tmp_path: Path) -> None:
    with running_sim(tmp_path, "--low-battery", time_scale=4.0) as sim:
        gcs = Gcs(sim)
        try:
            # The battery starts just above critical and drains only in flight: fly until it is.
            assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == (
                mavlink.MAV_RESULT_ACCEPTED
            )
            gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5)
            gcs.wait_text("battery critical", timeout=60.0)
            gcs.wait("disarmed after the failsafe landing", lambda: not gcs.armed, 60.0)
            gcs.texts.clear()
            assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == (
                mavlink.MAV_RESULT_DENIED
            )
            assert "battery critical" in gcs.wait_text("arm refused")
            assert not gcs.armed
        finally:
            gcs.close()


# ---- the rewrite itself, frame by frame ----------------------------------------------------


def _packed(msg: mavlink.MAVLink_message, v1: bool = False) -> bytes:
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    if v1:
        enc.WIRE_PROTOCOL_VERSION = "1.0"
    return msg.pack(enc, force_mavlink1=v1)


def _decoded(data: bytes) -> list[mavlink.MAVLink_message]:
    dec = mavlink.MAVLink(None)
    dec.robust_parsing = False
    return dec.parse_buffer(data) or []


def test_rewrite_sets_the_heartbeat_and_its_checksum_and_nothing_else() -> None:
    hb = mavlink.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 3)  # MAVSDK's: trailing zeros trimmed
    ack = mavlink.MAVLink_command_ack_message(400, 0)
    loiter = (3 << 24) | (4 << 16)  # PX4 AUTO.LOITER
    ident = Identity(base_mode=129, custom_mode=loiter, system_status=mavlink.MAV_STATE_ACTIVE)
    for v1 in (False, True):
        data = _packed(hb, v1) + _packed(ack, v1) + _packed(hb, v1)
        out = _decoded(rewrite_heartbeats(data, ident))  # pymavlink checks every checksum
        assert [m.get_type() for m in out] == ["HEARTBEAT", "COMMAND_ACK", "HEARTBEAT"]
        for m in (out[0], out[2]):
            assert (m.type, m.autopilot, m.system_status) == (2, 12, 4)
            assert (m.base_mode, m.custom_mode, m.mavlink_version) == (129, loiter, 3)
            assert mavutil.mode_string_v10(m) == "LOITER"
    assert rewrite_heartbeats(_packed(ack), ident) == _packed(ack)
    garbage = b"\x00\x01not mavlink"
    assert rewrite_heartbeats(garbage, ident) == garbage
    cut = _packed(hb)[:-3]
    assert rewrite_heartbeats(cut, ident) == cut  # a torn frame passes untouched


def test_x25_matches_the_mavlink_reference_value() -> None:
    assert x25_crc(b"123456789") == 0x6F91  # CRC-16/MCRF4XX check value


def test_unknown_connection_scheme_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim-vehicle", "--connect", "foo://x", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "foo://x" in err
    assert "udpin://" in err
