"""A full disk (ENOSPC) loses nothing that was good: a real, small tmpfs mounted for the test
(root only, as in CI's container; skipped otherwise), real `uavgcs replay` runs writing to it.

A recording that fills the disk mid-run is cut back to its last closed chunk and stays a valid
MCAP (`mcap`'s make_reader reads it, CRCs checked); the mission goes on, its summary is printed
and the error is one line. A --json that does not fit leaves the earlier file as it was and no
temporary file behind. An existing --out is never replaced by either.
"""

from __future__ import annotations

import json
import os
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_recordings import small_scene

from gcs.cli import main
from replay.mcap_writer import record_frames
from replay.output_files import partial_path


@contextmanager
def small_disk(where: Path, size: str) -> Iterator[Path]:
    """A tmpfs of `size` bytes ("300k") mounted at `where`, unmounted after."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs to fill needs root")
    where.mkdir()
    mount = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
        capture_output=True,
        text=True,
    )
    if mount.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mount.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=True)


def fill(disk: Path) -> None:
    """Take every free byte of `disk`."""
    with (disk / "filler").open("wb", buffering=0) as f:
        try:
            while f.write(b"\0" * 4096):
                pass
        except OSError:  # ENOSPC: full
            pass


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("full-disk") / "long.mcap"
    record_frames(small_scene(frames=300), path, {"scenario": "paper-multi", "seed": 1})
    return path


def test_a_recording_that_fills_the_disk_keeps_what_it_had(
    recording: Path, tmp_path: Path, capsys
) -> None:
    with small_disk(tmp_path / "disk", "256k") as disk:
        out = disk / "run.mcap"
        out.write_bytes(b"an earlier run")
        code = main(["replay", str(recording), "--out", str(out), "--observer", "truth",
                     "--no-progress", "--json", str(tmp_path / "run.json")])  # fmt: skip
        err = capsys.readouterr()
        assert code == 2, err
        assert out.read_bytes() == b"an earlier run"
        partial = partial_path(out)
        with partial.open("rb") as f:
            times = [m.log_time for _, _, m in make_reader(f, validate_crcs=True).iter_messages()]
        summary = json.loads((tmp_path / "run.json").read_text())
    assert "replay: 300 frames" in err.out  # the whole mission ran and was summed up
    lines = [x for x in err.err.splitlines() if "No space left on device" in x]
    assert len(lines) == 1, err.err
    assert "cannot write the recording" in lines[0]
    assert "it keeps what was recorded before, readable" in lines[0]
    assert "Traceback" not in err.err
    assert times  # the chunks closed before the disk was full
    assert summary["frames"] == 300
    assert summary["out"] == str(partial)
    assert "No space left on device" in summary["recording_error"]


def test_a_summary_that_does_not_fit_leaves_the_earlier_one(
    recording: Path, tmp_path: Path, capsys
) -> None:
    with small_disk(tmp_path / "disk", "64k") as disk:
        earlier = disk / "run.json"
        earlier.write_text('{"earlier": true}\n')
        fill(disk)
        code = main(["replay", str(recording), "--max-frames", "30", "--observer", "truth",
                     "--no-progress", "--json", str(earlier)])  # fmt: skip
        err = capsys.readouterr()
        left = sorted(p.name for p in disk.iterdir())
        kept = earlier.read_text()
    assert code == 2
    assert "replay: 30 frames" in err.out  # printed before the file that failed
    assert err.err.strip().splitlines()[-1] == (
        f"uavgcs replay: error: cannot write {earlier}: No space left on device"
    )
    assert kept == '{"earlier": true}\n'
    assert left == ["filler", "run.json"]  # no temporary file left behind
