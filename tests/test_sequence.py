"""OTB/UAV123 sequence folders: separators, NaN rows, mismatches, and the real UAV123 clips."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from shared_data import shared_path

from pipeline.errors import SourceError
from pipeline.types import Box, Georeference
from replay.sequence import find_sequences, load_sequence, read_groundtruth


def _write(root: Path, lines: list[str], n: int | None = None) -> Path:
    (root / "img").mkdir(parents=True)
    for i in range(n if n is not None else len(lines)):
        image = np.full((24, 32, 3), 10 * i, np.uint8)
        cv2.imwrite(str(root / "img" / f"{i + 1:06d}.jpg"), image)
    (root / "groundtruth_rect.txt").write_text("\n".join(lines) + "\n")
    return root


def test_comma_tab_and_space_separated_boxes_and_nan_rows(tmp_path: Path) -> None:
    root = _write(tmp_path / "seq", ["1,2,3,4", "5\t6\t7\t8", "9 10  11 12", "NaN,NaN,NaN,NaN"])
    seq = load_sequence(root)
    assert seq.name == "seq"
    assert len(seq) == 4
    assert seq.truth == (Box(1, 2, 3, 4), Box(5, 6, 7, 8), Box(9, 10, 11, 12), None)
    image = seq.read(2)
    assert image.shape == (24, 32, 3)
    assert image.dtype == np.uint8
    assert abs(int(image.mean()) - 20) <= 2


def test_frames_carry_time_georeference_and_truth(tmp_path: Path) -> None:
    seq = load_sequence(_write(tmp_path / "seq", ["0,0,10,10", "2,0,10,10", "nan nan nan nan"]))
    georef = Georeference.overhead(0.5, (16.0, 12.0))
    frames = list(seq.frames(10.0, georef))
    assert [f.timestamp for f in frames] == pytest.approx([0.0, 0.1, 0.2])
    assert frames[1].truth[0].velocity_px == pytest.approx((20.0, 0.0))
    assert frames[1].truth[0].velocity_m == pytest.approx((10.0, 0.0))
    assert frames[2].truth is None
    with pytest.raises(SourceError, match="fps"):
        next(seq.frames(0.0, georef))


@pytest.mark.parametrize(
    ("lines", "n", "message"),
    [
        (["1,2,3,4", "1,2,3"], None, "four numbers"),
        (["1,2,3,x"], None, "four numbers"),
        (["1,2,3,4"], 3, "must match"),
        ([""], 1, "no boxes"),
    ],
)
def test_malformed_ground_truth_is_a_source_error(
    tmp_path: Path, lines: list[str], n: int | None, message: str
) -> None:
    root = _write(tmp_path / "seq", lines, n)
    with pytest.raises(SourceError, match=message):
        load_sequence(root)


def test_missing_folders_and_images_are_source_errors(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="no img/"):
        load_sequence(tmp_path)
    with pytest.raises(SourceError, match="does not exist"):
        find_sequences(tmp_path / "absent")
    with pytest.raises(SourceError, match="no sequences"):
        find_sequences(tmp_path)
    (tmp_path / "empty" / "img").mkdir(parents=True)
    with pytest.raises(SourceError, match="no images"):
        load_sequence(tmp_path / "empty")
    with pytest.raises(SourceError, match="cannot read"):
        read_groundtruth(tmp_path / "nope.txt")
    root = _write(tmp_path / "broken", ["1,2,3,4"])
    (root / "img" / "000001.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(SourceError, match="cannot decode"):
        load_sequence(root).read(0)


def test_a_folder_without_ground_truth_still_reads(tmp_path: Path) -> None:
    root = _write(tmp_path / "seq", ["1,2,3,4"])
    (root / "groundtruth_rect.txt").unlink()
    seq = load_sequence(root)
    assert seq.truth is None
    assert [s.name for s in find_sequences(tmp_path)] == ["seq"]


def test_the_uav123_clips_read_as_documented() -> None:
    seqs = {s.name: s for s in find_sequences(shared_path("tracking", "uav123_10fps"))}
    assert {name: len(s) for name, s in seqs.items()} == {
        "boat1": 301,
        "person11": 241,
        "wakeboard7": 67,
    }
    boat = seqs["boat1"]
    assert boat.read(0).shape == (720, 1280, 3)
    assert boat.truth[0] == Box(393, 328, 155, 319)
