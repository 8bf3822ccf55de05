"""Whole missions: `uavgcs fly` on a synthetic scene against `uavgcs sim-vehicle` over MAVLink."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest
from vehicle_fixtures import en_route, free_udp_port, running_sim, wait_until

from gcs.cli import main

pytestmark = pytest.mark.timeout(120)

TIME_SCALE = 6.0
SUMMARY_KEYS = {
    "targets_total",
    "targets_visited",
    "mission_time_s",
    "distance_m",
    "replans",
    "returned_home",
    "landed",
}


def fly(
    tmp: Path, url: str, *extra: str, scenario: str = "paper-multi", targets: int = 6
) -> tuple[int, dict]:
    out = tmp / "summary.json"
    argv = ["fly", "--scenario", scenario, "--targets", str(targets), "--observer", "truth"]
    argv += ["--altitude", "10"]
    argv += ["--vehicle", url, "--time-scale", str(TIME_SCALE), "--json", str(out), *extra]
    code = main(argv)
    return code, json.loads(out.read_text())


def assert_complete(code: int, s: dict, targets: int) -> None:
    assert s.keys() >= SUMMARY_KEYS
    assert code == 0, s
    assert s["targets_total"] == targets
    assert s["targets_visited"] == targets
    assert s["returned_home"]
    assert s["landed"]
    assert s["mission_time_s"] > 10
    assert s["distance_m"] > 100
    assert not [e for e in s["vehicle_events"] if "refused" in e or "denied" in e.lower()]


def test_a_complete_mission_through_mavsdk(tmp_path: Path, capsys) -> None:
    with running_sim(tmp_path, time_scale=TIME_SCALE) as sim:
        code, s = fly(tmp_path, sim.gcs_url, targets=4)
    assert_complete(code, s, targets=4)
    out = capsys.readouterr().out
    assert "mission COMPLETE" in out
    assert "targets visited  4/4" in out
    assert "flying offboard setpoints" in out


def test_twenty_per_cent_packet_loss_still_completes(tmp_path: Path) -> None:
    with running_sim(tmp_path, "--packet-loss", "20", time_scale=TIME_SCALE) as sim:
        code, s = fly(tmp_path, sim.gcs_url, targets=4)
        assert "lost=0 " not in sim.output().splitlines()[-1]  # the relay really dropped packets
    assert_complete(code, s, targets=4)


def test_a_three_second_outage_pauses_and_resumes(tmp_path: Path, capsys) -> None:
    with running_sim(tmp_path, "--outage", "2:5", time_scale=TIME_SCALE) as sim:  # s after arming
        code, s = fly(tmp_path, sim.gcs_url, targets=4)
    out = capsys.readouterr().out
    assert "vehicle link lost: mission paused" in out
    assert "vehicle link back" in out
    assert "link restored" in out
    assert_complete(code, s, targets=4)


def test_a_restart_mid_flight_is_detected_and_the_mission_resumes(tmp_path: Path, capsys) -> None:
    with running_sim(tmp_path, "--restart-at", "2.5", time_scale=TIME_SCALE) as sim:
        code, s = fly(tmp_path, sim.gcs_url, targets=4)
        assert "restarts=1" in sim.output()
    out = capsys.readouterr().out
    assert "the autopilot restarted" in out
    # resumed: the link took off again where the vehicle was, the engine re-planned from there
    assert_complete(code, s, targets=4)


def test_kinematic_mission_and_an_unfinished_one_fails(tmp_path: Path) -> None:
    code, s = fly(tmp_path, "kinematic", scenario="crossing", targets=2)
    assert code == 0
    assert s["targets_visited"] == 2
    code, s = fly(tmp_path, "kinematic", "--max-time", "5", scenario="crossing", targets=2)
    assert code == 1
    assert not s["completed"]
    assert s["ended_by"] == "source ended"


def test_no_vehicle_is_one_clear_line(tmp_path: Path, capsys) -> None:
    url = f"udpin://127.0.0.1:{free_udp_port()}"
    code = main(["fly", "--vehicle", url, "--connect-timeout", "1", "--json", str(tmp_path / "x")])
    assert code == 2
    err = capsys.readouterr().err
    assert "no autopilot answered" in err
    assert "Traceback" not in err


def test_a_failsafe_return_ends_the_mission_and_no_new_take_off(tmp_path: Path, capsys) -> None:
    """Critical battery: the vehicle returns and lands by itself. That ends the mission with why;
    it is not an autopilot restart to take off again from."""
    with running_sim(tmp_path, "--battery", "16", time_scale=TIME_SCALE) as sim:
        code, s = fly(tmp_path, sim.gcs_url, targets=4)
        landed = wait_until(lambda: "READY            disarmed" in sim.output(), 30, 0.2)
        log = sim.output()
    out = capsys.readouterr().out
    assert code == 1
    assert s["ended_by"] == "vehicle"
    assert "by itself" in s["error"]
    assert "battery critical" in s["error"]
    assert "taking off again" not in out
    assert landed, log[-2000:]
    assert "arm refused" not in log
    assert "restarts=0" in log.splitlines()[-1]


def test_a_dead_simulator_is_an_error_saying_when_and_what(tmp_path: Path, capsys) -> None:
    """The simulator is killed mid-flight: `fly` gives up after --link-lost with the dead link
    in the JSON, and MAVSDK's "Sending message failed" is said once, not at every send."""
    with running_sim(tmp_path, time_scale=TIME_SCALE) as sim:

        def kill_mid_mission() -> None:
            if wait_until(lambda: en_route(sim), 90, 0.1):  # mid-mission, flying to a target
                sim.proc.kill()

        killer = threading.Thread(target=kill_mid_mission, daemon=True)
        killer.start()
        code, s = fly(tmp_path, sim.gcs_url, "--link-lost", "3", targets=4)
        killer.join(timeout=5)
    out = capsys.readouterr()
    assert code == 1
    assert s["ended_by"] == "vehicle error"
    assert "link lost: nothing heard from the vehicle for 3 s, since" in s["error"]
    assert "mission time" in s["error"]
    text = out.out + out.err
    assert text.count("Sending message failed") <= 2  # once as it came, once counted at the end
