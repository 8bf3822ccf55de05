"""The console under a real terminal (tmux): a closed terminal or a stop signal ends it within 5 s,
whatever screen is open, and the simulator it started goes with it.

Closing the terminal used to leave `uavgcs demo` running with no terminal, busy on a core and
deaf to SIGTERM and SIGINT: Textual's exit blocked writing to the terminal that was gone.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from vehicle_fixtures import wait_until

pytestmark = [
    pytest.mark.timeout(150),
    pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed"),
]

ROOT = Path(__file__).resolve().parents[1]


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().split(")")[-1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def screen(session: str) -> str:
    cmd = ["tmux", "capture-pane", "-p", "-t", session]
    return subprocess.run(cmd, capture_output=True, text=True, check=False).stdout


@pytest.fixture
def demo(tmp_path: Path):
    """`uavgcs demo` in a 120x40 tmux session; yields (session, pid of the console)."""
    session = f"uavgcs-test-{os.getpid()}-{tmp_path.name}"
    pidfile = tmp_path / "pid"
    cmd = f"echo $$ > {pidfile}; exec {sys.executable} -m gcs demo --observer truth"
    env = {**os.environ, "TERM": "xterm-256color"}
    subprocess.run(
        ["tmux", "new-session", "-d", "-s", session, "-x", "120", "-y", "40", "-c", str(ROOT), cmd],
        check=True,
        env=env,
    )
    try:
        assert wait_until(lambda: "quit" in screen(session), 90, 0.5), screen(session)
        pid = int(pidfile.read_text())
        assert wait_until(lambda: bool(children(pid)), 30, 0.2)  # the simulator
        yield session, pid
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], check=False, capture_output=True)
        if pidfile.exists():
            pid = int(pidfile.read_text())
            for p in [*children(pid), pid]:
                if alive(p):
                    os.kill(p, signal.SIGKILL)


def open_help(session: str) -> None:
    subprocess.run(["tmux", "send-keys", "-t", session, "?"], check=True)
    assert wait_until(lambda: "key" in screen(session).lower(), 10, 0.2), screen(session)


def assert_gone(pid: int, sim: list[int], t0: float) -> None:
    assert wait_until(lambda: not alive(pid), 5.0, 0.05), "the console outlived the stop"
    took = time.monotonic() - t0
    assert took < 5.0
    assert wait_until(lambda: not any(alive(p) for p in sim), 2.0), "the simulator outlived it"


def test_closing_the_terminal_with_help_open_ends_the_console(demo) -> None:
    session, pid = demo
    sim = children(pid)
    open_help(session)
    t0 = time.monotonic()
    subprocess.run(["tmux", "kill-session", "-t", session], check=True)  # SIGHUP, no terminal
    assert_gone(pid, sim, t0)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stop_signal_with_help_open_ends_the_console(demo, signum: int) -> None:
    session, pid = demo
    sim = children(pid)
    open_help(session)
    t0 = time.monotonic()
    os.kill(pid, signum)
    assert_gone(pid, sim, t0)
