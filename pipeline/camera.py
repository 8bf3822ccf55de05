"""Pixels -> ground metres for real video: a fixed scale, or the camera's view from telemetry.

A synthetic scene and a project recording carry their own georeference; a video file or a live
stream does not. Two things can supply it:

- a fixed overhead camera of known scale (`--metres-per-pixel`): the image centre over home;
- a nadir camera on the vehicle whose horizontal field of view is in the mission config
  (`[camera]` table): at altitude h with field of view f over W pixels it sees
  s = 2 h tan(f / 2) / W metres per pixel, centred under the vehicle and turned with its heading
  (or held north-up by a gimbal).

When neither is known the source refuses to open (`GeorefOptions.choose`): planning on a guessed
scale would fly the drone to the wrong place.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from pipeline.errors import ConfigError
from pipeline.types import Frame, Georeference, HomePoint, Telemetry


class CameraMount(enum.Enum):
    """Which way the top of the image points."""

    BODY = "body"  # fixed to the airframe: image up is the vehicle's nose (plus `yaw_deg`)
    NORTH_UP = "north-up"  # a gimbal holds the image's top to the north (plus `yaw_deg`)


@dataclass(frozen=True)
class CameraConfig:
    """The `[camera]` table of a mission config; `hfov_deg = 0` means not known."""

    hfov_deg: float = 0.0  # horizontal field of view, degrees
    mount: CameraMount = CameraMount.BODY
    yaw_deg: float = 0.0  # image up, clockwise from the nose (BODY) or from north (NORTH_UP)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.hfov_deg) and 0.0 <= self.hfov_deg < 180.0):
            raise ConfigError(f"camera hfov_deg must be 0 (unknown) .. 180, got {self.hfov_deg}")
        if not math.isfinite(self.yaw_deg):
            raise ConfigError(f"camera yaw_deg must be finite, got {self.yaw_deg}")

    @property
    def known(self) -> bool:
        return self.hfov_deg > 0.0

    @classmethod
    def from_mapping(cls, raw: dict[str, Any]) -> CameraConfig:
        unknown = set(raw) - {"hfov_deg", "mount", "yaw_deg"}
        if unknown:
            raise ConfigError(f"unknown camera settings: {', '.join(sorted(unknown))}")
        mount = raw.get("mount", CameraMount.BODY.value)
        try:
            return cls(
                hfov_deg=float(raw.get("hfov_deg", 0.0)),
                mount=CameraMount(mount),
                yaw_deg=float(raw.get("yaw_deg", 0.0)),
            )
        except ValueError as exc:
            choices = ", ".join(m.value for m in CameraMount)
            raise ConfigError(f"camera settings: {exc} (mount is one of {choices})") from None

    @classmethod
    def from_toml(cls, path: str | Path | None) -> CameraConfig:
        """The `[camera]` table of a mission config file (none: an unknown camera)."""
        if path is None:
            return cls()
        try:
            raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"cannot read mission config {path}: {exc.strerror}") from exc
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"mission config {path} is not valid TOML: {exc}") from exc
        table = raw.get("camera", {})
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: [camera] must be a table")
        return cls.from_mapping(table)


class Georeferencer(Protocol):
    """Gives each frame of an image source its pixel -> ground map."""

    @property
    def description(self) -> str:
        """How the scale is known, for reports."""
        ...

    @property
    def live(self) -> bool:
        """True: the map follows the vehicle's telemetry frame by frame."""
        ...

    def georef(self, width: int, height: int, telemetry: Telemetry | None) -> Georeference: ...


@dataclass(frozen=True)
class FixedScale:
    """An overhead camera of known scale, its image centre over the home point."""

    metres_per_pixel: float
    home: HomePoint = field(default_factory=HomePoint)
    live = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.metres_per_pixel) and self.metres_per_pixel > 0):
            raise ConfigError(f"metres per pixel must be positive, got {self.metres_per_pixel}")

    @property
    def description(self) -> str:
        return f"fixed scale {self.metres_per_pixel:g} m per pixel (--metres-per-pixel)"

    def georef(self, width: int, height: int, telemetry: Telemetry | None) -> Georeference:
        return _overhead(self.metres_per_pixel, width, height, self.home)


