"""Test helpers: a `uavgcs sim-vehicle` subprocess on a free loopback port, always killed after.

Never port 14540, so the tests can run beside a live demo or PX4 SITL.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from waits import wait_until

from gcs.link.core import LinkConfig
from gcs.link.mavsdk_vehicle import MavsdkVehicle
from gcs.sim.process import SimProcess, free_udp_port, sim_process

__all__ = [
    "en_route",
    "free_udp_port",
    "link_to",
    "running_sim",
    "status_lines",
    "wait_until",
]


@contextlib.contextmanager
def running_sim(tmp: Path, *args: str, time_scale: float = 4.0) -> Iterator[SimProcess]:
    """The simulator with `args` (fault flags...) at `time_scale`, stopped whatever happens."""
    with sim_process(tmp / "sim.log", args, time_scale) as sim:
        yield sim


def link_to(sim: SimProcess, **config: Any) -> MavsdkVehicle:
    cfg = {"url": sim.gcs_url, "connect_timeout_s": 10.0, **config}
    return MavsdkVehicle(LinkConfig(**cfg))


def status_lines(sim: SimProcess) -> list[str]:
    """The simulator's once-a-second status lines so far (mode, arming, speed, setpoint rate)."""
    return [line for line in sim.output().splitlines() if line.startswith("t=")]


def en_route(sim: SimProcess, speed: float = 2.0) -> bool:
    """The simulator's last status line has it armed in OFFBOARD, flying at `speed` m/s or more:
    a mission on its way to a target, not taking off or hovering."""
    lines = status_lines(sim)
    if not lines or " OFFBOARD " not in lines[-1] or " armed " not in lines[-1]:
        return False
    moving = re.search(r" v=\s*([0-9.]+)m/s", lines[-1])
    return moving is not None and float(moving.group(1)) >= speed
