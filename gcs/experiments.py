"""The paper's experiments as functions: the same scene flown by drones that plan differently.

Each run is a full mission through the engine and the kinematic drone, on the real tracker unless
`truth=True` feeds ground truth instead (to separate tracking error from planning error).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.engine import MissionEngine
from pipeline.engine_config import EngineConfig
from pipeline.forecast import ClairvoyantForecast
from pipeline.mission import MissionResult, StepHook, run_mission
from pipeline.observe import TrackerObserver, TruthObserver
from pipeline.vehicle import KinematicLimits, KinematicVehicle
from replay.scenario import ScenarioSpec
from replay.synthetic import SyntheticScene

# Who flies: how each drone plans, and what it observes.
METHODS: dict[str, dict] = {
    "predictive": {"use_prediction": True, "planner": "aco"},  # the paper's experimental drone
    "current_position": {"use_prediction": False, "planner": "aco"},  # its comparison drone
    "greedy": {"use_prediction": True, "planner": "greedy"},  # nearest intercept next
    # An upper bound, not a drone that could fly: it knows every target's true future trajectory
    # and plans on it exactly (Held-Karp).
    "oracle": {"use_prediction": True, "planner": "exact", "truth": True, "clairvoyant": True},
}


def fly(
    scene: SyntheticScene,
    config: EngineConfig,
    truth: bool = False,
    clairvoyant: bool = False,
    on_step: StepHook | None = None,
) -> MissionResult:
    """One mission over the scene, targets marked from its first frame's ground truth.

    `clairvoyant` plans on the scene's true future instead of the Kalman forecast (needs `truth`,
    which binds each target to the scene's id for it); `on_step` sees every step (a recorder).
    """
    forecast = ClairvoyantForecast(scene.times, scene.trajectories()) if clairvoyant else None
    engine = MissionEngine(
        config, observer=TruthObserver() if truth else TrackerObserver(), forecast=forecast
    )
    limits = KinematicLimits(max_speed=config.drone_speed)
    frames = scene.truth_frames() if truth else iter(scene)  # ground truth needs no pixels
    return run_mission(frames, engine, KinematicVehicle(limits), on_step=on_step)


def fly_method(
    scene: SyntheticScene, method: str, base: EngineConfig, truth: bool
) -> MissionResult:
    settings = dict(METHODS[method])
    observe_truth = settings.pop("truth", False) or truth
    clairvoyant = settings.pop("clairvoyant", False)
    return fly(scene, base.replace(**settings), truth=observe_truth, clairvoyant=clairvoyant)


def paper_config(spec: ScenarioSpec, settings: EngineConfig | None = None) -> EngineConfig:
    """Mission settings of the paper's experiments: the scenario's drone speed, headless start."""
    return (settings or EngineConfig()).replace(drone_speed=spec.drone_speed_m_s, auto_start=True)


@dataclass(frozen=True)
class Reach:
    """How one drone did against the first target it reached."""

    time_s: float | None  # mission time when it captured the target
    path_m: float | None  # distance flown until then


def reach(result: MissionResult) -> Reach:
    if not result.summary.visits:
        return Reach(None, None)
    t_visit = result.summary.visits[0][1] + result.path[0][0]
    pts = np.array([(x, y) for t, x, y in result.path if t <= t_visit + 1e-9])
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0
    return Reach(result.summary.visits[0][1], length)


def compare(
    scene_factory: Callable[[], SyntheticScene],
    base: EngineConfig,
    truth: bool,
    methods: Sequence[str] = ("predictive", "current_position"),
) -> dict[str, MissionResult]:
    """Fly a fresh copy of the same seeded scene once per method."""
    return {m: fly_method(scene_factory(), m, base, truth) for m in methods}


@dataclass(frozen=True)
class MethodStats:
    mean_s: float
    median_s: float
    p95_s: float
    visited_share: float
    completed: int
    scenes: int

    @classmethod
    def of(cls, results: Sequence[MissionResult]) -> MethodStats:
        times = np.array([r.summary.mission_time_s for r in results if r.summary.completed])
        total = sum(r.summary.targets_total for r in results)
        visited = sum(r.summary.targets_visited for r in results)
        if times.size == 0:
            nan = math.nan
            return cls(nan, nan, nan, visited / max(total, 1), 0, len(results))
        return cls(
            mean_s=float(times.mean()),
            median_s=float(np.median(times)),
            p95_s=float(np.percentile(times, 95)),
            visited_share=visited / max(total, 1),
            completed=int(times.size),
            scenes=len(results),
        )


def mission_time_or_inf(result: MissionResult) -> float:
    s = result.summary
    return s.mission_time_s if s.completed and s.mission_time_s is not None else math.inf


def monte_carlo(
    spec: ScenarioSpec,
    seeds: Sequence[int],
    truth: bool = False,
    methods: Sequence[str] = tuple(METHODS),
    progress: Callable[[int], None] | None = None,
    settings: EngineConfig | None = None,
) -> tuple[dict[str, MethodStats], float, dict[str, list[MissionResult]]]:
    """Every method on every seeded scene; returns stats, predictive's win rate and the runs.

    `settings` are the mission settings every drone starts from (default the engine's).
    """
    base = paper_config(spec, settings)
    runs: dict[str, list[MissionResult]] = {m: [] for m in methods}
    for k, seed in enumerate(seeds):
        for method, result in compare(
            lambda s=seed: SyntheticScene(spec, s), base, truth, methods
        ).items():
            runs[method].append(result)
        if progress:
            progress(k + 1)
    stats = {m: MethodStats.of(r) for m, r in runs.items()}
    win_rate = math.nan
    if "predictive" in runs and "current_position" in runs:
        pairs = zip(runs["predictive"], runs["current_position"], strict=True)
        wins = [mission_time_or_inf(p) < mission_time_or_inf(c) for p, c in pairs]
        win_rate = float(np.mean(wins)) if wins else math.nan
    return stats, win_rate, runs
