"""MOT-challenge ground truth: `frame,id,x,y,w,h,...` lines, one box per target per frame.

Only the first six fields are read (the rest are flags, confidence or class, which differ between
datasets). Frames may be 0- or 1-based; they are kept as written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.errors import SourceError


@dataclass(frozen=True)
class MotTrack:
    """One target's boxes over the frames it was annotated in, frames ascending."""

    target_id: int
    frames: np.ndarray  # (k,) int
    boxes: np.ndarray  # (k, 4) x, y, w, h in pixels

    @property
    def centers(self) -> np.ndarray:
        """(k, 2) box centres in pixels."""
        return self.boxes[:, :2] + 0.5 * self.boxes[:, 2:]


def read_mot(path: str | Path) -> dict[int, MotTrack]:
    """All tracks of a MOT file by target id; a clear SourceError on malformed lines."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise SourceError(f"cannot read MOT file {path}: {exc}") from exc
    rows: dict[int, dict[int, tuple[float, float, float, float]]] = {}
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(" ", "").split(",")
        try:
            frame, tid = int(float(parts[0])), int(float(parts[1]))
            box = tuple(float(v) for v in parts[2:6])
        except (ValueError, IndexError) as exc:
            raise SourceError(f"{path}:{lineno}: expected frame,id,x,y,w,h, got {line!r}") from exc
        if len(box) != 4 or not np.all(np.isfinite(box)):
            raise SourceError(f"{path}:{lineno}: box must be four finite numbers")
        track = rows.setdefault(tid, {})
        if frame in track:
            raise SourceError(f"{path}:{lineno}: target {tid} appears twice in frame {frame}")
        track[frame] = box
    if not rows:
        raise SourceError(f"{path}: no annotations")
    tracks = {}
    for tid, by_frame in sorted(rows.items()):
        frames = np.array(sorted(by_frame), dtype=np.int64)
        boxes = np.array([by_frame[f] for f in frames], dtype=np.float64)
        tracks[tid] = MotTrack(tid, frames, boxes)
    return tracks
