"""Recorded trajectories as a scene: reading MOT and SDD files, visibility, smoothing, fragments,
the windows the experiment flies, and intercepts on recorded (straight or jittery) tracks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from shared_data import shared_path

from pipeline.errors import SourceError
from pipeline.forecast import ClairvoyantForecast
from pipeline.motion import Motion
from pipeline.planner import MovingTargetPlanner
from replay.tracks import (
    RecordedScene,
    TrackFormat,
    detect_format,
    find_windows,
    read_recording,
)

MPP = 0.05  # metres per pixel of the small files below
SIZE = (400, 300)


def _sdd(tmp_path: Path, rows: list[tuple], name: str = "lab_video0") -> Path:
    """An SDD file with its reference frame and a scales file beside it."""
    path = tmp_path / f"{name}.txt"
    path.write_text(
        "".join(
            f'{tid} {x0} {y0} {x1} {y1} {f} {lost} {occ} 1 "{label}"\n'
            for tid, x0, y0, x1, y1, f, lost, occ, label in rows
        )
    )
    Image.new("RGB", SIZE).save(path.with_suffix(".jpg"))
    scene, video = name.split("_")
    (tmp_path / "estimated_scales.yaml").write_text(
        f"{scene}:\n   {video}:\n      scale: {MPP}\n      certainty: 1.0\n"
    )
    return path


def _walker(tid: int, f0: int, f1: int, x0: float, y0: float, vx: float, vy: float, **kw):
    """Rows of an agent walking straight at (vx, vy) px/frame, boxes rounded to whole pixels."""
    rows = []
    for f in range(f0, f1):
        cx, cy = x0 + vx * (f - f0), y0 + vy * (f - f0)
        lost = int(kw.get("lost", lambda f: False)(f))
        rows.append((tid, round(cx - 5), round(cy - 5), round(cx + 5), round(cy + 5), f, lost,
                     0, kw.get("label", "Pedestrian")))  # fmt: skip
    return rows


def test_sdd_scene_yields_ground_positions_and_visibility(tmp_path: Path) -> None:
    # agent 0 walks east 1 px/frame from the frame centre and is lost for frames 40..59
    path = _sdd(tmp_path, _walker(0, 0, 100, 200, 150, 1.0, 0.0, lost=lambda f: 40 <= f < 60))
    rec = read_recording(path)
    assert rec.format is TrackFormat.SDD
    assert rec.frame_size == SIZE
    assert rec.metres_per_pixel == MPP
    assert rec.fps == 30.0
    scene = RecordedScene(rec, [0], 0, 100)
    frames = list(scene)
    assert len(frames) == 100
    assert frames[10].timestamp == pytest.approx(10 / 30)
    for f in (0, 10, 30, 80, 99):
        t = frames[f].truth[0]
        # home is the frame centre; east = x offset x scale, north = -y offset x scale
        assert t.position_m == pytest.approx((f * MPP, 0.0), abs=0.6 * MPP)
        assert frames[f].georef.to_ground(np.array(t.box.center)) == pytest.approx(
            t.position_m, abs=1e-9
        )
    assert [frames[f].truth[0].in_frame for f in (39, 40, 59, 60)] == [True, False, False, True]
    assert frames[50].truth[0].velocity_m == pytest.approx((MPP * 30, 0.0), abs=0.05)
    assert frames[0].image.shape == (300, 400, 3)


def test_smoothing_takes_out_the_pixel_rounding(tmp_path: Path) -> None:
    # 0.4 px/frame: rounded boxes step 0 or 1 px a frame (0 or 1.5 m/s at 0.05 m/px, 30 fps)
    rows = _walker(0, 0, 300, 100, 150, 0.4, 0.0)
    raw = read_recording(_sdd(tmp_path, rows), smooth_s=0.0)
    smooth = read_recording(_sdd(tmp_path, rows))
    speeds = [np.hypot(*np.diff(r.ground(0, 30, 270), axis=0).T) * 30 for r in (raw, smooth)]
    true = 0.4 * MPP * 30
    assert np.percentile(speeds[0], 95) > 2 * true
    assert np.percentile(speeds[1], 95) == pytest.approx(true, rel=0.1)


def test_mot_file_detects_its_first_frame_and_needs_a_scale(tmp_path: Path) -> None:
    path = tmp_path / "gt.txt"
    path.write_text("".join(f"{f},3,{100 + f},50,10,10,1,1,1\n" for f in (1, 2, 3, 5)))
    assert detect_format(path) is TrackFormat.MOT
    with pytest.raises(SourceError, match="metres-per-pixel"):
        read_recording(path, fps=10, frame_size=(640, 480))
    rec = read_recording(path, metres_per_pixel=0.1, fps=10, frame_size=(640, 480))
    track = rec.tracks[3]
    assert list(track.frames) == [0, 1, 2, 3, 4]  # 1-based file: frame 1 is frame 0
    assert list(track.visible) == [True, True, True, False, True]  # no row in file frame 4
    zero = read_recording(path, metres_per_pixel=0.1, fps=10, frame_size=(640, 480), frame_base=0)
    assert list(zero.tracks[3].frames) == [1, 2, 3, 4, 5]


def test_bad_track_files_fail_with_one_clear_line(tmp_path: Path) -> None:
    bad = tmp_path / "x_video0.txt"
    bad.write_text("hello world\n")
    with pytest.raises(SourceError, match="not a MOT"):
        read_recording(bad, frame_size=(10, 10))
    path = _sdd(tmp_path, _walker(0, 0, 10, 50, 50, 1, 0), name="other_video3")
    (tmp_path / "estimated_scales.yaml").write_text("lab:\n  video0:\n    scale: 0.1\n")
    with pytest.raises(SourceError, match=r"no scale for other_video3\.txt"):
        read_recording(path)


def test_a_fragment_continuing_another_is_joined_into_one_agent(tmp_path: Path) -> None:
    # id 5 walks until frame 59, id 9 goes on from frame 70 where 5 was heading; id 7 elsewhere
    rows = _walker(5, 0, 60, 100, 100, 1.0, 0.0) + _walker(9, 70, 150, 170, 100, 1.0, 0.0)
    rows += _walker(7, 70, 150, 100, 250, 1.0, 0.0)
    rec = read_recording(_sdd(tmp_path, rows))
    assert rec.joined == 1
    assert set(rec.tracks) == {5, 7}
    assert rec.tracks[5].fragments == (5, 9)
    assert not rec.tracks[5].visible[60:70].any()
    assert rec.tracks[5].visible[70:].all()


def test_windows_are_deterministic_and_use_each_agent_once(tmp_path: Path) -> None:
    rows = []
    for k in range(6):  # six agents seen throughout 300 frames (10 s), one of them standing
        speed = 0.0 if k == 2 else 1.0
        rows += _walker(k, 0, 300, 60 + 10 * k, 40 + 40 * k, speed * 0.5, 0.0)
    rec = read_recording(_sdd(tmp_path, rows))
    windows = find_windows(rec, targets=2, window_s=4.0, step_s=2.0)
    # starts at 0, 2 s, 4 s, ... with agents 0, 1 then 3, 4 (2 stands still), then nobody left
    assert [(w.start, w.agents) for w in windows] == [(0, (0, 1)), (60, (3, 4))]
    assert find_windows(rec, targets=2, window_s=4.0, step_s=2.0) == windows


def test_oracle_on_a_straight_recorded_track_meets_it_where_the_geometry_says(
    tmp_path: Path,
) -> None:
    # 60 px north of home walking east 2 px/frame: p(t) = (3 t, 3) m; a drone at 5 m/s from home
    # meets it when (3 t)^2 + 3^2 = (5 t)^2, t = 0.75 s, at (2.25, 3)
    rec = read_recording(_sdd(tmp_path, _walker(0, 0, 240, 200, 90, 2.0, 0.0)))
    scene = RecordedScene(rec, [0], 0, 240)
    oracle = ClairvoyantForecast(scene.times, scene.trajectories())
    motion = oracle.motion(0.0, None, 1, None)  # type: ignore[arg-type]
    plan = MovingTargetPlanner().plan((0, 0), 0.0, 5.0, [(1, motion)])
    assert plan.unreachable == ()
    assert plan.intercept_times[0] == pytest.approx(0.75, abs=0.02)
    assert plan.intercept_points[0] == pytest.approx((2.25, 3.0), abs=0.05)


def _jittery(rng: np.random.Generator, speed: float, seconds: float, fps: float) -> Motion:
    """A straight walk at `speed` m/s east, 20 m north of the drone, with key-frame jumps: every
    frame is off the line by up to +-0.2 m, so single segments run at several times `speed`."""
    t = np.arange(int(seconds * fps)) / fps
    p = np.column_stack([speed * t, np.full_like(t, 20.0)])
    return Motion.through(t, p + rng.uniform(-0.2, 0.2, p.shape))


def test_a_jittery_track_is_not_faster_than_the_drone() -> None:
    motion = _jittery(np.random.default_rng(1), 1.5, 30.0, 30.0)
    seg = np.hypot(motion.knots[:-1, 3], motion.knots[:-1, 4])
    assert seg.max() > 3.0  # segments faster than the drone below
    plan = MovingTargetPlanner().plan((0, 0), 0.0, 3.0, [(1, motion)])
    assert plan.unreachable == ()
    # the straight line's intercept: (1.5 t)^2 + 20^2 = (3 t)^2, t = 20 / sqrt(6.75)
    assert plan.intercept_times[0] == pytest.approx(20 / math.sqrt(6.75), abs=0.2)


def test_a_track_that_outruns_the_drone_for_its_whole_future_is_unreachable() -> None:
    motion = _jittery(np.random.default_rng(2), 4.0, 30.0, 30.0)
    plan = MovingTargetPlanner().plan((0, 0), 0.0, 3.0, [(1, motion)])
    assert plan.unreachable == (1,)
    assert "no intercept within the forecast's 30 s" in plan.reasons[1]


def test_a_fast_segment_is_met_only_while_it_is_within_reach() -> None:
    # at 10 m east standing until t = 1, then dashing east at 20 m/s until t = 2, then standing
    motion = Motion.through(np.array([0.0, 1.0, 2.0]), np.array([[10.0, 0], [10, 0], [30, 0]]))
    drone = np.zeros(2)
    # at 15 m/s the drone reaches 10 m at 0.67 s, before the dash
    assert motion.first_meet(0.0, drone, 15.0) == pytest.approx(10 / 15)
    # at 8 m/s it is 2 m short at t = 1 and the dash outruns it: met at 30 m at 3.75 s
    assert motion.first_meet(0.0, drone, 8.0) == pytest.approx(30 / 8)
    assert motion.meet(0.0, drone, 8.0) == pytest.approx(30 / 8)


def test_shared_sdd_file_reads_with_its_scale_and_frame_size() -> None:
    rec = read_recording(shared_path("trajectories", "sdd", "quad_video0.txt"))
    assert rec.frame_size == (1983, 1088)
    assert rec.metres_per_pixel == pytest.approx(0.043606807)
    assert len(rec.tracks) == 10


def test_experiment_tracks_flies_every_window_and_writes_the_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    from gcs.cli import main

    rows = []
    for k in range(2):  # two walkers seen throughout 30 s, one more who leaves after 2 s
        rows += _walker(k, 0, 900, 120 + 150 * k, 60 + 150 * k, 0.2, 0.1 * k)
    rows += _walker(2, 0, 60, 100, 200, -1.0, 0.0)
    path = _sdd(tmp_path, rows)
    out = tmp_path / "tracks.json"
    code = main(["experiment", "tracks", str(path), "--targets", "2", "--window", "10",
                 "--min-speed", "0.2", "--json", str(out)])  # fmt: skip
    assert code == 0
    figures = json.loads(out.read_text())
    assert figures["windows_per_file"] == {"lab_video0.txt": 1}
    (scene,) = figures["scenes"]
    assert scene["target_ids"] == [0, 1]
    assert scene["start_s"] == 0.0
    # drone at twice the faster walker's 0.22 px/frame x 0.05 m/px x 30 fps
    speed = 2 * 30 * MPP * math.hypot(0.2, 0.1)
    assert scene["drone_speed_m_s"] == pytest.approx(speed, rel=0.02)
    for method in ("predictive", "current_position", "greedy", "oracle"):
        assert set(figures[method]) >= {"mean_s", "median_s", "p95_s", "visited_share",
                                        "completed", "scenes"}  # fmt: skip
        assert scene[method]["completed"], scene[method]
    assert 0.0 <= figures["predictive_win_rate"] <= 1.0
    assert "lab_video0.txt" in capsys.readouterr().out


def test_a_target_that_leaves_is_reported_and_one_that_comes_back_is_visited(
    tmp_path: Path,
) -> None:
    from gcs.experiments import fly
    from pipeline.engine_config import EngineConfig

    # 0.1 m/px, 40 x 30 m, home at the centre (200, 150) px. A: 15 m east, strolling east;
    # B: standing 15 m west, out of view from 0.5 s to 6 s (stale, out of the plan, after 3 s);
    # C: walks out through the west edge at once and never comes back.
    rows = _walker(0, 0, 900, 350, 150, 0.1, 0.0)
    rows += _walker(1, 0, 900, 50, 40, 0.0, 0.0, lost=lambda f: 15 <= f < 180)
    rows += _walker(2, 0, 60, 8, 250, -0.3, 0.0, lost=lambda f: f >= 20)
    path = _sdd(tmp_path, rows)
    (tmp_path / "estimated_scales.yaml").write_text("lab:\n  video0:\n    scale: 0.1\n")
    scene = RecordedScene(read_recording(path), [0, 1, 2], 0, 900)
    config = EngineConfig(auto_start=True, drone_speed=3.0, forecast_in_view=False)
    result = fly(scene, config, truth=True)
    s = result.summary
    visits = dict(s.visits)  # target id -> mission time (the mission starts at 1 s)
    assert set(visits) == {1, 2}
    assert visits[2] > 5.0  # caught once back in view
    assert s.not_visited == {3: "left the view before it was visited"}
    assert s.returned_home


def test_a_target_that_outruns_the_drone_for_a_while_is_followed_and_caught(
    tmp_path: Path,
) -> None:
    from gcs.experiments import fly
    from pipeline.engine_config import EngineConfig

    # 0.1 m/px, home at the centre: the agent runs east from 8 m out at 0.6 m/s for 3 s, then
    # stands; the drone flies 0.5 m/s, so there is no intercept until the agent stops
    rows = _walker(0, 0, 90, 280, 150, 0.2, 0.0) + _walker(0, 90, 900, 298, 150, 0.0, 0.0)
    path = _sdd(tmp_path, rows)
    (tmp_path / "estimated_scales.yaml").write_text("lab:\n  video0:\n    scale: 0.1\n")
    config = EngineConfig(auto_start=True, drone_speed=0.5, forecast_in_view=False)
    events: list = []
    scene = RecordedScene(read_recording(path), [0], 0, 900)
    followed = fly(scene, config, truth=True, on_step=lambda _f, snap: events.extend(snap.events))
    s = followed.summary
    assert s.targets_visited == 1, s.not_visited
    assert s.returned_home
    (outrun,) = [e for e in events if e.kind == "outrun"]
    assert outrun.message == "target 1 out of reach for now: following for up to 10 s"
    assert followed.summary.visits[0][1] > 3.0  # caught once it stood
    gave_up = fly(
        RecordedScene(read_recording(path), [0], 0, 900),
        config.replace(outrun_wait_s=0.0),
        truth=True,
    )
    assert gave_up.summary.targets_visited == 0
    assert gave_up.summary.not_visited == {1: "unreachable: no intercept before its forecast ends"}


def test_a_drone_that_visited_every_target_flies_home_after_the_recording_ends(
    tmp_path: Path,
) -> None:
    from gcs.experiments import TrackSource, WindowSpec, fly_window
    from pipeline.engine_config import EngineConfig
    from replay.tracks import Window

    # a 6 s file at 0.1 m/px: the agent walks west at 0.5 m/s from 7 m east of home; the drone
    # (2 x 0.5 m/s) catches it within 1 m at about 4.7 s, 3.7 m out, and is home after the end
    path = _sdd(tmp_path, _walker(0, 0, 180, 270, 150, -5 / 30, 0.0))
    (tmp_path / "estimated_scales.yaml").write_text("lab:\n  video0:\n    scale: 0.1\n")
    settings = EngineConfig(capture_radius=1.0, home_radius=0.5, forecast_in_view=False)
    spec = WindowSpec(TrackSource(str(path)), Window(0, 180, (0,)), settings, methods=("oracle",))
    (run,) = fly_window(spec).runs.values()
    assert run.targets_visited == 1
    assert run.visits[0][1] < 5.0
    assert run.completed, run.not_visited
    assert run.mission_time_s is not None
    assert run.mission_time_s > 6.0  # home after the file ends


def test_a_track_that_starts_later_is_met_on_its_first_segment_run_back() -> None:
    # knots from t = 2 on; at t = 0 the first segment runs back: (10 - 2, 0) closing at 1 m/s
    motion = Motion.through(np.array([2.0, 4.0]), np.array([[10.0, 0.0], [12.0, 0.0]]))
    assert motion.first_meet(0.0, np.zeros(2), 3.0) == pytest.approx(8 / 2)
    assert motion.meet(0.0, np.zeros(2), 3.0) == pytest.approx(8 / 2)


def test_a_window_whose_flown_order_breaks_is_flown_to_the_end(tmp_path: Path) -> None:
    """SDD gates_video7's 15 s window (agents 5, 8, 23, 28 from 35 s): a kept order's chain broke
    (one target out of reach in that order) within the re-plan interval, and the engine's snapshot
    looked up an intercept that was not there: `experiment tracks` ended in an internal error."""
    import json

    from gcs.cli import main

    path = shared_path("trajectories", "sdd", "gates_video7.txt")
    out = tmp_path / "g7.json"
    assert main(["experiment", "tracks", str(path), "--window", "15", "--json", str(out)]) == 0
    (scene,) = json.loads(out.read_text())["scenes"]
    assert scene["predictive"]["completed"], scene["predictive"]


def test_a_window_whose_oracle_missions_all_take_no_time_has_no_gap_to_divide_by(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two walkers within the capture radius of home throughout: every drone catches both where
    it stands and is home at once, so the oracle's mean is 0 s; the gap from it is reported as
    not defined, with the reason, not divided by (that ended in ZeroDivisionError)."""
    import json

    from gcs.cli import main

    rows = []
    for k in range(2):  # 1 m either side of the centre (home), drifting 0.1 m/s
        rows += _walker(k, 0, 300, 180 + 40 * k, 150, 0.0, 0.07)
    path = _sdd(tmp_path, rows)
    out = tmp_path / "tracks.json"
    code = main(["experiment", "tracks", str(path), "--targets", "2", "--window", "5",
                 "--min-speed", "0", "--json", str(out)])  # fmt: skip
    assert code == 0
    figures = json.loads(out.read_text())
    assert figures["oracle"]["mean_s"] == 0.0
    assert figures["oracle_gap"] is None
    printed = capsys.readouterr().out
    assert "gap from the oracle is not defined: every oracle mission took 0 s" in printed


