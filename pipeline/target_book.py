"""The target book: every target the operator marked, its filter, its state and how it changes.

One component of the engine (in the manner of Stone Soup's initiators, updaters and deleters): a
target is initiated from the operator's box (`mark`), updated from the observer's fix or coasted
without one each frame (`observe`), left out of the plan once lost too long (`age`), judged
unreachable or catchable by the planner (`judge`), and visited or removed. Each of these returns
the `Change`s it made, which the engine turns into events and re-plan reasons; the book itself
does no planning and keeps no mission state.
"""

from __future__ import annotations

import enum
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from pipeline.errors import ConfigError
from pipeline.forecast import EdgeModel
from pipeline.observe import Observation, Observer, match_truth
from pipeline.prediction import Prediction, PredictorConfig, TargetPredictor
from pipeline.tracking import TrackState
from pipeline.turning import TurnRate
from pipeline.types import Box, Frame


class TargetState(enum.Enum):
    TRACKING = "tracking"
    LOST = "lost"  # the tracker lost it; the filter coasts
    LEFT_FRAME = "left-frame"
    STALE = "stale"  # lost for longer than `stale_after`: left out of the plan
    UNREACHABLE = "unreachable"  # no intercept exists before its forecast ends
    VISITED = "visited"


MISSING = (TargetState.LOST, TargetState.LEFT_FRAME)  # not seen now, still planned for
GONE = (TargetState.VISITED, TargetState.STALE)  # no longer planned for


@dataclass(frozen=True)
class BookConfig:
    """What the book decides with (the engine's settings of the same names)."""

    predictor: PredictorConfig = field(default_factory=PredictorConfig)
    lost_confidence: float = 0.0  # tracks below this confidence feed no measurement
    turn_window_s: float = 2.0  # the turn rate's least-squares window, s
    max_turn_rate_deg_s: float = 15.0  # ... and its cap
    turn_edge_s: float = 2.0  # headings this close (in time) to the edge zone are left out
    forecast_in_view: bool = True  # targets keep to the camera's footprint (the edge model)


@dataclass
class TargetRecord:
    """One marked target: its Kalman filter, its turn rate and what the book knows of it."""

    predictor: TargetPredictor
    turning: TurnRate
    box: Box
    confidence: float
    state: TargetState
    truth_id: int | None
    marked_at: float
    visited_at: float | None = None
    outran: bool = False  # the planner found no intercept for it at some point
    last_seen: float = 0.0
    left_view: bool = False  # lost because it left the camera's view (not hidden in it)


@dataclass(frozen=True)
class Change:
    """Something the book did to a target that the operator (and the planner) should know."""

    kind: str  # the event kind: "target-added", "target-lost", ...
    message: str
    target_id: int
    replan: str | None = None  # the re-plan reason this gives, if the plan should be redone


