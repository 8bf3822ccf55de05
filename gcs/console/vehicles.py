"""The console's vehicle links: the in-process kinematic drone, or MAVSDK to a URL or the simulator.

The engine flies any `pipeline.vehicle.Vehicle`; the console also needs what the protocol leaves
out: connect, take off on the operator's word, land, say how the link is, and (for `--vehicle
sim`) start the simulated autopilot as a child process and make sure it is gone afterwards.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Protocol

import mavsdk

from pipeline.errors import VehicleError
from pipeline.types import Command, CommandKind
from pipeline.vehicle import KinematicLimits, KinematicVehicle, Vehicle


class VehicleLink(Protocol):
    """A vehicle plus the operator's controls over it."""

    vehicle: Vehicle
    name: str
    live: bool  # runs on the wall clock: calls may block, the replay runs at `fixed_speed`
    fixed_speed: float | None  # the replay speed the vehicle's clock imposes; None: any

    def connect(self) -> None: ...

    def take_off(self, altitude: float) -> None: ...

    def land(self) -> None: ...

    def status(self) -> str: ...

    def messages(self) -> list[str]: ...

    def close(self) -> None: ...


class KinematicLink:
    """`--vehicle none`: the in-process point-mass drone, always linked, on the mission clock."""

    name = "in-process"
    live = False
    fixed_speed = None

    def __init__(self, limits: KinematicLimits | None = None) -> None:
        self.vehicle = KinematicVehicle(limits)

    def connect(self) -> None:
        """Nothing to connect to: the drone lives in this process."""

    def take_off(self, altitude: float) -> None:
        self.vehicle.start(altitude)

    def land(self) -> None:
        self.vehicle.command(Command(CommandKind.LAND))

    def status(self) -> str:
        return "in-process"

    def messages(self) -> list[str]:
        return []

    def close(self) -> None:
        self.vehicle.close()


class MavsdkLink:
    """`--vehicle URL` (PX4 SITL, a real drone) or the simulator: the MAVSDK vehicle link."""

    live = True

    def __init__(self, url: str, sim: SimProcess | None = None) -> None:
        from gcs.link.mavsdk_vehicle import LinkConfig, MavsdkVehicle

        self.url, self.sim = url, sim
        self.fixed_speed = sim.speedup if sim else 1.0
        self.name = "sim" if sim else url
        self.vehicle = MavsdkVehicle(LinkConfig(url=url))
        self._connected = False
        self._landed = False
        self._failure: str | None = None
        self._core_log: list[str] = []
        self._log_lock = threading.Lock()
        # MAVSDK's core prints to the terminal, under the console's screen: route it to the log.
        mavsdk.log_subscribe(self._on_core_log)

    def _on_core_log(self, level: mavsdk.LogLevel, message: str, _file: str | None, _line: int):
        if level >= mavsdk.LogLevel.WARN:
            with self._log_lock:
                self._core_log.append(f"mavsdk: {message}")
        return True  # handled: keep it off the terminal

    def connect(self) -> None:
        self._failure = None
        if self.sim is not None and self.sim.exited():
            self._failure = "the simulator stopped"
            raise VehicleError(f"the simulated vehicle exited ({self.sim.returncode()})")
        try:
            self.vehicle.connect()
        except VehicleError:
            self._failure = "no answer"
            raise
        self._connected = True

    def take_off(self, altitude: float) -> None:
        self.vehicle.start(altitude)
        if self._landed:  # the operator's land holds until control is given back
            self.vehicle.resume()
            self._landed = False

    def land(self) -> None:
        self.vehicle.land()
        self._landed = True

    def status(self) -> str:
        if not self._connected:
            return f"not connected ({self._failure})" if self._failure else "connecting"
        return "connected" if self.vehicle.link_ok else "LOST"

    def messages(self) -> list[str]:
        with self._log_lock:
            core, self._core_log = self._core_log, []
        return core + self.vehicle.events()

    def close(self) -> None:
        self.vehicle.close()
        mavsdk.log_unsubscribe()
        if self.sim is not None:
            self.sim.stop()


def free_udp_port() -> int:
    """A UDP port on loopback that nothing holds right now (never PX4's 14540)."""
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        if port != 14540:
            return port


def _die_with_parent() -> None:
    """In the child: SIGTERM when the console dies, even by SIGKILL (Linux PR_SET_PDEATHSIG)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG


class SimProcess:
    """`python -m gcs sim-vehicle` as a child in its own process group, stopped for the user."""

    def __init__(self, port: int, speedup: float = 1.0) -> None:
        self.port, self.speedup = port, speedup
        url = f"udpout://127.0.0.1:{port}"
        cmd = [sys.executable, "-m", "gcs", "sim-vehicle", "--connect", url]
        cmd += ["--speedup", f"{speedup:g}"]
        try:
            self._proc = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,  # a Ctrl-C in the console's terminal is ours to handle
                preexec_fn=_die_with_parent if sys.platform == "linux" else None,
            )
        except OSError as exc:
            raise VehicleError(f"cannot start the simulated vehicle: {exc}") from exc
        time.sleep(0.2)
        if self.exited():
            raise VehicleError(f"the simulated vehicle exited at start ({self.returncode()})")

    def exited(self) -> bool:
        return self._proc.poll() is not None

    def returncode(self) -> int | None:
        return self._proc.poll()

    def stop(self, timeout: float = 5.0) -> None:
        """SIGTERM (the simulator's clean stop), then SIGKILL its group if it lingers."""
        if self.exited():
            return
        self._proc.send_signal(signal.SIGTERM)
        try:
            self._proc.wait(timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self._proc.pid, signal.SIGKILL)
            self._proc.wait(timeout)


def open_link(spec: str, sim_speedup: float = 1.0) -> VehicleLink:
    """`none`, `sim` or a MAVSDK URL, as the --vehicle option says.

    `sim_speedup` runs the simulator's clock faster (tests); the replay then keeps pace with it.
    """
    if spec == "none":
        return KinematicLink()
    if spec == "sim":
        port = free_udp_port()
        sim = SimProcess(port, sim_speedup)
        try:
            return MavsdkLink(f"udpin://127.0.0.1:{port}", sim)
        except Exception:
            sim.stop()
            raise
    if "://" not in spec:
        raise VehicleError(f"--vehicle {spec!r}: expected none, sim or a MAVSDK URL")
    return MavsdkLink(spec)
