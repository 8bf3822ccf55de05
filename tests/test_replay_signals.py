"""Stop signals in the data commands: a real `uavgcs replay --out` process, stopped by a real
SIGINT, SIGTERM or SIGHUP, writes its summary and --json saying so within 5 s (Python's own
teardown after that, about 2 s of garbage collection on a busy machine, is not counted), leaves
the recording so far as a finished MCAP under its partial name (an earlier --out untouched), and
exits 128 + N.

The stop itself (`gcs.interrupt.stop_requested`) is also checked in this process with real
signals: a loop waiting for a frame that does not come is interrupted between its steps, never
inside one, and a signal before any loop listens ends the process at once.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_recordings import small_scene, wait_for_recorded_seconds
from shared_data import shared_path
from waits import wait_until

from gcs.interrupt import FORCING_THREAD, Interrupted, stop_requested
from replay.mcap_writer import record_frames
from replay.output_files import partial_path

pytestmark = pytest.mark.timeout(240)

SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]


@pytest.fixture(scope="module")
def long_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("signals") / "long.mcap"
    record_frames(small_scene(frames=600), path, {"scenario": "paper-multi", "seed": 1})
    return path


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_a_stop_signal_ends_replay_with_its_summary_and_a_valid_recording(
    long_recording: Path, tmp_path: Path, signum: int
) -> None:
    out, summary, report = tmp_path / "run.mcap", tmp_path / "run.json", tmp_path / "report"
    out.write_bytes(b"an earlier run")
    log = tmp_path / "replay.out"
    argv = [sys.executable, "-m", "gcs", "replay", str(long_recording), "--out", str(out),
            "--json", str(summary), "--report", str(report), "--time-scale", "1",
            "--observer", "truth", "--no-progress"]  # fmt: skip
    with log.open("w") as sink:
        proc = subprocess.Popen(argv, stdout=sink, stderr=subprocess.STDOUT)
    try:
        wait_for_recorded_seconds(partial_path(out), 1.0, timeout=180.0)
        t0 = time.monotonic()
        proc.send_signal(signum)
        assert wait_until(summary.exists, 30.0, 0.02), "no summary"
        took = time.monotonic() - t0
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = log.read_text()
    name = signal.Signals(signum).name
    assert code == 128 + signum, text
    assert took < 5.0, f"{took:.1f} s\n{text}"
    assert "Traceback" not in text, text
    assert "internal error" not in text, text
    assert "ended: interrupted" in text, text
    assert f"the recording so far is in {partial_path(out)}" in text, text
    s = json.loads(summary.read_text())
    assert (s["ended_by"], s["stopped_by"], s["completed"]) == ("interrupted", name, False)
    assert s["out"] == str(partial_path(out))
    assert f"note: --report {report} not written: the run was interrupted" in text, text
    assert not (report / "report.md").exists()  # plots take seconds: a stop is to take fewer
    assert out.read_bytes() == b"an earlier run"  # a run that did not end replaces nothing
    with partial_path(out).open("rb") as f:  # finished: the summary and index are there
        reader = make_reader(f, validate_crcs=True)
        stats = reader.get_summary().statistics
        frames = [m for _, ch, m in reader.iter_messages() if ch.topic == "/camera/image"]
    assert stats is not None
    assert stats.message_count > 0
    assert len(frames) == s["frames"]  # every frame the summary counts is in the recording


def test_a_signal_while_waiting_for_a_slow_clock_stops_at_once(
    long_recording: Path, tmp_path: Path
) -> None:
    """At 0.01 x real time each frame waits 3.3 s: the wait ends with the signal."""
    out, summary = tmp_path / "run.mcap", tmp_path / "run.json"
    argv = [sys.executable, "-m", "gcs", "replay", str(long_recording), "--out", str(out),
            "--json", str(summary), "--time-scale", "0.01", "--observer", "truth",
            "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        wait_for_recorded_seconds(partial_path(out), 0.0, timeout=180.0)  # the first frame
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        assert wait_until(summary.exists, 30.0, 0.02), "no summary"
        took = time.monotonic() - t0
        text, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signal.SIGTERM, text
    assert took < 5.0, f"{took:.1f} s\n{text}"
    assert json.loads(summary.read_text())["ended_by"] == "interrupted"


def test_a_loop_stuck_between_steps_is_interrupted_after_the_grace() -> None:
    """No frame comes (a stalled stream): the wait is interrupted, within the grace and a bit."""
    with stop_requested("test", grace_s=0.5) as stop:
        stop.listen()
        t0 = time.monotonic()
        os.kill(os.getpid(), signal.SIGTERM)
        with pytest.raises(Interrupted) as raised:
            threading.Event().wait(30.0)  # the frame that never comes
        took = time.monotonic() - t0
    assert raised.value.signum == signal.SIGTERM
    assert stop.reason == "SIGTERM"
    assert 0.5 <= took < 10.0


def test_a_step_under_way_is_never_cut() -> None:
    """A step that outlasts the grace (a write, a long plan) runs to its end; the loop then
    sees the request itself, and is not interrupted after."""
    finished = []
    with stop_requested("test", grace_s=0.2) as stop:
        for step in stop.steps(range(100)):
            if step == 1:
                os.kill(os.getpid(), signal.SIGINT)
                os.kill(os.getpid(), signal.SIGINT)  # a second Ctrl-C mid-step too
                time.sleep(1.0)  # well past the grace; the sleep resumes after each signal
            finished.append(step)
        assert stop.acknowledged
        # the forcing thread lets go (and, until it has, must not interrupt the acknowledged loop)
        forcing = lambda: any(t.name == FORCING_THREAD for t in threading.enumerate())  # noqa: E731
        assert wait_until(lambda: not forcing(), 5)
    assert finished == [0, 1]
    assert stop.reason == "SIGINT"


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_a_signal_before_the_loop_listens_ends_the_process_at_once(signum: int) -> None:
    code = (
        "import os, signal, threading\n"
        "from gcs.interrupt import stop_requested\n"
        "with stop_requested('uavgcs test'):\n"
        "    print('ready', flush=True)\n"
        "    threading.Event().wait(60)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline() == "ready\n"
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signum
    assert err == f"uavgcs test: {signal.Signals(signum).name} before the run began: stopped\n"


def test_a_stop_signal_ends_record_sequence_with_the_frames_so_far(tmp_path: Path) -> None:
    """boat1's 301 frames as H.264 take seconds: stopped after its first chunk, the frames so
    far are a finished recording under the partial name, and --out is left as it was."""
    boat1 = shared_path("tracking", "uav123_10fps", "boat1")
    out = tmp_path / "boat1.mcap"
    out.write_bytes(b"an earlier recording")
    argv = [sys.executable, "-m", "gcs", "record-sequence", str(boat1),
            "--out", str(out), "--video", "h264"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        wait_for_recorded_seconds(partial_path(out), 0.5, timeout=120.0)
        assert proc.poll() is None, "it ended before the signal"
        proc.send_signal(signal.SIGTERM)
        text, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signal.SIGTERM, text
    assert "record-sequence: SIGTERM: stopped after" in text, text
    assert out.read_bytes() == b"an earlier recording"
    with partial_path(out).open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        stats = reader.get_summary().statistics
        frames = [m for _, ch, m in reader.iter_messages() if ch.topic == "/camera/image"]
    assert stats is not None
    count = int(text.split("stopped after ")[1].split()[0])
    assert 15 <= len(frames) == count < 301
