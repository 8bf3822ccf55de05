"""The mission engine end to end with the kinematic drone: visits, home, events, edge cases."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from gcs.experiments import fly, paper_config
from pipeline.actions import Refusal
from pipeline.engine import (
    AddTarget,
    HoldMission,
    MissionEngine,
    MissionState,
    RemoveTarget,
    ReturnHome,
    StartMission,
    footprint,
)
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from pipeline.mission import run_mission, truth_boxes
from pipeline.observe import TrackerObserver, TruthObserver
from pipeline.planner import MAX_TARGETS
from pipeline.replan_policy import UNINFORMED
from pipeline.types import Box, Telemetry
from pipeline.vehicle import KinematicLimits, KinematicVehicle
from replay.scenario import ScenarioSpec, TargetGroup, load_scenario
from replay.synthetic import SyntheticScene

CONFIG = EngineConfig(auto_start=True)


def test_full_mission_on_paper_multi_with_the_tracker_is_deterministic():
    spec = load_scenario("paper-multi")
    first = fly(SyntheticScene(spec, seed=0), CONFIG)
    s = first.summary
    assert s.targets_total == 6
    assert s.targets_visited == 6, s.not_visited
    assert len({t for t, _ in s.visits}) == 6  # every target once
    assert s.returned_home
    assert first.landed
    assert s.completed
    assert s.mission_time_s is not None
    assert 5.0 < s.mission_time_s < 60.0
    assert s.replans >= 7  # first plan plus one per visit at least
    again = fly(SyntheticScene(spec, seed=0), CONFIG)
    assert again.summary == s
    assert again.path == first.path


def test_visited_targets_stay_tracked_so_a_target_crossing_one_keeps_its_identity():
    # paper-multi seed 2: target 3 later crosses the path of target 2, visited at 26 s. When
    # visited targets left the tracker, nothing stopped track 3 from learning target 2 as they
    # crossed: it followed target 2 from then on, and the drone chased it until the video ended.
    spec = load_scenario("paper-multi")
    config = paper_config(spec, CONFIG)
    engine = MissionEngine(config, observer=TrackerObserver())
    vehicle = KinematicVehicle(KinematicLimits(max_speed=config.drone_speed))
    result = run_mission(SyntheticScene(spec, seed=2), engine, vehicle)
    assert result.summary.completed, result.summary.not_visited
    assert result.summary.mission_time_s is not None
    assert result.summary.mission_time_s < 60.0
    assert isinstance(engine.observer, TrackerObserver)
    assert {t.track_id for t in engine.observer.tracker.tracks} == set(range(1, 7))


def test_same_seed_same_mission_exactly_on_ground_truth():
    spec = load_scenario("paper-multi")
    runs = [fly(SyntheticScene(spec, seed=5), CONFIG, truth=True) for _ in range(2)]
    assert runs[0].summary == runs[1].summary
    assert runs[0].path == runs[1].path
    other = fly(SyntheticScene(spec, seed=6), CONFIG, truth=True)
    assert other.path != runs[0].path


def test_events_are_logged_in_order():
    engine = MissionEngine(CONFIG, observer=TruthObserver())
    scene = SyntheticScene(load_scenario("paper-multi"), seed=1)
    run_mission(scene, engine, KinematicVehicle())
    kinds = [e.kind for e in engine.events]
    assert kinds[:6] == ["target-added"] * 6
    assert kinds.count("target-visited") == 6
    assert kinds.index("mission-started") < kinds.index("target-visited")
    assert kinds[-2:] == ["returning", "home-reached"]
    assert engine.events[-2].message == "every target visited; returning home"  # no empty reason
    assert all(r.reason for r in engine.replans)


def _custom(*groups: TargetGroup, **fields) -> SyntheticScene:
    spec = ScenarioSpec(name="edge", duration_s=40.0, targets=groups, **fields)
    return SyntheticScene(spec, seed=3)


def test_stopping_and_reversing_targets_are_still_visited():
    scene = _custom(
        TargetGroup(motion="stop-and-go", speed_m_s=(7.0, 7.0), go_s=(1.0, 1.0),
                    stop_s=(2.0, 2.0), start_px=(150, 120), heading_deg=90.0),
        TargetGroup(motion="coordinated-turn", speed_m_s=(6.0, 6.0),
                    turn_rate_deg_s=(60.0, 60.0), start_px=(500, 150), heading_deg=270.0),
    )  # fmt: skip
    result = fly(scene, CONFIG, truth=True)
    assert result.summary.completed, result.summary.not_visited


def test_faster_and_leaving_targets_end_the_mission_with_reasons():
    scene = _custom(
        TargetGroup(speed_m_s=(4.0, 4.0), start_px=(320, 200), heading_deg=90.0),
        # Fleeing north faster than the drone: no intercept exists (where the forecast holds its
        # velocity past the edge; kept in view, it would be cornered there).
        TargetGroup(speed_m_s=(20.0, 20.0), start_px=(200, 420), heading_deg=0.0),
        # Leaves the frame through the west edge within a second.
        TargetGroup(speed_m_s=(12.0, 12.0), start_px=(40, 100), heading_deg=270.0),
        keep_in_frame=False,
    )
    result = fly(scene, CONFIG.replace(forecast_in_view=False), truth=True)
    s = result.summary
    assert result.ended_by == "home"  # home and landed, but two targets were never visited
    assert not result.completed
    assert s.returned_home
    assert s.targets_visited == 1
    assert s.visits[0][0] == 1
    assert set(s.not_visited) == {2, 3}
    reasons = " ".join(s.not_visited.values())
    assert "no intercept" in s.not_visited[2]
    assert "left the view before it was visited" in reasons


def test_an_early_return_names_each_target_left_behind_and_why():
    # The same three targets: the event that turns the drone home, and the landing, say which
    # targets it gives up and why, not "every reachable target done".
    scene = _custom(
        TargetGroup(speed_m_s=(4.0, 4.0), start_px=(320, 200), heading_deg=90.0),
        TargetGroup(speed_m_s=(20.0, 20.0), start_px=(200, 420), heading_deg=0.0),
        TargetGroup(speed_m_s=(12.0, 12.0), start_px=(40, 100), heading_deg=270.0),
        keep_in_frame=False,
    )
    engine = MissionEngine(CONFIG.replace(forecast_in_view=False), observer=TruthObserver())
    run_mission(scene.truth_frames(), engine, KinematicVehicle())
    returning = next(e for e in engine.events if e.kind == "returning")
    assert returning.data["reason"] == (
        "nothing left to catch: target 2 unreachable for a while (no intercept), then left the "
        "view before it was visited; target 3 left the view before it was visited"
    )
    assert returning.message == returning.data["reason"] + "; returning home"
    not_visited = engine.summary().not_visited  # the summary's words for the same two
    assert returning.data["reason"].endswith(f"target 3 {not_visited[3]}")
    assert f"target 2 {not_visited[2]}; " in returning.data["reason"]


def test_operator_adds_and_removes_targets_mid_mission():
    scene = SyntheticScene(load_scenario("paper-multi"), seed=2)
    frames = iter(scene)
    engine = MissionEngine(EngineConfig(), observer=TruthObserver())
    vehicle = KinematicVehicle()
    vehicle.start(30.0)
    first = next(frames)
    boxes = truth_boxes(first)
    telemetry = vehicle.advance(first.timestamp)
    actions = [AddTarget(b) for b in boxes[:3]] + [StartMission()]
    _, snap = engine.step(first, telemetry, actions)
    assert set(snap.order) == {1, 2, 3}
    for _ in range(10):
        frame = next(frames)
        _, snap = engine.step(frame, vehicle.advance(frame.timestamp))
    frame = next(frames)
    added_box = next(t.box for t in frame.truth if t.target_id == 4)
    _, snap = engine.step(frame, vehicle.advance(frame.timestamp),
                          [AddTarget(added_box), RemoveTarget(snap.order[-1])])  # fmt: skip
    assert 4 in snap.order  # the new target is planned at once ...
    assert len(snap.order) == 3  # ... and the removed one is gone
    assert snap.last_replan.reason.startswith("target 4 added")


def _started(scenario: str, telemetry: Telemetry, *more: object):
    """An engine on ground truth whose mission started on the scene's first frame (plus `more`
    actions); returns it, the remaining frames and that first step's command and snapshot."""
    frames = iter(SyntheticScene(load_scenario(scenario), seed=0))
    engine = MissionEngine(EngineConfig(), observer=TruthObserver())
    frame = next(frames)
    actions = [AddTarget(b) for b in truth_boxes(frame)] + [StartMission(), *more]
    return engine, frames, *engine.step(frame, telemetry, actions)


