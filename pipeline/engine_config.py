"""Mission configuration: one dataclass with documented defaults, loadable from TOML."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import ConfigError


@dataclass(frozen=True)
class EngineConfig:
    """Everything the mission engine decides with. Units: metres, seconds."""

    drone_speed: float = 15.0  # planning and pursuit speed, m/s (the paper's 2 px/frame)
    altitude: float = 30.0  # flight altitude above home, m
    capture_radius: float = 4.0  # a target is visited when the drone is this close, m
    home_radius: float = 3.0  # the mission ends when the drone is back this close to home, m
    final_approach: float = 30.0  # below this distance to the intercept, fly a velocity setpoint
    # ... and, where the drone knows the target's velocity (use_prediction), match it and close
    # the gap in about this long once that is within its speed (0: always flat out at the aim).
    approach_time: float = 1.0
    use_prediction: bool = True  # False: plan and fly on current positions (the paper's comparison)
    # Targets stay on the ground the camera sees (a fixed camera over a bounded area, the paper's
    # setup): forecasts keep to the footprint instead of leaving it. False when the camera rides
    # on the pursuing drone and targets may walk out of its view.
    forecast_in_view: bool = True
    # ... and turn back in near its edge: once a target's heading would take it within
    # `edge_margin` m of the edge in `edge_look_ahead_s`, its forecast steers towards the middle at
    # up to `edge_turn_rate_deg_s` (0: it slides along the edge). The defaults are how the
    # synthetic scenes' targets keep to the frame; for a real site they are an assumption.
    edge_margin: float = 4.5
    edge_look_ahead_s: float = 1.0
    edge_turn_rate_deg_s: float = 90.0
    # A target's own turn rate is the slope of its filtered heading over `turn_window_s`, capped
    # at `max_turn_rate_deg_s` (sharper is a manoeuvre, not a turn to hold); headings within
    # `turn_edge_s` of the edge zone are left out, as those turns are the edge model's.
    turn_window_s: float = 2.0
    max_turn_rate_deg_s: float = 15.0
    turn_edge_s: float = 2.0
    # The vehicle's horizontal acceleration limit, m/s^2: the planner charges every turn of theta
    # the s (1 - cos theta) / a seconds it loses (inf: turns are free, the point model).
    drone_accel: float = 6.0
    planner: str = "aco"  # "aco" (improved ant colony), "exact" (Held-Karp) or "greedy"
    planner_time_limit: float = 0.05  # wall-clock budget of one re-plan, s
    replan_period: float = 1.0  # re-plan at least this often while flying, s
    replan_drift: float = 5.0  # re-plan when a planned intercept point moved this far, m ...
    replan_min_interval: float = 0.25  # ... but no more often than this, s
    hysteresis_ratio: float = 0.02  # switch order only if the new plan is this much quicker ...
    hysteresis_s: float = 0.2  # ... and by at least this many seconds
    commit_s: float = 3.0  # within this many seconds of the next intercept, keep that target next
    lost_confidence: float = 0.0  # tracks below this confidence feed no measurement
    seed: int = 0  # seeds the ant colony
    auto_start: bool = False  # start the mission by itself once targets are marked (headless runs)
    auto_start_after: float = 1.0  # ... and observed this long, so their filters have a velocity
    land_at_home: bool = True  # land when home is reached after the last target ...
    land_speed: float = 1.0  # ... once slower than this there, m/s (LAND stops where it is)

    def __post_init__(self) -> None:
        positive = (
            "drone_speed", "drone_accel", "capture_radius", "home_radius", "replan_period",
            "land_speed", "turn_window_s",
        )  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and math.isfinite(value)):
                raise ConfigError(f"{name} must be a positive number, got {value!r}")
        if self.planner not in ("aco", "exact", "greedy"):
            raise ConfigError(f"planner must be aco, exact or greedy, got {self.planner!r}")
        at_least_zero = (
            "edge_margin", "edge_look_ahead_s", "edge_turn_rate_deg_s", "turn_edge_s",
            "max_turn_rate_deg_s", "approach_time",
        )  # fmt: skip
        for name in at_least_zero:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value >= 0 and math.isfinite(value)):
                raise ConfigError(f"{name} must be a number >= 0, got {value!r}")
        if self.planner_time_limit <= 0 or self.altitude < 0:
            raise ConfigError("planner_time_limit must be > 0 and altitude >= 0")

    def replace(self, **changes: Any) -> EngineConfig:
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(f"unknown mission settings: {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_toml(cls, path: str | Path) -> EngineConfig:
        """Read the `[mission]` table (or the top level) of a TOML file."""
        try:
            raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"cannot read mission config {path}: {exc.strerror}") from exc
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"mission config {path} is not valid TOML: {exc}") from exc
        return cls().replace(**raw.get("mission", raw))

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
