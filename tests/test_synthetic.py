"""The synthetic scene: determinism, motion models, georeference, limits and bad parameters."""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import ConfigError
from replay.scenario import ScenarioSpec, TargetGroup, load_scenario, scenario_names
from replay.synthetic import SyntheticScene


def _spec(**fields) -> ScenarioSpec:
    """A small custom scene: one target group (`group=`) unless `targets=` says otherwise."""
    fields.setdefault("targets", (fields.pop("group", TargetGroup()),))
    fields.setdefault("duration_s", 2.0)
    return ScenarioSpec(**fields)


def test_catalogue_has_the_issue_scenarios():
    assert {"paper-single", "paper-multi", "crossing", "swarm-20", "stress-50"} <= set(
        scenario_names()
    )
    assert load_scenario("paper-multi").target_count == 6
    assert load_scenario("stress-50").target_count == 50


def test_frame_format_defaults():
    frame = SyntheticScene(load_scenario("paper-multi"), seed=3).frame(0)
    assert frame.image.shape == (480, 640, 3)
    assert frame.image.dtype == np.uint8
    assert frame.timestamp == 0.0
    assert len(frame.truth) == 6


def test_background_is_textured_not_flat():
    img = SyntheticScene(_spec(targets=()), seed=1).frame(0).image.astype(float)
    # Local texture: the mean absolute difference between neighbouring pixels is well above noise.
    assert np.abs(np.diff(img, axis=1)).mean() > 2.0
    assert img.std() > 10.0


def _digest(scene: SyntheticScene) -> str:
    h = hashlib.sha256()
    for frame in scene:
        h.update(frame.image.tobytes())
        h.update(repr(frame.truth).encode())
    return h.hexdigest()


def test_same_seed_same_bytes_different_seed_differs():
    spec = load_scenario("swarm-20").replace(duration_s=1.0)
    assert _digest(SyntheticScene(spec, seed=7)) == _digest(SyntheticScene(spec, seed=7))
    assert _digest(SyntheticScene(spec, seed=7)) != _digest(SyntheticScene(spec, seed=8))


def test_synth_cli_writes_byte_identical_files(tmp_path: Path):
    def run(out: Path, seed: int) -> dict[str, str]:
        cmd = [
            sys.executable,
            "-m",
            "gcs",
            "synth",
            "--scenario",
            "crossing",
            "--seed",
            str(seed),
            "--frames",
            "8",
            "--out",
            str(out),
        ]
        done = subprocess.run(cmd, capture_output=True, text=True, check=True)
        assert "8 frames" in done.stdout
        return {
            str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*"))
            if p.is_file()
        }

    a, b, c = run(tmp_path / "a", 1), run(tmp_path / "b", 1), run(tmp_path / "c", 2)
    assert len(a) == 8 + 2  # frames, truth.csv, scene.json
    assert a == b
    assert a["truth.csv"] != c["truth.csv"]


@pytest.mark.parametrize("speed", [3.0, 7.5, 12.0])
def test_constant_velocity_moves_at_configured_speed(speed: float):
    group = TargetGroup(
        motion="constant-velocity", speed_m_s=(speed, speed), start_px=(200, 240), heading_deg=90.0
    )
    scene = SyntheticScene(_spec(group=group, duration_s=1.0), seed=0)
    first, last = scene.frame(0).truth[0], scene.frame(len(scene) - 1).truth[0]
    elapsed = scene.times[-1]
    moved = math.dist(first.position_m, last.position_m)
    assert moved / elapsed == pytest.approx(speed, rel=1e-6)
    assert last.velocity_m == pytest.approx((speed, 0.0), abs=1e-9)  # heading 90: due east
    # In the image: 0.25 m/px, so speed / 0.25 px/s to the right.
    assert last.velocity_px[0] == pytest.approx(speed / 0.25, rel=1e-6)


def test_paper_speeds_are_one_and_two_pixels_per_frame():
    spec = load_scenario("paper-single")
    target = SyntheticScene(spec, seed=0).frame(10).truth[0]
    px_per_frame = math.hypot(*target.velocity_px) / spec.fps
    assert px_per_frame == pytest.approx(1.0, abs=0.01)
    assert spec.drone_speed_m_s / spec.metres_per_pixel / spec.fps == pytest.approx(2.0)


def test_coordinated_turn_keeps_speed_and_turns_at_rate():
    group = TargetGroup(
        motion="coordinated-turn",
        speed_m_s=(6.0, 6.0),
        turn_rate_deg_s=(20.0, 20.0),
        start_px=(320, 240),
        heading_deg=0.0,
    )
    scene = SyntheticScene(_spec(group=group, duration_s=3.0), seed=0)
    v0 = np.array(scene.frame(0).truth[0].velocity_m)
    v1 = np.array(scene.frame(30).truth[0].velocity_m)  # one second later
    assert np.hypot(*v1) == pytest.approx(6.0, rel=1e-6)
    turned = math.degrees(math.atan2(v1[0], v1[1]) - math.atan2(v0[0], v0[1]))
    assert turned == pytest.approx(20.0, abs=0.01)


def test_stop_and_go_stops_and_resumes():
    group = TargetGroup(
        motion="stop-and-go",
        speed_m_s=(6.0, 6.0),
        go_s=(1.0, 1.0),
        stop_s=(1.5, 1.5),
        start_px=(320, 240),
        heading_deg=90.0,
    )
    scene = SyntheticScene(_spec(group=group, duration_s=6.0), seed=0)
    speeds = [math.hypot(*scene.frame(i).truth[0].velocity_m) for i in range(len(scene))]
    assert max(speeds) == pytest.approx(6.0, abs=1e-6)
    assert min(speeds) == pytest.approx(0.0, abs=1e-6)
    assert speeds[-1] > 1.0 or speeds[-30] > 1.0  # it picked up again