def test_link_loss_pauses_and_resumes():
    good = Telemetry(time=0.0, position=(0.0, 0.0), in_air=True, armed=True)
    engine, frames, command, snap = _started("paper-multi", good)
    assert snap.mission is MissionState.ACTIVE
    lost = dataclasses.replace(good, link_ok=False)
    command, snap = engine.step(next(frames), lost)
    assert snap.mission is MissionState.PAUSED
    assert command.kind.value == "hold"
    assert any(e.kind == "link-lost" for e in snap.events)
    command, snap = engine.step(next(frames), good)
    assert snap.mission is MissionState.ACTIVE
    assert snap.last_replan.reason == "link restored"
    assert command.kind.value in ("goto", "velocity")


def test_lands_once_hovering_over_home_not_while_passing_through():
    away = Telemetry(time=0.0, position=(40.0, 0.0), in_air=True, armed=True)
    engine, frames, command, snap = _started("paper-single", away, ReturnHome())
    assert snap.mission is MissionState.RETURNING
    passing = Telemetry(time=0.1, position=(-1.0, 0.5), velocity=(-9.0, 0.0), in_air=True)
    command, snap = engine.step(next(frames), passing)
    assert "home-reached" in [e.kind for e in snap.events]  # the mission time stops on arrival
    assert (snap.mission, command.kind.value) == (MissionState.RETURNING, "goto")
    hovering = dataclasses.replace(passing, time=0.2, velocity=(0.3, -0.2))
    command, snap = engine.step(next(frames), hovering)
    assert (snap.mission, command.kind.value) == (MissionState.LANDING, "land")
    assert engine.summary().returned_home


