"""Run the simulated vehicle as a child process on a free loopback port, and stop it for sure.

Used by `--vehicle sim` (console, demo, fly), `uavgcs bench vehicle` and the tests: the simulator
is a separate process, as PX4 SITL would be, so the link flies, is measured and is tested over
real UDP. It runs as `python -m gcs.sim`, the `uavgcs sim-vehicle` command without importing the
rest of the CLI (the tracker, filterpy, the console), which starts seconds quicker.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from pipeline.errors import VehicleError

PX4_OFFBOARD_PORT = 14540


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 nothing is bound to now (never PX4's 14540, a live demo's)."""
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        if port != PX4_OFFBOARD_PORT:
            return port


def _die_with_parent() -> None:
    """In the child: SIGTERM when the parent dies, even by SIGKILL (Linux PR_SET_PDEATHSIG)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG


class SimProcess:
    """The simulator sending to a free loopback port, at `time_scale` x real time, with `args`
    (fault flags ...); its output goes to `log` (with a status line a second) or nowhere.

    It runs in its own process group (a Ctrl-C in the user's terminal is the parent's to handle)
    and, on Linux, dies with its parent."""

    def __init__(
        self, *, time_scale: float = 1.0, args: Sequence[str] = (), log: Path | None = None
    ) -> None:
        self.port, self.time_scale, self.log = free_udp_port(), time_scale, log
        cmd = [sys.executable, "-m", "gcs.sim", "--connect", f"udpout://127.0.0.1:{self.port}"]
        cmd += ["--time-scale", f"{time_scale:g}", *(["--status"] if log else []), *args]
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        try:
            with contextlib.ExitStack() as files:
                out = files.enter_context(log.open("w")) if log else subprocess.DEVNULL
                self.proc = subprocess.Popen(
                    cmd,
                    stdin=subprocess.DEVNULL,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                    env=env,
                    start_new_session=True,
                    preexec_fn=_die_with_parent if sys.platform == "linux" else None,
                )
        except OSError as exc:
            raise VehicleError(f"cannot start the simulated vehicle: {exc}") from exc

    @property
    def gcs_url(self) -> str:
        """Where a ground station listens to find this simulator."""
        return f"udpin://127.0.0.1:{self.port}"

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log and self.log.exists() else ""

    def exited(self) -> bool:
        return self.proc.poll() is not None

    def returncode(self) -> int | None:
        return self.proc.poll()

    def check_started(self, wait_s: float = 0.2) -> None:
        """A VehicleError if the simulator exits within `wait_s` (a bad flag, a busy port)."""
        time.sleep(wait_s)
        if self.exited():
            raise VehicleError(f"the simulated vehicle exited at start ({self.returncode()})")

    def stop(self, timeout: float = 5.0) -> None:
        """SIGTERM (the simulator's clean stop), then SIGKILL its group if it lingers, and wait:
        no orphan or zombie is left behind."""
        if self.exited():
            return
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout)


@contextlib.contextmanager
def sim_process(
    log: Path, args: Sequence[str] = (), time_scale: float = 1.0
) -> Iterator[SimProcess]:
    """The simulator logging to `log` for the `with` block; stopped however the block ends."""
    sim = SimProcess(time_scale=time_scale, args=args, log=log)
    try:
        yield sim
    finally:
        sim.stop()
