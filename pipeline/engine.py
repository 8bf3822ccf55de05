"""The mission engine: frames in, one vehicle command and a state snapshot out, per step.

This is the loop of the paper's Fig. 1, shared by the console, headless replay and scripted
missions: track every marked target, map its box to ground metres through the frame's
georeference, update its Kalman filter, ask the forecast (`pipeline.forecast`) where each target
will be, decide whether to re-plan the tour home on those motions (turns paid at the vehicle's
acceleration limit), and command the vehicle towards the next intercept. The engine does no I/O
and keeps no clock of its own: time is the source's timestamps, telemetry comes in with each step.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pipeline.actions import (
    Action,
    AddTarget,
    HoldMission,
    Refusal,
    RefusedAction,
    RemoveTarget,
    ReplanNow,
    ResumeMission,
    ReturnHome,
    StartMission,
)
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError, GcsError
from pipeline.forecast import EdgeModel, Forecast, KalmanForecast
from pipeline.forecast import compile_kernels as compile_forecast_kernels
from pipeline.heldkarp import MAX_NODES
from pipeline.motion import Motion
from pipeline.observe import Observation, Observer, TrackerObserver, match_truth
from pipeline.planner import Flight, MovingTargetPlanner, Plan, Target
from pipeline.prediction import Prediction, PredictorConfig, TargetPredictor
from pipeline.tracking import TrackState
from pipeline.turning import TurnRate
from pipeline.types import Box, Command, CommandKind, Frame, Telemetry

HOME = (0.0, 0.0)
HOME_SETTLE_S = 5.0  # land after this long at home even if the drone never hovers still


class MissionState(enum.Enum):
    IDLE = "idle"  # watching and planning; the drone holds
    ACTIVE = "active"  # flying the tour
    HELD = "held"  # the operator paused the mission
    PAUSED = "paused"  # the link is lost; resumes by itself when it is back
    RETURNING = "returning"  # every target done: flying home
    LANDING = "landing"
    COMPLETE = "complete"


class TargetState(enum.Enum):
    TRACKING = "tracking"
    LOST = "lost"  # the tracker lost it; the filter coasts
    LEFT_FRAME = "left-frame"
    STALE = "stale"  # lost for longer than `stale_after`: left out of the plan
    UNREACHABLE = "unreachable"  # faster than the drone: no intercept exists
    VISITED = "visited"


# -- what the engine reports ---------------------------------------------------------------------


@dataclass(frozen=True)
class Event:
    """Something an operator should know, with when it happened."""

    time: float
    frame: int
    kind: str
    message: str
    data: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Replan:
    """One re-planning decision: why, the order before and after, and what it gained."""

    time: float
    frame: int
    reason: str
    old_order: tuple[int, ...]
    new_order: tuple[int, ...]
    gain_s: float | None  # mission time saved against keeping the old order; None if not comparable
    switched: bool
    mission_time: float


@dataclass(frozen=True)
class TargetStatus:
    target_id: int
    state: TargetState
    box: Box
    confidence: float
    position: tuple[float, float]  # filtered ground position now, m
    velocity: tuple[float, float]
    position_cov: np.ndarray  # 2x2, m^2
    intercept_point: tuple[float, float] | None
    eta: float | None  # absolute time of the planned intercept
    order_index: int | None  # place in the tour, 0 = next
    visited_at: float | None

    @property
    def speed(self) -> float:
        return math.hypot(*self.velocity)


@dataclass(frozen=True)
class Snapshot:
    time: float
    frame_index: int
    mission: MissionState
    targets: tuple[TargetStatus, ...]
    plan: Plan | None
    command: Command
    telemetry: Telemetry
    replans: int
    last_replan: Replan | None
    visited: tuple[int, ...]
    events: tuple[Event, ...]  # raised during this step
    refused: tuple[RefusedAction, ...] = ()  # the step's operator actions that were not taken

    @property
    def order(self) -> tuple[int, ...]:
        return self.plan.order if self.plan else ()


@dataclass(frozen=True)
class MissionSummary:
    targets_total: int
    targets_visited: int
    visits: tuple[tuple[int, float], ...]  # (target id, mission time of the visit)
    not_visited: Mapping[int, str]  # target id -> why not
    mission_time_s: float | None  # start -> home again; None if it never got home
    returned_home: bool
    replans: int

    @property
    def completed(self) -> bool:
        return self.returned_home and self.targets_visited == self.targets_total


# -- the engine ----------------------------------------------------------------------------------


@dataclass
class _Target:
    predictor: TargetPredictor
    turning: TurnRate
    box: Box
    confidence: float
    state: TargetState
    truth_id: int | None
    marked_at: float
    visited_at: float | None = None
    outran: bool = False  # the planner found it faster than the drone at some point
    last_seen: float = 0.0


class MissionEngine:
    """Tracking -> prediction -> planning -> command, one `step` per frame."""

    def __init__(
        self,
        config: EngineConfig | None = None,
        observer: Observer | None = None,
        predictor: PredictorConfig | None = None,
        forecast: Forecast | None = None,
    ) -> None:
        self.config = config or EngineConfig()
        self.observer = observer or TrackerObserver()
        self.predictor_config = predictor or PredictorConfig()
        cfg = self.config
        self.edge = EdgeModel(cfg.edge_margin, cfg.edge_look_ahead_s, cfg.edge_turn_rate_deg_s)
        self.forecast = forecast or KalmanForecast(cfg.use_prediction, edge=self.edge)
        compile_forecast_kernels()  # as the planner and the tracker do, before a live clock runs
        exact_max = MAX_NODES if self.config.planner == "exact" else 9
        self.planner = MovingTargetPlanner(seed=self.config.seed, exact_max=exact_max)
        self.state = MissionState.IDLE
        self.auto_start = self.config.auto_start  # headless runs switch it on
        self.events: list[Event] = []
        self.replans: list[Replan] = []
        self._targets: dict[int, _Target] = {}
        self._visited: list[int] = []
        self._plan: Plan | None = None
        self._planned_at = -math.inf
        self._reasons: list[str] = []
        self._step_events: list[Event] = []
        self._t = 0.0
        self._frame = -1
        self._started_at: float | None = None
        self._home_at: float | None = None
        self._resume_state = MissionState.ACTIVE
        self._abort_reason: str | None = None

    # -- the step -------------------------------------------------------------------------------

    def step(
        self, frame: Frame, telemetry: Telemetry, actions: Iterable[Action] = ()
    ) -> tuple[Command, Snapshot]:
        """Advance the mission to `frame`; return the vehicle command and the state snapshot.

        The step is one transaction per frame: the operator's actions are checked and applied
        first, each on its own (a refused one is reported in `Snapshot.refused` and as an
        `action-refused` event, and changes nothing), then the frame is observed exactly once,
        predicted, planned on and commanded from. A target marked on this frame is not observed
        again in it: its box is its observation.
        """
        self._t, self._frame, self._step_events = frame.timestamp, frame.index, []
        self._footprint = footprint(frame)
        self._predictions: dict[int, Prediction] = {}
        self._motions: dict[int, Motion] = {}
        marked: list[int] = []
        refused = tuple(
            r for action in actions if (r := self._apply(action, frame, marked)) is not None
        )
        for obs in self.observer.update(frame, skip=marked):
            self._observe(obs, frame)
        if self._auto_start_due():
            self._start()
        self._age_lost_targets()
        if not self._link(telemetry):
            command = Command(CommandKind.HOLD)
            return command, self._snapshot(command, telemetry, refused)
        drone = np.array(telemetry.position, dtype=np.float64)
        if self.state is MissionState.ACTIVE:
            self._check_visits(drone, frame)
        self._plan_if_needed(drone, Flight(telemetry.velocity, HOME, self.config.drone_accel))
        command = self._command(drone, telemetry)
        return command, self._snapshot(command, telemetry, refused)

    def _prediction(self, target_id: int) -> Prediction:
        """Each target's prediction for this step's time, with its turn rate, once per step."""
        if target_id not in self._predictions:
            target = self._targets[target_id]
            belief = target.predictor.predict(self._t)
            self._predictions[target_id] = replace(belief, turn_rate=target.turning.rate)
        return self._predictions[target_id]

    def _watch_turn(self, target: _Target) -> None:
        """Feed the target's turn-rate estimate its fresh velocity (left out near the edge)."""
        cfg, (position, velocity) = self.config, target.predictor.estimate
        edge = cfg.forecast_in_view and self.edge.heads_in(
            position, velocity, self._footprint, cfg.turn_edge_s
        )
        target.turning.observe(self._t, velocity, steady=not edge)

    def _motion(self, target_id: int) -> Motion:
        """Each target's forecast motion from this step's time, computed once per step."""
        if target_id not in self._motions:
            target = self._targets[target_id]
            self._motions[target_id] = self.forecast.motion(
                self._t,
                self._prediction(target_id),
                target.truth_id,
                self._footprint if self.config.forecast_in_view else None,
            )
        return self._motions[target_id]

    def _auto_start_due(self) -> bool:
        if not (self.auto_start and self.state is MissionState.IDLE and self._plannable()):
            return False
        first_marked = min(t.marked_at for t in self._targets.values())
        return self._t - first_marked >= self.config.auto_start_after

    def _observe(self, obs: Observation, frame: Frame) -> None:
        target = self._targets.get(obs.target_id)
        if target is None or target.state is TargetState.VISITED:
            return
        t, was = self._t, target.state
        if obs.state is TrackState.TRACKING and obs.confidence >= self.config.lost_confidence:
            ground = frame.georef.to_ground(np.array(obs.box.center))
            if np.all(np.isfinite(ground)) and target.predictor.update(t, ground, obs.confidence):
                target.box, target.confidence, target.last_seen = obs.box, obs.confidence, t
                self._watch_turn(target)
            if was in (TargetState.LOST, TargetState.LEFT_FRAME, TargetState.STALE):
                self._event(
                    "target-reacquired", f"target {obs.target_id} re-acquired", obs.target_id
                )
                self._reasons.append(f"target {obs.target_id} re-acquired")
            if was is not TargetState.UNREACHABLE:
                target.state = TargetState.TRACKING
            return
        target.predictor.coast(t)
        target.confidence = obs.confidence
        lost = TargetState.LEFT_FRAME if obs.state is TrackState.LEFT_FRAME else TargetState.LOST
        if was in (TargetState.TRACKING, TargetState.UNREACHABLE):
            target.state = lost
            what = "left the frame" if lost is TargetState.LEFT_FRAME else "lost by the tracker"
            self._event(f"target-{lost.value}", f"target {obs.target_id} {what}", obs.target_id)

    def _age_lost_targets(self) -> None:
        for target_id, target in self._targets.items():
            lost = target.state in (TargetState.LOST, TargetState.LEFT_FRAME)
            if lost and target.predictor.stale:
                target.state = TargetState.STALE
                self._event(
                    "target-stale",
                    f"target {target_id} lost too long, left out of the plan",
                    target_id,
                )
                self._reasons.append(f"target {target_id} stale")

    def _apply(self, action: Action, frame: Frame, marked: list[int]) -> RefusedAction | None:
        """Take one operator action, or say why not (then nothing changed)."""
        refusal = self._refusal(action)
        if refusal is None and isinstance(action, AddTarget):
            try:
                marked.append(self._add_target(frame, action.box))
            except GcsError as exc:  # the box cannot start a track: nothing was added
                refusal = Refusal.BAD_BOX, str(exc)
        if refusal is not None:
            reason, message = refusal
            self._event("action-refused", message, reason=reason.value)
            return RefusedAction(action, reason, message)
        if isinstance(action, RemoveTarget):
            self._remove_target(action.target_id)
        elif isinstance(action, StartMission):
            self._start()
        elif isinstance(action, HoldMission):
            self.state = MissionState.HELD
            self._event("mission-held", "mission held by the operator")
        elif isinstance(action, ResumeMission):
            self.state = MissionState.ACTIVE
            self._event("mission-resumed", "mission resumed")
            self._reasons.append("resumed")
        elif isinstance(action, ReturnHome):
            self._abort_reason = "mission ended early by the operator"
            self._go_home("returning home on the operator's order")
        elif isinstance(action, ReplanNow):
            self._reasons.append("operator asked")
        return None

    def _refusal(self, action: Action) -> tuple[Refusal, str] | None:
        """Why the mission cannot take `action` now (the box of an AddTarget is checked on use)."""
        state = self.state
        if isinstance(action, RemoveTarget) and action.target_id not in self._targets:
            return Refusal.NO_SUCH_TARGET, f"no target {action.target_id} to remove"
        if isinstance(action, StartMission):
            if not self._plannable():
                return Refusal.NOTHING_TO_VISIT, "nothing to visit: mark a target first"
            if state is not MissionState.IDLE:
                return Refusal.NOT_IDLE, f"the mission is already {state.value}"
        if isinstance(action, HoldMission) and state is not MissionState.ACTIVE:
            return Refusal.NOT_ACTIVE, f"cannot hold: the mission is {state.value}"
        if isinstance(action, ResumeMission) and state is not MissionState.HELD:
            return Refusal.NOT_HELD, f"cannot resume: the mission is {state.value}"
        underway = (MissionState.ACTIVE, MissionState.HELD, MissionState.IDLE)
        if isinstance(action, ReturnHome) and state not in underway:
            return Refusal.NOT_UNDERWAY, f"cannot return home: the mission is {state.value}"
        return None

    def _start(self) -> None:
        self.state, self._started_at = MissionState.ACTIVE, self._t
        self._event("mission-started", f"mission started with {len(self._active())} targets")
        self._reasons.append("mission started")

    def _add_target(self, frame: Frame, box: Box) -> int:
        """Start tracking an operator's box on `frame`; returns the new target id.

        Everything that can refuse the box runs before the observer takes it, so a refused box
        leaves no track behind.
        """
        if not box.is_valid():
            raise ConfigError(f"a target box needs a positive size, got {box.as_tuple()}")
        ground = frame.georef.to_ground(np.array(box.center))
        predictor = TargetPredictor(self.predictor_config, frame.timestamp, ground)
        target_id = self.observer.add(frame, box)
        truth = match_truth(frame, box)
        self._targets[target_id] = _Target(
            predictor=predictor,
            turning=TurnRate(self.config.turn_window_s, self.config.max_turn_rate_deg_s),
            box=box,
            confidence=1.0,
            state=TargetState.TRACKING,
            truth_id=truth.target_id if truth else None,
            marked_at=frame.timestamp,
            last_seen=frame.timestamp,
        )
        self._event("target-added", f"target {target_id} marked", target_id)
        self._reasons.append(f"target {target_id} added")
        return target_id

    def _remove_target(self, target_id: int) -> None:
        del self._targets[target_id]
        self.observer.remove(target_id)
        self._event("target-removed", f"target {target_id} removed", target_id)
        self._reasons.append(f"target {target_id} removed")

    def _link(self, telemetry: Telemetry) -> bool:
        if not telemetry.link_ok:
            if self.state is not MissionState.PAUSED:
                self._resume_state, self.state = self.state, MissionState.PAUSED
                self._event("link-lost", "vehicle link lost: mission paused")
            return False
        if self.state is MissionState.PAUSED:
            self.state = self._resume_state
            self._event("link-restored", "vehicle link back: re-planning from where it is")
            self._reasons.append("link restored")
        return True

    def _check_visits(self, drone: np.ndarray, frame: Frame) -> None:
        truth = {t.target_id: t for t in frame.truth or ()}
        radius = self.config.capture_radius
        for target_id, target in self._active().items():
            estimate = self._prediction(target_id).position
            d_est = float(np.hypot(*(estimate - drone)))
            real = truth.get(target.truth_id) if target.truth_id is not None else None
            # With ground truth, only a real capture counts; otherwise the estimate decides.
            d_true = float(np.hypot(*(np.array(real.position_m) - drone))) if real else None
            if (d_true if d_true is not None else d_est) > radius:
                continue
            # A visited target stays tracked: its track is what keeps another target that
            # crosses it from taking its place (the tracker freezes tracks that overlap).
            target.state, target.visited_at = TargetState.VISITED, self._t
            self._visited.append(target_id)
            data = {"estimate_distance_m": d_est, "truth_distance_m": d_true}
            self._event("target-visited", f"target {target_id} visited", target_id, **data)
            self._reasons.append(f"target {target_id} visited")
        if (
            self.state is MissionState.ACTIVE
            and not self._plannable()
            and self._started_at is not None
        ):
            self._go_home("every reachable target done: returning home")

    def _go_home(self, message: str) -> None:
        self.state, self._plan = MissionState.RETURNING, None
        self._event("returning", message)

    # -- planning -------------------------------------------------------------------------------

    def _active(self) -> dict[int, _Target]:
        """Targets still to visit whose position is known well enough to plan on."""
        gone = (TargetState.VISITED, TargetState.STALE)
        return {i: t for i, t in self._targets.items() if t.state not in gone}

    def _plannable(self) -> bool:
        """Something left to fly for: a catchable target, or targets the planner has not judged."""
        active = self._active().values()
        catchable = any(t.state is not TargetState.UNREACHABLE for t in active)
        return catchable or (bool(active) and self._plan is None)

    def _planning_inputs(self) -> list[Target]:
        return [(target_id, self._motion(target_id)) for target_id in self._active()]

    def _plan_if_needed(self, drone: np.ndarray, flight: Flight) -> None:
        """Re-plan when due, from where the drone is and how it is flying, to home."""
        if self.state not in (MissionState.IDLE, MissionState.ACTIVE, MissionState.HELD):
            return
        targets = self._planning_inputs()
        if not targets:
            self._plan, self._reasons = None, []
            return
        cfg, speed = self.config, self.config.drone_speed
        current = None
        if self._plan is not None:
            current = self.planner.evaluate(
                drone, self._t, speed, targets, self._plan.order, flight
            )
        reason = self._reasons[0] if self._reasons else None
        if reason is None and current is not None:
            if self._t - self._planned_at >= cfg.replan_period:
                reason = "periodic"
            elif (
                self._t - self._planned_at >= cfg.replan_min_interval
                and _drift(self._plan, current) > cfg.replan_drift
            ):
                reason = "prediction drift"
        if reason is None and self._plan is None:
            reason = "first plan"
        if reason is None:
            self._plan = current
            return
        self._reasons = []
        new = self._solve(drone, targets, flight)
        old_order = self._plan.order if self._plan else ()
        comparable = (
            current is not None
            and set(current.order) | set(current.unreachable) == {t[0] for t in targets}
            and math.isfinite(current.mission_time)
        )
        gain = current.mission_time - new.mission_time if comparable else None
        threshold = (
            max(cfg.hysteresis_s, cfg.hysteresis_ratio * (current.mission_time - self._t))
            if comparable
            else 0.0
        )
        switched = not comparable or (gain is not None and gain > threshold)
        if switched and comparable and self._committed(current, new):
            switched = False
        self._plan = new if switched else current
        self._planned_at = self._t
        record = Replan(
            self._t,
            self._frame,
            reason,
            old_order,
            self._plan.order,
            gain,
            switched,
            self._plan.mission_time,
        )
        self.replans.append(record)
        for target_id in new.unreachable:
            target = self._targets[target_id]
            if target.state is not TargetState.UNREACHABLE:
                target.state, target.outran = TargetState.UNREACHABLE, True
                self._event(
                    "target-unreachable", f"target {target_id} is faster than the drone", target_id
                )
        for target_id in self._plan.order:
            if self._targets[target_id].state is TargetState.UNREACHABLE:
                self._targets[target_id].state = TargetState.TRACKING
        # Told while flying only: before the start the order settles as the filters converge.
        if switched and old_order != self._plan.order and self.state is MissionState.ACTIVE:
            gain_text = f", {gain:.2f} s quicker" if gain is not None else ""
            self._event(
                "replan",
                f"re-planned ({reason}): order {list(self._plan.order)}{gain_text}",
                reason=reason,
                old=list(old_order),
                new=list(self._plan.order),
                gain_s=gain,
            )

    def _committed(self, current: Plan, new: Plan) -> bool:
        """True when the drone is about to catch the current next target and the new plan would
        turn it away: predictions wobble most at short range, where turning costs the most."""
        if not current.order or not new.order or current.order[0] == new.order[0]:
            return False
        return current.intercept_times[0] - self._t < self.config.commit_s

    def _solve(self, drone: np.ndarray, targets: Sequence[Target], flight: Flight) -> Plan:
        cfg = self.config
        if cfg.planner == "greedy":  # a baseline: always the soonest-caught target next
            return self.planner.greedy(drone, self._t, cfg.drone_speed, targets, flight)
        return self.planner.plan(
            drone, self._t, cfg.drone_speed, targets, cfg.planner_time_limit, flight=flight
        )

    # -- commanding -----------------------------------------------------------------------------

    def _command(self, drone: np.ndarray, telemetry: Telemetry) -> Command:
        cfg = self.config
        if self.state is MissionState.RETURNING:
            if self._home_at is None and float(np.hypot(*drone)) <= cfg.home_radius:
                self._home_at = self._t  # the mission time ends here, on arrival
                self._event("home-reached", "back at home", mission_time_s=self.mission_time)
            arrived = self._home_at is not None
            if arrived and not cfg.land_at_home:
                self.state = MissionState.COMPLETE
            # An autopilot's LAND brakes and descends where it is: it is ordered once hovering
            # over home, so a drone that arrives fast (or a late command) does not land metres off.
            elif arrived and (
                telemetry.ground_speed <= cfg.land_speed or self._t - self._home_at > HOME_SETTLE_S
            ):
                self.state = MissionState.LANDING
            else:
                return Command(
                    CommandKind.GOTO, position=HOME, speed=cfg.drone_speed, altitude=cfg.altitude
                )
        if self.state is MissionState.LANDING:
            if not telemetry.in_air and telemetry.altitude < 0.5:
                self.state = MissionState.COMPLETE
                self._event("mission-complete", "landed: mission complete")
            return Command(CommandKind.LAND)
        if self.state is not MissionState.ACTIVE or not self._plan or not self._plan.order:
            return Command(CommandKind.HOLD)
        # Aim where the forecast says the next target will be met (where it is, if never).
        motion = self._motion(self._plan.order[0])
        dt = motion.meet(self._t, drone, cfg.drone_speed)
        here = motion.at(self._t)
        aim = motion.at(self._t + dt) if math.isfinite(dt) else here
        # Never aim past the ground the camera sees: a target tracked inside it either turns
        # before the edge or leaves, and either way the edge is the last fix. The aim is cut
        # back to where the line here -> aim leaves the footprint: here + (aim - here) min(1, u).
        aim = here + (aim - here) * min(1.0, _exit_time(here, aim - here, self._footprint))
        delta = aim - drone
        distance = float(np.hypot(*delta))
        point = (float(aim[0]), float(aim[1]))
        if distance > cfg.final_approach:
            return Command(
                CommandKind.GOTO, position=point, speed=cfg.drone_speed, altitude=cfg.altitude
            )
        # Final approach: full speed along the line of sight to the aim point, no braking ...
        direction = delta / distance if distance > 1e-9 else np.zeros(2)
        velocity = direction * cfg.drone_speed
        if cfg.use_prediction and cfg.approach_time > 0:
            # ... but once the drone can, it flies the target's velocity plus the gap r closed in
            # approach_time T, v = v_target + r / T (r shrinks as e^(-t / T)): slower than flat
            # out, so at the acceleration limit it turns tighter and sweeps past fewer targets it
            # passes close by, and it meets each one near its velocity, not across it.
            match = motion.velocity_at(self._t) + (here - drone) / cfg.approach_time
            if float(np.hypot(*match)) <= cfg.drone_speed:
                velocity = match
        return Command(
            CommandKind.VELOCITY,
            position=point,
            velocity=(float(velocity[0]), float(velocity[1])),
            speed=cfg.drone_speed,
            altitude=cfg.altitude,
        )

    # -- reporting ------------------------------------------------------------------------------

    def _event(self, kind: str, message: str, target_id: int | None = None, **data: Any) -> None:
        if target_id is not None:
            data["target_id"] = target_id
        event = Event(self._t, self._frame, kind, message, data)
        self.events.append(event)
        self._step_events.append(event)

    @property
    def mission_time(self) -> float | None:
        if self._started_at is None or self._home_at is None:
            return None
        return self._home_at - self._started_at

    def _snapshot(
        self, command: Command, telemetry: Telemetry, refused: tuple[RefusedAction, ...]
    ) -> Snapshot:
        plan = self._plan
        order = {tid: k for k, tid in enumerate(plan.order)} if plan else {}
        statuses = []
        for target_id, target in self._targets.items():
            pred = self._prediction(target_id)
            k = order.get(target_id)
            point = tuple(float(v) for v in plan.intercept_points[k]) if k is not None else None
            statuses.append(
                TargetStatus(
                    target_id=target_id,
                    state=target.state,
                    box=target.box,
                    confidence=target.confidence,
                    position=(float(pred.position[0]), float(pred.position[1])),
                    velocity=(float(pred.velocity[0]), float(pred.velocity[1])),
                    position_cov=pred.covariance[:2, :2],
                    intercept_point=point,  # type: ignore[arg-type]
                    eta=float(plan.intercept_times[k]) if k is not None else None,
                    order_index=k,
                    visited_at=target.visited_at,
                )
            )
        return Snapshot(
            time=self._t,
            frame_index=self._frame,
            mission=self.state,
            targets=tuple(statuses),
            plan=plan,
            command=command,
            telemetry=telemetry,
            replans=len(self.replans),
            last_replan=self.replans[-1] if self.replans else None,
            visited=tuple(self._visited),
            events=tuple(self._step_events),
            refused=refused,
        )

    def summary(self) -> MissionSummary:
        """Who was visited when, who was not and why, and the mission time."""
        start = self._started_at or 0.0
        visits = tuple(
            (tid, self._targets[tid].visited_at - start)  # type: ignore[operator]
            for tid in self._visited
        )
        reasons = {
            TargetState.LOST: "lost by the tracker",
            TargetState.LEFT_FRAME: "left the frame",
            TargetState.STALE: "lost by the tracker for too long (left the frame or hidden)",
            TargetState.UNREACHABLE: "unreachable: faster than the drone",
            TargetState.TRACKING: self._abort_reason or "mission did not finish",
        }
        not_visited = {
            tid: ("unreachable: faster than the drone, then " if t.outran else "")
            + reasons[t.state]
            if t.state is not TargetState.UNREACHABLE
            else reasons[t.state]
            for tid, t in self._targets.items()
            if t.visited_at is None
        }
        return MissionSummary(
            targets_total=len(self._targets),
            targets_visited=len(self._visited),
            visits=visits,
            not_visited=not_visited,
            mission_time_s=self.mission_time,
            returned_home=self._home_at is not None,
            replans=len(self.replans),
        )


def footprint(frame: Frame) -> np.ndarray:
    """The ground the frame shows: its four corners mapped to metres (4 x 2)."""
    h, w = frame.image.shape[:2]
    return frame.georef.to_ground(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]))


def _exit_time(p: np.ndarray, v: np.ndarray, polygon: np.ndarray) -> float:
    """When the ray p + v t, from p inside the convex polygon, leaves it (inf if it never does).

    Per edge a -> b the ray meets the edge's line where cross(b - a, p + v t - a) = 0; from inside,
    the first such crossing at t > 0 is the exit.
    """
    exits = []
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        e = b - a
        side = e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])
        rate = e[0] * v[1] - e[1] * v[0]
        if rate != 0.0 and (t := -side / rate) > 0.0:
            exits.append(t)
    return min(exits) if exits else math.inf


def _drift(old: Plan, new: Plan) -> float:
    """Largest move of a planned intercept point between two costings of the same order."""
    if old.order != new.order or not old.order:
        return math.inf if old.order != new.order else 0.0
    return max(
        float(np.hypot(*(np.asarray(a) - np.asarray(b))))
        for a, b in zip(old.intercept_points, new.intercept_points, strict=True)
    )
