"""Where the engine's target observations come from: the KCF tracker, or ground truth.

Both observers take the operator's boxes and return one `Observation` per target per frame, so the
engine is the same whether it runs on the real tracker or, to separate tracking error from
planning error in experiments, on the synthetic scene's ground truth.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Protocol

from pipeline.errors import ConfigError
from pipeline.tracking import MultiTargetTracker, TrackState, compile_kernels
from pipeline.types import Box, Frame, TruthTarget


@dataclass(frozen=True, slots=True)
class Observation:
    """One target in one frame, as the engine sees it."""

    target_id: int
    box: Box
    state: TrackState
    confidence: float  # 0..1


class Observer(Protocol):
    def add(self, frame: Frame, box: Box) -> int:
        """Bind the operator's box on `frame` to a new target; returns its id."""
        ...

    def remove(self, target_id: int) -> None: ...

    def update(self, frame: Frame, skip: Collection[int] = ()) -> tuple[Observation, ...]:
        """Observe every target in `frame` but those in `skip` (marked on this very frame)."""
        ...


class TrackerObserver:
    """The project's multi-target KCF tracker."""

    def __init__(self, tracker: MultiTargetTracker | None = None) -> None:
        compile_kernels()  # before any live clock runs: see `compile_kernels`
        self.tracker = tracker or MultiTargetTracker()

    def add(self, frame: Frame, box: Box) -> int:
        return self.tracker.add(frame.image, box)

    def remove(self, target_id: int) -> None:
        self.tracker.remove(target_id)

    def update(self, frame: Frame, skip: Collection[int] = ()) -> tuple[Observation, ...]:
        return tuple(
            Observation(t.track_id, t.box, t.state, float(t.confidence))
            for t in self.tracker.update(frame.image, skip)
            if t.track_id not in skip
        )


class TruthObserver:
    """Ground truth in place of the tracker: each operator box is bound to the truth it overlaps."""

    hidden_share = 0.6  # a target this much under an occluder counts as lost

    def __init__(self) -> None:
        self._bound: dict[int, int] = {}  # target id -> truth id
        self._next = 1  # ids start at 1, as the tracker's do

    def add(self, frame: Frame, box: Box) -> int:
        if not frame.truth:
            raise ConfigError("ground-truth observation needs a source that has ground truth")
        best = match_truth(frame, box)
        if best is None:
            raise ConfigError(f"no ground-truth target under the box {box.as_tuple()}")
        target_id, self._next = self._next, self._next + 1
        self._bound[target_id] = best.target_id
        return target_id

    def remove(self, target_id: int) -> None:
        self._bound.pop(target_id, None)

    def update(self, frame: Frame, skip: Collection[int] = ()) -> tuple[Observation, ...]:
        truth = {t.target_id: t for t in frame.truth or ()}
        out = []
        for target_id, truth_id in self._bound.items():
            if target_id in skip:
                continue
            t = truth.get(truth_id)
            if t is None or not t.in_frame:
                state = TrackState.LEFT_FRAME
            elif t.occluded >= self.hidden_share:
                state = TrackState.LOST
            else:
                state = TrackState.TRACKING
            box = t.box if t is not None else Box(0, 0, 0, 0)
            confidence = 1.0 if state is TrackState.TRACKING else 0.0
            out.append(Observation(target_id, box, state, confidence))
        return tuple(out)


def match_truth(frame: Frame, box: Box) -> TruthTarget | None:
    """The ground-truth target the box overlaps most, if the frame has truth and any overlaps."""
    best = max(frame.truth or (), key=lambda t: t.box.iou(box), default=None)
    return best if best is not None and best.box.iou(box) > 0.0 else None
