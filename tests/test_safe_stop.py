"""Stop signals against a real vehicle: `uavgcs fly` as a subprocess, the simulator as another,
MAVLink over UDP loopback, and pymavlink (not the project's link) checking what the vehicle does.

SIGINT, SIGTERM and SIGHUP mid-mission: the process is gone within 5 s, the vehicle was commanded
home (or down, per `safe_stop`) and acked it, and the --json summary says it was interrupted.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from vehicle_fixtures import en_route, running_sim, status_lines, wait_until

from gcs.sim.process import SimProcess

pytestmark = pytest.mark.timeout(150)

TIME_SCALE = 4.0


def start_fly(tmp: Path, sim: SimProcess, *extra: str) -> subprocess.Popen:
    argv = [sys.executable, "-m", "gcs", "fly", "--scenario", "paper-multi", "--targets", "4"]
    argv += ["--observer", "truth", "--altitude", "10", "--vehicle", sim.gcs_url]
    argv += ["--time-scale", str(TIME_SCALE), "--json", str(tmp / "fly.json"), *extra]
    out = (tmp / "fly.out").open("w")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, env=env)


def vehicle_heartbeat(sim: SimProcess) -> mavutil.mavlink.MAVLink_heartbeat_message:
    """The vehicle's heartbeat as pymavlink reads it on the port `fly` listened on."""
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{sim.port}", source_system=254)
    try:
        hb = conn.wait_heartbeat(timeout=10)
        assert hb is not None, sim.output()[-2000:]
        return hb
    finally:
        conn.close()


@pytest.mark.parametrize(
    ("signum", "how", "modes"),
    [
        (signal.SIGINT, "return", {"RTL", "LAND"}),
        (signal.SIGTERM, "return", {"RTL", "LAND"}),
        (signal.SIGHUP, "land", {"LAND"}),
    ],
    ids=["SIGINT", "SIGTERM", "SIGHUP-land"],
)
def test_a_stop_signal_mid_mission_sends_the_vehicle_home(
    tmp_path: Path, signum: int, how: str, modes: set[str]
) -> None:
    config = tmp_path / "mission.toml"
    config.write_text(f'[mission]\nsafe_stop = "{how}"\n')
    with running_sim(tmp_path, time_scale=TIME_SCALE) as sim:
        fly = start_fly(tmp_path, sim, "--config", str(config))
        try:
            log = tmp_path / "fly.out"
            flying = wait_until(lambda: "flying offboard setpoints" in log.read_text(), 90, 0.2)
            assert flying, log.read_text()
            on_its_way = wait_until(lambda: en_route(sim), 30, 0.1)  # to the first target
            assert on_its_way, status_lines(sim)[-6:]
            t0 = time.monotonic()
            fly.send_signal(signum)
            code = fly.wait(timeout=10)
            took = time.monotonic() - t0
        finally:
            if fly.poll() is None:
                fly.kill()
                fly.wait()
        out = log.read_text()
        assert took < 5.0, out
        assert code == 128 + signum, out
        assert "Traceback" not in out
        s = json.loads((tmp_path / "fly.json").read_text())
        assert s["ended_by"] == "interrupted"
        assert s["stopped_by"] == signal.Signals(signum).name
        what = "return to launch" if how == "return" else "land"
        assert s["safe_stop"].startswith(f"{what} acknowledged"), s
        assert not s["completed"]
        hb = vehicle_heartbeat(sim)
        armed = hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert mavutil.mode_string_v10(hb) in modes or not armed, hb
