"""Multi-target tracking: one KCF filter per operator-marked target, all updated per frame.

Track ids are stable integers that are never reused. Each frame all filters go through
`pipeline.kcf.track_frame` together, so the patches of every target share one feature extraction
and one batched FFT per stage.
"""

from __future__ import annotations

import enum
import functools
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.errors import ConfigError
from pipeline.kcf import (
    KCFParams,
    TargetFilter,
    check_box,
    check_frame,
    start_filter,
    track_frame,
)
from pipeline.types import Box

# A box with less than this share of its area inside the frame has left it.
MIN_VISIBLE_SHARE = 0.25


class TrackState(enum.Enum):
    TRACKING = "tracking"  # the filter found the target in this frame
    LOST = "lost"  # no confident response: last good box kept, re-detection running
    LEFT_FRAME = "left-frame"  # the last good box lies (mostly) outside the frame


@dataclass(frozen=True, slots=True)
class Track:
    """One target after a frame: what the mission engine and the console read."""

    track_id: int
    box: Box
    state: TrackState
    confidence: float  # 0..1, the response peak relative to this target's first ones
    psr: float  # peak-to-sidelobe ratio of the last response
    peak: float  # maximum of the last response
    frames_lost: int  # consecutive frames without a confident response
    age: int  # frames since the operator marked the target


class MultiTargetTracker:
    """Tracks for the targets the operator marks: `add`, `remove`, and `update` per frame."""

    def __init__(self, params: KCFParams | None = None) -> None:
        self.params = params or KCFParams()
        self._filters: dict[int, TargetFilter] = {}
        self._ages: dict[int, int] = {}
        self._tracks: dict[int, Track] = {}
        self._next_id = 1
        self._frame_shape: tuple[int, ...] | None = None

    def __len__(self) -> int:
        return len(self._filters)

    @property
    def tracks(self) -> tuple[Track, ...]:
        """The tracks as of the last `add` or `update`, ordered by id."""
        return tuple(self._tracks[i] for i in sorted(self._tracks))

    def add(self, image: np.ndarray, box: Box | Sequence[float]) -> int:
        """Start a track on `box` (x, y, w, h) in this frame; returns its new id."""
        frame = check_frame(image)
        f = start_filter(frame, self.params, check_box(box, frame))
        track_id = self._next_id
        self._next_id += 1
        self._filters[track_id] = f
        self._ages[track_id] = 0
        self._tracks[track_id] = self._snapshot(track_id, f, frame.shape)
        return track_id

    def remove(self, track_id: int) -> None:
        """Stop tracking; a ConfigError for an id that is not (or no longer) tracked."""
        if track_id not in self._filters:
            raise ConfigError(f"no track with id {track_id}; tracked: {sorted(self._filters)}")
        del self._filters[track_id], self._ages[track_id], self._tracks[track_id]

    def update(self, image: np.ndarray, skip: Collection[int] = ()) -> tuple[Track, ...]:
        """Track every target but those in `skip` (just marked on this image) into this frame;
        frames of another size are handled as they come."""
        frame = check_frame(image)
        ids = sorted(i for i in self._filters if i not in skip)
        track_frame(frame, [self._filters[i] for i in ids])
        for i in ids:
            self._ages[i] += 1
            self._tracks[i] = self._snapshot(i, self._filters[i], frame.shape)
        return self.tracks

    def _snapshot(self, track_id: int, f: TargetFilter, shape: tuple[int, ...]) -> Track:
        box = f.box
        # Lost on its way out: the box carried on by its velocity has left the frame.
        vx, vy = f.velocity
        ahead = Box(box.x + vx * f.frames_lost, box.y + vy * f.frames_lost, box.w, box.h)
        if _visible_share(box, shape) < MIN_VISIBLE_SHARE or (
            f.lost and _visible_share(ahead, shape) < MIN_VISIBLE_SHARE
        ):
            state = TrackState.LEFT_FRAME
        else:
            state = TrackState.LOST if f.lost else TrackState.TRACKING
        return Track(
            track_id=track_id,
            box=box,
            state=state,
            confidence=f.confidence,
            psr=f.psr,
            peak=f.peak,
            frames_lost=f.frames_lost,
            age=self._ages[track_id],
        )


def _visible_share(box: Box, shape: tuple[int, ...]) -> float:
    h, w = shape[:2]
    ix = max(0.0, min(box.x + box.w, w) - max(box.x, 0.0))
    iy = max(0.0, min(box.y + box.h, h) - max(box.y, 0.0))
    return ix * iy / (box.w * box.h)


@functools.cache
def compile_kernels() -> None:
    """Compile (or load from numba's cache) the tracker's kernels by tracking a tiny target.

    The first compile takes seconds; a live run (console, `fly`) calls this before its clock
    starts, so a fresh install does not skip video while numba works (and lose the targets).
    """
    rng = np.random.default_rng(0)
    image = (rng.random((64, 64, 3)) * 255).astype(np.uint8)
    tracker = MultiTargetTracker()
    tracker.add(image, Box(24.0, 24.0, 16.0, 16.0))
    tracker.update(image)