class TargetBook:
    """The marked targets by id, in marking order, and every state change they go through."""

    def __init__(self, config: BookConfig, observer: Observer, edge: EdgeModel) -> None:
        self.config = config
        self.observer = observer
        self.edge = edge
        self.targets: dict[int, TargetRecord] = {}
        self._t = 0.0
        self._footprint = np.zeros((4, 2))
        self._predictions: dict[int, Prediction] = {}

    def begin(self, t: float, footprint: np.ndarray) -> None:
        """A new step at time t over the ground `footprint` (4 x 2): predictions are redone."""
        self._t, self._footprint, self._predictions = t, footprint, {}

    # -- initiation and deletion ------------------------------------------------------------------

    def mark(self, frame: Frame, box: Box) -> tuple[int, Change]:
        """Start a target on the operator's box in `frame` (a ConfigError if it cannot be).

        Everything that can refuse the box runs before the observer takes it, so a refused box
        leaves no track behind.
        """
        if not box.is_valid():
            raise ConfigError(f"a target box needs a positive size, got {box.as_tuple()}")
        ground = frame.georef.to_ground(np.array(box.center))
        predictor = TargetPredictor(self.config.predictor, frame.timestamp, ground)
        target_id = self.observer.add(frame, box)
        truth = match_truth(frame, box)
        self.targets[target_id] = TargetRecord(
            predictor=predictor,
            turning=TurnRate(self.config.turn_window_s, self.config.max_turn_rate_deg_s),
            box=box,
            confidence=1.0,
            state=TargetState.TRACKING,
            truth_id=truth.target_id if truth else None,
            marked_at=frame.timestamp,
            last_seen=frame.timestamp,
        )
        message = f"target {target_id} marked"
        return target_id, Change("target-added", message, target_id, f"target {target_id} added")

    def remove(self, target_id: int) -> Change:
        """Stop tracking a marked target (the caller checks that it is marked)."""
        del self.targets[target_id]
        self.observer.remove(target_id)
        message = f"target {target_id} removed"
        return Change("target-removed", message, target_id, f"target {target_id} removed")

    def age(self) -> list[Change]:
        """Targets lost for longer than the filter's `stale_after_s` leave the plan."""
        changes = []
        for target_id, target in self.targets.items():
            if target.state in MISSING and target.predictor.stale:
                target.state = TargetState.STALE
                why = "left the view before it was visited" if target.left_view else "lost too long"
                message = f"target {target_id} {why}: left out of the plan, the tour goes on"
                reason = f"target {target_id} stale"
                changes.append(Change("target-stale", message, target_id, reason))
        return changes

    # -- updates ------------------------------------------------------------------------------

    def observe(self, frame: Frame, skip: Collection[int] = ()) -> list[Change]:
        """Observe `frame` once and fold each target's fix into its filter (or coast it)."""
        changes: list[Change] = []
        for obs in self.observer.update(frame, skip=skip):
            changes += self._update(obs, frame)
        return changes

    def _update(self, obs: Observation, frame: Frame) -> list[Change]:
        target = self.targets.get(obs.target_id)
        if target is None or target.state is TargetState.VISITED:
            return []
        t, was, tid = self._t, target.state, obs.target_id
        if obs.state is TrackState.TRACKING and obs.confidence >= self.config.lost_confidence:
            changes = []
            ground = frame.georef.to_ground(np.array(obs.box.center))
            if np.all(np.isfinite(ground)) and target.predictor.update(t, ground, obs.confidence):
                target.box, target.confidence, target.last_seen = obs.box, obs.confidence, t
                self._watch_turn(target)
            if was in (*MISSING, TargetState.STALE):
                back = "back in view" if target.left_view else "re-acquired"
                message, reason = f"target {tid} {back}", f"target {tid} re-acquired"
                changes.append(Change("target-reacquired", message, tid, reason))
                target.left_view = False
            if was is not TargetState.UNREACHABLE:
                target.state = TargetState.TRACKING
            return changes
        target.predictor.coast(t)
        target.confidence = obs.confidence
        lost = TargetState.LEFT_FRAME if obs.state is TrackState.LEFT_FRAME else TargetState.LOST
        if was not in (TargetState.TRACKING, TargetState.UNREACHABLE):
            return []
        target.state, target.left_view = lost, lost is TargetState.LEFT_FRAME
        what = "left the frame" if lost is TargetState.LEFT_FRAME else "lost by the tracker"
        return [Change(f"target-{lost.value}", f"target {tid} {what}", tid)]

    def _watch_turn(self, target: TargetRecord) -> None:
        """Feed the target's turn-rate estimate its fresh velocity (left out near the edge)."""
        cfg, (position, velocity) = self.config, target.predictor.estimate
        edge = cfg.forecast_in_view and self.edge.heads_in(
            position, velocity, self._footprint, cfg.turn_edge_s
        )
        target.turning.observe(self._t, velocity, steady=not edge)

    def judge(self, unreachable: Mapping[int, str], planned: Iterable[int]) -> list[Change]:
        """The planner's verdict: who it finds no intercept for now (id -> why), and who is in
        the tour again."""
        changes = []
        for target_id, why in unreachable.items():
            target = self.targets[target_id]
            if target.state is not TargetState.UNREACHABLE:
                target.state, target.outran = TargetState.UNREACHABLE, True
                message = f"target {target_id} cannot be caught: {why}"
                changes.append(Change("target-unreachable", message, target_id))
        for target_id in planned:
            if self.targets[target_id].state is TargetState.UNREACHABLE:
                self.targets[target_id].state = TargetState.TRACKING
        return changes

    def visit(self, target_id: int) -> None:
        """The drone caught the target now. It stays tracked: its track is what keeps another
        target that crosses it from taking its place (the tracker freezes tracks that overlap)."""
        target = self.targets[target_id]
        target.state, target.visited_at = TargetState.VISITED, self._t

    # -- what the others read -------------------------------------------------------------------

    def prediction(self, target_id: int) -> Prediction:
        """Each target's prediction for this step's time, with its turn rate, once per step."""
        if target_id not in self._predictions:
            target = self.targets[target_id]
            belief = target.predictor.predict(self._t)
            self._predictions[target_id] = replace(belief, turn_rate=target.turning.rate)
        return self._predictions[target_id]

    def active(self) -> dict[int, TargetRecord]:
        """Targets still to visit whose position is known well enough to plan on."""
        return {i: t for i, t in self.targets.items() if t.state not in GONE}
