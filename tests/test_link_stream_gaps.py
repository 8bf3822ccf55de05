"""What the vehicle sees of the setpoint stream when the engine's process is busy, counted by
the simulator itself (`gap=` in its status line), over real MAVLink/UDP."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from vehicle_fixtures import link_to, running_sim, status_lines, wait_until

from pipeline.types import Command, CommandKind

pytestmark = pytest.mark.timeout(90)


def _gap_ms(sim) -> float:
    lines = status_lines(sim)
    found = re.search(r" gap=(\d+)ms", lines[-1]) if lines else None
    assert found, lines[-1:] or "no status line yet"
    return float(found.group(1))


def test_a_stalled_link_loop_leaves_the_vehicle_no_gap(tmp_path: Path) -> None:
    """The link's event loop blocked for 1.5 s (a slow send, a starved thread): MAVSDK's offboard
    plugin resends the last setpoint from its own thread, so the vehicle stays in OFFBOARD with
    no gap of 0.5 s. (The GIL held as long stalls those resends too, by 0.5 s to over 1 s in
    runs here: why every engine kernel releases it, tests/test_kernels_nogil.py.)"""
    with running_sim(tmp_path, time_scale=1.0) as sim, link_to(sim) as v:
        v.start(3.0)
        v.command(Command(CommandKind.VELOCITY, velocity=(2.0, 0.0)))
        v._bridge.call_soon(lambda: time.sleep(1.5))  # the link's loop does nothing meanwhile
        before = len(status_lines(sim))
        assert wait_until(lambda: len(status_lines(sim)) >= before + 3, 10)  # 2 s after it
        assert v.telemetry().flight_mode == "OFFBOARD"
        assert _gap_ms(sim) < 500.0