@functools.lru_cache(maxsize=8)  # one per video size: frames share it (it is immutable)
def _overhead(metres_per_pixel: float, width: int, height: int, home: HomePoint) -> Georeference:
    return Georeference.overhead(metres_per_pixel, (width / 2.0, height / 2.0), home)


@dataclass(frozen=True)
class TelemetryCamera:
    """A nadir camera on the vehicle: scale from altitude and field of view, turned by heading.

    Before any telemetry (or while the vehicle reports no height above ground) the view is the
    one the mission plans to fly: `altitude` metres over home, image up to the north."""

    camera: CameraConfig
    altitude: float  # the mission's flight altitude, m: the assumption until telemetry says
    home: HomePoint = field(default_factory=HomePoint)
    live = True

    def __post_init__(self) -> None:
        if not self.camera.known:
            raise ConfigError("a telemetry georeference needs the camera's hfov_deg")

    @property
    def description(self) -> str:
        return (
            f"telemetry: altitude, heading and a {self.camera.hfov_deg:g} deg field of view "
            f"({self.camera.mount.value} mount)"
        )

    def georef(self, width: int, height: int, telemetry: Telemetry | None) -> Georeference:
        h, east, north, heading = self.altitude, 0.0, 0.0, 0.0
        tel = telemetry
        if tel is not None and math.isfinite(tel.altitude) and tel.altitude > 0:
            h, (east, north), heading = tel.altitude, tel.position, tel.heading_deg
        h = max(h, 1.0)  # on the ground the footprint is a point: keep the map invertible
        # metres per pixel of a nadir camera: s = 2 h tan(f / 2) / W
        s = 2.0 * h * math.tan(math.radians(self.camera.hfov_deg) / 2.0) / width
        up = self.camera.yaw_deg + (heading if self.camera.mount is CameraMount.BODY else 0.0)
        th = math.radians(up)  # image up points at bearing th (clockwise from north)
        c, si = math.cos(th), math.sin(th)
        cx, cy = width / 2.0, height / 2.0
        # ground = p + s (dx r - dy u), image right r = (cos th, -sin th), up u = (sin th, cos th)
        H = np.array(
            [
                [s * c, -s * si, east - s * (c * cx - si * cy)],
                [-s * si, -s * c, north + s * (si * cx + c * cy)],
                [0.0, 0.0, 1.0],
            ]
        )
        return Georeference(H, self.home)


@dataclass(frozen=True)
class GeorefOptions:
    """What the operator said about a camera without a georeference of its own."""

    metres_per_pixel: float | None = None  # --metres-per-pixel: a fixed overhead camera
    camera: CameraConfig = CameraConfig()  # the mission config's [camera] table
    altitude: float = 30.0  # the mission's flight altitude, m
    home: HomePoint | None = None

    def choose(self, what: str) -> Georeferencer:
        """The fixed scale when given, else the telemetry camera when its FOV is known; else
        a ConfigError: without a scale no plan can be made."""
        home = self.home or HomePoint()
        if self.metres_per_pixel is not None:
            return FixedScale(self.metres_per_pixel, home)
        if self.camera.known:
            return TelemetryCamera(self.camera, self.altitude, home)
        raise ConfigError(
            f"{what} has no georeference, so no plan can be made from it: give "
            "--metres-per-pixel M (a fixed overhead camera), or the camera's hfov_deg in the "
            "[camera] table of --config (pixels to metres from the vehicle's altitude and heading)"
        )


def georeferenced(frame: Frame, georeference: Georeferencer | None, telemetry: Telemetry) -> Frame:
    """`frame` with the map its camera had at `telemetry`, for a live georeference; else as is.

    The mission loops call it between advancing the vehicle and stepping the engine, so the map
    is the vehicle's pose at the frame's own time."""
    if georeference is None or not georeference.live:
        return frame
    h, w = frame.image.shape[:2]
    return dataclasses.replace(frame, georef=georeference.georef(w, h, telemetry))
