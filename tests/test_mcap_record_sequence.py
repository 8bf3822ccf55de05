"""`uavgcs record-sequence`: an OTB/UAV123 folder becomes a recording that replays with truth."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap_recordings import pattern_image
from shared_data import shared_path

from gcs.cli import main
from pipeline.types import Box
from replay.mcap_source import McapFrameSource


def _sequence(root: Path, n: int = 5, suffix: str = ".jpg") -> list[Box]:
    (root / "img").mkdir(parents=True)
    boxes = [Box(4.0 + i, 3.0, 6.0, 5.0) for i in range(n)]
    for i in range(n):
        cv2.imwrite(str(root / "img" / f"{i + 1:06d}{suffix}"), pattern_image(i, 48, 64))
    lines = [",".join(f"{v:g}" for v in b.as_tuple()) for b in boxes]
    lines[2] = "NaN,NaN,NaN,NaN"  # target out of view on frame 3
    (root / "groundtruth_rect.txt").write_text("\n".join(lines) + "\n")
    return boxes


def test_sequence_replays_with_its_truth_and_jpeg_bytes_kept(tmp_path: Path, capsys) -> None:
    boxes = _sequence(tmp_path / "seq")
    out = tmp_path / "seq.mcap"
    assert main(["record-sequence", str(tmp_path / "seq"), "--out", str(out), "--fps", "10"]) == 0
    assert "5 frames 64x48 @ 10 fps with ground truth" in capsys.readouterr().out
    source = McapFrameSource(out)
    frames = list(source)
    assert [f.timestamp for f in frames] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert frames[0].truth[0].box == boxes[0]
    assert frames[2].truth is None
    assert frames[4].truth[0].box == boxes[4]
    # the JPEG file's own bytes were stored: decoding them gives what OpenCV reads from the file
    on_disk = cv2.imread(str(tmp_path / "seq" / "img" / "000004.jpg"))
    np.testing.assert_array_equal(frames[3].image, on_disk)
    assert source.georef_source == "default (1 m per pixel)"


def test_a_given_scale_and_home_become_the_recordings_georeference(tmp_path: Path) -> None:
    _sequence(tmp_path / "seq", n=3, suffix=".png")
    out = tmp_path / "geo.mcap"
    args = ["record-sequence", str(tmp_path / "seq"), "--out", str(out)]
    assert (
        main([*args, "--metres-per-pixel", "0.3", "--home-lat", "46.5", "--home-lon", "7.1"]) == 0
    )
    source = McapFrameSource(out)
    frame = next(iter(source))
    assert source.georef_source == "recording"
    assert frame.georef.metres_per_pixel == pytest.approx(0.3)
    assert (frame.georef.home.lat_deg, frame.georef.home.lon_deg) == (46.5, 7.1)
    # PNG frames are re-encoded as JPEG: close, not equal
    assert np.abs(frame.image.astype(int) - pattern_image(0, 48, 64)).mean() < 8


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--fps", "0"], "--fps must be positive"),
        (["--max-frames", "0"], "--max-frames must be positive"),
        (["--metres-per-pixel", "-2"], "--metres-per-pixel must be positive"),
        (["--home-lat", "10"], "give both --home-lat and --home-lon"),
    ],
)
def test_bad_options_are_one_line_errors(tmp_path: Path, capsys, extra, message) -> None:
    _sequence(tmp_path / "seq", n=3)
    args = ["record-sequence", str(tmp_path / "seq"), "--out", str(tmp_path / "x.mcap"), *extra]
    assert main(args) == 2
    assert message in capsys.readouterr().err


def test_a_folder_without_images_is_a_clear_error(tmp_path: Path, capsys) -> None:
    assert main(["record-sequence", str(tmp_path), "--out", str(tmp_path / "x.mcap")]) == 2
    assert "no img/ directory" in capsys.readouterr().err


def test_uav123_sequence_records(tmp_path: Path) -> None:
    out = tmp_path / "boat1.mcap"
    boat1 = shared_path("tracking", "uav123_10fps", "boat1")
    args = ["record-sequence", str(boat1), "--out", str(out), "--fps", "10"]
    assert main([*args, "--max-frames", "12"]) == 0
    frames = list(McapFrameSource(out))
    assert len(frames) == 12
    assert frames[0].image.shape == (720, 1280, 3)
    assert frames[0].truth[0].box.is_valid()
