"""Test helpers: a `uavgcs sim-vehicle` subprocess on a free loopback port, always killed after.

Never port 14540, so the tests can run beside a live demo or PX4 SITL.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from gcs.link.mavsdk_vehicle import LinkConfig, MavsdkVehicle
from gcs.sim.process import SimProcess, free_udp_port, sim_process

__all__ = ["free_udp_port", "link_to", "running_sim", "wait_until"]


@contextlib.contextmanager
def running_sim(tmp: Path, *args: str, time_scale: float = 4.0) -> Iterator[SimProcess]:
    """The simulator with `args` (fault flags...) at `time_scale`, stopped whatever happens."""
    with sim_process(tmp / "sim.log", args, time_scale) as sim:
        yield sim


def link_to(sim: SimProcess, **config: Any) -> MavsdkVehicle:
    cfg = {"url": sim.gcs_url, "connect_timeout_s": 10.0, **config}
    return MavsdkVehicle(LinkConfig(**cfg))


def wait_until(predicate: Callable[[], bool], timeout: float, step: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()
