"""`uavgcs synth` stopped by a signal keeps what it rendered and never replaces a finished output:
the frames so far under the partial name, exit 128 + N, as `record-sequence` does. Real
processes and real signals."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_recordings import wait_for_recorded_seconds
from waits import wait_until

from replay.output_files import partial_path

pytestmark = pytest.mark.timeout(120)
FRAMES = 3000  # minutes of rendering: the signal always comes mid-way


def _synth(out: Path) -> subprocess.Popen[str]:
    argv = [sys.executable, "-m", "gcs", "synth", "--frames", str(FRAMES), "--out", str(out)]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stopped(proc: subprocess.Popen[str], signum: int) -> str:
    try:
        assert proc.poll() is None, "it ended before the signal"
        proc.send_signal(signum)
        text, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signum, text
    name = signal.Signals(signum).name
    assert f"synth: {name}: stopped after" in text, text
    return text


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_stopped_recording_is_kept_whole_under_its_partial_name(
    tmp_path: Path, signum: int
) -> None:
    out = tmp_path / "scene.mcap"
    out.write_bytes(b"an earlier recording")
    proc = _synth(out)
    wait_for_recorded_seconds(partial_path(out), 0.5, timeout=90.0)
    text = _stopped(proc, signum)
    assert out.read_bytes() == b"an earlier recording"
    with partial_path(out).open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_summary() is not None  # finished: indexed, not only readable
        frames = [m for _, ch, m in reader.iter_messages() if ch.topic == "/camera/image"]
    count = int(text.split("stopped after ")[1].split()[0])
    assert 0 < len(frames) == count < FRAMES


def test_a_stopped_frame_folder_is_kept_with_its_truth_and_the_finished_one_left(
    tmp_path: Path,
) -> None:
    out = tmp_path / "scene"
    (out / "frames").mkdir(parents=True)
    (out / "truth.csv").write_text("an earlier scene\n")
    proc = _synth(out)
    partial = partial_path(out)
    assert wait_until(lambda: len(list((partial / "frames").glob("*.png"))) >= 5, 90)
    text = _stopped(proc, signal.SIGTERM)
    assert (out / "truth.csv").read_text() == "an earlier scene\n"
    assert not list((out / "frames").iterdir())
    count = int(text.split("stopped after ")[1].split()[0])
    assert len(list((partial / "frames").glob("*.png"))) == count
    with (partial / "truth.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {int(r["frame"]) for r in rows} == set(range(count))
    assert (partial / "scene.json").is_file()
