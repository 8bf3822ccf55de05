"""Run `uavgcs sim-vehicle` as a child process on a free loopback port, and stop it for sure.

Used by `uavgcs bench vehicle` and the tests: the simulator is a separate process, as PX4 SITL
would be, so the link is measured and tested over real UDP.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

PX4_OFFBOARD_PORT = 14540


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 nothing is bound to now (never PX4's 14540, a live demo's)."""
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        if port != PX4_OFFBOARD_PORT:
            return port


@dataclass
class SimProcess:
    proc: subprocess.Popen
    port: int
    log: Path  # the simulator's stdout: its banner and one status line per second

    @property
    def gcs_url(self) -> str:
        """Where a ground station listens to find this simulator."""
        return f"udpin://127.0.0.1:{self.port}"

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""


@contextlib.contextmanager
def sim_process(log: Path, args: Sequence[str] = (), speedup: float = 1.0) -> Iterator[SimProcess]:
    """Start the simulator sending to a free port (plus `args`); SIGTERM/SIGKILL it on exit.

    It runs as `python -m gcs.sim`, the `uavgcs sim-vehicle` command without importing the rest
    of the CLI (the tracker, filterpy, the console), which starts seconds quicker.
    """
    port = free_udp_port()
    cmd = [
        sys.executable,
        "-m",
        "gcs.sim",
        "--connect",
        f"udpout://127.0.0.1:{port}",
        "--speedup",
        str(speedup),
        "--status",
        *args,
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with log.open("w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
    try:
        yield SimProcess(proc, port, log)
    finally:
        stop_process(proc)


def stop_process(proc: subprocess.Popen) -> None:
    """SIGTERM, SIGKILL after 5 s, and wait: no orphan or zombie is left behind."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5.0)
