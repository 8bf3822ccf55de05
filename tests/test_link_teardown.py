"""Links made one after another in one process (the soak's and the console's reconnects) give
back everything they took: threads (the link's loop, its executor, MAVSDK's own) and files
(MAVSDK's UDP sockets, the loop's self-pipe), over real MAVLink/UDP to `uavgcs sim-vehicle`."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest
from vehicle_fixtures import link_to, running_sim, wait_until

from pipeline.types import Command, CommandKind

pytestmark = pytest.mark.timeout(120)


def _os_threads() -> set[str]:
    return set(os.listdir("/proc/self/task"))


def _open_files() -> set[tuple[str, str]]:
    """(fd, what it is: a path, socket:[inode], pipe:[inode]) for every open descriptor."""
    out = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            out.add((fd, os.readlink(f"/proc/self/fd/{fd}")))
        except FileNotFoundError:  # the listing's own descriptor, closed since
            continue
    return out


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_each_closed_link_releases_its_threads_sockets_and_files(tmp_path: Path) -> None:
    with running_sim(tmp_path) as sim:
        threads, tasks, files = set(threading.enumerate()), _os_threads(), _open_files()
        for n in range(4):
            v = link_to(sim)
            v.connect()
            if n == 0:  # one that flew: offboard streaming, acked commands, a landing
                v.start(3.0)
                v.command(Command(CommandKind.LAND))
                assert v.wait_for(lambda t: not t.in_air, 20) is not None
            assert _os_threads() - tasks, "a live link runs threads of its own"
            assert [f for f in _open_files() - files if "socket" in f[1]], "and a UDP socket"
            v.close()
            assert set(threading.enumerate()) <= threads, f"link {n}: {threading.enumerate()}"
            left: list[set] = []

            def released(left: list[set] = left) -> bool:
                left[:] = [_os_threads() - tasks, _open_files() - files]
                return not any(left)

            # The kernel ends a joined thread's task a moment after the join: waited for.
            assert wait_until(released, 5), f"link {n} left threads/files: {left}"
