"""Where the engine's target observations come from: the KCF tracker, or ground truth.

Both observers take the operator's boxes and return one `Observation` per target per frame, so the
engine is the same whether it runs on the real tracker or, to separate tracking error from
planning error in experiments, on the synthetic scene's ground truth.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any, Protocol

from pipeline.errors import ConfigError, GcsError
from pipeline.kcf import KCFParams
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


def tracker_threads(setting: int = 0) -> int:
    """How many threads the tracker shares a frame's patches between (`KCFParams.workers`):
    `setting` when it is 1 or more (`EngineConfig.tracker_workers`); 0 chooses 2 when this
    process may run on at least 3 cores (its CPU affinity, which a container or `taskset`
    narrows), else 1: a core for the engine's thread, one for the decoder's (the prefetch
    thread) and one free for the tracker's second thread. On 2 cores the second thread cost
    time: `bench replay --video` (H.264 1280x720, 5 targets, load 8-10) replayed 1.3-1.5x real
    time on 2 tracker threads against 1.6-2.1x on one, though the engine's thread took less CPU
    (11.2-13.5 ms a frame against 12.8-15.7): its half of a frame's patches waited for a core.
    The boxes are the same bit for bit with any number (tests/test_kcf_workers.py)."""
    if setting >= 1:
        return setting
    return 2 if len(os.sched_getaffinity(0)) >= 3 else 1


class TrackerObserver:
    """The project's multi-target KCF tracker, on `workers` threads unless a `tracker` is given."""

    def __init__(self, tracker: MultiTargetTracker | None = None, *, workers: int = 1) -> None:
        compile_kernels()  # before any live clock runs: see `compile_kernels`
        self.tracker = tracker or MultiTargetTracker(KCFParams(workers=workers))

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


class TrackerPass:
    """One tracker run over a scene, shared by every drone that flies the scene.

    Why one run can serve them all: the tracker sees only the pictures and the operator's calls
    (`add`, `remove`, `update` with its `skip`). A synthetic scene's pictures do not depend on the
    drone (the camera's drift is scripted), headless runs mark every target on the first frame
    for every drone, and nothing removes a target (a visited one stays tracked: `TargetBook.visit`).
    So the calls, and with them the tracker's answers, are the same for every drone up to the
    frame where its mission ends. The first drone to reach a frame runs the real tracker on it
    (the picture rendered by `frame_at`); the others read what it answered. A drone whose calls
    differ from the recorded ones (other marks) gets an error, never another drone's observations.
    """

    def __init__(
        self, frame_at: Callable[[int], Frame], tracker: TrackerObserver | None = None
    ) -> None:
        self._frame_at = frame_at
        self._tracker = tracker or TrackerObserver()
        self._picture: Frame | None = None  # the frame the tracker last looked at
        # every call the tracker got, in order, with what it returned or raised
        self._calls: list[tuple[Call, Any, GcsError | None]] = []

    @property
    def frames_tracked(self) -> int:
        """How many frames the tracker itself ran on (as many as the longest mission's)."""
        return sum(1 for call, _, _ in self._calls if call[0] == "update")

    def observer(self) -> Observer:
        """An observer for one more drone: it replays the pass, and extends it past its end."""
        return _PassObserver(self)

    def answer(self, k: int, call: Call) -> Any:
        """What the tracker answered to the `k`-th call (asking it now if no drone got this far)."""
        if k == len(self._calls):
            self._calls.append(self._ask(call))
        recorded, value, error = self._calls[k]
        if recorded != call:
            raise ConfigError(
                f"a shared tracker pass was asked {call[0]} on frame {call[1]} where it recorded "
                f"{recorded[0]} on frame {recorded[1]}: the drones did not mark the same targets"
            )
        if error is not None:
            raise error
        return value

    def _ask(self, call: Call) -> tuple[Call, Any, GcsError | None]:
        name, index, argument = call
        try:
            if name == "remove":
                self._tracker.remove(argument)
                return call, None, None
            if self._picture is None or self._picture.index != index:
                self._picture = self._frame_at(index)
            return call, getattr(self._tracker, name)(self._picture, argument), None
        except GcsError as error:  # a refused box: every drone that marks it is refused
            return call, None, error


# One call an observer got: its name, the frame's index (-1 for remove) and its argument
Call = tuple[str, int, Any]


class _PassObserver:
    """One drone's view of a `TrackerPass`: its k-th call gets the pass's k-th answer."""

    def __init__(self, tracker_pass: TrackerPass) -> None:
        self._pass = tracker_pass
        self._k = 0

    def _ask(self, call: Call) -> Any:
        self._k += 1
        return self._pass.answer(self._k - 1, call)

    def add(self, frame: Frame, box: Box) -> int:
        return int(self._ask(("add", frame.index, box)))

    def remove(self, target_id: int) -> None:
        self._ask(("remove", -1, target_id))

    def update(self, frame: Frame, skip: Collection[int] = ()) -> tuple[Observation, ...]:
        observations: tuple[Observation, ...] = self._ask(("update", frame.index, frozenset(skip)))
        return observations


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