def test_random_acceleration_changes_velocity_within_bounds():
    group = TargetGroup(motion="random-accel", speed_m_s=(6.0, 6.0), accel_std_m_s2=2.0)
    scene = SyntheticScene(_spec(group=group, duration_s=4.0), seed=5)
    v = np.array([scene.frame(i).truth[0].velocity_m for i in range(len(scene))])
    speed = np.hypot(v[:, 0], v[:, 1])
    assert np.ptp(v[:, 0]) > 0.5
    assert speed.min() >= 0.3 * 6.0 - 1e-9
    assert speed.max() <= 1.6 * 6.0 + 1e-9


def test_georeference_maps_pixel_centre_to_ground_truth():
    spec = load_scenario("swarm-20").replace(duration_s=2.0)  # with camera drift
    scene = SyntheticScene(spec, seed=2)
    for i in (0, 30, 59):
        frame = scene.frame(i)
        for t in frame.truth:
            ground = frame.georef.to_ground(np.array(t.box.center))
            assert ground == pytest.approx(t.position_m, abs=1e-6)
            assert frame.georef.to_pixel(ground) == pytest.approx(t.box.center, abs=1e-6)
    assert scene.georef(0).metres_per_pixel == pytest.approx(0.25)
    home_px = scene.georef(0).to_pixel(np.zeros(2))
    assert home_px == pytest.approx(spec.home_px)


def test_rendered_target_is_where_truth_says():
    group = TargetGroup(look="car", size_px=(30.0, 30.0), start_px=(300, 200), heading_deg=90.0)
    with_target = SyntheticScene(_spec(group=group, noise_std=0.0), seed=4).frame(5)
    empty = SyntheticScene(_spec(targets=(), noise_std=0.0), seed=4).frame(5)
    diff = np.abs(with_target.image.astype(int) - empty.image.astype(int)).sum(axis=2) > 10
    ys, xs = np.nonzero(diff)
    box = with_target.truth[0].box
    assert xs.min() >= box.x - 2
    assert xs.max() <= box.x + box.w + 2
    assert ys.min() >= box.y - 2
    assert ys.max() <= box.y + box.h + 2
    assert (xs.mean(), ys.mean()) == pytest.approx(box.center, abs=1.5)


def test_targets_stay_in_frame_or_leave_when_allowed():
    stay = load_scenario("swarm-20").replace(duration_s=20.0, camera_drift_px_s=(0.0, 0.0))
    scene = SyntheticScene(stay, seed=1)
    assert all(t.in_frame for i in range(0, len(scene), 25) for t in scene.truth(i))
    leave = stay.replace(keep_in_frame=False)
    scene = SyntheticScene(leave, seed=1)
    assert any(not t.in_frame for t in scene.truth(len(scene) - 1))


def test_growth_and_occlusion_and_illumination():
    group = TargetGroup(size_px=(20.0, 20.0), growth=2.0, start_px=(320, 240), speed_m_s=(0, 0))
    scene = SyntheticScene(_spec(group=group, duration_s=2.0), seed=0)
    assert scene.truth(len(scene) - 1)[0].box.w == pytest.approx(2 * scene.truth(0)[0].box.w)
    occluded = load_scenario("stress-50")
    scene = SyntheticScene(occluded, seed=3)
    assert any(t.occluded > 0.2 for i in range(0, len(scene), 10) for t in scene.truth(i))
    lit = load_scenario("paper-multi").replace(illumination_amplitude=0.3, noise_std=0.0)
    scene = SyntheticScene(lit, seed=0)
    means = [scene.frame(i).image.mean() for i in (0, 60, 180)]  # period 8 s: 0, +2 s, +6 s
    assert means[1] > means[0] * 1.15 > means[2] * 1.3


@pytest.mark.parametrize("count", [0, 1, 50])
def test_zero_one_and_fifty_targets(count: int):
    spec = load_scenario("stress-50").with_target_count(count).replace(duration_s=0.5)
    frames = list(SyntheticScene(spec, seed=0))
    assert len(frames) == 15
    assert all(len(f.truth) == count for f in frames)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"fps": 0.0}, "fps must be positive"),
        ({"width": -5}, "frame size"),
        ({"duration_s": 0.0}, "duration must be positive"),
        ({"metres_per_pixel": -1.0}, "metres per pixel"),
        ({"targets": (TargetGroup(size_px=(-3.0, 10.0)),)}, "size_px"),
        ({"targets": (TargetGroup(motion="teleport"),)}, "unknown motion model"),
        ({"colour": "red"}, "unknown scenario fields"),
    ],
)
def test_bad_parameters_fail_clearly(change: dict, message: str):
    with pytest.raises(ConfigError, match=message):
        load_scenario("paper-multi").replace(**change)


def test_unknown_scenario_and_bad_cli_values_are_one_line_errors(tmp_path: Path):
    with pytest.raises(ConfigError, match="known: paper-single"):
        load_scenario("no-such-scene")
    for extra in (["--scenario", "nope"], ["--fps", "0"], ["--targets", "51"], ["--width", "-4"]):
        done = subprocess.run(
            [sys.executable, "-m", "gcs", "synth", "--out", str(tmp_path / "x"), *extra],
            capture_output=True,
            text=True,
        )
        assert done.returncode == 2
        assert "Traceback" not in done.stderr
        assert done.stderr.startswith("uavgcs synth: error:")
