"""Image sequences in the OTB / UAV123 layout: `<seq>/img/*.jpg` and `<seq>/groundtruth_rect.txt`.

Ground truth has one `x,y,w,h` line per frame (commas, tabs or spaces between the numbers); rows
of NaN mark frames where the target is not visible and come back as None. Boxes are kept exactly
as written, so every tracker is scored against the same numbers.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pipeline.errors import SourceError
from pipeline.types import Box, Frame, Georeference, TruthTarget

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
GROUNDTRUTH = "groundtruth_rect.txt"
_SEPARATORS = re.compile(r"[,\s;]+")


@dataclass(frozen=True)
class ImageSequence:
    """One sequence: its frame files in order and, when the folder has it, a box per frame."""

    name: str
    paths: tuple[Path, ...]
    truth: tuple[Box | None, ...] | None

    def __len__(self) -> int:
        return len(self.paths)

    def read(self, index: int) -> np.ndarray:
        """Frame `index` as a BGR uint8 image."""
        path = self.paths[index]
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise SourceError(f"cannot decode image {path}")
        return image

    def images(self) -> Iterator[np.ndarray]:
        for i in range(len(self)):
            yield self.read(i)

    def frames(self, fps: float, georef: Georeference) -> Iterator[Frame]:
        """The sequence as Frames at `fps`, the ground-truth box (if any) as target 0."""
        if not (fps > 0 and math.isfinite(fps)):
            raise SourceError(f"fps must be positive, got {fps}")
        prev: Box | None = None
        for i, image in enumerate(self.images()):
            box = self.truth[i] if self.truth else None
            yield Frame(i, i / fps, image, georef, _truth(box, prev, fps, georef, image.shape))
            prev = box


def _truth(
    box: Box | None, prev: Box | None, fps: float, georef: Georeference, shape: tuple[int, ...]
) -> tuple[TruthTarget, ...] | None:
    if box is None:
        return None
    cx, cy = box.center
    vx, vy = (
        (0.0, 0.0) if prev is None else ((cx - prev.center[0]) * fps, (cy - prev.center[1]) * fps)
    )
    pos = georef.to_ground(np.array([cx, cy]))
    ahead = georef.to_ground(np.array([cx + vx, cy + vy]))
    in_frame = 0 <= cx < shape[1] and 0 <= cy < shape[0]
    return (
        TruthTarget(
            target_id=1,  # the sequence's one target, id 1 as the tracker's first
            box=box,
            velocity_px=(vx, vy),
            position_m=(float(pos[0]), float(pos[1])),
            velocity_m=(float(ahead[0] - pos[0]), float(ahead[1] - pos[1])),
            in_frame=in_frame,
        ),
    )


def load_sequence(folder: str | Path) -> ImageSequence:
    """Read a sequence folder; a SourceError says what is missing or malformed."""
    root = Path(folder)
    img_dir = root / "img"
    if not img_dir.is_dir():
        raise SourceError(f"{root} is not a sequence folder: no img/ directory in it")
    try:
        paths = tuple(sorted(p for p in img_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES))
    except OSError as exc:
        raise SourceError(f"cannot list the images in {img_dir}: {exc.strerror}") from None
    if not paths:
        raise SourceError(f"{img_dir} holds no images ({', '.join(IMAGE_SUFFIXES)})")
    gt_path = root / GROUNDTRUTH
    truth = read_groundtruth(gt_path) if gt_path.is_file() else None
    if truth is not None and len(truth) != len(paths):
        raise SourceError(
            f"{gt_path} has {len(truth)} boxes for {len(paths)} images; they must match"
        )
    return ImageSequence(root.name, paths, truth)


def read_groundtruth(path: str | Path) -> tuple[Box | None, ...]:
    """One box per non-empty line; a line of NaNs (target not visible) is None."""
    boxes: list[Box | None] = []
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise SourceError(f"cannot read ground truth {path}: {exc.strerror}") from exc
    for n, line in enumerate(text.splitlines(), start=1):
        fields = [f for f in _SEPARATORS.split(line.strip()) if f]
        if not fields:
            continue
        try:
            values = [float(f) for f in fields]
        except ValueError:
            raise SourceError(f"{path}:{n}: expected four numbers x,y,w,h, got {line!r}") from None
        if len(values) != 4:
            raise SourceError(f"{path}:{n}: expected four numbers x,y,w,h, got {len(values)}")
        box = Box(*values)
        boxes.append(box if box.is_valid() else None)
    if not boxes:
        raise SourceError(f"{path} holds no boxes")
    return tuple(boxes)


def find_sequences(root: str | Path) -> list[ImageSequence]:
    """Every sequence folder directly under `root` (or `root` itself if it is one), by name."""
    base = Path(root)
    if not base.is_dir():
        raise SourceError(f"sequence folder {base} does not exist")
    if (base / "img").is_dir():
        return [load_sequence(base)]
    seqs = [load_sequence(d) for d in sorted(base.iterdir()) if (d / "img").is_dir()]
    if not seqs:
        raise SourceError(f"no sequences (folders with img/) under {base}")
    return seqs
