"""The mission engine: frames in, one vehicle command and a state snapshot out, per step.

This is the loop of the paper's Fig. 1, shared by the console, headless replay and scripted
missions, wired from named parts: the target book (`pipeline.target_book`: marking, each target's
Kalman filter and state, deletion) observes the frame, the forecast (`pipeline.forecast`) says
where each target will be, the planner (injected; `pipeline.planner`) plans the tour home on
those motions (turns paid at the vehicle's acceleration limit) when the re-plan policy
(`pipeline.replan_policy`) says so and keeps it only if it buys time, and guidance
(`pipeline.guidance`) turns the plan's next target into a vehicle command. The engine itself is
the wiring and the mission's state machine (idle, flying, held, paused by a lost link, home,
landed). It does no I/O and keeps no clock: time is the source's timestamps, telemetry comes in
with each step.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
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
from pipeline.errors import GcsError
from pipeline.forecast import EdgeModel, Forecast, KalmanForecast
from pipeline.forecast import compile_kernels as compile_forecast_kernels
from pipeline.guidance import Guidance, GuidanceConfig, pass_offset
from pipeline.heldkarp import MAX_NODES
from pipeline.motion import Motion
from pipeline.observe import Observer, TrackerObserver, tracker_threads
from pipeline.planner import MAX_TARGETS, Flight, MovingTargetPlanner, Plan, TargetForecast
from pipeline.prediction import PredictorConfig
from pipeline.replan_policy import (
    UNINFORMED,
    HomeNoise,
    ReplanConfig,
    ReplanPolicy,
    gain_words,
)
from pipeline.snapshot import (
    Event,
    MissionState,
    MissionSummary,
    Replan,
    Snapshot,
    TargetStatus,
)
from pipeline.stability import OrderLog, order_words
from pipeline.target_book import BookConfig, Change, TargetBook, TargetRecord, TargetState
from pipeline.types import Command, CommandKind, Frame, Telemetry
from pipeline.vehicle import stopping_point

__all__ = [  # the engine's vocabulary, importable from here as from its parts
    "Action",
    "AddTarget",
    "Event",
    "HoldMission",
    "MissionEngine",
    "MissionState",
    "MissionSummary",
    "Refusal",
    "RefusedAction",
    "RemoveTarget",
    "Replan",
    "ReplanNow",
    "ResumeMission",
    "ReturnHome",
    "Snapshot",
    "StartMission",
    "TargetState",
    "TargetStatus",
    "footprint",
]

HOME = (0.0, 0.0)
HOME_SETTLE_S = 5.0  # land after this long at home even if the drone never hovers still


class MissionEngine:
    """Tracking -> prediction -> planning -> command, one `step` per frame."""

    def __init__(
        self,
        config: EngineConfig | None = None,
        observer: Observer | None = None,
        predictor: PredictorConfig | None = None,
        forecast: Forecast | None = None,
        planner: MovingTargetPlanner | None = None,
    ) -> None:
        self.config = cfg = config or EngineConfig()
        self.edge = EdgeModel(cfg.edge_margin, cfg.edge_look_ahead_s, cfg.edge_turn_rate_deg_s)
        book = BookConfig(
            predictor=predictor or PredictorConfig(),
            lost_confidence=cfg.lost_confidence,
            turn_window_s=cfg.turn_window_s,
            max_turn_rate_deg_s=cfg.max_turn_rate_deg_s,
            turn_edge_s=cfg.turn_edge_s,
            forecast_in_view=cfg.forecast_in_view,
        )
        if observer is None:
            observer = TrackerObserver(workers=tracker_threads(cfg.tracker_workers))
        self.book = TargetBook(book, observer, self.edge)
        self.forecast = forecast or KalmanForecast(cfg.use_velocity, edge=self.edge)
        compile_forecast_kernels()  # as the planner and the tracker do, before a live clock runs
        exact_max = MAX_NODES if cfg.planner == "exact" else 9
        self.planner = planner or MovingTargetPlanner(seed=cfg.seed, exact_max=exact_max)
        self.policy = ReplanPolicy(
            ReplanConfig(
                period=cfg.replan_period,
                drift=cfg.replan_drift,
                min_interval=cfg.replan_min_interval,
                hysteresis_ratio=cfg.hysteresis_ratio,
                hysteresis_s=cfg.hysteresis_s,
                commit_s=cfg.commit_s,
                return_noise=cfg.return_noise,
                tail_noise=cfg.tail_noise,
                noise_memory=cfg.noise_memory,
                noise_clip=cfg.noise_clip,
                noise_floor=cfg.noise_floor,
                gain_band=cfg.gain_band,
            )
        )
        self._noise = HomeNoise()  # the flown plan's home-time noise, for the hysteresis
        self._plan_informed = True  # the flown order was judged knowing every target's velocity
        self.guidance = Guidance(
            GuidanceConfig(
                drone_speed=cfg.drone_speed,
                altitude=cfg.altitude,
                final_approach=cfg.final_approach,
                approach_time=cfg.approach_time,
                match_velocity=cfg.use_velocity,
                pass_offset=pass_offset(
                    cfg.capture_radius, cfg.capture_aim, cfg.drone_speed, cfg.drone_accel
                ),
            )
        )
        self.state = MissionState.IDLE
        self.auto_start = cfg.auto_start  # headless runs switch it on
        self.events: list[Event] = []
        self.replans: list[Replan] = []
        self.order_log = OrderLog()  # how often the planned order changes (and flip-flops)
        self._visited: list[int] = []
        self._plan: Plan | None = None
        self._planned_at = -math.inf
        self._reasons: list[str] = []
        self._step_events: list[Event] = []
        self._t = 0.0
        self._frame = -1
        self._footprint = np.zeros((4, 2))
        self._motions: dict[int, Motion] = {}
        self._started_at: float | None = None
        self._home_at: float | None = None
        self._resume_state = MissionState.ACTIVE
        self._abort_reason: str | None = None
        self._home_reason: str | None = None  # why the drone turned home with targets left
        self._outrun_since: float | None = None  # every target left has outrun the drone since

    @property
    def observer(self) -> Observer:
        return self.book.observer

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
        self._motions = {}
        self.book.begin(self._t, self._footprint)
        marked: list[int] = []
        refused = tuple(
            r for action in actions if (r := self._apply(action, frame, marked)) is not None
        )
        self._note(self.book.observe(frame, skip=marked))
        if self._auto_start_due():
            self._start()
        self._note(self.book.age())
        if not self._link(telemetry):
            command = Command(CommandKind.HOLD)
            return command, self._snapshot(command, telemetry, refused)
        drone = np.array(telemetry.position, dtype=np.float64)
        if self.state is MissionState.ACTIVE:
            self._check_visits(drone, frame)
        cfg = self.config
        flight = Flight(telemetry.velocity, HOME, cfg.drone_accel, cfg.capture_radius)
        self._plan_if_needed(drone, flight)
        if self.state in (MissionState.IDLE, MissionState.ACTIVE, MissionState.HELD):
            self.order_log.observe(self._t, self._plan.order if self._plan else ())
        command = self._command(drone, telemetry)
        return command, self._snapshot(command, telemetry, refused)

    def _motion(self, target_id: int) -> Motion:
        """Each target's forecast motion from this step's time, computed once per step."""
        if target_id not in self._motions:
            self._motions[target_id] = self.forecast.motion(
                self._t,
                self.book.prediction(target_id),
                self.book.targets[target_id].truth_id,
                self._footprint if self.config.forecast_in_view else None,
            )
        return self._motions[target_id]

    def _auto_start_due(self) -> bool:
        if not (self.auto_start and self.state is MissionState.IDLE and self._plannable()):
            return False
        first_marked = min(t.marked_at for t in self.book.targets.values())
        return self._t - first_marked >= self.config.auto_start_after

    # -- operator actions -----------------------------------------------------------------------

    def _apply(self, action: Action, frame: Frame, marked: list[int]) -> RefusedAction | None:
        """Take one operator action, or say why not (then nothing changed)."""
        refusal = self._refusal(action)
        if refusal is None and isinstance(action, AddTarget):
            try:
                target_id, change = self.book.mark(frame, action.box)
            except GcsError as exc:  # the box cannot start a track: nothing was added
                refusal = Refusal.BAD_BOX, str(exc)
            else:
                marked.append(target_id)
                self._note([change])
        if refusal is not None:
            reason, message = refusal
            self._event("action-refused", message, reason=reason.value)
            return RefusedAction(action, reason, message)
        if isinstance(action, RemoveTarget):
            self._note([self.book.remove(action.target_id)])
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
        if isinstance(action, RemoveTarget) and action.target_id not in self.book.targets:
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
        if isinstance(action, AddTarget) and len(self.book.active()) >= MAX_TARGETS:
            return Refusal.TOO_MANY_TARGETS, (
                f"already {MAX_TARGETS} targets, the most one mission plans for within its "
                "re-plan budget: remove one first"
            )
        underway = (MissionState.ACTIVE, MissionState.HELD, MissionState.IDLE)
        if isinstance(action, ReturnHome) and state not in underway:
            return Refusal.NOT_UNDERWAY, f"cannot return home: the mission is {state.value}"
        return None

    # -- the mission's states -------------------------------------------------------------------

    def _start(self) -> None:
        self.state, self._started_at = MissionState.ACTIVE, self._t
        active = len(self.book.active())
        self._event("mission-started", f"mission started with {active} targets")
        self._reasons.append("mission started")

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
        for target_id, target in self.book.active().items():
            estimate = self.book.prediction(target_id).position
            d_est = float(np.hypot(*(estimate - drone)))
            real = truth.get(target.truth_id) if target.truth_id is not None else None
            # With ground truth, only a real capture counts, of a target the camera sees (the
            # truth of one out of view is a guess); otherwise the estimate decides.
            if real is not None and not real.in_frame:
                continue
            d_true = float(np.hypot(*(np.array(real.position_m) - drone))) if real else None
            if (d_true if d_true is not None else d_est) > radius:
                continue
            self.book.visit(target_id)
            self._visited.append(target_id)
            data = {"estimate_distance_m": d_est, "truth_distance_m": d_true}
            self._event("target-visited", f"target {target_id} visited", target_id, **data)
            self._reasons.append(f"target {target_id} visited")
        if self.state is not MissionState.ACTIVE or self._started_at is None:
            return
        if self._plannable():
            self._outrun_since = None
        elif not (left := self._left_behind()):
            self._go_home("every target visited; returning home")
        elif not self._following_outrun():
            self._home_reason = f"nothing left to catch: {left}"
            self._go_home(f"{self._home_reason}; returning home", reason=self._home_reason)

    def _following_outrun(self) -> bool:
        """Whether the drone still follows targets that all outrun it, for `outrun_wait_s`.

        A target faster than the drone on its forecast has no intercept now, but a car pulling
        away or a runner sprinting slows again, and on a real recording it often does within
        seconds (SDD nexus_video5: four cars out of reach from 6.6 s, all caught by 12 s by a
        drone that kept after them), so the drone goes after the nearest one instead of home.
        """
        active = self.book.active().items()
        outrun = [i for i, t in active if t.state is TargetState.UNREACHABLE]
        if not outrun:
            return False
        if self._outrun_since is None:
            self._outrun_since = self._t
            wait = self.config.outrun_wait_s
            self._event(
                "outrun",
                f"{_id_list(outrun)} out of reach for now: following for up to {wait:g} s",
                targets=outrun,
            )
        return self._t - self._outrun_since < self.config.outrun_wait_s

    def _landed_event(self) -> None:
        """ "mission complete" only when every marked target was visited; otherwise the mission
        ended early, and the event says how far it got and why (the operator's return, targets
        lost or unreachable), so no face reports an early return as a complete mission."""
        total, visited = len(self.book.targets), len(self._visited)
        if visited == total:
            self._event("mission-complete", "landed: mission complete", visited=visited)
            return
        why = (
            self._abort_reason or self._home_reason or "the other targets were lost or unreachable"
        )
        self._event(
            "mission-ended-early",
            f"landed: ended early, {visited} of {total} visited ({why})",
            visited=visited,
            total=total,
            reason=why,
        )

    def _go_home(self, message: str, **data: Any) -> None:
        self.state, self._plan = MissionState.RETURNING, None
        self._event("returning", message, **data)

    def _left_behind(self) -> str:
        """Which targets the drone turns home without, and why, by target ("targets 2 and 5 lost
        by the tracker for too long ..."): an early return is only believable with its reasons.
        The words are the summary's `not_visited` reasons, so every face says the same."""
        groups: dict[str, list[int]] = {}
        for target_id, target in self.book.targets.items():
            if target.visited_at is None:
                groups.setdefault(self._not_visited_because(target), []).append(target_id)
        return "; ".join(f"{_id_list(ids)} {why}" for why, ids in groups.items())

    def _not_visited_because(self, target: TargetRecord) -> str:
        """Why a target was not (yet) visited, in the operator's words."""
        state = target.state
        if state is TargetState.UNREACHABLE:
            return "unreachable: no intercept before its forecast ends"
        if target.left_view and state is TargetState.STALE:
            why = "left the view before it was visited"
        else:
            why = {
                TargetState.LOST: "lost by the tracker",
                TargetState.LEFT_FRAME: "left the frame",
                TargetState.STALE: "lost by the tracker for too long (hidden or not found)",
            }.get(state, self._abort_reason or "mission did not finish")
        return ("unreachable for a while (no intercept), then " if target.outran else "") + why

    # -- planning -------------------------------------------------------------------------------

    def _plannable(self) -> bool:
        """Something left to fly for: a catchable target, or targets the planner has not judged."""
        active = self.book.active().values()
        catchable = any(t.state is not TargetState.UNREACHABLE for t in active)
        return catchable or (bool(active) and self._plan is None)

    def _planning_inputs(self) -> list[TargetForecast]:
        return [(target_id, self._motion(target_id)) for target_id in self.book.active()]

    def _plan_if_needed(self, drone: np.ndarray, flight: Flight) -> None:
        """Re-plan when the policy says so, from where the drone is and how it flies, to home."""
        if self.state not in (MissionState.IDLE, MissionState.ACTIVE, MissionState.HELD):
            return
        targets = self._planning_inputs()
        if not targets:
            self._plan, self._reasons = None, []
            return
        current = None
        if self._plan is not None:
            current = self.planner.evaluate(
                drone, self._t, self.config.drone_speed, targets, self._plan.order, flight
            )
        pending = self._reasons[0] if self._reasons else None
        reason = self.policy.trigger(self._t, self._planned_at, self._plan, current, pending)
        if reason is None:
            self._plan = current
            return
        self._reasons = []
        new = self._solve(drone, targets, flight)
        old_order = self._plan.order if self._plan else ()
        flying = self.state is MissionState.ACTIVE
        if current is not None:
            self._noise = self._noise.observe(current, self._t, flying, self.policy.config)
        # a return to an order left moments ago, or a change behind the next target, must beat
        # the forecasts' noise as well as the hysteresis (`ReplanPolicy.decide`)
        decision = self.policy.decide(
            self._t,
            current,
            new,
            {t[0] for t in targets},
            noise=self._noise.rms,
            jump=self._noise.jump,
            returning=self.order_log.left_recently(new.order, self._t),
            informed=self._plan_informed,
        )
        # the order flown from now on was judged on forecasts that knew every target's motion
        self._plan_informed = all(
            self.forecast.informed(self.book.prediction(target[0])) for target in targets
        )
        self._plan = current if current is not None and not decision.adopt else new
        self._noise = self._noise.anchor(self._plan, self._t, flying)
        self._planned_at = self._t
        self.replans.append(
            Replan(
                self._t,
                self._frame,
                reason,
                old_order,
                self._plan.order,
                decision.gain_s,
                decision.adopt,
                self._plan.home_time,
                decision.reason,
                decision.band_s,
            )
        )
        self._note(self.book.judge(new.reasons, self._plan.order))
        # Told while flying only: before the start the order settles as the filters converge.
        if decision.adopt and old_order != self._plan.order and self.state is MissionState.ACTIVE:
            gain = decision.gain_s
            if decision.reason == UNINFORMED:  # no gain to claim, and why
                gain_text = f"; {UNINFORMED}"
            else:
                gain_text = f", {gain_words(gain, decision.band_s)}" if gain is not None else ""
            self._event(
                "replan",
                f"re-planned ({reason}): order {order_words(self._plan.order)}{gain_text}",
                reason=reason,
                old=list(old_order),
                new=list(self._plan.order),
                gain_s=gain,
                band_s=decision.band_s,
            )

    def _solve(self, drone: np.ndarray, targets: Sequence[TargetForecast], flight: Flight) -> Plan:
        cfg = self.config
        if cfg.planner == "greedy":  # a baseline: always the soonest-caught target next
            return self.planner.greedy(drone, self._t, cfg.drone_speed, targets, flight)
        return self.planner.plan(
            drone,
            self._t,
            cfg.drone_speed,
            targets,
            cfg.planner_time_limit,
            flight=flight,
            iterations=cfg.planner_iterations or None,
        )

    # -- commanding -----------------------------------------------------------------------------

    def _command(self, drone: np.ndarray, telemetry: Telemetry) -> Command:
        cfg = self.config
        if self.state is MissionState.RETURNING:
            if self._home_at is None and float(np.hypot(*drone)) <= cfg.home_radius:
                self._home_at = self._t  # the mission time ends here, on arrival
                self._event("home-reached", "back at home", mission_time_s=self.mission_time_s)
            home_at = self._home_at
            if home_at is not None and not cfg.land_at_home:
                self.state = MissionState.COMPLETE
            # An autopilot's LAND brakes and descends where it is: it is ordered once hovering
            # over home, so a drone that arrives fast (or a late command) does not land metres off.
            # "Over home" is checked at every step, not only on arrival: a drone that overshot
            # (a late setpoint, telemetry behind the vehicle) and turns round out there is slow
            # at the turn, metres from home.
            elif (
                home_at is not None
                and self._stops_over_home(drone, telemetry)
                and (telemetry.ground_speed <= cfg.land_speed or self._t - home_at > HOME_SETTLE_S)
            ):
                self.state = MissionState.LANDING
            else:
                return self.guidance.goto(HOME)
        if self.state is MissionState.LANDING:
            if not telemetry.in_air and telemetry.altitude < 0.5:
                self.state = MissionState.COMPLETE
                self._landed_event()
            return Command(CommandKind.LAND)
        if self.state is not MissionState.ACTIVE or not self._plan:
            return Command(CommandKind.HOLD)
        if not self._plan.order:
            return (
                self._follow_nearest(drone)
                if self._outrun_since is not None
                else Command(CommandKind.HOLD)
            )
        motion = self._motion(self._plan.order[0])
        plan = self._plan
        then = np.asarray(plan.intercept_points[1] if len(plan.order) > 1 else HOME, dtype=float)
        return self.guidance.pursue(self._t, drone, motion, self._footprint, then)

    def _follow_nearest(self, drone: np.ndarray) -> Command:
        """Towards where the nearest target that outruns the drone is now (`_following_outrun`)."""
        positions = [self.book.prediction(t).position for t in self.book.active()]
        nearest = min(positions, key=lambda p: float(np.hypot(*(p - drone))))
        return self.guidance.goto((float(nearest[0]), float(nearest[1])))

    def _stops_over_home(self, drone: np.ndarray, telemetry: Telemetry) -> bool:
        """Whether a LAND ordered now comes down inside the home radius, braking at the drone's
        acceleration from its velocity."""
        here = (float(drone[0]), float(drone[1]))
        stop = stopping_point(here, telemetry.velocity, self.config.drone_accel)
        return math.hypot(*stop) <= self.config.home_radius

    # -- reporting ------------------------------------------------------------------------------

    def _event(self, kind: str, message: str, target_id: int | None = None, **data: Any) -> None:
        if target_id is not None:
            data["target_id"] = target_id
        event = Event(self._t, self._frame, kind, message, data)
        self.events.append(event)
        self._step_events.append(event)

    def _note(self, changes: Iterable[Change]) -> None:
        """The book's changes as events, and as re-plan reasons where they call for one."""
        for change in changes:
            self._event(change.kind, change.message, change.target_id)
            if change.replan is not None:
                self._reasons.append(change.replan)

    @property
    def mission_time_s(self) -> float | None:
        if self._started_at is None or self._home_at is None:
            return None
        return self._home_at - self._started_at

    def _snapshot(
        self, command: Command, telemetry: Telemetry, refused: tuple[RefusedAction, ...]
    ) -> Snapshot:
        plan = self._plan
        order = {tid: k for k, tid in enumerate(plan.order)} if plan else {}
        statuses = []
        for target_id, target in self.book.targets.items():
            pred = self.book.prediction(target_id)
            k = order.get(target_id)
            point = None
            if plan is not None and k is not None:
                x, y = plan.intercept_points[k]
                point = (float(x), float(y))
            statuses.append(
                TargetStatus(
                    target_id=target_id,
                    state=target.state,
                    box=target.box,
                    confidence=target.confidence,
                    position=(float(pred.position[0]), float(pred.position[1])),
                    velocity=(float(pred.velocity[0]), float(pred.velocity[1])),
                    position_cov=pred.covariance[:2, :2],
                    intercept_point=point,
                    eta=float(plan.intercept_times[k]) if plan and k is not None else None,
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
            stability=self.order_log.stats,
        )

    def summary(self) -> MissionSummary:
        """Who was visited when, who was not and why, and the mission time."""
        start = self._started_at or 0.0
        targets = self.book.targets
        visits = tuple(
            (tid, visited_at - start)
            for tid in self._visited
            if (visited_at := targets[tid].visited_at) is not None
        )
        not_visited = {
            tid: self._not_visited_because(t) for tid, t in targets.items() if t.visited_at is None
        }
        return MissionSummary(
            targets_total=len(targets),
            targets_visited=len(self._visited),
            visits=visits,
            not_visited=not_visited,
            mission_time_s=self.mission_time_s,
            returned_home=self._home_at is not None,
            replans=len(self.replans),
            stability=self.order_log.stats,
        )


def footprint(frame: Frame) -> np.ndarray:
    """The ground the frame shows: its four corners mapped to metres (4 x 2)."""
    h, w = frame.image.shape[:2]
    return frame.georef.to_ground(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]))


def _id_list(ids: list[int]) -> str:
    """Ids as the operator reads them: "target 3", "targets 2 and 5", "targets 1, 2 and 4"."""
    names = [str(i) for i in ids]
    if len(names) == 1:
        return f"target {names[0]}"
    return f"targets {', '.join(names[:-1])} and {names[-1]}"
