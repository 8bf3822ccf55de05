"""Test helpers: a `uavgcs sim-vehicle` subprocess on a free loopback port, always killed after.

Never port 14540, so the tests can run beside a live demo or PX4 SITL.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from gcs.link.mavsdk_vehicle import LinkConfig, MavsdkVehicle

REPO = Path(__file__).resolve().parents[1]


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing listens on right now (and not PX4's 14540)."""
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port != 14540:
            return port


@dataclass
class SimProcess:
    proc: subprocess.Popen
    port: int
    log: Path

    @property
    def gcs_url(self) -> str:
        """Where the ground station listens for this simulator."""
        return f"udpin://127.0.0.1:{self.port}"

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def link(self, **config: object) -> MavsdkVehicle:
        cfg = {"url": self.gcs_url, "connect_timeout_s": 10.0, **config}
        return MavsdkVehicle(LinkConfig(**cfg))  # type: ignore[arg-type]


@contextlib.contextmanager
def running_sim(tmp: Path, *args: str, speedup: float = 4.0) -> Iterator[SimProcess]:
    """Start the simulator with `args` (fault flags...) and kill it, whatever happens."""
    port = free_udp_port()
    log = tmp / f"sim-{port}.log"
    cmd = [
        sys.executable,
        "-m",
        "gcs",
        "sim-vehicle",
        "--connect",
        f"udpout://127.0.0.1:{port}",
        "--speedup",
        str(speedup),
        "--status",
        *args,
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with log.open("w") as out:
        proc = subprocess.Popen(
            cmd, cwd=REPO, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )
    try:
        yield SimProcess(proc, port, log)
    finally:
        stop(proc)


def stop(proc: subprocess.Popen) -> None:
    """SIGTERM, then SIGKILL after 5 s; waits, so no zombie or orphan is left."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5.0)


def wait_until(predicate, timeout: float, step: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()
