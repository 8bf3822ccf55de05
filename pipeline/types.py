"""The shared vocabulary: boxes, frames, georeference, telemetry and commands.

Ground coordinates are local metres (east, north) around the home point; altitude is metres above
home. Image coordinates are pixels, x to the right and y down, boxes as (x, y, w, h) with (x, y)
the top-left corner. Times are seconds on the source's clock.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True)
class Box:
    """An axis-aligned image box: top-left corner (x, y) and size (w, h), in pixels."""

    x: float
    y: float
    w: float
    h: float

    @property
    def center(self) -> tuple[float, float]:
        return (self.x + self.w / 2.0, self.y + self.h / 2.0)

    @classmethod
    def from_center(cls, cx: float, cy: float, w: float, h: float) -> Box:
        return cls(cx - w / 2.0, cy - h / 2.0, w, h)

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.x, self.y, self.w, self.h)

    def is_valid(self) -> bool:
        """Finite with a positive area: the only boxes a tracker can start from."""
        vals = (self.x, self.y, self.w, self.h)
        return all(math.isfinite(v) for v in vals) and self.w > 0 and self.h > 0

    def iou(self, other: Box) -> float:
        ix = max(0.0, min(self.x + self.w, other.x + other.w) - max(self.x, other.x))
        iy = max(0.0, min(self.y + self.h, other.y + other.h) - max(self.y, other.y))
        inter = ix * iy
        union = self.w * self.h + other.w * other.h - inter
        return inter / union if union > 0 else 0.0


@dataclass(frozen=True, slots=True)
class HomePoint:
    """Where the mission starts and ends: the origin of the local ground frame."""

    lat_deg: float = 47.397742  # PX4 SITL's default home, Zurich
    lon_deg: float = 8.545594
    alt_m: float = 488.0


@dataclass(frozen=True)
class Georeference:
    """Pixel -> local ground metres (east, north) as a 3x3 homography, around a home point.

    A homography covers the overhead camera (a scale and an offset) and an oblique one alike; the
    engine only ever maps through it, so both work the same downstream.
    """

    pixel_to_ground: np.ndarray
    home: HomePoint = field(default_factory=HomePoint)

    def __post_init__(self) -> None:
        H = np.asarray(self.pixel_to_ground, dtype=np.float64)
        if H.shape != (3, 3) or not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-12:
            raise ValueError("a georeference needs a finite, invertible 3x3 homography")
        object.__setattr__(self, "pixel_to_ground", H)
        object.__setattr__(self, "_ground_to_pixel", np.linalg.inv(H))

    @classmethod
    def overhead(
        cls, metres_per_pixel: float, home_px: tuple[float, float], home: HomePoint | None = None
    ) -> Georeference:
        """A nadir camera: east grows with x, north grows against y, `home_px` is the origin."""
        if not (metres_per_pixel > 0 and math.isfinite(metres_per_pixel)):
            raise ValueError(f"metres per pixel must be positive, got {metres_per_pixel}")
        s, (hx, hy) = metres_per_pixel, home_px
        H = np.array([[s, 0.0, -s * hx], [0.0, -s, s * hy], [0.0, 0.0, 1.0]])
        return cls(H, home or HomePoint())

    @property
    def metres_per_pixel(self) -> float:
        """Mean linear scale at the home pixel (exact for an overhead camera)."""
        return math.sqrt(abs(np.linalg.det(self.pixel_to_ground[:2, :2])))

    def to_ground(self, pixels: np.ndarray) -> np.ndarray:
        """Map (..., 2) pixel points to (..., 2) ground metres (east, north)."""
        return _apply(self.pixel_to_ground, pixels)

    def to_pixel(self, ground: np.ndarray) -> np.ndarray:
        """Map (..., 2) ground points (east, north) back to pixels."""
        return _apply(self._ground_to_pixel, ground)  # type: ignore[attr-defined]

    def as_list(self) -> list[list[float]]:
        return self.pixel_to_ground.tolist()


def _apply(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    p = np.asarray(pts, dtype=np.float64)
    flat = p.reshape(-1, 2)
    hom = flat @ H[:, :2].T + H[:, 2]
    return (hom[:, :2] / hom[:, 2:3]).reshape(p.shape)


@dataclass(frozen=True, slots=True)
class TruthTarget:
    """Ground truth of one target in one frame, when the source knows it."""

    target_id: int
    box: Box
    velocity_px: tuple[float, float]  # pixels per second in the image
    position_m: tuple[float, float]  # ground (east, north)
    velocity_m: tuple[float, float]  # ground metres per second
    in_frame: bool  # False once the target has left the image
    occluded: float = 0.0  # share of the box hidden, 0..1


@dataclass(frozen=True)
class Frame:
    """One video frame with its time, its georeference and, for synthetic scenes, ground truth."""

    index: int
    timestamp: float
    image: np.ndarray  # BGR uint8, HxWx3
    georef: Georeference
    truth: tuple[TruthTarget, ...] | None = None


class CommandKind(enum.Enum):
    """What the engine asks of the vehicle."""

    GOTO = "goto"  # fly to `position` at up to `speed`
    VELOCITY = "velocity"  # hold `velocity` (final approach on a moving target)
    HOLD = "hold"  # stop and hover where it is
    LAND = "land"


@dataclass(frozen=True, slots=True)
class Command:
    """One vehicle command, in local ground metres."""

    kind: CommandKind
    position: tuple[float, float] | None = None
    velocity: tuple[float, float] | None = None
    speed: float | None = None
    altitude: float | None = None


@dataclass(frozen=True, slots=True)
class Telemetry:
    """What the vehicle reports, in the same local frame as commands."""

    time: float
    position: tuple[float, float]  # east, north metres from home
    velocity: tuple[float, float] = (0.0, 0.0)
    altitude: float = 0.0
    heading_deg: float = 0.0
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    battery: float = 1.0  # remaining share, 0..1
    flight_mode: str = "UNKNOWN"
    armed: bool = False
    in_air: bool = False
    link_ok: bool = True

    @property
    def ground_speed(self) -> float:
        return math.hypot(*self.velocity)