def test_a_drone_that_never_hovers_still_lands_after_settling_time():
    drifting = Telemetry(time=0.0, position=(0.5, 0.5), velocity=(2.0, 0.0), in_air=True)
    engine, frames, command, snap = _started("paper-single", drifting, ReturnHome())
    kinds = []
    for i, frame in enumerate(frames, start=1):
        command, snap = engine.step(frame, dataclasses.replace(drifting, time=i / 30))
        kinds.append(command.kind.value)
        if snap.mission is MissionState.LANDING or i > 30 * 7:
            break
    assert kinds[-1] == "land"
    assert 30 * 5 <= len(kinds) <= 30 * 5 + 2  # HOME_SETTLE_S


def test_zero_targets_holds_and_start_is_refused():
    scene = SyntheticScene(load_scenario("paper-multi").with_target_count(0), seed=0)
    engine = MissionEngine(EngineConfig())
    frame = scene.frame(0)
    command, snap = engine.step(frame, Telemetry(0.0, (0.0, 0.0)), [StartMission()])
    assert command.kind.value == "hold"
    assert snap.mission is MissionState.IDLE
    assert [r.reason for r in snap.refused] == [Refusal.NOTHING_TO_VISIT]
    assert snap.events[-1].kind == "action-refused"
    assert snap.events[-1].message == "nothing to visit: mark a target first"


