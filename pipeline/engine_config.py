"""Mission configuration: one dataclass with documented defaults, loadable from TOML."""

from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import ConfigError

SHIPPED = Path(__file__).resolve().parents[1] / "data" / "mission.toml"


@dataclass(frozen=True)
class EngineConfig:
    """Everything the mission engine decides with. Units: metres, seconds."""

    drone_speed: float = 15.0  # planning and pursuit speed, m/s (the paper's 2 px/frame)
    altitude: float = 30.0  # flight altitude above home, m
    capture_radius: float = 4.0  # a target is visited when the drone is this close, m
    # The planner costs every leg as ending the capture radius short of the target, where the
    # visit counts; the drone aims `capture_aim` of it off each target, towards the tour's next
    # point, as far as it turns that tightly (`pipeline.guidance.pass_offset`: 2 m for a 3 m/s
    # drone, 0.2 m at 15 m/s). Both together, 5 SDD windows (drones at 1.9-7 m/s): predictive
    # 16.63 -> 16.08 s, beating current position on 3 -> 4 of 5; 200 synthetic scenes (truth):
    # 36.19 -> 35.70 s, 94.0 -> 96.0 %. The radius costed alone (capture_aim 0) cost the
    # predictive drone 2 of its 3 SDD wins.
    capture_aim: float = 0.5
    home_radius: float = 3.0  # the mission ends when the drone is back this close to home, m
    final_approach: float = 30.0  # below this distance to the intercept, fly a velocity setpoint
    # ... and, where the drone knows the target's velocity (use_velocity), match it and close
    # the gap in about this long once that is within its speed (0: always flat out at the aim).
    approach_time: float = 1.0
    # The targets' velocities are known (the Kalman filter's, forecast ahead): False plans and
    # flies on current positions only (the paper's comparison drone).
    use_velocity: bool = True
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
    # the s (1 - cos theta) / a seconds it loses (its maximum, 1e6: turns are free, the point
    # model).
    drone_accel: float = 6.0
    planner: str = "aco"  # "aco" (improved ant colony), "exact" (Held-Karp) or "greedy"
    planner_time_limit: float = 0.05  # wall-clock budget of one re-plan, s ...
    # ... or, when > 0, an iteration budget in its place: the colony then plans the same on a busy
    # machine as on an idle one, which batch experiments need (a wall budget makes their results
    # depend on the load). The stall limits still end a settled colony sooner.
    planner_iterations: int = 0
    replan_period: float = 1.0  # re-plan at least this often while flying, s
    replan_drift: float = 5.0  # re-plan when a planned intercept point moved this far, m ...
    replan_min_interval: float = 0.25  # ... but no more often than this, s
    hysteresis_ratio: float = 0.02  # switch order only if the new plan is this much quicker ...
    hysteresis_s: float = 0.2  # ... and by at least this many seconds
    commit_s: float = 3.0  # within this many seconds of the next intercept, keep that target next
    # When every target left outruns the drone (no intercept on its forecast), follow the nearest
    # for this long before turning home: one faster for a while often slows again (0: go home).
    outrun_wait_s: float = 10.0
    # Flapping (pipeline.replan_policy): a return to an order left less than 5 s before must
    # beat `return_noise` x the noise of the flown plan's predicted home time (the root mean square
    # of its moves between re-plans, newest weighted `noise_memory`, each move counted at most
    # `noise_clip` x that noise or `noise_floor` x the clip, whichever is more), a change behind
    # the next target `tail_noise` x it. 200 synthetic scenes (monte-carlo, ground truth,
    # predictive drone; tuned on seeds 0-39): both 0 (off) 36.11 s, 3.48 flip-flops a mission, 20.0
    # order changes a minute; both 2, moves unclipped: 36.45 s, 0.44, 10.3; both 3, clipped at 3 x
    # max(noise, 1 s): 36.19 s, 0.43, 11.0 (seeds 0-39: 35.74 s, 0.45; both 2 clipped: 35.41 s,
    # 0.82). A claimed gain is told ± `gain_band` x the same noise.
    return_noise: float = 3.0
    tail_noise: float = 3.0
    noise_memory: float = 0.3
    noise_clip: float = 3.0
    noise_floor: float = 1.0
    gain_band: float = 2.0  # a claimed gain is told ± this x the home-time noise (or its jump)
    lost_confidence: float = 0.0  # tracks below this confidence feed no measurement
    seed: int = 0  # seeds the ant colony
    auto_start: bool = False  # start the mission by itself once targets are marked (headless runs)
    auto_start_after: float = 1.0  # ... and observed this long, so their filters have a velocity
    land_at_home: bool = True  # land when home is reached after the last target ...
    land_speed: float = 1.0  # ... once slower than this there, m/s (LAND stops where it is)
    # What a run stopped by a signal or the operator's quit leaves a flying vehicle doing:
    # "return" home by the autopilot's RTL, or "land" where it is.
    safe_stop: str = "return"
    # Threads of the KCF tracker a frame's patches are shared between (`KCFParams.workers`):
    # the boxes, and so the mission, are the same bit for bit with any number, only the speed
    # differs. 0 chooses (`pipeline.observe.tracker_threads`): 2 when this process may run on
    # at least 3 cores (the engine's, the decoder's and a free one), else 1.
    tracker_workers: int = 0

    def __post_init__(self) -> None:
        """Every value checked by its declared type (a TOML string is no boolean, a float no
        seed) and, for numbers, finite and in its range: a setting taken with the wrong meaning
        flies the wrong mission."""
        for f in dataclasses.fields(self):
            _check_setting(f.name, str(f.type), getattr(self, f.name))
        if self.planner not in ("aco", "exact", "greedy"):
            raise ConfigError(f"planner must be aco, exact or greedy, got {self.planner!r}")
        if self.safe_stop not in ("return", "land"):
            raise ConfigError(f"safe_stop must be return or land, got {self.safe_stop!r}")

    def replace(self, **changes: Any) -> EngineConfig:
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(f"unknown mission settings: {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_toml(cls, path: str | Path, profile: str | None = None) -> EngineConfig:
        """Read the `[mission]` table (or the top level) of a TOML file, then the `[profile]`
        table over it where there is one (`recorded`: settings for recorded real motion)."""
        try:
            raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"cannot read mission config {path}: {exc.strerror}") from exc
        except UnicodeDecodeError:
            raise ConfigError(f"mission config {path} is not text (UTF-8 TOML)") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"mission config {path} is not valid TOML: {exc}") from exc
        top = {k: v for k, v in raw.items() if not isinstance(v, dict)}
        table = raw.get("mission", top)
        overlay = raw.get(profile, {}) if profile else {}
        if not isinstance(table, dict) or not isinstance(overlay, dict):
            raise ConfigError(f"mission config {path}: [mission] must be a table of settings")
        try:
            return cls().replace(**table).replace(**overlay)
        except ConfigError as exc:
            raise ConfigError(f"mission config {path}: {exc}") from None

    @classmethod
    def shipped(cls, profile: str | None = None) -> EngineConfig:
        """The settings of the shipped `data/mission.toml`, with a profile's table over them."""
        return cls.from_toml(SHIPPED, profile)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# The range of every number setting, ends included: wide enough for any airframe and site, narrow
