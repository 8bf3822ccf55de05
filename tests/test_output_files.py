"""No data loss: outputs are checked before a run, written whole, and never replace an input.

The recordings here are real MCAP files, the commands are the real CLI, and the kill is a real
SIGKILL of a real `uavgcs replay` process.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import pytest
from mcap.reader import make_reader
from mcap_recordings import pattern_image, small_scene, wait_for_recorded_seconds
from unprivileged import as_nobody, open_folder

from gcs.cli import main
from pipeline.errors import ConfigError
from replay.mcap_writer import record_frames
from replay.output_files import check_outputs, partial_path, replacing, write_text


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("outputs") / "c.mcap"
    record_frames(small_scene(frames=5), path, {"scenario": "paper-multi", "seed": 3})
    return path


@pytest.mark.parametrize(
    "args",
    [
        ["replay", "{rec}", "--json", "{rec}"],
        ["info", "{rec}", "--json", "{rec}"],
        ["replay", "{rec}", "--out", "{rec}"],
        ["replay", "{rec}", "--out", "{link}"],  # a hard link to the input
        ["replay", "{rec}", "--json", "{sym}"],  # a symlink to the input
    ],
)
def test_an_output_that_is_the_input_is_refused_and_the_input_kept(
    args: list[str], recording: Path, tmp_path: Path, capsys
) -> None:
    link, sym = tmp_path / "hard.mcap", tmp_path / "sym.mcap"
    os.link(recording, link)
    sym.symlink_to(recording)
    before = recording.read_bytes()
    argv = [a.format(rec=recording, link=link, sym=sym) for a in args]
    assert main([*argv, "--no-progress"] if argv[0] == "replay" else argv) == 2
    err = capsys.readouterr().err.strip()
    assert "is the input" in err
    assert len(err.splitlines()) == 1
    assert recording.read_bytes() == before


def test_two_outputs_on_one_file_are_refused(recording: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "r.mcap"
    assert main(["replay", str(recording), "--out", str(out), "--json", str(out)]) == 2
    assert "--json" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d, "is a directory"),
        (lambda d: d / "missing" / "s.json", "does not exist"),
        (lambda d: _file(d / "f") / "s.json", "does not exist"),
    ],
)
def test_a_bad_json_path_is_found_before_the_run(
    make, message: str, recording: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "never.mcap"
    argv = ["replay", str(recording), "--out", str(out), "--json", str(make(tmp_path))]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
    assert not partial_path(out).exists()  # the recording was never started


def test_every_command_checks_its_outputs_first(tmp_path: Path, capsys) -> None:
    missing = tmp_path / "nowhere" / "x"
    for argv in (
        ["fly", "--vehicle", "kinematic", "--json", f"{missing}.json"],
        ["experiment", "paper-multi", "--png", f"{missing}.png"],
        ["experiment", "monte-carlo", "--json", f"{missing}.json"],
        ["synth", "--out", f"{missing}.mcap"],
        ["synth", "--out", str(tmp_path / "frames"), "--preview", f"{missing}.png"],
        ["bench", "planning", "--json", f"{missing}.json"],
    ):
        assert main(argv) == 2, argv
        assert "does not exist" in capsys.readouterr().err, argv


def test_a_folder_output_that_is_a_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="is a file, not a folder"):
        check_outputs({"--report": _file(tmp_path / "r")}, folders=["--report"])


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    path.write_text("old")

    def fail_half_way() -> None:
        with replacing(path) as temp:
            temp.write_text("half")
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        fail_half_way()
    assert path.read_text() == "old"
    assert list(tmp_path.iterdir()) == [path]
    write_text(path, "new")
    assert path.read_text() == "new"
    assert list(tmp_path.iterdir()) == [path]


def test_record_sequence_meeting_a_bad_image_keeps_the_existing_out(tmp_path: Path, capsys) -> None:
    seq = tmp_path / "seq"
    (seq / "img").mkdir(parents=True)
    for i in range(6):
        cv2.imwrite(str(seq / "img" / f"{i + 1:06d}.png"), pattern_image(i, 48, 64))
    (seq / "img" / "000004.png").write_bytes(b"not an image")
    (seq / "groundtruth_rect.txt").write_text("4,3,6,5\n" * 6)
    out = tmp_path / "seq.mcap"
    out.write_bytes(b"yesterday's recording")
    assert main(["record-sequence", str(seq), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "cannot decode image" in err
    assert "the 3 frames before it are in" in err
    assert out.read_bytes() == b"yesterday's recording"
    # what was recorded before the bad image is kept, readable, under the partial name
    with partial_path(out).open("rb") as f:
        images = [m for _, ch, m in make_reader(f).iter_messages() if ch.topic == "/camera/image"]
    assert len(images) == 3


def test_a_killed_replay_leaves_a_recording_the_standard_reader_reads(tmp_path: Path) -> None:
    """SIGKILL mid-run: the partial recording reads with `mcap`'s make_reader up to its last
    second, and no file is left at the final name."""
    source = tmp_path / "long.mcap"
    record_frames(small_scene(frames=300), source, {"scenario": "paper-multi", "seed": 1})
    out = tmp_path / "run.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs", "replay", str(source), "--out", str(out), "--time-scale", "1",
         "--observer", "truth", "--no-progress"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    partial = partial_path(out)
    try:
        seen = wait_for_recorded_seconds(partial, 3.0, timeout=60.0)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert not out.exists()
    with partial.open("rb") as f:
        times = [m.log_time for _, _, m in make_reader(f, validate_crcs=True).iter_messages()]
    assert times
    assert (max(times) - min(times)) / 1e9 >= seen


def _file(path: Path) -> Path:
    path.write_text("a file")
    return path


def test_an_output_folder_without_write_permission_is_refused(recording: Path, capsys) -> None:
    main(["info", str(recording)])  # imports the command before the permissions drop
    capsys.readouterr()
    with open_folder() as folder:
        locked = folder / "locked"
        locked.mkdir(mode=0o555)
        with as_nobody():
            code = main(["info", str(recording), "--json", str(locked / "s.json")])
    assert code == 2
    assert "no permission to write in" in capsys.readouterr().err
