"""Build a console session from command-line choices (shared by `console` and `demo`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gcs.console.feed import FrameFeed, open_feed
from gcs.console.session import MissionSession
from gcs.console.vehicles import KinematicLink, VehicleLink, open_link
from pipeline.camera import GeorefOptions
from pipeline.engine import MissionEngine
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError, GcsError
from pipeline.observe import Observer, TrackerObserver, TruthObserver


@dataclass
class Launch:
    session: MissionSession
    notices: list[str] = field(default_factory=list)


def make_observer(kind: str) -> Observer:
    if kind == "tracker":
        return TrackerObserver()
    if kind == "truth":
        return TruthObserver()
    raise ConfigError(f"observer must be tracker or truth, got {kind!r}")


def launch(
    source: str,
    vehicle: str = "kinematic",
    *,
    topic: str | None = None,
    config: EngineConfig | None = None,
    observer: str = "tracker",
    time_scale: float = 1.0,
    duration_s: float | None = None,
    fallback: bool = False,
    georef: GeorefOptions | None = None,
    playing: bool = True,
) -> Launch:
    """Open the feed and the vehicle and build the session; `fallback` turns a vehicle that
    cannot start into the in-process drone with a notice (the demo), instead of an error.
    `georef` maps a video's pixels to metres (a fixed scale or the camera's field of view).
    `time_scale` is the replay's speed, and the simulator's clock with `vehicle` sim; a session
    not `playing` shows its first frame and waits."""
    if not (time_scale > 0 and math.isfinite(time_scale)):
        raise ConfigError(f"--time-scale must be a positive number, got {time_scale:g}")
    feed: FrameFeed = open_feed(source, topic, duration_s, georef)
    notices: list[str] = []
    try:
        link: VehicleLink = open_link(vehicle, time_scale)
    except GcsError as exc:
        if not fallback:
            raise
        link = KinematicLink()
        notices.append(f"{exc}; flying the in-process drone instead (--vehicle kinematic)")
    engine = MissionEngine(config or EngineConfig(), observer=make_observer(observer))
    if link.fixed_speed is not None and time_scale != link.fixed_speed:
        notices.append(f"the replay runs at x{link.fixed_speed:g} with a live vehicle")
        time_scale = link.fixed_speed
    return Launch(MissionSession(feed, engine, link, speed=time_scale, playing=playing), notices)