# enough that arithmetic on them stays finite (drone_speed = 1e308 overflowed the planner).
# Settings named in _ABOVE_ZERO must also be > 0 (a divisor or a period).
_RANGES: dict[str, tuple[float, float]] = {
    "drone_speed": (0.0, 200.0),  # m/s
    "altitude": (0.0, 1000.0),  # m
    "capture_radius": (0.0, 1000.0),  # m
    "capture_aim": (0.0, 0.9),  # share of the capture radius
    "home_radius": (0.0, 1000.0),  # m
    "final_approach": (0.0, 10_000.0),  # m
    "approach_time": (0.0, 60.0),  # s
    "edge_margin": (0.0, 1000.0),  # m
    "edge_look_ahead_s": (0.0, 60.0),
    "edge_turn_rate_deg_s": (0.0, 3600.0),
    "turn_window_s": (0.0, 60.0),
    "max_turn_rate_deg_s": (0.0, 3600.0),
    "turn_edge_s": (0.0, 60.0),
    "drone_accel": (0.0, 1e6),  # m/s^2; 1e6 is the point model (turns cost nothing)
    "planner_time_limit": (0.0, 60.0),  # s
    "planner_iterations": (0, 100_000),  # colony iterations (0: the wall-clock budget)
    "replan_period": (0.0, 3600.0),  # s
    "replan_drift": (0.0, 10_000.0),  # m
    "replan_min_interval": (0.0, 3600.0),  # s
    "hysteresis_ratio": (0.0, 1.0),  # share of the remaining mission
    "hysteresis_s": (0.0, 3600.0),
    "commit_s": (0.0, 3600.0),
    "outrun_wait_s": (0.0, 3600.0),  # s
    "return_noise": (0.0, 100.0),  # multiples of the home-time noise
    "tail_noise": (0.0, 100.0),  # multiples of the home-time noise
    "noise_memory": (0.0, 1.0),  # weight of the newest move
    "noise_clip": (0.0, 100.0),  # multiples of the noise so far
    "noise_floor": (0.0, 3600.0),  # s
    "gain_band": (0.0, 100.0),  # multiples of the home-time noise
    "lost_confidence": (0.0, 1.0),  # tracker confidence
    "seed": (0, 2**32 - 1),  # numpy and numba take unsigned 32-bit seeds
    "auto_start_after": (0.0, 3600.0),  # s
    "land_speed": (0.0, 100.0),  # m/s
    "tracker_workers": (0, 16),  # threads (0: chosen from the cores this process may use)
}
_ABOVE_ZERO = frozenset(
    ("drone_speed", "capture_radius", "home_radius", "turn_window_s", "drone_accel",
     "planner_time_limit", "replan_period", "land_speed")
)  # fmt: skip


def _check_setting(name: str, kind: str, value: Any) -> None:
    """Raise a ConfigError naming `name` unless `value` is of `kind` (the field's annotation) and,
    for a number, finite and within `_RANGES`."""
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{name} must be true or false, got {value!r}")
        return
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{name} must be a string, got {value!r}")
        return
    whole = kind == "int"
    # numbers.Integral/Real: numpy's scalars count too (a seed from a range of them)
    number = isinstance(value, numbers.Integral if whole else numbers.Real)
    if isinstance(value, bool) or not number or not math.isfinite(value):
        what = "a whole number" if whole else "a finite number"
        raise ConfigError(f"{name} must be {what}, got {value!r}")
    low, high = _RANGES.get(name, (-math.inf, math.inf))
    strict = name in _ABOVE_ZERO
    if not (low < value <= high if strict else low <= value <= high):
        bounds = f"{'above' if strict else 'from'} {low:g} {'up ' if strict else ''}to {high:g}"
        raise ConfigError(f"{name} must be {bounds}, got {value!r}")
