"""Scenario specifications: what a synthetic scene contains, read from `data/scenarios.toml`.

Every number a scene uses lives in a `ScenarioSpec`; the generator adds nothing but the seed.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any

from pipeline.errors import ConfigError

MOTIONS = ("constant-velocity", "coordinated-turn", "random-accel", "stop-and-go")
LOOKS = ("blob", "car")
MAX_TARGETS = 50
# Bounds that keep a scene's per-frame arrays allocatable (synth --fps 1e12 ran out of memory).
MAX_FPS = 1000.0
MAX_SIDE = 8192  # px
MAX_FRAMES = 1_000_000

Range = tuple[float, float]


@dataclass(frozen=True)
class TargetGroup:
    """`count` targets sharing a motion model; ranges are sampled per target with the seed."""

    count: int = 1
    motion: str = "constant-velocity"  # one of MOTIONS, or "mixed" to cycle through them
    speed_m_s: Range = (5.0, 8.0)
    size_px: Range = (20.0, 36.0)  # box side before aspect; cars are 1.8x longer than wide
    look: str = "blob"  # one of LOOKS, or "mixed"
    turn_rate_deg_s: Range = (-10.0, 10.0)  # coordinated turn
    accel_std_m_s2: float = 1.0  # random acceleration: white-noise std
    go_s: Range = (2.0, 5.0)  # stop-and-go: time moving, then time stopped
    stop_s: Range = (1.0, 3.0)
    growth: float = 1.0  # size factor reached at the end of the scene (2.0: grows 2x)
    start_px: tuple[float, float] | None = None  # None: a random start inside the frame
    heading_deg: float | None = None  # compass heading, 0 = north (up); None: random

    def validate(self) -> None:
        if not 0 <= self.count <= MAX_TARGETS:
            raise ConfigError(f"a target group needs 0..{MAX_TARGETS} targets, got {self.count}")
        if self.motion not in (*MOTIONS, "mixed"):
            raise ConfigError(f"unknown motion model {self.motion!r}; known: {', '.join(MOTIONS)}")
        if self.look not in (*LOOKS, "mixed"):
            raise ConfigError(f"unknown target look {self.look!r}; known: {', '.join(LOOKS)}")
        _check_range("speed_m_s", self.speed_m_s, low=0.0)
        _check_range("size_px", self.size_px, low=4.0)
        _check_range("go_s", self.go_s, low=0.1)
        _check_range("stop_s", self.stop_s, low=0.0)
        _check_range("turn_rate_deg_s", self.turn_rate_deg_s, low=-360.0)
        if not (self.growth > 0 and math.isfinite(self.growth)):
            raise ConfigError(f"growth must be positive, got {self.growth}")
        if not self.accel_std_m_s2 >= 0:
            raise ConfigError(f"accel_std_m_s2 must be >= 0, got {self.accel_std_m_s2}")


@dataclass(frozen=True)
class ScenarioSpec:
    """A whole scene: camera, frame format, disturbances and target groups."""

    name: str = "custom"
    description: str = ""
    width: int = 640
    height: int = 480
    fps: float = 30.0
    duration_s: float = 20.0
    metres_per_pixel: float = 0.25
    home_px: tuple[float, float] = (320.0, 440.0)
    drone_speed_m_s: float = 15.0
    camera_drift_px_s: tuple[float, float] = (0.0, 0.0)
    noise_std: float = 2.0  # sensor noise, grey levels
    illumination_amplitude: float = 0.0  # relative gain swing, 0.2 = +-20 %
    illumination_period_s: float = 8.0
    occluders: int = 0  # tree canopies drawn over the targets
    keep_in_frame: bool = True  # targets bounce off the frame edges; False lets them leave
    targets: tuple[TargetGroup, ...] = field(default_factory=tuple)

    @property
    def frame_count(self) -> int:
        return round(self.duration_s * self.fps)

    @property
    def target_count(self) -> int:
        return sum(g.count for g in self.targets)

    def validate(self) -> ScenarioSpec:
        if self.width < 16 or self.height < 16:
            raise ConfigError(f"frame size must be at least 16x16, got {self.width}x{self.height}")
        if self.width > MAX_SIDE or self.height > MAX_SIDE:
            raise ConfigError(f"frame size must be at most {MAX_SIDE} px a side, got "
                              f"{self.width}x{self.height}")  # fmt: skip
        if not (0 < self.fps <= MAX_FPS):
            raise ConfigError(f"fps must be positive and at most {MAX_FPS:g}, got {self.fps:g}")
        if not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise ConfigError(f"duration must be positive, got {self.duration_s} s")
        if self.frame_count > MAX_FRAMES:
            raise ConfigError(
                f"{self.frame_count:,} frames ({self.duration_s:g} s at {self.fps:g} fps) is more "
                f"than the {MAX_FRAMES:,} a scene may have"
            )
        if not self.metres_per_pixel > 0:
            raise ConfigError(f"metres per pixel must be positive, got {self.metres_per_pixel}")
        if not self.drone_speed_m_s > 0:
            raise ConfigError(f"drone speed must be positive, got {self.drone_speed_m_s}")
        if self.noise_std < 0 or self.illumination_amplitude < 0 or self.occluders < 0:
            raise ConfigError("noise, illumination amplitude and occluders must be >= 0")
        if not 0 <= self.illumination_amplitude < 1 or self.illumination_period_s <= 0:
            raise ConfigError("illumination amplitude must be in [0, 1) and its period positive")
        if self.target_count > MAX_TARGETS:
            raise ConfigError(f"at most {MAX_TARGETS} targets, got {self.target_count}")
        for group in self.targets:
            group.validate()
        return self

    def with_target_count(self, n: int) -> ScenarioSpec:
        """The same scene with `n` targets: groups are cycled (or cut) in their order."""
        if not 0 <= n <= MAX_TARGETS:
            raise ConfigError(f"target count must be 0..{MAX_TARGETS}, got {n}")
        templates = [dataclasses.replace(g, count=1) for g in self.targets for _ in range(g.count)]
        if not templates:
            templates = [TargetGroup()]
        groups = tuple(templates[i % len(templates)] for i in range(n))
        if n > len(templates):  # repeated templates must not share a fixed start and heading
            groups = tuple(
                g if i < len(templates) else dataclasses.replace(g, start_px=None, heading_deg=None)
                for i, g in enumerate(groups)
            )
        return dataclasses.replace(self, targets=groups).validate()

    def replace(self, **changes: Any) -> ScenarioSpec:
        """A validated copy with some top-level fields changed (CLI overrides)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(f"unknown scenario fields: {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes).validate()


def _check_range(name: str, value: Range, low: float) -> None:
    lo, hi = value
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < low or hi < lo:
        raise ConfigError(f"{name} must be a range [min, max] with min >= {low}, got {value}")


def _as_range(value: Any, name: str) -> Range:
    if isinstance(value, int | float):
        return (float(value), float(value))
    if isinstance(value, list | tuple) and len(value) == 2:
        return (float(value[0]), float(value[1]))
    raise ConfigError(f"{name} must be a number or a [min, max] pair, got {value!r}")


_RANGE_FIELDS = ("speed_m_s", "size_px", "turn_rate_deg_s", "go_s", "stop_s")


def _group_from_toml(raw: dict[str, Any], where: str) -> TargetGroup:
    known = {f.name for f in dataclasses.fields(TargetGroup)}
    unknown = set(raw) - known
    if unknown:
        raise ConfigError(f"{where}: unknown target fields {', '.join(sorted(unknown))}")
    values = dict(raw)
    for name in _RANGE_FIELDS:
        if name in values:
            values[name] = _as_range(values[name], f"{where}.{name}")
    if values.get("start_px") is not None:
        values["start_px"] = tuple(float(v) for v in values["start_px"])
    return TargetGroup(**values)


def scenario_from_toml(name: str, raw: dict[str, Any], defaults: dict[str, Any]) -> ScenarioSpec:
    """Build a spec from one TOML table on top of the `[defaults]` table."""
    merged = {**defaults, **raw}
    groups = merged.pop("targets", [])
    known = {f.name for f in dataclasses.fields(ScenarioSpec)}
    unknown = set(merged) - known
    if unknown:
        raise ConfigError(f"scenario {name!r}: unknown fields {', '.join(sorted(unknown))}")
    for pair in ("home_px", "camera_drift_px_s"):
        if pair in merged:
            merged[pair] = tuple(float(v) for v in merged[pair])
    targets = tuple(_group_from_toml(g, f"{name}.targets[{i}]") for i, g in enumerate(groups))
    return ScenarioSpec(name=name, targets=targets, **merged).validate()


@cache
def _catalogue() -> dict[str, ScenarioSpec]:
    text = resources.files("data").joinpath("scenarios.toml").read_text(encoding="utf-8")
    raw = tomllib.loads(text)
    defaults = raw.pop("defaults", {})
    return {name: scenario_from_toml(name, table, defaults) for name, table in raw.items()}


def scenario_names() -> tuple[str, ...]:
    return tuple(_catalogue())


def load_scenario(name: str) -> ScenarioSpec:
    """The named scenario, or a ConfigError that lists the known names."""
    try:
        return _catalogue()[name]
    except KeyError:
        raise ConfigError(
            f"unknown scenario {name!r}; known: {', '.join(scenario_names())}"
        ) from None
