"""MAVSDK's own log goes through the project's logging (`uavgcs.mavsdk`): quiet by default,
every line with `uavgcs --debug`, plain text with no colour codes when it is piped, and in the
console's events while the console owns the terminal. Against the real simulated vehicle."""

from __future__ import annotations

import logging
import re
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.cli.console import _log_in_events
from gcs.sim.process import free_udp_port
from gcs.vehicle_spec import check_vehicle_spec
from pipeline.errors import VehicleError
from tests.test_console_app import make_session
from tests.vehicle_fixtures import link_to, running_sim


def _sim_vehicle(*flags: str) -> subprocess.CompletedProcess[str]:
    """`uavgcs [flags] sim-vehicle` for a second, its output piped as a user's `| less` is."""
    cmd = [sys.executable, "-m", "gcs", *flags, "sim-vehicle", "--duration", "1"]
    cmd += ["--connect", f"udpout://127.0.0.1:{free_udp_port()}"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_mavsdks_log_is_quiet_by_default_and_plain_text_with_debug() -> None:
    quiet = _sim_vehicle()
    assert quiet.returncode == 0, quiet.stderr
    assert "MAVSDK version" not in quiet.stdout + quiet.stderr
    shown = _sim_vehicle("--debug")
    assert shown.returncode == 0, shown.stderr
    line = r"^\d\d:\d\d:\d\d uavgcs\.mavsdk INFO: MAVSDK version: v\d"
    assert re.search(line, shown.stderr, re.M), shown.stderr
    for run in (quiet, shown):
        assert "\x1b" not in run.stdout + run.stderr  # no colour codes in a pipe


def test_the_links_mavsdk_log_reaches_the_logger_and_not_stderr(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.DEBUG, logger="uavgcs.mavsdk")
    with running_sim(tmp_path) as sim, link_to(sim) as vehicle:
        vehicle.connect()
    said = [(r.levelname, r.getMessage()) for r in caplog.records if r.name == "uavgcs.mavsdk"]
    assert any(
        level == "INFO" and text.startswith("New system on: 127.0.0.1") for level, text in said
    ), said
    out, err = capfd.readouterr()  # MAVSDK's own printing would reach the file descriptors
    assert "New system on" not in out + err
    assert "\x1b" not in out + err


def test_with_debug_the_console_shows_the_log_in_its_events() -> None:
    session = make_session()
    log = logging.getLogger("uavgcs.mavsdk")
    log.setLevel(logging.DEBUG)
    try:
        with _log_in_events(True, session):
            log.info("New system on: 127.0.0.1:14540 (system ID: 1)")
        log.info("after the screen is gone")
        with _log_in_events(False, session):
            log.info("without --debug")
    finally:
        log.setLevel(logging.NOTSET)
    lines = [(line.kind, line.text) for line in session.drain() if line.kind == "log"]
    assert lines == [("log", "uavgcs.mavsdk INFO: New system on: 127.0.0.1:14540 (system ID: 1)")]


@pytest.mark.parametrize(
    ("spec", "why"),
    [
        ("nonsense", "expected kinematic, sim or a URL"),
        ("http://127.0.0.1:14540", "no such link http://"),
        ("udpin://0.0.0.0:99999", "the port must be 1-65535"),
        ("udpout://127.0.0.1", "the port must be 1-65535"),
    ],
)
def test_a_bad_vehicle_says_why_and_lists_the_accepted_forms(spec: str, why: str) -> None:
    with pytest.raises(VehicleError, match=re.escape(why)) as caught:
        check_vehicle_spec(spec)
    for form in ("udpin://", "udpout://", "tcpin://", "tcpout://", "serial://"):
        assert form in str(caught.value)


@pytest.mark.parametrize(
    "spec",
    ["kinematic", "sim", "udpin://0.0.0.0:14540", "udp://:14540", "serial:///dev/ttyS0:57600"],
)
def test_the_forms_mavsdk_takes_pass(spec: str) -> None:
    check_vehicle_spec(spec)


def test_a_bad_vehicle_is_one_line_before_anything_loads() -> None:
    """Said in one line before the kernels load or MAVSDK starts (a bad port took minutes)."""
    code = (
        "import sys; from gcs.cli import main\n"
        "code = main(['fly', '--vehicle', 'udpin://0.0.0.0:99999'])\n"
        "print(code, sorted(m for m in ('mavsdk', 'numba', 'cv2') if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.split() == ["2", "[]"], done.stdout + done.stderr
    assert "accepted forms: udpin://" in done.stderr