def test_a_tour_whose_every_order_breaks_leaves_out_the_target_it_breaks_at() -> None:
    """Two targets faster than the drone, both closing in (each can be met from the start) on
    paths that cross: whichever is caught first, the other has passed and outruns the drone. The
    solvers' best order then stopped at its second target with no home time, and flying it
    ended in the engine's IndexError (MDMT 26-1, an 8 s window): it is left out instead."""
    targets = [(1, np.array([0.0, 10.0]), np.array([0.0, -6.0])),
               (2, np.array([10.0, 0.0]), np.array([-6.0, 0.0]))]  # fmt: skip
    planner = MovingTargetPlanner()
    for solved in (
        planner.plan((0, 0), 0.0, 2.0, targets),
        planner.greedy((0, 0), 0.0, 2.0, targets),
    ):
        assert len(solved.order) == 1
        assert len(solved.intercept_times) == 1
        assert math.isfinite(solved.home_time)
        (left_out,) = solved.unreachable
        assert left_out not in solved.order
        assert "outruns the drone" in solved.reasons[left_out]


def test_an_mdmt_window_whose_every_order_breaks_is_flown_to_the_end(tmp_path: Path) -> None:
    """MDMT 26-1's 8 s window (a moving camera): no order catches all four targets, and every
    drone but two ended in "IndexError: tuple index out of range"."""
    import json

    from gcs.cli import main

    path = shared_path("tracking", "mdmt_gt", "26-1.txt")
    out = tmp_path / "mdmt.json"
    args = ["--metres-per-pixel", "0.05", "--fps", "30", "--frame-size", "1920x1080"]
    assert main(["experiment", "tracks", str(path), *args, "--window", "8",
                 "--json", str(out)]) == 0  # fmt: skip
    (scene,) = json.loads(out.read_text())["scenes"]
    for method in ("predictive", "current_position", "greedy", "oracle"):
        assert scene[method]["targets_visited"] >= 3, scene[method]


