"""Georeference of real video: a fixed scale, or a nadir camera from telemetry (2h tan(f/2)/W)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.camera import (
    CameraConfig,
    CameraMount,
    FixedScale,
    GeorefOptions,
    TelemetryCamera,
    georeferenced,
)
from pipeline.errors import ConfigError
from pipeline.types import Frame, Georeference, Telemetry

W, H = 640, 480


def tel(altitude: float, heading: float = 0.0, position=(10.0, -5.0)) -> Telemetry:
    return Telemetry(time=0.0, position=position, altitude=altitude, heading_deg=heading)


def test_nadir_scale_is_two_h_tan_half_fov_over_width():
    cam = TelemetryCamera(CameraConfig(hfov_deg=90.0), altitude=30.0)
    geo = cam.georef(W, H, tel(40.0))
    assert geo.metres_per_pixel == pytest.approx(2 * 40.0 * math.tan(math.radians(45)) / W)
    # the image centre is under the vehicle
    assert geo.to_ground(np.array([W / 2, H / 2])) == pytest.approx([10.0, -5.0])


@pytest.mark.parametrize(("heading", "up"), [(0.0, (0, 1)), (90.0, (1, 0)), (180.0, (0, -1))])
def test_body_mount_turns_the_image_with_the_heading(heading, up):
    cam = TelemetryCamera(CameraConfig(hfov_deg=60.0), altitude=30.0)
    geo = cam.georef(W, H, tel(30.0, heading, position=(0.0, 0.0)))
    top = geo.to_ground(np.array([W / 2, 0.0]))  # the middle of the top edge: ahead of the nose
    assert top / np.linalg.norm(top) == pytest.approx(up, abs=1e-9)


def test_north_up_mount_ignores_the_heading():
    cam = TelemetryCamera(CameraConfig(hfov_deg=60.0, mount=CameraMount.NORTH_UP), altitude=30)
    a = cam.georef(W, H, tel(30.0, 0.0)).pixel_to_ground
    b = cam.georef(W, H, tel(30.0, 135.0)).pixel_to_ground
    assert np.allclose(a, b)


def test_without_telemetry_the_view_is_the_planned_hover_over_home():
    cam = TelemetryCamera(CameraConfig(hfov_deg=90.0), altitude=30.0)
    for telemetry in (None, tel(0.0)):  # none yet, or on the ground
        geo = cam.georef(W, H, telemetry)
        assert geo.metres_per_pixel == pytest.approx(60.0 / W)
        assert geo.to_ground(np.array([W / 2, H / 2])) == pytest.approx([0.0, 0.0])


def test_a_live_georeference_rewrites_the_frame_and_a_fixed_one_keeps_it():
    fixed = FixedScale(0.5)
    frame = Frame(0, 0.0, np.zeros((H, W, 3), np.uint8), fixed.georef(W, H, None))
    assert georeferenced(frame, fixed, tel(30.0)) is frame
    assert georeferenced(frame, None, tel(30.0)) is frame
    cam = TelemetryCamera(CameraConfig(hfov_deg=90.0), altitude=30.0)
    moved = georeferenced(frame, cam, tel(30.0))
    assert isinstance(moved.georef, Georeference)
    assert moved.georef.metres_per_pixel == pytest.approx(60.0 / W)


def test_choose_prefers_the_fixed_scale_then_the_camera_else_refuses():
    camera = CameraConfig(hfov_deg=70.0)
    assert isinstance(GeorefOptions(0.2, camera).choose("v"), FixedScale)
    assert isinstance(GeorefOptions(None, camera).choose("v"), TelemetryCamera)
    with pytest.raises(ConfigError, match="v has no georeference, so no plan can be made"):
        GeorefOptions().choose("v")


def test_camera_table_of_a_mission_config(tmp_path):
    path = tmp_path / "mission.toml"
    path.write_text('[mission]\naltitude = 40.0\n[camera]\nhfov_deg = 82.0\nmount = "north-up"\n')
    cam = CameraConfig.from_toml(path)
    assert cam == CameraConfig(82.0, CameraMount.NORTH_UP, 0.0)
    path.write_text('[camera]\nhfov_deg = 82.0\nmount = "sideways"\n')
    with pytest.raises(ConfigError, match="mount is one of body, north-up"):
        CameraConfig.from_toml(path)
    path.write_text("[camera]\nfov = 82.0\n")
    with pytest.raises(ConfigError, match="unknown camera settings: fov"):
        CameraConfig.from_toml(path)
    assert not CameraConfig.from_toml(None).known


def test_the_mission_loop_maps_each_frame_from_its_own_telemetry(tmp_path):
    """A video with a telemetry georeference: the frames the engine sees are mapped from the
    vehicle's reported altitude (45 m), not the camera's planned-hover assumption (30 m)."""
    from pipeline.engine import MissionEngine
    from pipeline.engine_config import EngineConfig
    from pipeline.mission import run_mission
    from pipeline.observe import TruthObserver
    from pipeline.vehicle import KinematicVehicle
    from replay.video_source import VideoFrameSource
    from tests.video_fixtures import scene_video

    path = tmp_path / "v.mp4"
    scene_video(path, seconds=1.0)
    camera = TelemetryCamera(CameraConfig(hfov_deg=90.0), altitude=30.0)
    source = VideoFrameSource(path, georeference=camera)
    assert next(iter(source)).georef.metres_per_pixel == pytest.approx(60.0 / W)  # no telemetry
    seen: list[float] = []
    engine = MissionEngine(EngineConfig(altitude=45.0), observer=TruthObserver())
    run_mission(
        source, engine, KinematicVehicle(), targets=[], georeference=camera,
        on_step=lambda frame, snap: seen.append(frame.georef.metres_per_pixel),
    )  # fmt: skip
    assert len(seen) == 30
    # s = 2 h tan(f/2) / W at the telemetry's h = 45 m
    assert seen == pytest.approx([2 * 45.0 * math.tan(math.radians(45.0)) / W] * 30)