def test_one_target_more_than_the_planners_cap_is_refused_in_one_line():
    """MAX_TARGETS marked, the next one is refused (the re-plan budget would not hold); once
    one is removed, a target can be marked again."""
    frame = SyntheticScene(load_scenario("paper-multi"), seed=0).frame(0)
    engine = MissionEngine(EngineConfig())
    grid = [Box(8 + 30 * (k % 20), 8 + 40 * (k // 20), 16, 16) for k in range(MAX_TARGETS + 1)]
    _, snap = engine.step(frame, Telemetry(0.0, (0.0, 0.0)), [AddTarget(b) for b in grid])
    assert len(snap.targets) == MAX_TARGETS
    assert [r.reason for r in snap.refused] == [Refusal.TOO_MANY_TARGETS]
    assert snap.refused[0].action == AddTarget(grid[-1])
    assert snap.refused[0].message == (
        f"already {MAX_TARGETS} targets, the most one mission plans for within its re-plan "
        "budget: remove one first"
    )
    _, snap = engine.step(frame, Telemetry(0.0, (0.0, 0.0)), [RemoveTarget(1), AddTarget(grid[-1])])
    assert not snap.refused
    assert len(snap.targets) == MAX_TARGETS


def test_a_refused_action_is_reported_and_the_others_of_the_step_still_apply():
    scene = SyntheticScene(load_scenario("crossing"), seed=0)
    engine = MissionEngine(EngineConfig())
    frame = scene.frame(0)
    good = truth_boxes(frame)[0]
    actions = [AddTarget(Box(10, 10, 0, 5)), AddTarget(good), HoldMission(), RemoveTarget(9)]
    _, snap = engine.step(frame, Telemetry(0.0, (0.0, 0.0)), actions)
    assert [(r.action, r.reason) for r in snap.refused] == [
        (actions[0], Refusal.BAD_BOX),
        (actions[2], Refusal.NOT_ACTIVE),
        (actions[3], Refusal.NO_SUCH_TARGET),
    ]
    assert "positive size" in snap.refused[0].message
    refused = [e for e in snap.events if e.kind == "action-refused"]
    assert [e.data["reason"] for e in refused] == ["bad-box", "not-active", "no-such-target"]
    assert [t.target_id for t in snap.targets] == [1]  # the good box was marked all the same
    # ... on this very frame, which is its observation: the tracker did not track it again here.
    assert isinstance(engine.observer, TrackerObserver)
    assert [t.age for t in engine.observer.tracker.tracks] == [0]
    engine.step(scene.frame(1), Telemetry(1 / 30, (0.0, 0.0)))
    assert [t.age for t in engine.observer.tracker.tracks] == [1]


def test_one_target_mission():
    spec = load_scenario("paper-single")
    result = fly(SyntheticScene(spec, seed=0), dataclasses.replace(CONFIG, drone_speed=15.0))
    assert result.summary.completed
    assert result.summary.targets_total == 1


def test_order_does_not_flap():
    spec = load_scenario("swarm-20").with_target_count(8).replace(duration_s=90.0)
    scene = SyntheticScene(spec, seed=4)
    engine = MissionEngine(CONFIG, observer=TruthObserver())
    result = run_mission(scene, engine, KinematicVehicle())
    assert result.summary.completed
    switches = [r for r in engine.replans if r.switched and r.old_order and r.gain_s is not None]
    assert all(r.gain_s > 0 for r in switches)  # a switch always buys time
    assert len(result.order_changes) < len(engine.replans)


def test_no_gain_is_claimed_against_the_order_planned_before_the_targets_had_a_velocity():
    # paper-multi seed 0 on ground truth, started at once (as the console's demo is): the first
    # order is planned on each target's first fix. At the first re-plan, 0.3 s later, that order
    # costed on the velocities then known looked 17 s slower than the new one, and the events
    # said "17.xx s quicker"; on the scene's true future the new order was 25 s slower.
    spec = load_scenario("paper-multi")
    config = paper_config(spec, EngineConfig(auto_start=True, auto_start_after=0.0))
    engine = MissionEngine(config, observer=TruthObserver())
    vehicle = KinematicVehicle(KinematicLimits(max_speed=config.drone_speed))
    result = run_mission(SyntheticScene(spec, seed=0), engine, vehicle)
    assert result.summary.completed
    first, *later = [r for r in engine.replans if r.switched and r.old_order]
    assert first.old_order == engine.replans[0].new_order  # the first order, from t = 0
    assert (first.gain_s, first.decision) == (None, UNINFORMED)
    replanned = [e for e in engine.events if e.kind == "replan" and e.data["old"]]
    told = [e.message for e in replanned]
    assert "quicker" not in told[0]
    assert UNINFORMED in told[0]
    # orders planned on velocities are compared as before, with their gain
    assert later
    assert all(r.gain_s is not None and r.gain_s > 0 for r in later)
    assert all("forecast" in m and "quicker" in m for m in told[1:])
    # ... said as the forecast's figure with the noise it was judged against, once measured
    bands = [e.data["band_s"] for e in replanned[1:]]
    assert any(band > 0 for band in bands)
    assert all(f"± {b:.1f} s" in e.message for b, e in zip(bands, replanned[1:], strict=True) if b)


def test_invalid_box_and_config_are_clear_errors(tmp_path: Path):
    engine = MissionEngine(EngineConfig())
    frame = SyntheticScene(load_scenario("crossing"), seed=0).frame(0)
    _, snap = engine.step(frame, Telemetry(0.0, (0.0, 0.0)), [AddTarget(Box(10, 10, 0, 5))])
    assert "positive size" in snap.refused[0].message
    assert not snap.targets
    with pytest.raises(ConfigError, match="drone_speed"):
        EngineConfig(drone_speed=0)
    with pytest.raises(ConfigError, match="unknown mission settings"):
        EngineConfig().replace(warp_drive=True)
    toml = tmp_path / "mission.toml"
    toml.write_text("[mission]\ndrone_speed = 12.0\ncapture_radius = 2.5\n")
    cfg = EngineConfig.from_toml(toml)
    assert (cfg.drone_speed, cfg.capture_radius) == (12.0, 2.5)
    toml.write_text("[mission\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        EngineConfig.from_toml(toml)


def test_prediction_visits_sooner_than_current_position():
    spec = load_scenario("paper-single")
    predictive = fly(SyntheticScene(spec, seed=0), CONFIG, truth=True)
    current = fly(SyntheticScene(spec, seed=0), CONFIG.replace(use_velocity=False), truth=True)
    t_pred, t_cur = predictive.summary.visits[0][1], current.summary.visits[0][1]
    assert t_pred < t_cur
    assert np.isfinite(t_pred)


def test_shipped_mission_toml_is_the_defaults():
    shipped = Path(__file__).resolve().parents[1] / "data" / "mission.toml"
    assert EngineConfig.from_toml(shipped) == EngineConfig()


def _planned_intercepts(config: EngineConfig) -> tuple[np.ndarray, np.ndarray]:
    """Every intercept point planned over paper-multi seed 2 (ground truth), and the view's box."""
    scene = SyntheticScene(load_scenario("paper-multi"), seed=2)
    engine = MissionEngine(config, observer=TruthObserver())
    points: list[np.ndarray] = []

    def collect(frame, snap):
        if snap.plan is not None:
            points.extend(snap.plan.intercept_points)

    result = run_mission(scene.truth_frames(), engine, KinematicVehicle(), on_step=collect)
    assert result.summary.completed
    view = footprint(scene.frame(0))
    return np.array(points), np.stack([view.min(axis=0), view.max(axis=0)])


def test_planned_intercepts_stay_on_the_ground_the_camera_sees():
    """The forecast keeps tracked targets inside the footprint, so the tour never plans to meet
    one where the camera could not see it; without `forecast_in_view` the velocity is held past
    the edge and some planned meetings lie outside."""
    pts, (lo, hi) = _planned_intercepts(CONFIG)
    assert len(pts) > 100
    assert np.all(pts >= lo - 1e-6)
    assert np.all(pts <= hi + 1e-6)
    pts, (lo, hi) = _planned_intercepts(CONFIG.replace(forecast_in_view=False))
    assert np.any((pts < lo - 1.0) | (pts > hi + 1.0))


def _approach_commands(config: EngineConfig) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(commanded velocity, target velocity, target - drone) of every velocity setpoint flown at
    the one constant-velocity target of paper-single (ground truth)."""
    engine = MissionEngine(config, observer=TruthObserver())
    out = []

    def collect(frame, snap):
        if snap.command.kind.value == "velocity" and snap.plan and snap.plan.order:
            target = next(t for t in snap.targets if t.target_id == snap.plan.order[0])
            gap = np.array(target.position) - np.array(snap.telemetry.position)
            out.append((np.array(snap.command.velocity), np.array(target.velocity), gap))

    scene = SyntheticScene(load_scenario("paper-single"), seed=0)
    assert run_mission(
        scene.truth_frames(), engine, KinematicVehicle(), on_step=collect
    ).summary.completed
    return out


def test_final_approach_matches_the_targets_velocity_once_the_drone_can():
    """Within reach the drone flies v_target + gap / approach_time, slower than flat out; before
    that, and always for the comparison drone that knows no velocity, full speed at the aim
    (on the target itself: the pass offset's shift towards the next leg is guidance's test)."""
    cfg = CONFIG.replace(approach_time=1.0, capture_aim=0.0)
    commands = _approach_commands(cfg)
    speeds = np.array([np.hypot(*v) for v, _, _ in commands])
    matched = speeds < cfg.drone_speed - 1e-6
    assert matched.sum() >= 5
    assert (~matched).sum() >= 5
    for (v, vt, gap), m in zip(commands, matched, strict=True):
        if m:
            assert v == pytest.approx(vt + gap / cfg.approach_time, abs=0.05)
    current = _approach_commands(cfg.replace(use_velocity=False))
    assert current
    assert all(np.hypot(*v) == pytest.approx(cfg.drone_speed) for v, _, _ in current)