def _circler(tid: int, frames: int, cx: float, cy: float, radius: float, w: float) -> list[tuple]:
    """Rows of an agent circling (cx, cy) px at `w` rad/frame, boxes rounded to whole pixels."""
    rows = []
    for f in range(frames):
        x, y = cx + radius * math.cos(w * f), cy + radius * math.sin(w * f)
        rows.append((tid, round(x - 5), round(y - 5), round(x + 5), round(y + 5), f, 0, 0,
                     "Biker"))  # fmt: skip
    return rows


def test_the_turn_study_finds_a_circling_agent_turning_and_a_straight_one_not(
    tmp_path: Path,
) -> None:
    from gcs.experiments import turn_study

    # 0.1 m/px: a walk east at 1.5 m/s, and a biker circling 12 m out at 0.75 m/s (3.6 deg/s)
    straight = _sdd(tmp_path, _walker(0, 0, 600, 20, 40, 0.5, 0.0), "lab_video0")
    circle = _sdd(tmp_path, _circler(0, 600, 200, 150, 120.0, 0.25 / 120.0), "lab_video1")
    (tmp_path / "estimated_scales.yaml").write_text(  # both videos' scales (_sdd wrote one)
        "lab:\n  video0:\n    scale: 0.1\n  video1:\n    scale: 0.1\n"
    )
    walk, ring = (turn_study(read_recording(p)) for p in (straight, circle))
    assert walk.moments > 0
    assert ring.moments > 0
    assert ring.turning / ring.moments > 0.8
    assert ring.median("turning", 5.0) < 0.5 * ring.median("held", 5.0)
    assert walk.median("turning", 5.0) <= walk.median("held", 5.0) + 0.05
